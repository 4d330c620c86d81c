"""
An axis's motion profile on the drive: written by the SDO worker, taken by the control cycle.

A new profile (velocity, accelerations) goes to the drive as a
:class:`~crossstrip_ros.driver.axis_jobs.ProfileWrite`; the axis moves by it (its stops, its
progress watch) only once the drive holds it, and only the control cycle changes the axis's
configuration. A write whose caller gave up and that lands later is undone (the old profile
written back), so that the drive, the axis and the parameters never disagree for long.
"""

from crossstrip_ros.driver.axis_jobs import outcome, ProfileWrite
from crossstrip_ros.driver.boot import AxisError
from crossstrip_ros.driver.config import profile_excess


class AxisProfile:
    """The profile writes of one axis (a part of Axis)."""

    def __init__(self, axis):
        self.axis = axis
        self._writes = []              # ProfileWrites under way

    def refusal(self, config):
        """Return why ``config``'s profile cannot be written now ('' if it can)."""
        axis = self.axis
        if axis.busy or not axis.operational:
            return (f'{axis.config.joint} is not configured yet (booting or silent); set the '
                    f'profile again once driver_state is ready')
        return profile_excess(config, axis._setup.maxima)

    def write(self, config):
        """
        Write ``config``'s motion profile (velocity, accelerations) to the drive, then take it.

        Return its :class:`ProfileWrite`: ``done`` is completed by the step that takes it (the
        drive holds the new profile and the axis moves by it). If a write fails, the old
        profile is written back and nothing changes here (``done`` fails). Refused
        (ValueError) while the drive is not configured or a boot is under way: the boot would
        write the old profile after it.
        """
        refusal = self.refusal(config)
        if refusal:
            raise ValueError(refusal)
        axis = self.axis
        old = axis.config
        new_setup, old_setup = axis.drive_setup(config), axis.drive_setup(old)

        def write():
            try:
                new_setup.write_profile()
            except Exception as error:      # noqa: B902 - any SDO error: back to the old one
                try:
                    old_setup.write_profile()
                except Exception as again:  # noqa: B902
                    raise AxisError(f'{error}; writing the old profile back failed too '
                                    f'({again}): the drive may hold part of the new one until '
                                    f'its next boot') from error
                raise

        self._writes.append(ProfileWrite(config, old, axis.jobs.run(write)))
        return self._writes[-1]

    def take(self):
        """Apply the profile writes the worker has finished; return the events."""
        events = []
        joint = self.axis.config.joint
        for write in [w for w in self._writes if w.job.done()]:
            self._writes.remove(write)
            error = outcome(write.job)
            if error is not None:
                write.done.set_exception(AxisError(
                    f'{joint}: a stop came first; the profile write was dropped')
                    if write.job.cancelled() else error)
                if write.abandoned and not write.job.cancelled():
                    events.append(('warning', f'{joint}: the profile write that timed out '
                                              f'failed later ({error}); the drive holds the '
                                              f'profile it had'))
                continue
            if write.abandoned and not write.undo:
                # Answered 'old profile kept' already: the drive must not run the new one.
                write.done.set_exception(AxisError(f'{joint}: the profile write timed out'))
                try:
                    self.write(write.old).undo = True
                except ValueError as refused:
                    self._take(write.config)
                    events.append(('error', f'{joint}: the profile write that timed out landed '
                                            f'later, and the old profile cannot be written '
                                            f'back now ({refused}): the driver runs the new '
                                            f'profile, the parameters still show the old one'))
                    continue
                events.append(('warning', f'{joint}: the profile write that timed out landed '
                                          f'later; writing the old profile back'))
                continue
            self._take(write.config)
            write.done.set_result(write.config)
            if write.undo:
                events.append(('info', f'{joint}: the old profile is back on the drive'))
        return events

    def _take(self, config):
        axis = self.axis
        axis.config = config
        axis.supervision.progress.set_profile(config.velocity, config.acceleration,
                                              config.deceleration)
