"""
The two exchanges of controlword and statusword an axis runs with its drive, as state machines.

Pure logic: each says what to send next from what the drive answered; the axis sends it.

- The set-point handshake of profile position mode (CiA 402 bits 4 and 12): a set-point goes out
  with bit 4 high, the drive acknowledges it with bit 12, the master drops bit 4 and the drive
  drops bit 12. Only then can the next set-point go out; one that comes in between waits, and
  the latest such wins.
- Homing (mode 6): switch to homing mode, bit 4 low then high (homing starts on its rising edge),
  wait for "homing attained" with "target reached", hold where the slide stands and switch
  back to profile position mode.
"""

import enum
from typing import NamedTuple, Optional

from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.driver.axis_words import _HOLD_SET_POINT, _HOMING_START, _RESEND_AFTER, \
    _SET_POINT
from crossstrip_ros.driver.boot import AxisError
from crossstrip_ros.driver.state import HomingPhase


class Send(NamedTuple):
    """A controlword to send; ``target`` None keeps the last target."""

    controlword: int
    target: Optional[int] = None      # counts
    new_set_point: bool = False       # the drive is to follow a new target (watch it)


class SetPointPhase(enum.Enum):
    """Where the set-point handshake stands."""

    IDLE = 'idle'                                 # the next set-point goes out at once
    AWAITING_ACK = 'awaiting the acknowledgement'  # bit 4 high, bit 12 not yet
    AWAITING_RELEASE = 'awaiting the release'      # bit 4 low, bit 12 still high


class SetPointHandshake:
    """The set-point handshake of one axis."""

    def __init__(self):
        self.phase = SetPointPhase.IDLE
        self.pending = None           # counts waiting for the handshake of the one before

    def clear(self):
        """Forget the exchange under way (a stop, an enable, a boot): the next goes out at once."""
        self.phase = SetPointPhase.IDLE
        self.pending = None

    def offer(self, counts):
        """Return the Send for a new set-point now, or None if it waits (it is kept as pending)."""
        if self.phase is not SetPointPhase.IDLE:
            self.pending = counts
            return None
        self.phase = SetPointPhase.AWAITING_ACK
        return Send(_SET_POINT, counts, True)

    def step(self, acknowledged, since_sent):
        """
        Return the Send this cycle needs, or None.

        ``acknowledged`` is the statusword's bit 12; ``since_sent`` is the time (s) since the
        last controlword went out: one unanswered for ``_RESEND_AFTER`` is sent again.
        """
        if self.phase is SetPointPhase.AWAITING_ACK:
            if acknowledged:
                self.phase = SetPointPhase.AWAITING_RELEASE
                return Send(_HOLD_SET_POINT)
            return Send(_SET_POINT) if since_sent > _RESEND_AFTER else None
        if self.phase is SetPointPhase.AWAITING_RELEASE:
            if not acknowledged:
                self.phase = SetPointPhase.IDLE
                target, self.pending = self.pending, None
                return None if target is None else self.offer(target)
            return Send(_HOLD_SET_POINT) if since_sent > _RESEND_AFTER else None
        return None


class HomingStep(enum.Enum):
    """What a homing procedure needs of its axis this cycle."""

    WAIT = 'wait'
    POWER = 'bring the power stage to operation enabled'
    SEND = 'send the controlword given'
    FINISH = 'hold where the slide stands and switch back to profile position mode'


class HomingProcedure:
    """
    One homing run of one axis, from the switch into homing mode to the switch back.

    The mode switches are SDO jobs: :meth:`mode_taken` is told when one is done.
    """

    def __init__(self, joint, now, timeout):
        self.joint = joint
        self.timeout = timeout
        self.deadline = now + timeout
        self.phase = HomingPhase.SET_MODE

    @property
    def in_homing_mode(self):
        """Return True while the drive runs (or is to start) its homing method."""
        return self.phase in (HomingPhase.START, HomingPhase.RUNNING)

    def mode_taken(self):
        """Take a finished mode switch; return True if the homing is done (back in PP mode)."""
        if self.phase is HomingPhase.SET_MODE:
            self.phase = HomingPhase.START
        elif self.phase is HomingPhase.RESTORE_MODE:
            return True
        return False

    def step(self, now, enabled, statusword, controlword):
        """
        Return (HomingStep, controlword or None) for this cycle; raise AxisError if it fails.

        ``enabled``: the drive is operation enabled; ``controlword``: the last one sent.
        """
        if now > self.deadline:
            raise AxisError(f'{self.joint}: homing did not finish within {self.timeout} s')
        if not self.in_homing_mode:
            return HomingStep.WAIT, None
        if not enabled:
            return HomingStep.POWER, None
        if self.phase is HomingPhase.START:
            if controlword != _HOLD_SET_POINT:
                return HomingStep.SEND, _HOLD_SET_POINT     # bit 4 low first: homing starts
            self.phase = HomingPhase.RUNNING                # on its rising edge
            return HomingStep.SEND, _HOMING_START
        if statusword & sm.SW_HOMING_ERROR:
            raise AxisError(f'{self.joint}: the drive reported a homing error '
                            f'(statusword 0x{statusword:04X})')
        if statusword & sm.SW_HOMING_ATTAINED and statusword & sm.SW_TARGET_REACHED:
            self.phase = HomingPhase.RESTORE_MODE
            return HomingStep.FINISH, _HOLD_SET_POINT
        return HomingStep.WAIT, None
