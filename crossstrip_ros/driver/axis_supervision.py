"""
How an axis is supervised: silence, stale feedback, faults and stalls, all by bus time.

Silence and stale feedback are judged on the bus's :class:`BusClock` (a gap of the whole bus
is no drive's silence), and so is progress: the TPDOs' positions reach the
:class:`ProgressWatch` with their BusClock times and it is judged at the last TPDO's, so a jam
after ten gaps of the whole bus trips as soon as one after none. Also the EMCYs, a fault without
one (the statusword's fault bit), fault resets that cannot clear the fault, a drive that
restarted by itself, and the frames that could not be read.
"""

import math

from crossstrip_ros.cia402 import objects as od, statemachine as sm
from crossstrip_ros.cia402.codes import emcy_text
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis_words import _NMT_NAMES, _PROGRESS_COUNTS, FAULT_RESET_PATIENCE
from crossstrip_ros.driver.boot import NO_HOMING
from crossstrip_ros.driver.supervision import LinkMonitor, ProgressWatch

UNREADABLE_REPORT_EVERY = 1.0    # s between error lines of frames that cannot be read


class AxisSupervision:
    """The supervision of one axis (a part of Axis): its link, its progress, its faults."""

    def __init__(self, axis):
        self.axis = axis
        config, master = axis.config, axis.master
        self.link = LinkMonitor()
        epsilon = _PROGRESS_COUNTS / abs(config.counts_per_meter)
        # Slack: two feedback periods, and half a second for what a real drive adds before a
        # slide moves (brake release, jerk-limited starts, settling).
        slack = 2.0 * master.feedback_period + 0.5
        self.progress = ProgressWatch(config.velocity, config.acceleration, config.deceleration,
                                      epsilon, slack)
        self.stalled = ''              # why the slide stopped progressing (until a recover)
        self.last_emcy = ''
        self.reset_refused = ''        # why fault resets are given up (reported once)
        self.lost_reference = ''       # why a restart lost the position reference (once)
        self._emcys = []               # (code, register) taken, not yet judged
        self._faulted = False          # the statusword's fault bit, last judged
        self._resetting_since = None   # when fault resets began on a drive still in fault
        self._state_before_boot = None
        self._state_after_boot = None  # the CiA 402 state of the first TPDO after our reset
        self.restart_check_pending = False   # a boot is done; its states not yet compared
        self._unreadable = []          # frames the receive side could not read, not yet said
        self._unreadable_said = -math.inf
        self.malformed_frames = 0      # TPDOs too short for their mapping
        self.malformed_emcys = 0       # EMCY frames not 8 bytes long

    def take(self, heard):
        """Take the link times, the EMCYs and the unreadable frames of the inbox's take."""
        self.link.take(heard.link)
        self._emcys.extend(heard.emcys)
        self._state_after_boot = heard.state_after_reset
        for text in heard.unreadable:
            if text.startswith('an EMCY'):
                self.malformed_emcys += 1
            else:
                self.malformed_frames += 1
            self._unreadable.append(text)

    def unreadable_report(self, now):
        """
        Return the error event of the frames that could not be read, if one is due, or [].

        Said at once, then at most every ``UNREADABLE_REPORT_EVERY`` s with the count since:
        a drive that garbles every frame must not flood the log (diagnostics count them all).
        """
        if not self._unreadable or now - self._unreadable_said < UNREADABLE_REPORT_EVERY:
            return []
        first, more = self._unreadable[0], len(self._unreadable) - 1
        self._unreadable, self._unreadable_said = [], now
        also = f' (and {more} more unreadable frames since)' if more else ''
        config = self.axis.config
        return [('error', f'{config.joint}: drive node {config.node_id} sent {first}{also}: '
                          f'what it said is unknown')]

    def forgive_faults(self):
        """Let the fault the drive shows now pass (a recover resets it); a new one trips."""
        self._faulted = True
        self._resetting_since = None
        self.reset_refused = ''
        self.stalled = ''

    def judge_fault_resets(self, now, state, controlword):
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
        elif now - self._resetting_since > FAULT_RESET_PATIENCE and not self.reset_refused:
            self.reset_refused = (
                f'{self.axis.config.joint}: the drive stays in fault after '
                f'{now - self._resetting_since:.1f} s of fault resets: its cause persists'
                f' (last heard: {self.last_emcy or "no EMCY"}); remove the cause')
            self._resetting_since = now

    def boot_begins(self, state):
        """Begin a boot from the CiA 402 ``state`` (the one before our reset)."""
        self._state_before_boot = state
        self._state_after_boot = None
        self.restart_check_pending = False

    def boot_done(self):
        """Mark the boot done: its states before and after are to be compared."""
        self.restart_check_pending = True

    def compare_states_across_boot(self):
        """
        Tell a drive that restarted from one whose communication we reset.

        NMT reset communication leaves the CiA 402 power state as it was; a drive that lost
        power comes back in switch on disabled. So an axis that was switched on (or quick
        stopped, or faulted) before our reset and is switch on disabled after it restarted by
        itself -- even when its own boot-up message went by unseen -- and lost its reference.
        """
        after = self._state_after_boot
        if not self.restart_check_pending or after is None:
            return
        self.restart_check_pending = False
        before, axis = self._state_before_boot, self.axis
        powered = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED,
                   State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE, State.FAULT)
        if before in powered and after in (State.SWITCH_ON_DISABLED,
                                           State.NOT_READY_TO_SWITCH_ON) \
                and axis.homed and axis.config.homing_method != NO_HOMING:
            axis.homed = False
            self.lost_reference = (f'the drive restarted by itself ({before.value} before our '
                                   f'reset, {after.value} after it): its position reference '
                                   f'is lost')

    def link_alive(self, bus_now):
        """Return True if the drive is configured, NMT operational, heard and feeding back."""
        axis, master = self.axis, self.axis.master
        heartbeat_silence, feedback_silence = self.link.silence(bus_now)
        heard = self.link.heartbeat is not None and self.link.feedback is not None
        return (axis.operational and not axis._restarted
                and axis._nmt_state == od.NMT_OPERATIONAL and heard
                and heartbeat_silence <= master.heartbeat_timeout
                and feedback_silence <= master.stale_timeout)

    def take_lost_reference(self):
        """Return (once) why the axis lost its position reference in a restart, or ''."""
        lost, self.lost_reference = self.lost_reference, ''
        return lost

    def supervise(self, bus_now, judge_silence=True):
        """
        Return a fault description if the drive is faulted, silent or stale, else None.

        Without ``judge_silence`` (a recover waiting for the bus to speak again) heartbeat and
        feedback silence are not judged.
        """
        axis = self.axis
        joint, master = axis.config.joint, axis.master
        emcys, self._emcys = self._emcys, []
        fault = None
        for code, register in emcys:
            text = emcy_text(code, register)
            if code != 0:
                self.last_emcy = text
                fault = fault or f'{joint}: drive reported {text}'
        if not axis.operational:
            return fault
        refused, self.reset_refused = self.reset_refused, ''
        if refused:
            return fault or refused
        heartbeat_silence, feedback_silence = self.link.silence(bus_now)
        unanswered = self.link.unanswered_syncs(axis._sync_count())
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
        nmt_state = axis._nmt_state
        if nmt_state is not None and nmt_state != od.NMT_OPERATIONAL:
            return fault or (f'{joint}: the drive left NMT operational: '
                             f'{_NMT_NAMES.get(nmt_state, hex(nmt_state))}')
        # A fault without its EMCY (lost, or a drive that sends none) shows in the statusword;
        # only its rising edge trips, so a recover can reset a fault that is still there.
        statusword = axis.statusword
        faulted = statusword is not None and bool(statusword & sm.SW_FAULT)
        rising, self._faulted = faulted and not self._faulted, faulted
        if rising:
            return fault or f'{joint}: drive in fault (statusword 0x{statusword:04X})'
        stalled = self.progress.stalled(self.link.feedback) \
            if self.link.feedback is not None else ''
        if stalled and axis.power_target is State.OPERATION_ENABLED and not axis.homing:
            self.stalled = stalled
            return fault or f'no progress on {joint}: {stalled}'
        return fault
