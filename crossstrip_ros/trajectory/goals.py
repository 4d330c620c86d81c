"""A tip goal's vocabulary: its states, what it asks for, and what goal_status says of it."""

from dataclasses import dataclass, field
import enum


class GoalState(str, enum.Enum):
    """The states of a goal on ``goal_status`` (the value is the message text)."""

    ACCEPTED = 'accepted'
    EXECUTING = 'executing'
    SUCCEEDED = 'succeeded'
    REJECTED = 'rejected'
    ABORTED = 'aborted'
    PREEMPTED = 'preempted'
    CANCELED = 'canceled'

    def __str__(self):
        return self.value

    @property
    def terminal(self):
        """Return True for the states that end a goal (each goal gets exactly one)."""
        return self in TERMINAL

    @property
    def level(self):
        """Return 0 (OK), 1 (WARN) or 2 (ERROR), as the contract maps the state."""
        return _LEVELS[self]


# The states by their short names (the executor and its parts speak of them all the time).
ACCEPTED, EXECUTING, SUCCEEDED = GoalState.ACCEPTED, GoalState.EXECUTING, GoalState.SUCCEEDED
REJECTED, ABORTED = GoalState.REJECTED, GoalState.ABORTED
PREEMPTED, CANCELED = GoalState.PREEMPTED, GoalState.CANCELED

# The set-point that asks the driver to brake to a hold, and how a stop is watched.
STOP = 'stop'
STOP_TIMEOUT = 3.0         # s to see the slides at rest after a stop before ending anyway
STOP_RESEND = 0.5          # s between repeated stops while the slides still move
STOP_REST_STATES = 3       # joint states in a row at rest that end a stopping goal

TERMINAL = frozenset((GoalState.SUCCEEDED, GoalState.REJECTED, GoalState.ABORTED,
                      GoalState.PREEMPTED, GoalState.CANCELED))
OK, WARN, ERROR = 0, 1, 2
_LEVELS = {GoalState.ACCEPTED: OK, GoalState.EXECUTING: OK, GoalState.SUCCEEDED: OK,
           GoalState.PREEMPTED: WARN, GoalState.CANCELED: WARN, GoalState.REJECTED: ERROR,
           GoalState.ABORTED: ERROR}


@dataclass(frozen=True)
class TipGoal:
    """A planar tip goal as received: id, point (m) and frame."""

    goal_id: str
    x: float
    y: float
    z: float
    frame: str = ''


@dataclass
class GoalStatus:
    """One goal_status message: the goal id, its state, the reason, and key values."""

    goal_id: str
    state: GoalState
    reason: str = ''
    values: dict = field(default_factory=dict)

    @property
    def level(self):
        """Return OK, WARN or ERROR as the contract maps it from the state."""
        return self.state.level


def goal_id_from_stamp(sec, nanosec):
    """Return the contract's goal id for a header stamp: '<sec>.<nanosec:09d>'."""
    return f'{sec}.{nanosec:09d}'
