"""The driver's vocabulary: its states, the homing phases, and an axis's feedback."""

import enum
from typing import NamedTuple, Optional


class DriverState(str, enum.Enum):
    """What the driver reports on ``driver_state`` (the value is the text on the topic)."""

    STARTING = 'starting'      # booting, configuring and enabling the drives
    HOMING = 'homing'
    READY = 'ready'            # motion commands are executed
    HALTED = 'halted'          # quick-stopped, disabled or not homed: the reason says which
    FAULT = 'fault'            # a fault stopped both axes; recover clears it
    STOPPED = 'stopped'        # shut down

    def __str__(self):
        return self.value


class HomingPhase(enum.Enum):
    """Where an axis is in its homing procedure (CiA 402 homing mode 6)."""

    SET_MODE = 'switching to homing mode'
    START = 'starting'
    RUNNING = 'running'
    RESTORE_MODE = 'switching back to profile position mode'


class Feedback(NamedTuple):
    """An axis as the master last heard it (None where nothing was heard yet)."""

    statusword: Optional[int]
    position: Optional[float]          # m
    velocity: Optional[float]          # m/s
    feedback_age: Optional[float]      # s since the last TPDO, by the bus's clock
    heartbeat_age: Optional[float]     # s since the last heartbeat, by the bus's clock


class MasterPhase(enum.Enum):
    """The master's own steps (each shows as a DriverState: master._PUBLIC says which)."""

    BOOTING = 'starting: booting and configuring the drives'
    CONFIGURED = 'configured; the drives are disabled until enabled'
    ENABLING = 'starting: enabling the drives'
    HOMING = 'homing'
    READY = 'ready'
    DISABLED = 'disabled; call enable'
    HALTED = 'halted; call enable or recover'
    NOT_HOMED = 'not homed'
    FAULT = 'fault'
    STOPPING = 'stopping: bringing the drives to standstill, then disabling them'
    STOPPED = 'stopped'
