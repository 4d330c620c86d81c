"""
How an axis is supervised: silence, stale feedback and stalls, by bus time.

Also restarts detected across a boot, and fault resets that cannot clear the fault.
"""

import math
import time

from crossstrip_ros.cia402 import objects as od, statemachine as sm
from crossstrip_ros.cia402.codes import emcy_text
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis_words import _NMT_NAMES, _PROGRESS_COUNTS, FAULT_RESET_PATIENCE
from crossstrip_ros.driver.boot import NO_HOMING
from crossstrip_ros.driver.supervision import ProgressWatch


class AxisSupervision:
    """The supervision of one axis (a part of Axis)."""

    def _progress_watch(self):
        config = self.config
        epsilon = _PROGRESS_COUNTS / abs(config.counts_per_meter)
        # Slack: two feedback periods, and half a second for what a real drive adds before a
        # slide moves (brake release, jerk-limited starts, settling).
        slack = 2.0 * self.master.feedback_period + 0.5
        return ProgressWatch(config.velocity, config.acceleration, config.deceleration,
                             epsilon, slack)

    def heard_within(self, seconds):
        """Return True if a frame from the drive arrived in the last ``seconds`` (our clock)."""
        with self._lock:
            arrival = self._last_arrival
        return arrival is not None and time.monotonic() - arrival <= seconds

    def link_alive(self, bus_now):
        """Return True if the drive is configured, NMT operational, heard and feeding back."""
        with self._lock:
            heartbeat_silence, feedback_silence = self.link.silence(bus_now)
            heard = self.link.heartbeat is not None and self.link.feedback is not None
            nmt_state = self._nmt_state
        return (self.operational and not self._restarted and nmt_state == od.NMT_OPERATIONAL
                and heard and heartbeat_silence <= self.master.heartbeat_timeout
                and feedback_silence <= self.master.stale_timeout)

    def watch_from(self, bus_now):
        """Restart the heartbeat and feedback supervision at bus time ``bus_now``."""
        with self._lock:
            self.link.restart(bus_now, self._sync_count())

    def forgive_faults(self):
        """Let the fault the drive shows now pass (a recover resets it); a new one trips."""
        self._faulted = True
        self._resetting_since = None
        self._reset_refused = ''
        self.stalled = ''

    def supervise(self, bus_now, judge_silence=True):
        """
        Return a fault description if the drive is faulted, silent or stale, else None.

        Without ``judge_silence`` (a recover waiting for the bus to speak again) heartbeat and
        feedback silence are not judged.
        """
        with self._lock:
            emcys = list(self._emcys)
            self._emcys.clear()
            heartbeat_silence, feedback_silence = self.link.silence(bus_now)
            unanswered = self.link.unanswered_syncs(self._sync_count())
            statusword, nmt_state = self._statusword, self._nmt_state
            stalled = self.progress.stalled(self.link.feedback) \
                if self.link.feedback is not None else ''
        fault = None
        for code, register in emcys:
            text = emcy_text(code, register)
            if code != 0:
                self.last_emcy = text
                fault = fault or f'{self.config.joint}: drive reported {text}'
        if not self.operational:
            return fault
        refused, self._reset_refused = self._reset_refused, ''
        if refused:
            return fault or refused
        joint, master = self.config.joint, self.master
        if not judge_silence:
            heartbeat_silence = feedback_silence = unanswered = 0
        if heartbeat_silence > master.heartbeat_timeout:
            return fault or (f'{joint}: heartbeat lost (none for {heartbeat_silence:.3f} s '
                             f'by the bus; timeout {master.heartbeat_timeout} s)')
        if master.feedback_sync:
            allowed = max(2, math.ceil(master.stale_timeout / master.feedback_period))
            if unanswered > allowed:
                return fault or (f'{joint}: feedback stale (no TPDO answered the last '
                                 f'{unanswered} SYNCs; {allowed} allowed)')
        elif feedback_silence > master.stale_timeout:
            return fault or (f'{joint}: feedback stale (no TPDO for {feedback_silence:.3f} s '
                             f'by the bus; timeout {master.stale_timeout} s)')
        if nmt_state is not None and nmt_state != od.NMT_OPERATIONAL:
            return fault or (f'{joint}: the drive left NMT operational: '
                             f'{_NMT_NAMES.get(nmt_state, hex(nmt_state))}')
        # A fault without its EMCY (lost, or a drive that sends none) shows in the statusword;
        # only its rising edge trips, so a recover can reset a fault that is still there.
        faulted = statusword is not None and bool(statusword & sm.SW_FAULT)
        rising, self._faulted = faulted and not self._faulted, faulted
        if rising:
            return fault or f'{joint}: drive in fault (statusword 0x{statusword:04X})'
        if stalled and self.power_target is State.OPERATION_ENABLED and self._homing is None:
            self.stalled = stalled
            return fault or f'no progress on {joint}: {stalled}'
        return fault

    @property
    def restart_check_pending(self):
        """Return True while the state after a boot is not yet compared with the one before."""
        return self._restart_check

    def _compare_states_across_boot(self):
        """
        Tell a drive that restarted from one whose communication we reset.

        NMT reset communication leaves the CiA 402 power state as it was; a drive that lost
        power comes back in switch on disabled. So an axis that was switched on (or quick
        stopped, or faulted) before our reset and is switch on disabled after it restarted by
        itself -- even when its own boot-up message went by unseen -- and lost its reference.
        """
        with self._lock:
            after = self._state_after_boot
        if not self._restart_check or after is None:
            return
        self._restart_check = False
        before = self._state_before_boot
        powered = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED,
                   State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE, State.FAULT)
        if before in powered and after in (State.SWITCH_ON_DISABLED,
                                           State.NOT_READY_TO_SWITCH_ON) \
                and self.homed and self.config.homing_method != NO_HOMING:
            self.homed = False
            self._lost_reference = (f'the drive restarted by itself ({before.value} before our '
                                    f'reset, {after.value} after it): its position reference '
                                    f'is lost')

    def take_lost_reference(self):
        """Return (once) why the axis lost its position reference in a restart, or ''."""
        lost, self._lost_reference = self._lost_reference, ''
        return lost

    def _judge_fault_resets(self, now, state, controlword):
        """
        Give up resetting a fault that stays (a broken encoder): say why, once, and stop.

        A drive whose fault's cause persists may stay in fault without a word; without this,
        a recover would wait for it until its service timeout.
        """
        if state is not State.FAULT or controlword != sm.FAULT_RESET:
            self._resetting_since = None
            return
        if self._resetting_since is None:
            self._resetting_since = now
        elif now - self._resetting_since > FAULT_RESET_PATIENCE and not self._reset_refused:
            self._reset_refused = (
                f'{self.config.joint}: the drive stays in fault after '
                f'{now - self._resetting_since:.1f} s of fault resets: its cause persists'
                f' (last heard: {self.last_emcy or "no EMCY"}); remove the cause')
            self._resetting_since = now
