"""
Commissioning a drive through the driver: SDO reads and writes, NMT commands (no ROS here).

What ros2_canopen's drivers offer as ``sdo_read``, ``sdo_write`` and ``nmt_*``, with the rules
that keep the driver's own configuration true: an object the driver configures itself (the
profile, homing, the PDOs, the heartbeats, the stop and fault reactions, the mode, the
set-points) is refused, naming the parameter that owns it, and nothing is written, nor any
NMT command sent, while that axis's power stage is on (operation enabled, quick stop active:
a halted slide holds on it). Values are read and written as the drive's
dictionary (its EDS) types them, through canopen's own encoding.
"""

import struct

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import POWERED
from crossstrip_ros.cia402.words import data_type_name

# (first index, last index, who owns it): what boot.py writes, and what the cycle sends.
OWNED = (
    (od.CONSUMER_HEARTBEAT_TIME, od.CONSUMER_HEARTBEAT_TIME, 'consumer_timeout'),
    (od.PRODUCER_HEARTBEAT_TIME, od.PRODUCER_HEARTBEAT_TIME, 'heartbeat_period'),
    (0x1400, 0x15FF, 'the driver (its RPDO communication: state_rate)'),
    (0x1600, 0x17FF, 'the driver (its RPDO mapping)'),
    (0x1800, 0x19FF, 'feedback_period, feedback_sync (the TPDO communication)'),
    (0x1A00, 0x1BFF, 'the driver (its TPDO mapping)'),
    (od.ABORT_CONNECTION_OPTION_CODE, od.ABORT_CONNECTION_OPTION_CODE,
     'the driver (the drive reactions, doc/stopping.md)'),
    (od.CONTROLWORD, od.CONTROLWORD, "the driver's control cycle"),
    (od.QUICK_STOP_OPTION_CODE, od.FAULT_REACTION_OPTION_CODE,
     'the driver (the drive reactions, doc/stopping.md)'),
    (od.MODES_OF_OPERATION, od.MODES_OF_OPERATION, 'the driver (profile position, homing)'),
    (od.TARGET_POSITION, od.TARGET_POSITION, 'joint_command, joint_trajectory'),
    (od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT, 'q1_limits, q2_limits'),
    (od.MAX_PROFILE_VELOCITY, od.MAX_PROFILE_VELOCITY, 'profile_velocity'),
    (od.PROFILE_VELOCITY, od.PROFILE_VELOCITY, 'profile_velocity'),
    (od.PROFILE_ACCELERATION, od.PROFILE_ACCELERATION, 'profile_acceleration'),
    (od.PROFILE_DECELERATION, od.PROFILE_DECELERATION, 'profile_deceleration'),
    (od.QUICK_STOP_DECELERATION, od.QUICK_STOP_DECELERATION, 'quick_stop_deceleration'),
    (od.HOMING_METHOD, od.HOMING_METHOD, 'homing_method'),
    (od.HOMING_SPEEDS, od.HOMING_SPEEDS, 'homing_speed'),
    (od.HOMING_ACCELERATION, od.HOMING_ACCELERATION, 'homing_acceleration'),
    (od.MAX_ACCELERATION, od.MAX_ACCELERATION, 'profile_acceleration'),
    (od.MAX_DECELERATION, od.MAX_DECELERATION, 'profile_deceleration, quick_stop_deceleration'),
)

NMT_COMMANDS = {'start': od.NMT_START, 'stop': od.NMT_STOP,
                'pre-operational': od.NMT_PRE_OPERATIONAL, 'reset-node': od.NMT_RESET_NODE,
                'reset-communication': od.NMT_RESET_COMMUNICATION}
RESETS = ('reset-node', 'reset-communication')


class CommissioningError(ValueError):
    """A request refused before it reaches the bus (the message says why)."""


def owner(index):
    """Return who owns the object at ``index`` (a parameter, the driver), or ''."""
    return next((who for first, last, who in OWNED if first <= index <= last), '')


def check_index(index, subindex):
    """Raise CommissioningError for an index or subindex outside CANopen's ranges."""
    if not 0 <= index <= 0xFFFF:
        raise CommissioningError(f'index 0x{index:X} is outside 0x0000 ... 0xFFFF')
    if not 0 <= subindex <= 0xFF:
        raise CommissioningError(f'subindex {subindex} is outside 0 ... 255')


def variable(dictionary, index, subindex):
    """Return the dictionary's entry (canopen ODVariable) of index/subindex, or None."""
    try:
        return dictionary.get_variable(index, subindex)
    except (KeyError, TypeError):
        return None


def describe(entry):
    """Return (name, data type name) of a dictionary entry ('', '' for None)."""
    if entry is None:
        return '', ''
    parent = getattr(entry, 'parent', None)
    name = f'{parent.name}: {entry.name}' if parent is not None and \
        getattr(parent, 'name', entry.name) != entry.name else entry.name
    return name, data_type_name(entry.data_type) or str(entry.data_type)


def decode(entry, raw):
    """Return the bytes as text by the entry's type (hex bytes without an entry)."""
    if entry is None:
        return raw.hex(' ')
    try:
        value = entry.decode_raw(raw)
    except Exception:               # noqa: B902 - a drive's bytes that do not fit their type
        return raw.hex(' ')
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex(' ')
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 9:
        return f'{value} (0x{value & 0xFFFFFFFFFFFFFFFF:X})' if value < 0 else \
            f'{value} (0x{value:X})'
    return str(value)


def encode(entry, text):
    """Return the bytes of ``text`` by the entry's type; CommissioningError if it does not fit."""
    from canopen.objectdictionary import datatypes

    if entry is None:
        raise CommissioningError("the drive's EDS has no such object: its type is unknown, "
                                 'so the value cannot be encoded')
    text = text.strip()
    try:
        if entry.data_type in datatypes.INTEGER_TYPES:
            value = int(text, 0)
        elif entry.data_type in datatypes.FLOAT_TYPES:
            value = float(text)
        elif entry.data_type == datatypes.BOOLEAN:
            if text.lower() not in ('0', '1', 'true', 'false'):
                raise ValueError(text)
            value = text.lower() in ('1', 'true')
        elif entry.data_type == datatypes.VISIBLE_STRING:
            value = text
        else:
            value = bytes.fromhex(text)
        return entry.encode_raw(value)
    except (ValueError, OverflowError, TypeError, struct.error) as error:
        raise CommissioningError(f'{text!r} is not a value of {describe(entry)[1]} '
                                 f'({error})') from None


def powered(state):
    """Return ``state`` in words if its power stage is on (no write, no NMT then), else ''."""
    return state.value if state in POWERED else ''


def _powered_refusal(powered):
    return f'the axis is powered ({powered}): disable it first (enable false)' if powered \
        else ''


def write_refusal(index, powered):
    """Return why a write to ``index`` is refused ('' if it may go); ``powered``: its state."""
    who = owner(index)
    if who:
        return f'0x{index:04X} is configured by the driver: set {who} instead'
    return _powered_refusal(powered)


def nmt_refusal(command, powered):
    """Return why an NMT command is refused ('' if it may go); ``powered``: its state."""
    if command not in NMT_COMMANDS:
        return f'unknown NMT command {command!r} (known: {", ".join(NMT_COMMANDS)})'
    return _powered_refusal(powered)
