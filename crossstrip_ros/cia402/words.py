"""
CAN frames in CiA 301 / CiA 402 words, as a commissioning engineer reads a bus (no ROS).

:func:`frame_words` names one frame: NMT commands, SYNC, EMCY with its text, heartbeats and
boot-ups, SDO requests and answers (the object's name and the value by the dictionary's data
type, aborts in words), and the PDOs by the mapping this driver configures (RPDO1: controlword
and target position; TPDO1: statusword and position actual value; ``objects.RPDO1_ENTRIES``,
``TPDO1_ENTRIES``), the controlword's command and the statusword's state spelled out.
"""

import functools
import struct

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.codes import emcy_text, sdo_abort_text
from crossstrip_ros.cia402.statemachine import CW_CHANGE_SET_IMMEDIATELY, CW_FAULT_RESET, \
    CW_HALT, CW_NEW_SET_POINT, decode_state, device_command

NMT_COMMANDS = {od.NMT_START: 'start', od.NMT_STOP: 'stop',
                od.NMT_PRE_OPERATIONAL: 'enter pre-operational', od.NMT_RESET_NODE: 'reset node',
                od.NMT_RESET_COMMUNICATION: 'reset communication'}
NMT_STATES = {od.NMT_BOOT_UP: 'boot-up', od.NMT_STOPPED: 'stopped',
              od.NMT_OPERATIONAL: 'operational', od.NMT_PRE_OPERATIONAL_STATE: 'pre-operational'}
_SIGNED = {'INTEGER8': 1, 'INTEGER16': 2, 'INTEGER32': 4, 'INTEGER64': 8}
_UNSIGNED = {'BOOLEAN': 1, 'UNSIGNED8': 1, 'UNSIGNED16': 2, 'UNSIGNED32': 4, 'UNSIGNED64': 8}


@functools.lru_cache(maxsize=None)
def _data_type_names():
    from canopen.objectdictionary import datatypes

    return {getattr(datatypes, name): name for name in dir(datatypes)
            if name.isupper() and isinstance(getattr(datatypes, name), int)}


def data_type_name(data_type):
    """Return canopen's name of a CANopen data type code (e.g. 'UNSIGNED32'), or None."""
    return _data_type_names().get(data_type)


class Dictionary:
    """Object names and data types from an EDS (canopen's import_od), for SDO words."""

    def __init__(self, eds):
        import canopen

        self._od = canopen.import_od(eds)

    def entry(self, index, subindex):
        """Return (name, data type name) of an object, or (None, None) if the EDS lacks it."""
        try:
            obj = self._od[index]
        except KeyError:
            return None, None
        if hasattr(obj, 'data_type'):           # a variable: no subindices
            variable, name = obj, obj.name
        else:                                   # a record or an array
            try:
                variable = obj[subindex]
            except KeyError:
                return obj.name, None
            name = f'{obj.name}: {variable.name}'
        return name, data_type_name(variable.data_type)


def _value(data, type_name):
    if type_name in _SIGNED:
        return str(int.from_bytes(data[:_SIGNED[type_name]], 'little', signed=True))
    if type_name in _UNSIGNED:
        value = int.from_bytes(data[:_UNSIGNED[type_name]], 'little')
        return f'{value} (0x{value:0{2 * _UNSIGNED[type_name]}X})' if value > 9 else str(value)
    if type_name == 'REAL32':
        return f'{struct.unpack("<f", data[:4])[0]:g}'
    return data.hex(' ')


def controlword_words(controlword):
    """Return e.g. 'controlword 0x003F (enable operation, new set-point, change set ...)'."""
    command = device_command(controlword)
    parts = [command.value if command is not None else 'no command']
    if controlword & CW_FAULT_RESET:
        parts.append('fault reset')
    if controlword & CW_NEW_SET_POINT:
        parts.append('new set-point')
    if controlword & CW_CHANGE_SET_IMMEDIATELY:
        parts.append('change set immediately')
    if controlword & CW_HALT:
        parts.append('halt')
    return f'controlword 0x{controlword:04X} ({", ".join(parts)})'


def statusword_words(statusword):
    """Return e.g. 'statusword 0x1637 (operation enabled, target reached)'."""
    state = decode_state(statusword)
    parts = [state.value if state is not None else 'no state']
    for bit, name in ((7, 'warning'), (10, 'target reached'), (11, 'internal limit'),
                      (12, 'set-point acknowledged'), (13, 'following error')):
        if statusword & (1 << bit):
            parts.append(name)
    return f'statusword 0x{statusword:04X} ({", ".join(parts)})'


def _sdo(kind, node, data, dictionary):
    command, (index, subindex) = data[0], struct.unpack_from('<HB', data, 1)
    name, type_name = dictionary.entry(index, subindex) if dictionary else (None, None)
    where = f'0x{index:04X}:{subindex:02X}' + (f' {name}' if name else '')
    specifier = command >> 5
    if specifier == 4:
        return f'SDO abort {kind} node {node} {where}: ' + \
            sdo_abort_text(struct.unpack_from('<I', data, 4)[0]).split(': ', 1)[1]
    if kind == 'request':
        if specifier == 1:
            if command & 0x02:          # expedited: the value is in the frame
                size = 4 - (command >> 2 & 3) if command & 0x01 else 4
                return f'SDO write node {node} {where} = {_value(data[4:4 + size], type_name)}'
            return f'SDO write node {node} {where} (segmented)'
        if specifier == 2:
            return f'SDO read node {node} {where}'
        return f'SDO request node {node}: segment or block transfer (0x{command:02X})'
    if specifier == 3:
        return f'SDO written node {node} {where}'
    if specifier == 2:
        if command & 0x02:
            size = 4 - (command >> 2 & 3) if command & 0x01 else 4
            return f'SDO answer node {node} {where} = {_value(data[4:4 + size], type_name)}'
        return f'SDO answer node {node} {where} (segmented)'
    return f'SDO answer node {node}: segment or block transfer (0x{command:02X})'


def frame_words(can_id, data, dictionary=None):
    """Return one frame in CiA 301 / 402 words (``dictionary``: a :class:`Dictionary`)."""
    data = bytes(data)
    function, node = can_id & 0x780, can_id & 0x7F
    if can_id == od.NMT_COB_ID and len(data) >= 2:
        target = f'node {data[1]}' if data[1] else 'all nodes'
        return f'NMT {NMT_COMMANDS.get(data[0], f"command 0x{data[0]:02X}")} {target}'
    if can_id == od.SYNC_COB_ID:
        return 'SYNC' + (f' counter {data[0]}' if data else '')
    if function == od.EMCY_BASE and node:
        if len(data) < 3:
            return f'EMCY node {node}: short frame'
        code, register = struct.unpack_from('<HB', data)
        if code == 0:
            return f'EMCY node {node}: error reset (no error)'
        return f'EMCY node {node}: {emcy_text(code, register)[len("EMCY "):]}'
    if function == od.HEARTBEAT_BASE and node and len(data) == 1:
        state = NMT_STATES.get(data[0] & 0x7F, f'state 0x{data[0]:02X}')
        return f'boot-up node {node}' if data[0] == od.NMT_BOOT_UP else \
            f'heartbeat node {node}: {state}'
    if function in (od.SDO_RX_BASE, od.SDO_TX_BASE) and node and len(data) == 8:
        return _sdo('request' if function == od.SDO_RX_BASE else 'answer', node, data,
                    dictionary)
    if function == od.RPDO1_BASE and node and len(data) == 6:
        controlword, target = struct.unpack('<Hi', data)
        return f'RPDO1 node {node}: {controlword_words(controlword)}, target position {target}'
    if function == od.TPDO1_BASE and node and len(data) == 6:
        statusword, position = struct.unpack('<Hi', data)
        return f'TPDO1 node {node}: {statusword_words(statusword)}, position actual {position}'
    return f'0x{can_id:03X}: not a frame this driver uses'
