"""
How an axis homes: the CiA 402 homing mode run to its end.

The positions before and after are recorded, so a zeroing method that shifts the frame says so.
"""

from crossstrip_ros.cia402 import objects as od, statemachine as sm
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis_words import _HOLD_SET_POINT, _HOMING_START
from crossstrip_ros.driver.boot import AxisError, NO_HOMING
from crossstrip_ros.driver.state import HomingPhase


class AxisHoming:
    """The homing of one axis (a part of Axis)."""

    def start_homing(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        if self.config.homing_method == NO_HOMING:
            return                    # absolute position: nothing to home
        with self._lock:
            self.progress.clear()
        self.homed = False
        self._homing = HomingPhase.SET_MODE
        self._homing_deadline = now + self.master.homing_timeout
        self._homing_from = self.feedback().position
        self._set_mode(od.HOMING_MODE)

    @property
    def homing(self):
        """Return True while homing runs."""
        return self._homing is not None

    def _describe_homing(self):
        after = self.feedback().position
        before = 'unknown' if self._homing_from is None else f'{self._homing_from * 1e3:.3f} mm'
        return (f'{self.config.joint}: homed with method {self.config.homing_method}: the '
                f'position read {before} before and {after * 1e3:.3f} mm after')

    def _step_homing(self, now, state, statusword):
        joint = self.config.joint
        if now > self._homing_deadline:
            self._homing = None
            raise AxisError(f'{joint}: homing did not finish within '
                            f'{self.master.homing_timeout} s')
        if state is not State.OPERATION_ENABLED:
            self._step_power(now, state)
            return []
        if self._homing is HomingPhase.START:
            if self._controlword != _HOLD_SET_POINT:
                self._send(_HOLD_SET_POINT, now=now)      # bit 4 low first: homing starts on
            else:                                         # its rising edge
                self._send(_HOMING_START, now=now)
                self._homing = HomingPhase.RUNNING
            return []
        if statusword & sm.SW_HOMING_ERROR:
            self._homing = None
            raise AxisError(f'{joint}: the drive reported a homing error '
                            f'(statusword 0x{statusword:04X})')
        if statusword & sm.SW_HOMING_ATTAINED and statusword & sm.SW_TARGET_REACHED:
            with self._lock:
                position = self._position
            self._send(_HOLD_SET_POINT, position, now)
            self._homing = HomingPhase.RESTORE_MODE
            self._set_mode(od.PROFILE_POSITION_MODE)
        return []
