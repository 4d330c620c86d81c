"""
How an axis stops: a ramp to standstill, then a hold or a disable.

Never a power cut under a moving slide: the disable waits for standstill, within a deadline.
A stop comes before SDO work: what waits for the axis's worker (a profile write) is dropped.
"""

import time

from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis_words import _HALT, _LOG, _RESEND_AFTER
from crossstrip_ros.driver.boot import AxisError
from crossstrip_ros.driver.stopping import After, Ramp, StandstillWatch, Stop, stop_time


class AxisStops:
    """The stops of one axis (a part of Axis): the Stop under way and the standstill watch."""

    def __init__(self, axis):
        self.axis = axis
        self.stop = None               # the Stop under way
        self.standstill_watch = StandstillWatch(axis.master.feedback_period)
        self._late = []                # stops that ended at their deadline, not at standstill

    def take_late(self):
        """Return (once) the stops that ended at their deadline rather than at standstill."""
        late, self._late = self._late, []
        return late

    def _begin(self):
        """Do what every stop does first: forget the set-points, drop the queued SDO work."""
        axis = self.axis
        axis.forget_motion()
        dropped = axis.jobs.cancel_queued()
        if dropped:
            _LOG.warning('%s: a stop dropped %d SDO job(s) waiting for the drive',
                         axis.config.joint, dropped)

    def _new_stop(self, ramp, after, now):
        axis = self.axis
        config = axis.config
        feedback = axis.feedback()
        speed = max(config.velocity, abs(feedback.velocity or 0.0))
        deceleration = config.deceleration if ramp is Ramp.PROFILE else \
            config.quick_stop_deceleration
        return Stop(ramp, after, now,
                    now + stop_time(speed, deceleration, axis.master.feedback_period),
                    feedback.position)

    def _send_quick_stop(self, now):
        try:
            self.axis.send(sm.QUICK_STOP, now=now)
        except AxisError as error:
            _LOG.error('%s', error)       # step() keeps resending it

    def quick_stop(self, now=None):
        """
        Command a quick stop at once; never raises.

        The drive ramps down and holds where its option code lets it. A disable already
        under way still follows at standstill.
        """
        axis = self.axis
        now = time.monotonic() if now is None else now
        self._begin()
        axis.power_target = State.QUICK_STOP_ACTIVE
        axis.homing_part.abandon()
        if self.stop is None or self.stop.after is not After.DISABLE:
            self.stop = None
        if axis.operational and axis.state is State.OPERATION_ENABLED:
            self._send_quick_stop(now)

    def brake_to_hold(self, now):
        """
        Brake on the profile deceleration (the halt bit) and hold where the slide stops.

        For cancel, abort and an empty trajectory. Return False when there is nothing to
        brake (the axis is not operation enabled under a motion command).
        """
        axis = self.axis
        self._begin()
        if not axis.operational or axis.homing or \
                axis.power_target is not State.OPERATION_ENABLED or \
                axis.state is not State.OPERATION_ENABLED:
            return False
        self.stop = self._new_stop(Ramp.PROFILE, After.HOLD, now)
        axis.send(_HALT, now=now)
        return True

    def end_hold_braking(self):
        """End a brake to a hold for a new set-point: it goes out with the halt bit cleared."""
        if self.stop is not None and self.stop.after is After.HOLD:
            self.stop = None
            self.axis.set_point.clear()

    def stop_and_disable(self, now):
        """
        Quick-stop, then disable once the slide stands still (or its stop is late).

        For enable false, lifecycle deactivate, cleanup and shutdown, and the signals. A drive
        in fault (or its reaction) is left to it: it stops by itself, and a fault is never
        reset unasked.
        """
        axis = self.axis
        self._begin()
        axis.homing_part.abandon()
        state = axis.state
        if not axis.operational or state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            axis.power_target = None if state in (State.FAULT, State.FAULT_REACTION_ACTIVE) \
                else State.SWITCH_ON_DISABLED
            self.stop = None
            return
        if state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            if self.stop is None or self.stop.after is not After.DISABLE:
                self.stop = self._new_stop(Ramp.QUICK_STOP, After.DISABLE, now)
            axis.power_target = State.QUICK_STOP_ACTIVE
            if state is State.OPERATION_ENABLED:
                self._send_quick_stop(now)
        else:
            self.stop = None                    # no torque: nothing is braking
            axis.power_target = State.SWITCH_ON_DISABLED

    @property
    def stopping(self):
        """Return True while a stop waits for standstill."""
        return self.stop is not None

    @property
    def deadline(self):
        """Return when the stop under way is late (monotonic s), or None."""
        return None if self.stop is None else self.stop.deadline

    def standstill(self, since):
        """Return True if the slide has stood still since ``since`` (monotonic s)."""
        state, statusword = self.axis.state, self.axis.statusword
        if state is State.QUICK_STOP_ACTIVE and statusword & sm.SW_TARGET_REACHED:
            return True                              # the drive's own word
        if state in (State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                     State.FAULT):
            return True          # the drive ended its stop itself (option codes 1-4), a fault
        return self.standstill_watch.still(since)

    def step(self, now, state):
        """Follow the stop under way: at standstill (or once late) hold or disable."""
        axis, stop = self.axis, self.stop
        if stop.after is After.HOLD and state is not State.OPERATION_ENABLED:
            self.stop = None                 # a quick stop or a fault took over
            return []
        standstill = self.standstill(stop.started)
        if not standstill and not stop.late(now):
            if stop.after is After.HOLD and axis.controlword != _HALT and \
                    now - axis.controlword_time > _RESEND_AFTER:
                axis.send(_HALT, now=now)
            return []
        self.stop = None
        events = []
        joint = axis.config.joint
        position = axis.feedback().position
        travelled = '' if position is None or stop.position is None else \
            f' after {abs(position - stop.position) * 1e3:.3f} mm'
        if not standstill:
            allowed = stop.deadline - stop.started
            late = (f'{joint}: not at standstill {now - stop.started:.3f} s after the '
                    f'{stop.ramp.value} ({allowed:.3f} s allowed)')
            self._late.append(late)
            events.append(('warning', f'{late}; '
                                      f'{"holding" if stop.after is After.HOLD else "disabling"}'
                                      f' anyway'))
        if stop.after is After.HOLD:
            # Released from the halt on a set-point where the slide stands: it holds there,
            # and progress is not watched (nothing is to move).
            axis.hold_here(now)
            events.append(('info', f'{joint}: braked on the {stop.ramp.value}{travelled}; '
                                   f'holding'))
        else:
            axis.power_target = State.SWITCH_ON_DISABLED
            events.append(('info', f'{joint}: stopped ({stop.ramp.value}){travelled}; '
                                   f'disabling'))
        return events
