"""
How an axis stops: a ramp to standstill, then a hold or a disable.

Never a power cut under a moving slide: the disable waits for standstill, within a deadline.
"""

import time

from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.statemachine import decode_state, State
from crossstrip_ros.driver.axis_words import _HALT, _LOG, _RESEND_AFTER
from crossstrip_ros.driver.boot import AxisError
from crossstrip_ros.driver.stopping import After, Ramp, Stop, stop_time


class AxisStops:
    """The stops of one axis (a part of Axis)."""

    def _forget_motion(self):
        """Every stop: no set-point is watched or pending, so the next is judged afresh."""
        with self._lock:
            self.progress.clear()
        self._set_point.clear()

    def _new_stop(self, ramp, after, now):
        config = self.config
        feedback = self.feedback()
        speed = max(config.velocity, abs(feedback.velocity or 0.0))
        deceleration = config.deceleration if ramp is Ramp.PROFILE else \
            config.quick_stop_deceleration
        return Stop(ramp, after, now,
                    now + stop_time(speed, deceleration, self.master.feedback_period),
                    feedback.position)

    def quick_stop(self, now=None):
        """
        Command a quick stop at once; never raises.

        The drive ramps down and holds where its option code lets it. A disable already
        under way still follows at standstill.
        """
        now = time.monotonic() if now is None else now
        self._forget_motion()
        self.power_target = State.QUICK_STOP_ACTIVE
        self._homing = None
        if self._stop is None or self._stop.after is not After.DISABLE:
            self._stop = None
        if self.operational and self.state is State.OPERATION_ENABLED:
            try:
                self._send(sm.QUICK_STOP, now=now)
            except AxisError as error:
                _LOG.error('%s', error)       # step() keeps resending it

    def brake_to_hold(self, now):
        """
        Brake on the profile deceleration (the halt bit) and hold where the slide stops.

        For cancel, abort and an empty trajectory. Return False when there is nothing to
        brake (the axis is not operation enabled under a motion command).
        """
        self._forget_motion()
        if not self.operational or self._homing is not None or \
                self.power_target is not State.OPERATION_ENABLED or \
                self.state is not State.OPERATION_ENABLED:
            return False
        self._stop = self._new_stop(Ramp.PROFILE, After.HOLD, now)
        self._send(_HALT, now=now)
        return True

    def stop_and_disable(self, now):
        """
        Quick-stop, then disable once the slide stands still (or its stop is late).

        For enable false, lifecycle deactivate, cleanup and shutdown, and the signals. A drive
        in fault (or its reaction) is left to it: it stops by itself, and a fault is never
        reset unasked.
        """
        self._forget_motion()
        self._homing = None
        state = self.state
        if not self.operational or state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            self.power_target = None if state in (State.FAULT, State.FAULT_REACTION_ACTIVE) \
                else State.SWITCH_ON_DISABLED
            self._stop = None
            return
        if state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            if self._stop is None or self._stop.after is not After.DISABLE:
                self._stop = self._new_stop(Ramp.QUICK_STOP, After.DISABLE, now)
            self.power_target = State.QUICK_STOP_ACTIVE
            if state is State.OPERATION_ENABLED:
                try:
                    self._send(sm.QUICK_STOP, now=now)
                except AxisError as error:
                    _LOG.error('%s', error)     # step() keeps resending it
        else:
            self._stop = None                   # no torque: nothing is braking
            self.power_target = State.SWITCH_ON_DISABLED

    @property
    def stopping(self):
        """Return True while a stop waits for standstill."""
        return self._stop is not None

    @property
    def stop_deadline(self):
        """Return when the stop under way is late (monotonic s), or None."""
        return None if self._stop is None else self._stop.deadline

    def standstill(self, since):
        """Return True if the slide has stood still since ``since`` (monotonic s)."""
        with self._lock:
            statusword = self._statusword
            still = self._standstill.still(since)
        state = None if statusword is None else decode_state(statusword)
        if state is State.QUICK_STOP_ACTIVE and statusword & sm.SW_TARGET_REACHED:
            return True                              # the drive's own word
        if state in (State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                     State.FAULT):
            return True          # the drive ended its stop itself (option codes 1-4), a fault
        return still

    def _step_stop(self, now, state):
        """Follow the stop under way: at standstill (or once late) hold or disable."""
        stop = self._stop
        if stop.after is After.HOLD and state is not State.OPERATION_ENABLED:
            self._stop = None                # a quick stop or a fault took over
            return []
        standstill = self.standstill(stop.started)
        if not standstill and not stop.late(now):
            if stop.after is After.HOLD and self._controlword != _HALT and \
                    now - self._controlword_time > _RESEND_AFTER:
                self._send(_HALT, now=now)
            return []
        self._stop = None
        events = []
        joint = self.config.joint
        position = self.feedback().position
        travelled = '' if position is None or stop.position is None else \
            f' after {abs(position - stop.position) * 1e3:.3f} mm'
        if not standstill:
            allowed = stop.deadline - stop.started
            events.append(('warning', f'{joint}: not at standstill {now - stop.started:.3f} s '
                                      f'after the {stop.ramp.value} ({allowed:.3f} s allowed); '
                                      f'{"holding" if stop.after is After.HOLD else "disabling"}'
                                      f' anyway'))
        if stop.after is After.HOLD:
            with self._lock:
                counts = self._position
            if counts is not None:
                # Released from the halt on a set-point where the slide stands: it holds there,
                # and progress is not watched (nothing is to move).
                self._forget_motion()
                send = self._set_point.offer(counts)
                self._send(send.controlword, send.target, now)
            events.append(('info', f'{joint}: braked on the {stop.ramp.value}{travelled}; '
                                   f'holding'))
        else:
            self.power_target = State.SWITCH_ON_DISABLED
            events.append(('info', f'{joint}: stopped ({stop.ramp.value}){travelled}; '
                                   f'disabling'))
        return events
