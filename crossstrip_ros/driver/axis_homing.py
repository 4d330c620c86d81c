"""
How an axis homes: the CiA 402 homing mode run to its end (driver/handshakes.HomingProcedure).

The positions before and after are recorded, so a zeroing method that shifts the frame says so.
"""

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.boot import AxisError, NO_HOMING
from crossstrip_ros.driver.handshakes import HomingProcedure, HomingStep


class AxisHoming:
    """The homing of one axis (a part of Axis): the procedure, the reference, the record."""

    def __init__(self, axis):
        self.axis = axis
        self.homed = axis.config.homing_method == NO_HOMING
        self.unreferenced = ''         # why the axis is not homed and must not home by itself
        self.record = ''               # the last homing: positions before and after
        self.procedure = None          # the HomingProcedure under way
        self._from = None              # where the slide read when it began (m)

    @property
    def running(self):
        """Return True while homing runs."""
        return self.procedure is not None

    @property
    def in_homing_mode(self):
        """Return True while the drive runs (or is to start) its homing method."""
        return self.procedure is not None and self.procedure.in_homing_mode

    def boot_starts(self, keep_homing):
        """Begin a boot: the reference stays only if asked to (and there is one)."""
        self.homed = self.axis.config.homing_method == NO_HOMING or (self.homed and keep_homing)
        self.procedure = None

    def abandon(self):
        """End the homing under way: a stop came (its axis is then not homed)."""
        self.procedure = None

    def start(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        axis = self.axis
        if axis.config.homing_method == NO_HOMING:
            return                    # absolute position: nothing to home
        axis.supervision.progress.clear()
        self.homed = False
        self.procedure = HomingProcedure(axis.config.joint, now, axis.master.homing_timeout)
        self._from = axis.feedback().position
        axis.set_mode(od.HOMING_MODE)

    def mode_switched(self):
        """Take a finished mode switch; return the events (the homing's end)."""
        if self.procedure is None or not self.procedure.mode_taken():
            return []
        self.procedure = None
        self.homed = True
        self.unreferenced = ''
        after = self.axis.feedback().position
        before = 'unknown' if self._from is None else f'{self._from * 1e3:.3f} mm'
        self.record = (f'{self.axis.config.joint}: homed with method '
                       f'{self.axis.config.homing_method}: the position read {before} before '
                       f'and {after * 1e3:.3f} mm after')
        return [('info', self.record)]

    def step(self, now, state, statusword):
        """Run this cycle's part of the homing (the drive is in homing mode)."""
        axis = self.axis
        try:
            step, controlword = self.procedure.step(now, state is State.OPERATION_ENABLED,
                                                    statusword, axis.controlword)
        except AxisError:
            self.procedure = None
            raise
        if step is HomingStep.POWER:
            axis.step_power(now, state)
        elif step is HomingStep.SEND:
            axis.send(controlword, now=now)
        elif step is HomingStep.FINISH:
            axis.send(controlword, axis.position_counts, now)
            axis.set_mode(od.PROFILE_POSITION_MODE)
