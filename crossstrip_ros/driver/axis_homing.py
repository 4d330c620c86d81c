"""
How an axis homes: the CiA 402 homing mode run to its end (driver/handshakes.HomingProcedure).

The positions before and after are recorded, so a zeroing method that shifts the frame says so.
"""

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.boot import AxisError, NO_HOMING
from crossstrip_ros.driver.handshakes import HomingProcedure, HomingStep


class AxisHoming:
    """The homing of one axis (a part of Axis)."""

    def start_homing(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        if self.config.homing_method == NO_HOMING:
            return                    # absolute position: nothing to home
        with self._lock:
            self.progress.clear()
        self.homed = False
        self._homing = HomingProcedure(self.config.joint, now, self.master.homing_timeout)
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
        try:
            step, controlword = self._homing.step(now, state is State.OPERATION_ENABLED,
                                                  statusword, self._controlword)
        except AxisError:
            self._homing = None
            raise
        if step is HomingStep.POWER:
            self._step_power(now, state)
        elif step is HomingStep.SEND:
            self._send(controlword, now=now)
        elif step is HomingStep.FINISH:
            with self._lock:
                position = self._position
            self._send(controlword, position, now)
            self._set_mode(od.PROFILE_POSITION_MODE)
