"""
The CiA 402 power state machine as tables, for both ends of the bus.

The master's side reads the drive's state from the statusword and reaches a target state one
transition at a time; both come from canopen's ``State402`` tables (statusword coding, the
transition table and the path to any state). The device's side -- which state a controlword
takes a drive to -- is the table :data:`DEVICE_TRANSITIONS`, used by the simulated drive.
"""

import enum

from canopen.profiles.p402 import State402


class State(enum.Enum):
    """States of the CiA 402 power state machine (the value is shown on diagnostics)."""

    NOT_READY_TO_SWITCH_ON = 'not ready to switch on'
    SWITCH_ON_DISABLED = 'switch on disabled'
    READY_TO_SWITCH_ON = 'ready to switch on'
    SWITCHED_ON = 'switched on'
    OPERATION_ENABLED = 'operation enabled'
    QUICK_STOP_ACTIVE = 'quick stop active'
    FAULT_REACTION_ACTIVE = 'fault reaction active'
    FAULT = 'fault'

    @property
    def canopen_name(self):
        """Return the name canopen's State402 tables use for this state."""
        return self.value.upper()


_BY_CANOPEN_NAME = {state.canopen_name: state for state in State}

# Statusword bits.
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5            # 0 = quick stop active
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11
SW_SET_POINT_ACKNOWLEDGE = 1 << 12   # profile position mode
SW_HOMING_ATTAINED = 1 << 12         # homing mode
SW_FOLLOWING_ERROR = 1 << 13         # profile position mode
SW_HOMING_ERROR = 1 << 13            # homing mode

# Controlword bits.
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2               # 0 = quick stop
CW_ENABLE_OPERATION = 1 << 3
CW_NEW_SET_POINT = 1 << 4            # profile position mode
CW_HOMING_START = 1 << 4             # homing mode
CW_CHANGE_SET_IMMEDIATELY = 1 << 5
CW_FAULT_RESET = 1 << 7
CW_HALT = 1 << 8

# Device control commands (CiA 402), as canopen names them.
SHUTDOWN = State402.CW_SHUTDOWN                       # 0x06
SWITCH_ON = State402.CW_SWITCH_ON                     # 0x07
ENABLE_OPERATION = State402.CW_OPERATION_ENABLED      # 0x0F
DISABLE_VOLTAGE = State402.CW_DISABLE_VOLTAGE         # 0x00
QUICK_STOP = State402.CW_QUICK_STOP                   # 0x02
FAULT_RESET = State402.CW_SWITCH_ON_DISABLED          # 0x80

# The statusword bits (of the state's mask) each state shows; the simulated drive writes these.
STATE_BITS = {state: State402.SW_MASK[state.canopen_name][1] for state in State}

# The states in which the power stage drives the slide (in the others it coasts).
POWERED = (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)

# States the drive leaves by itself: the master sends nothing while it is in them.
_AUTOMATIC = (State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE)


def decode_state(statusword):
    """Return the State a statusword reports, or None if the bits match no state."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return _BY_CANOPEN_NAME[name]
    return None


def next_controlword(state, target):
    """
    Return the controlword that takes a drive in ``state`` one step toward ``target``.

    Returns None when nothing is to be sent: the target is reached, the drive is changing state
    by itself (not ready to switch on, fault reaction active), or there is no path (a quick stop
    can only be commanded from operation enabled). Only operation enabled is reached through
    intermediate states; other targets need a direct transition. A state that is not known
    yet (None: no statusword heard) gets nothing either.
    """
    if state is None or state is target or state in _AUTOMATIC:
        return None
    direct = State402.TRANSITIONTABLE.get((state.canopen_name, target.canopen_name))
    if direct is not None or target is not State.OPERATION_ENABLED:
        return direct
    step = State402.next_state_indirect(state.canopen_name)
    return State402.TRANSITIONTABLE.get((state.canopen_name, step))


# -- the device's side --------------------------------------------------------------------


class Command(enum.Enum):
    """Device control commands a controlword carries (fault reset is its own edge)."""

    DISABLE_VOLTAGE = 'disable voltage'
    QUICK_STOP = 'quick stop'
    SHUTDOWN = 'shutdown'
    SWITCH_ON = 'switch on'          # from operation enabled: disable operation
    ENABLE_OPERATION = 'enable operation'


# (mask, value, command), the first match wins (CiA 402, table "device control commands").
DEVICE_COMMANDS = (
    (0x82, 0x00, Command.DISABLE_VOLTAGE),
    (0x86, 0x02, Command.QUICK_STOP),
    (0x87, 0x06, Command.SHUTDOWN),
    (0x8F, 0x07, Command.SWITCH_ON),
    (0x8F, 0x0F, Command.ENABLE_OPERATION),
)

# (state, command) -> new state; a pair not listed leaves the state as it is.
DEVICE_TRANSITIONS = {
    (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,      # 7
    (State.SWITCHED_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,             # 10
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,       # 9
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,       # 12
    (State.READY_TO_SWITCH_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,           # 7
    (State.SWITCHED_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,                  # 10
    (State.OPERATION_ENABLED, Command.QUICK_STOP): State.QUICK_STOP_ACTIVE,             # 11
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,             # 2
    (State.SWITCHED_ON, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,                    # 6
    (State.OPERATION_ENABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,              # 8
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON): State.SWITCHED_ON,                   # 3
    (State.OPERATION_ENABLED, Command.SWITCH_ON): State.SWITCHED_ON,                    # 5
    (State.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION): State.OPERATION_ENABLED,      # 3+4
    (State.SWITCHED_ON, Command.ENABLE_OPERATION): State.OPERATION_ENABLED,             # 4
    (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION): State.OPERATION_ENABLED,       # 16
}


def device_command(controlword):
    """Return the Command a controlword carries, or None (bits that match no command)."""
    for mask, value, command in DEVICE_COMMANDS:
        if controlword & mask == value:
            return command
    return None


def device_transition(state, controlword):
    """Return the state a drive in ``state`` goes to on ``controlword`` (fault reset aside)."""
    return DEVICE_TRANSITIONS.get((state, device_command(controlword)), state)
