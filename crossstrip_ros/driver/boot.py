"""
Booting and configuring one drive over SDO: the one-off work, run on its axis's SDO worker.

What is written comes from the master's parameters; how it is written from the drive's
dictionary. An object the dictionary lacks is skipped with one warning when it is optional and
stops the driver when it is not. An object the dictionary marks read-only (``ro``, ``const``)
is read and compared instead of written: a drive whose fixed value differs from the parameter
stops the driver with one error naming the parameter, the object and both values.
"""

from contextlib import contextmanager
import logging
import time

import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.codes import sdo_abort_text
from crossstrip_ros.cia402.words import NMT_COMMANDS
from crossstrip_ros.driver.config import profile_excess

_LOG = logging.getLogger(__name__)

NO_HOMING = 0            # homing_method 0: absolute position, nothing to home
ZEROING_METHODS = (35, 37)   # homing methods that make zero wherever the slide stands
CLOSING_POLL = 0.05      # s: how soon a boot waiting for its drive sees the axis close


# What a drive reaction that does not brake lets happen (see od.DRIVE_REACTIONS).
_REACTION_LOST = {
    od.FAULT_REACTION_OPTION_CODE: 'a fault lets the slide coast',
    od.ABORT_CONNECTION_OPTION_CODE: 'if our heartbeat stops, the slide runs on or coasts',
    od.SHUTDOWN_OPTION_CODE: 'a shutdown under a moving slide lets it coast',
    od.DISABLE_OPERATION_OPTION_CODE: 'a disable operation under a moving slide lets it coast',
    od.HALT_OPTION_CODE: 'the halt bit does not brake to a hold',
}


class AxisError(Exception):
    """A drive could not be booted, configured or driven; the message says why."""


class ConfigurationError(AxisError):
    """The parameters do not fit the drive's dictionary: no recover can help."""


def load_dictionary(eds, node_id, joint):
    """Load and check a drive's object dictionary; raise ValueError naming what is wrong."""
    try:
        dictionary = canopen.import_od(eds, node_id=node_id)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f'{joint}: cannot read the object dictionary {eds!r}: {error}') from None
    for index, name in od.MANDATORY_OBJECTS.items():
        if index not in dictionary:
            raise ValueError(f'{joint}: the object dictionary {eds!r} lacks the mandatory '
                             f'object 0x{index:04X} ({name})')
    return dictionary


class DriveSetup:
    """
    Boot one drive and configure it: NMT reset, boot-up, SDO set-up, NMT start.

    Parameters
    ----------
    node : canopen.RemoteNode
    config : AxisConfig
    master : MasterConfig
    bootup, started : threading.Event
        Set by the axis's heartbeat callback on a boot-up message and on NMT operational.
    warn : callable
        ``warn(message)`` reports a skipped optional object once.
    on_reset : callable, optional
        Called just before each NMT reset goes out (a boot-up before it was not ours).
    closing : threading.Event, optional
        Set when the axis closes: a boot that waits for the drive gives up at once.
    reset : int
        The NMT reset that begins the boot: reset communication (the drive keeps its position
        and power state), or reset node where a commissioning call asks for it.

    """

    def __init__(self, node, config, master, bootup, started, warn, on_reset=None,
                 closing=None, reset=od.NMT_RESET_COMMUNICATION):
        self.node = node
        self._reset = reset
        self._on_reset = on_reset
        self._closing = closing
        self.config = config
        self.master = master
        self._bootup = bootup
        self._started = started
        self._warn = warn
        self._where = f'{config.joint} (node {config.node_id})'
        self.quick_stop_no_hold = ''        # after configure(): why a quick stop will not hold
        self.reaction_notes = []            # after configure(): reactions that do not brake
        self.maxima = {}                    # after configure(): the drive's profile maxima (SI)

    def run(self):
        """Boot, configure and start the drive; raise AxisError saying what failed."""
        master, joint, node_id = self.master, self.config.joint, self.config.node_id
        for _ in range(master.boot_retries + 1):
            self._bootup.clear()
            if self._on_reset is not None:
                self._on_reset()
            self.node.nmt.send_command(self._reset)
            if self._wait(self._bootup, master.boot_timeout):
                break
        else:
            raise AxisError(f'{joint}: drive node {node_id} did not answer: no boot-up message '
                            f'within {master.boot_timeout} s after each of '
                            f'{master.boot_retries + 1} NMT {NMT_COMMANDS[self._reset]} '
                            f'commands')
        # A boot-up the drive sent on its own (it power-cycled) can arrive just after we cleared
        # the event, and our reset's own boot-up later, in the middle of the configuration,
        # which the reset would then have wiped. So configure until no boot-up arrived during it.
        for _ in range(master.boot_retries + 2):
            self._bootup.clear()
            self._give_up_if_closing()
            self._check_device_type()
            self.configure()
            if not self._bootup.is_set():
                break
            _LOG.warning('%s: drive node %d restarted while being configured; configuring '
                         'again', joint, node_id)
        else:
            raise AxisError(f'{joint}: drive node {node_id} keeps restarting while being '
                            f'configured')
        self._started.clear()
        self.node.nmt.send_command(od.NMT_START)
        # Operational once its own heartbeat says so (the drive's last one said pre-operational).
        if not self._wait(self._started, master.boot_timeout):
            raise AxisError(f'{joint}: drive node {node_id} did not report NMT operational '
                            f'within {master.boot_timeout} s after NMT start')

    def _wait(self, event, timeout):
        """Wait for ``event`` up to ``timeout``; raise AxisError at once if the axis closes."""
        deadline = time.monotonic() + timeout
        while not event.wait(min(CLOSING_POLL, max(deadline - time.monotonic(), 0.0))):
            self._give_up_if_closing()
            if time.monotonic() >= deadline:
                return False
        return True

    def _give_up_if_closing(self):
        if self._closing is not None and self._closing.is_set():
            raise AxisError(f'{self.config.joint}: drive node {self.config.node_id}: the boot '
                            f'was given up, the driver is stopping')

    def _check_device_type(self):
        """Read 0x1000 until the drive answers; warn if it is not a CiA 402 device."""
        # A boot-up the drive sent just before our reset (it power-cycled by itself) can
        # arrive after it, while the drive is rebooting again and deaf: retry the first SDO.
        joint, node_id = self.config.joint, self.config.node_id
        for _ in range(self.master.boot_retries + 2):
            try:
                device_type = int.from_bytes(self.node.sdo.upload(0x1000, 0)[:4], 'little')
                break
            except SdoCommunicationError:
                continue
            except SdoAbortedError as error:
                raise AxisError(f'{self._where}: reading the device type failed: '
                                f'{sdo_abort_text(error.code)}') from None
        else:
            raise AxisError(f'{joint}: drive node {node_id} sent its boot-up message but does '
                            f'not answer SDO requests (timeout {self.master.sdo_timeout} s)')
        if device_type & 0xFFFF != 402:
            self._warn(f'{joint}: drive node {node_id} reports device type '
                       f'0x{device_type:08X}, not a CiA 402 drive profile')

    # -- the configuration ----------------------------------------------------------------

    def configure(self):
        """Write (or, where the dictionary fixes them, check) every configured object."""
        config, master, scaling = self.config, self.master, self.config.scaling
        node_id = config.node_id
        self.put(od.PRODUCER_HEARTBEAT_TIME, 0, round(master.heartbeat_period * 1000),
                 'heartbeat_period')
        self.put(od.CONSUMER_HEARTBEAT_TIME, 1,
                 master.master_node_id << 16 | round(master.consumer_timeout * 1000),
                 'consumer_timeout', optional=True)
        self._configure_pdo(self.node.rpdo[1], od.RPDO1_BASE + node_id, od.TRANSMISSION_EVENT,
                            None, od.RPDO1_ENTRIES, 'the set-point RPDO1')
        if master.feedback_sync:
            kind, timer = od.TRANSMISSION_SYNC, None
        else:
            kind, timer = od.TRANSMISSION_EVENT, max(1, round(master.feedback_period * 1000))
        self._configure_pdo(self.node.tpdo[1], od.TPDO1_BASE + node_id, kind, timer,
                            od.TPDO1_ENTRIES, 'feedback_period/feedback_sync')
        self.read_maxima()
        excess = profile_excess(config, self.maxima)
        if excess:
            raise ConfigurationError(f'{excess}; lower the parameter')
        self.write_profile()
        limits = f'{config.joint}_limits'
        low, high = scaling.limits_to_counts(config.limits)
        self.put(od.SOFTWARE_POSITION_LIMIT, 1, low, limits, optional=True)
        self.put(od.SOFTWARE_POSITION_LIMIT, 2, high, limits, optional=True)
        if config.homing_method != NO_HOMING:
            self.put(od.HOMING_METHOD, 0, config.homing_method, 'homing_method', optional=True)
            self.put(od.HOMING_SPEEDS, 1, scaling.speed_to_counts(config.homing_speed),
                     'homing_speed', optional=True)
            self.put(od.HOMING_SPEEDS, 2, scaling.speed_to_counts(config.homing_zero_speed),
                     'homing_speed', optional=True)
            self.put(od.HOMING_ACCELERATION, 0,
                     scaling.speed_to_counts(config.homing_acceleration),
                     'homing_acceleration', optional=True)
        self.put(od.QUICK_STOP_DECELERATION, 0,
                 scaling.speed_to_counts(config.quick_stop_deceleration),
                 'quick_stop_deceleration', optional=True)
        self.quick_stop_no_hold = self.configure_quick_stop()
        self.reaction_notes = self.configure_reactions()
        self.put(od.MODES_OF_OPERATION, 0, od.PROFILE_POSITION_MODE, 'the mode of operation')

    def configure_quick_stop(self):
        """
        Make a quick stop end in a hold (0x605A = 6) where the dictionary lets it.

        Return '' when a quick stop holds, else why it will not (the drive's fixed option code
        ends a quick stop in switch on disabled: no holding torque), warned once.
        """
        name = f'0x{od.QUICK_STOP_OPTION_CODE:04X} (quick stop option code)'
        entry = self._entry(od.QUICK_STOP_OPTION_CODE, 0)
        if entry is None:
            why = (f"the drive's dictionary lacks {name}: whether halt holds is the drive's "
                   f'own setting')
        elif entry.writable:
            self.put(od.QUICK_STOP_OPTION_CODE, 0, od.QUICK_STOP_HOLD, 'halt (a holding quick '
                     'stop)')
            return ''
        else:
            try:
                code = self._sdo(od.QUICK_STOP_OPTION_CODE, 0).raw
            except (SdoAbortedError, SdoCommunicationError) as error:
                code = f'unreadable ({error})'
            if code in od.QUICK_STOP_HOLDING_CODES:
                return ''
            why = (f'{name} is fixed ({entry.access_type}) at {code}: a quick stop ends in '
                   f'switch on disabled, so after halt the drive will not hold its position')
        why = f'{self.config.joint}: {why}'
        self._warn(why)
        return why

    def configure_reactions(self):
        """
        Set the drive's own reactions to brake and hold (0x605E, 0x6007, 0x605B/C, 0x605D).

        A drive left at its vendor's defaults may let a slide coast on a fault, run on when
        our heartbeat stops, or coast when its power stage is switched off. Each object is
        written where the dictionary lets it and read back; one the dictionary lacks, fixes
        at a value that does not brake, or that the drive does not keep, is warned once and
        returned as a note (the master names them in halt's answer and diagnostics).
        """
        notes = []
        for index, name, wanted, braking in od.DRIVE_REACTIONS:
            label = f'0x{index:04X} ({name})'
            entry = self._entry(index, 0)
            if entry is None:
                notes.append(f"the drive's dictionary lacks {label}: how the drive reacts is "
                             f'its own setting')
                continue
            refused = ''
            with self._talking(f'configuring {label}'):
                variable = self._sdo(index, 0)
                if entry.writable:
                    try:
                        variable.raw = wanted
                    except SdoAbortedError as error:
                        refused = f'writing {wanted} was refused ({sdo_abort_text(error.code)})'
                value = variable.raw
            if value in braking:
                continue
            how = refused or ('fixed' if not entry.writable else f'{wanted} written, not kept')
            notes.append(f'{label} is {value} ({how}): {_REACTION_LOST[index]}')
        notes = [f'{self.config.joint}: {note}' for note in notes]
        for note in notes:
            self._warn(note)
        return notes

    def read_maxima(self):
        """Read the drive's profile maxima that its dictionary has into ``maxima`` (SI)."""
        self.maxima = {}
        for field_name, index in (('velocity', od.MAX_PROFILE_VELOCITY),
                                  ('acceleration', od.MAX_ACCELERATION),
                                  ('deceleration', od.MAX_DECELERATION)):
            entry = self._entry(index, 0)
            if entry is None:
                continue
            try:
                counts = self._sdo(index, 0).raw
            except (SdoAbortedError, SdoCommunicationError) as error:
                raise AxisError(f'{self._where}: reading 0x{index:04X} ({entry.name}) failed: '
                                f'{error}') from None
            # Speeds have no sign: a reversed axis (counts_per_meter < 0) has positive maxima.
            self.maxima[field_name] = counts / abs(self.config.counts_per_meter)

    def write_profile(self, velocity=None, acceleration=None, deceleration=None):
        """Write the profile velocity, acceleration and deceleration (m/s, m/s^2)."""
        config, scaling = self.config, self.config.scaling
        for index, value, parameter in (
                (od.PROFILE_VELOCITY, velocity or config.velocity, 'profile_velocity'),
                (od.PROFILE_ACCELERATION, acceleration or config.acceleration,
                 'profile_acceleration'),
                (od.PROFILE_DECELERATION, deceleration or config.deceleration,
                 'profile_deceleration')):
            self.put(index, 0, scaling.speed_to_counts(value), parameter, optional=True)

    def _entry(self, index, subindex):
        entry = self.node.object_dictionary.get(index)
        if entry is not None and not isinstance(entry, ODVariable):
            entry = entry.get(subindex)
        return entry

    def _sdo(self, index, subindex):
        entry = self.node.object_dictionary[index]
        return self.node.sdo[index] if isinstance(entry, ODVariable) else \
            self.node.sdo[index][subindex]

    def put(self, index, subindex, value, parameter, optional=False):
        """
        Write one object, or compare it where the dictionary makes it read-only.

        A missing object is skipped with one warning when ``optional``; ``parameter`` names
        what the value comes from in an error.
        """
        name = f'0x{index:04X}:{subindex:02X}'
        entry = self._entry(index, subindex)
        if entry is None:
            if not optional:
                raise ConfigurationError(f"{self.config.joint}: the drive's dictionary lacks "
                                         f'{name}')
            self._warn(f"{self.config.joint}: the drive's dictionary lacks {name}; "
                       f'not configured')
            return
        name = f'{name} ({entry.name})'
        variable = self._sdo(index, subindex)
        try:
            if entry.writable:
                variable.raw = value
                return
            actual = variable.raw
        except SdoAbortedError as error:
            verb = f'writing {value} to' if entry.writable else 'reading'
            raise AxisError(f'{self._where}: {verb} {name} failed: '
                            f'{sdo_abort_text(error.code)}') from None
        except SdoCommunicationError as error:
            verb = 'writing' if entry.writable else 'reading'
            raise AxisError(f'{self._where}: {verb} {name} timed out ({error}; SDO timeout '
                            f'{self.master.sdo_timeout} s)') from None
        if actual != value:
            raise ConfigurationError(
                f'{self._where}: {parameter} needs {value} in {name}, which the dictionary of '
                f'the drive makes {entry.access_type} (read-only), and the drive has {actual}')

    @contextmanager
    def _talking(self, what):
        """Turn an SDO abort or timeout while doing ``what`` into an AxisError saying so."""
        try:
            yield
        except SdoAbortedError as error:
            raise AxisError(f'{self._where}: {what} failed: '
                            f'{sdo_abort_text(error.code)}') from None
        except SdoCommunicationError as error:
            raise AxisError(f'{self._where}: {what} timed out ({error}; SDO timeout '
                            f'{self.master.sdo_timeout} s)') from None

    def _configure_pdo(self, pdo, cob_id, kind, timer, entries, parameter):
        """Map a PDO through canopen (or check a fixed mapping against what is needed)."""
        com = [(pdo.com_record.od.index, 1), (pdo.com_record.od.index, 2)]
        if timer is not None:
            com.append((pdo.com_record.od.index, 5))
        mapping = [(pdo.map_array.od.index, sub) for sub in range(len(entries) + 1)]
        objects = [self._entry(index, sub) for index, sub in com + mapping]
        missing = [f'0x{i:04X}:{s:02X}' for (i, s), e in zip(com + mapping, objects) if e is None]
        if missing:
            listed = ', '.join(missing)
            raise ConfigurationError(f"{self.config.joint}: the drive's dictionary lacks "
                                     f'{listed} for {parameter}')
        with self._talking(f'configuring {parameter}'):
            if all(entry.writable for entry in objects):
                pdo.clear()
                for index, subindex, bits in entries:
                    pdo.add_variable(index, subindex, bits)
                pdo.cob_id, pdo.trans_type, pdo.event_timer = cob_id, kind, timer
                pdo.enabled = True
                pdo.save()
                return
            pdo.read()             # a fixed mapping: read it and check it does what we need
        have = (pdo.cob_id, pdo.trans_type, pdo.event_timer if timer is not None else None,
                sorted((v.index, v.subindex, v.length) for v in pdo.map))
        want = (cob_id, kind, timer, sorted(entries))
        if not pdo.enabled or have != want:
            disabled = '' if pdo.enabled else ' (disabled)'
            mapped = _objects((v.index, v.subindex, v.length) for v in pdo.map)
            raise ConfigurationError(
                f'{self._where}: {parameter} needs the PDO at 0x{pdo.com_record.od.index:04X} '
                f'as COB-ID 0x{cob_id:03X}, type {kind}, timer {timer}, objects '
                f'{_objects(entries)}; the fixed PDO of the drive has COB-ID '
                f'0x{pdo.cob_id:03X}, type {pdo.trans_type}, timer {pdo.event_timer}, objects '
                f'{mapped}{disabled}')


def _objects(entries):
    return ', '.join(f'0x{index:04X}:{sub:02X}' for index, sub, _ in entries)
