"""
One slide drive as the master sees it, cycle by cycle: feedback, supervision, set-points.

canopen does the protocol: the node's NMT master (commands, heartbeat callbacks), its PDO maps
(RPDO1 out, TPDO1 in); the EMCY frames we read ourselves. An axis is its parts, each the one
owner of its state, and every part is run by one thread:

- the receive side (:class:`~crossstrip_ros.driver.axis_inbox.AxisInbox`): canopen's receive
  callbacks on python-can's Notifier thread store what arrives there, under its lock, and
  nothing else;
- the SDO work (:class:`~crossstrip_ros.driver.axis_jobs.SdoJobs`): boot and configuration,
  mode switches, profile writes, on the axis's own worker thread (canopen's SDO client is not
  thread-safe and waits for the drive); it touches nothing of the axis;
- everything else is the control cycle's: :meth:`Axis.step` takes the inbox, judges it, runs
  the power state machine, the set-point handshake of profile position mode
  (:class:`~crossstrip_ros.driver.handshakes.SetPointHandshake`), the homing
  (:class:`~crossstrip_ros.driver.axis_homing.AxisHoming`), the stops
  (:class:`~crossstrip_ros.driver.axis_stops.AxisStops`) and the supervision
  (:class:`~crossstrip_ros.driver.axis_supervision.AxisSupervision`), and sends the RPDO.
  Commands (enable, move, the stops) are called by the same owner between steps: the driver
  node hands them to its control cycle as requests.
"""

import time

import can
import canopen
from crossstrip_ros.cia402 import objects as od, statemachine as sm
from crossstrip_ros.cia402.statemachine import decode_state, next_controlword, State
from crossstrip_ros.driver.axis_homing import AxisHoming
from crossstrip_ros.driver.axis_inbox import AxisInbox
from crossstrip_ros.driver.axis_jobs import SdoJobs
from crossstrip_ros.driver.axis_profile import AxisProfile
from crossstrip_ros.driver.axis_stops import AxisStops
from crossstrip_ros.driver.axis_supervision import AxisSupervision
from crossstrip_ros.driver.axis_words import _HOLD_SET_POINT, _LOG, _RESEND_AFTER, \
    FAULT_RESET_PATIENCE
from crossstrip_ros.driver.boot import AxisError, DriveSetup, load_dictionary, NO_HOMING
from crossstrip_ros.driver.callbacks import CallbackGuard
from crossstrip_ros.driver.handshakes import SetPointHandshake
from crossstrip_ros.driver.state import Feedback
from crossstrip_ros.driver.velocity import VelocityEstimate

__all__ = ['Axis', 'AxisError', 'FAULT_RESET_PATIENCE', 'SendError', 'load_dictionary']


class SendError(AxisError):
    """A frame could not be sent: the CAN interface failed."""


class Axis:
    """
    The master's view of one CiA 402 slide drive (see the module docstring for its parts).

    Parameters
    ----------
    config : AxisConfig
    master : MasterConfig
    network : canopen.Network
        Connected network the drive is on.
    dictionary : canopen.ObjectDictionary
        The drive's dictionary, loaded by :func:`load_dictionary`.
    sync_count : callable
        Returns how many SYNCs the master has sent (TPDOs on SYNC are judged by it).
    bus_clock : BusClock
        The clock of the master's bus, shared by its axes (silences of the whole bus cut).

    """

    def __init__(self, config, master, network, dictionary, sync_count, bus_clock):
        self.config = config
        self.master = master
        self.scaling = config.scaling
        self.node = canopen.RemoteNode(config.node_id, dictionary)
        self._sync_count = sync_count
        self.callback_errors = CallbackGuard(config.joint)
        guard = self.callback_errors.wrap
        self.inbox = AxisInbox(config.joint, config.node_id, self.node.nmt, bus_clock,
                               sync_count)
        # Ours before canopen's EMCY consumer (add_node subscribes it): it raises on a frame it
        # cannot unpack, and the callbacks after it on that COB-ID would not run.
        network.subscribe(od.EMCY_BASE + config.node_id, guard('EMCY', self.inbox.on_emcy))
        network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = master.sdo_timeout
        self.node.sdo.MAX_RETRIES = 1     # canopen counts attempts: 1 = no retry, fail fast
        self.node.nmt.add_heartbeat_callback(guard('heartbeat', self.inbox.on_heartbeat))
        self._tpdo = self.node.tpdo[1]
        self._tpdo.add_callback(guard('TPDO', self.inbox.on_tpdo))
        self._rpdo = self.node.rpdo[1]
        self.jobs = SdoJobs(config.joint)
        # The cycle's copy of what was heard, from the inbox at each refresh().
        self._statusword = self._position = self._nmt_state = None
        self._last_arrival = None
        self._velocity = VelocityEstimate()     # counts/s, from the TPDOs' bus times
        self._restarted = False        # a boot-up came that was not our reset's
        self._hand_writes = []         # commissioning SDO writes in flight: power waits for them
        # Its parts.
        self.supervision = AxisSupervision(self)
        self.stops = AxisStops(self)
        self.homing_part = AxisHoming(self)
        self.set_point = SetPointHandshake()
        self.profile = AxisProfile(self)
        # The power state machine and the RPDO.
        self.warnings = []
        self.operational = False
        self.power_target = None
        self.controlword = None
        self.controlword_time = 0.0
        self._target = None            # counts of the last set-point sent
        self._setup = None             # the DriveSetup of the last boot
        self.quick_stop_no_hold = ''   # why a quick stop of this drive will not hold ('' holds)
        self.reaction_notes = []       # the drive's own reactions that do not brake, in words

    # -- what was heard (the cycle's copy) ----------------------------------------------------

    def refresh(self):
        """Take what the receive thread stored since the last refresh, in order."""
        heard = self.inbox.take()
        progress, standstill = self.supervision.progress, self.stops.standstill_watch
        for sample in heard.samples:
            progress.update(self.scaling.to_meters(sample.position), sample.clock_time,
                            bool(sample.statusword & sm.SW_SET_POINT_ACKNOWLEDGE))
            standstill.update(sample.position, sample.arrival)
            self._velocity.add(sample.bus_time, sample.position)
        self._statusword, self._position = heard.statusword, heard.position
        self._nmt_state, self._last_arrival = heard.nmt_state, heard.last_arrival
        self._restarted = self._restarted or heard.restarted
        self.supervision.take(heard)

    @property
    def latest_frame(self):
        """Return the bus time of the drive's latest frame (None before any)."""
        return self.supervision.link.latest

    def feedback(self, bus_now=None):
        """Return the axis's Feedback; ages are by the bus's clock at ``bus_now``."""
        link = self.supervision.link
        feedback_age, heartbeat_age = (None if t is None or bus_now is None else bus_now - t
                                       for t in (link.feedback, link.heartbeat))
        if self._position is None:
            return Feedback(self._statusword, None, None, feedback_age, heartbeat_age)
        velocity = self._velocity.velocity() / self.scaling.counts_per_meter
        return Feedback(self._statusword, self.scaling.to_meters(self._position), velocity,
                        feedback_age, heartbeat_age)

    @property
    def state(self):
        """Return the drive's CiA 402 state from the last statusword (None before any)."""
        return None if self._statusword is None else decode_state(self._statusword)

    @property
    def statusword(self):
        """Return the last statusword received (None before any)."""
        return self._statusword

    @property
    def position_counts(self):
        """Return the last position actual received (counts; None before any)."""
        return self._position

    # -- the parts' faces ---------------------------------------------------------------------

    @property
    def homed(self):
        """Return True if the axis has its position reference."""
        return self.homing_part.homed

    @homed.setter
    def homed(self, value):
        self.homing_part.homed = value

    @property
    def unreferenced(self):
        """Return why the axis is not homed and must not home by itself ('' if it may)."""
        return self.homing_part.unreferenced

    @unreferenced.setter
    def unreferenced(self, why):
        self.homing_part.unreferenced = why

    @property
    def homing_record(self):
        """Return the last homing: positions before and after ('' before any)."""
        return self.homing_part.record

    @property
    def homing(self):
        """Return True while homing runs."""
        return self.homing_part.running

    def start_homing(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        self.homing_part.start(now)

    @property
    def stopping(self):
        """Return True while a stop waits for standstill."""
        return self.stops.stopping

    @property
    def stop_deadline(self):
        """Return when the stop under way is late (monotonic s), or None."""
        return self.stops.deadline

    def quick_stop(self, now=None):
        """Command a quick stop at once (see AxisStops.quick_stop); never raises."""
        self.stops.quick_stop(now)

    def brake_to_hold(self, now):
        """Brake on the profile deceleration and hold (see AxisStops.brake_to_hold)."""
        return self.stops.brake_to_hold(now)

    def stop_and_disable(self, now):
        """Quick-stop, then disable at standstill (see AxisStops.stop_and_disable)."""
        self.stops.stop_and_disable(now)

    @property
    def stalled(self):
        """Return why the slide stopped progressing ('' unless it did, until a recover)."""
        return self.supervision.stalled

    @property
    def last_emcy(self):
        """Return the drive's last EMCY in words ('' before any)."""
        return self.supervision.last_emcy

    def supervise(self, bus_now, judge_silence=True):
        """Return a fault description if the drive is faulted, silent or stale, else None."""
        return self.supervision.supervise(bus_now, judge_silence)

    def heard_within(self, seconds):
        """Return True if a frame from the drive arrived in the last ``seconds`` (our clock)."""
        arrival = self._last_arrival
        return arrival is not None and time.monotonic() - arrival <= seconds

    def heard_since(self, since):
        """Return True if a frame from the drive arrived after ``since`` (monotonic s)."""
        return self._last_arrival is not None and self._last_arrival > since

    def link_alive(self, bus_now):
        """Return True if the drive is configured, NMT operational, heard and feeding back."""
        return self.supervision.link_alive(bus_now)

    def watch_from(self, bus_now):
        """Restart the heartbeat and feedback supervision at bus time ``bus_now``."""
        self.supervision.link.restart(bus_now, self._sync_count())

    def forgive_faults(self):
        """Let the fault the drive shows now pass (a recover resets it); a new one trips."""
        self.supervision.forgive_faults()

    @property
    def restart_check_pending(self):
        """Return True while the state after a boot is not yet compared with the one before."""
        return self.supervision.restart_check_pending

    @property
    def malformed_frames(self):
        """Return how many TPDOs were too short for their mapping."""
        return self.supervision.malformed_frames

    @property
    def malformed_emcys(self):
        """Return how many EMCY frames were not 8 bytes long."""
        return self.supervision.malformed_emcys

    def unreadable_report(self, now):
        """Return the error event of the frames that could not be read, if one is due, or []."""
        return self.supervision.unreadable_report(now)

    def take_lost_reference(self):
        """Return (once) why the axis lost its position reference in a restart, or ''."""
        return self.supervision.take_lost_reference()

    # -- SDO jobs (the worker thread) ---------------------------------------------------------

    @property
    def busy(self):
        """Return True while a boot or a mode switch runs."""
        return self.jobs.busy

    def write_by_hand(self, index, subindex, data):
        """
        Write an object for commissioning on the worker; return the Future of the transfer.

        Judged with the axis unpowered, and kept so: no controlword toward operation enabled
        goes out until the transfer is over (an enable meanwhile waits for it).
        """
        future = self.jobs.run(self.node.sdo.download, index, subindex, data)
        self._hand_writes = [job for job in self._hand_writes if not job.done()] + [future]
        return future

    def read_object(self, index, subindex=0):
        """Read an object over SDO on the axis's worker; return a Future of its bytes."""
        return self.jobs.run(self.node.sdo.upload, index, subindex)

    def _warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)
            _LOG.warning(message)

    def drive_setup(self, config, **boot):
        return DriveSetup(self.node, config, self.master, self.inbox.bootup,
                          self.inbox.started, self._warn, **boot)

    def start_boot(self, keep_homing=False, reset=od.NMT_RESET_COMMUNICATION):
        """
        Start boot-up and configuration (NMT ``reset``, wait for boot-up, SDO set-up, start).

        With ``keep_homing`` (a recover) the axis stays homed: resetting communication keeps
        the drive's position; only a drive that restarted by itself must be homed again.
        """
        self.operational = False
        self.supervision.boot_begins(self.state)
        self.inbox.begin_boot()
        self.homing_part.boot_starts(keep_homing and not self._restarted)
        self._restarted = False
        self.controlword = None
        self.set_point.clear()
        self.stops.stop = None
        setup = self._setup = self.drive_setup(self.config, on_reset=self.inbox.reset_going_out,
                                               closing=self.jobs.closing, reset=reset)
        self.jobs.submit('boot', setup.run)

    def set_profile(self, config):
        """Write ``config``'s motion profile to the drive (see AxisProfile.write)."""
        return self.profile.write(config)

    def profile_refusal(self, config):
        """Return why ``config``'s profile cannot be written now ('' if it can)."""
        return self.profile.refusal(config)

    def set_mode(self, mode):
        """Switch the mode of operation (an SDO job the step waits for)."""
        setup = self.drive_setup(self.config)
        self.jobs.submit(f'mode {mode}', lambda: setup.put(od.MODES_OF_OPERATION, 0, mode,
                                                           'the mode of operation'))

    # -- PDO out ------------------------------------------------------------------------------

    def send(self, controlword, target=None, now=None):
        """Send the RPDO: ``controlword`` with ``target`` (counts; None keeps the last one)."""
        target = self._target if target is None else target
        if target is None:
            target = self._position or 0
        self._target = target
        self.controlword = controlword
        self.controlword_time = time.monotonic() if now is None else now
        try:
            self._rpdo[od.CONTROLWORD].raw = controlword
            self._rpdo[od.TARGET_POSITION].raw = target
            self._rpdo.transmit()
        except (can.CanError, OSError, RuntimeError, KeyError, ValueError) as error:
            raise SendError(f'{self.config.joint}: sending controlword 0x{controlword:04X} '
                            f'failed: {error}') from None

    def move(self, position):
        """Send a new set-point (m) now, or as soon as the previous one is acknowledged."""
        counts = self.scaling.to_counts(position)
        self.stops.end_hold_braking()
        self._follow(self.set_point.offer(counts))

    def _follow(self, send, now=None):
        # Send what the set-point handshake asks for (nothing when it says None).
        if send is None:
            return
        if send.new_set_point:
            # Watched from when it goes out: a set-point queued behind the handshake of the
            # one before is not yet the drive's, and that one's acknowledgement is not its own.
            self.supervision.progress.set_point(self.scaling.to_meters(send.target))
        self.send(send.controlword, send.target, now)

    def hold_here(self, now):
        """Send a set-point where the slide stands: it holds there, progress is not watched."""
        if self._position is None:
            return
        self.forget_motion()
        send = self.set_point.offer(self._position)
        self.send(send.controlword, send.target, now)

    def forget_motion(self):
        """Every stop: no set-point is watched or pending, so the next is judged afresh."""
        self.supervision.progress.clear()
        self.set_point.clear()

    def disable(self):
        """
        Send disable voltage (controlword 0) if the drive is configured; never raises.

        Return why it could not be sent ('' when it went out, or there was nothing to send).
        """
        self.stops.stop = None
        self.power_target = State.SWITCH_ON_DISABLED if self.operational else None
        if not self.operational:
            return ''
        try:
            self.send(sm.DISABLE_VOLTAGE)
        except AxisError as error:
            _LOG.error('%s', error)
            return str(error)
        return ''

    def nmt_command(self, code):
        """Send an NMT command to the drive (e.g. pre-operational at shutdown)."""
        self.node.nmt.send_command(code)

    def enable(self):
        """Aim for operation enabled; the next set-point is judged from scratch."""
        self.forget_motion()
        self.stops.stop = None
        self.power_target = State.OPERATION_ENABLED

    # -- the cycle ----------------------------------------------------------------------------

    def step(self, now):
        """Do this cycle's part of the work; return a list of (level, message) events."""
        events = self.profile.take()
        result = self.jobs.result()
        if result is not None:
            events += self._job_done(*result)
        if not self.operational or self.busy:
            return events
        self.supervision.compare_states_across_boot()
        state = self.state
        statusword = self.statusword or 0
        if self.homing_part.in_homing_mode:
            self.homing_part.step(now, state, statusword)
        elif self.power_target is not None:
            if self.stops.stop is not None:
                events += self.stops.step(now, state)
            self.step_power(now, state)
            if state is State.OPERATION_ENABLED and self.power_target is State.OPERATION_ENABLED:
                acknowledged = bool(statusword & sm.SW_SET_POINT_ACKNOWLEDGE)
                self._follow(self.set_point.step(acknowledged, now - self.controlword_time),
                             now)
        return events

    def _job_done(self, name, error):
        if isinstance(error, AxisError):
            raise error
        if error is not None:
            raise AxisError(f'{self.config.joint}: {name} failed: {type(error).__name__}: '
                            f'{error}')
        events = []
        if name == 'boot':
            self.operational = True
            self.inbox.mark_operational()
            self.quick_stop_no_hold = self._setup.quick_stop_no_hold
            self.reaction_notes = self._setup.reaction_notes
            link = self.supervision.link
            link.restart(link.latest, self._sync_count())   # judged from its first frames
            if self._restarted and self.homed and self.config.homing_method != NO_HOMING:
                # It restarted by itself before our reset came: its reference is lost.
                self.homed = False
                self.supervision.lost_reference = ('the drive restarted by itself (its '
                                                   'position reference is lost)')
            self._restarted = False
            self.supervision.boot_done()
            events.append(('info', f'{self.config.joint}: drive node {self.config.node_id} '
                                   f'configured and started'))
        else:
            events += self.homing_part.mode_switched()
        return events

    def step_power(self, now, state):
        """Send the controlword that takes the drive toward ``power_target``."""
        controlword = next_controlword(state, self.power_target)
        self.supervision.judge_fault_resets(now, state, controlword)
        if controlword is None:
            return
        if self._hand_writes and self.power_target is State.OPERATION_ENABLED:
            self._hand_writes = [job for job in self._hand_writes if not job.done()]
            if self._hand_writes:
                return              # a commissioning write is in flight: not onto power
        if controlword == sm.FAULT_RESET and (self.controlword or 0) & sm.CW_FAULT_RESET:
            controlword = sm.DISABLE_VOLTAGE        # fault reset acts on a rising edge
        if controlword == sm.ENABLE_OPERATION:
            controlword = _HOLD_SET_POINT           # enable without a new set-point
            self._target = self._position           # hold where the slide is
        if controlword != self.controlword or now - self.controlword_time > _RESEND_AFTER:
            self.send(controlword, now=now)

    def close(self):
        """Stop the SDO worker (after the owner stopped the drive); a boot under way ends."""
        self.jobs.close()
