"""
The CiA 402 power state machine as tables: statusword -> state, (state, target) -> controlword.

The drive's state is read from the statusword bits (CiA 402, table "state coding"); the master
reaches a target state one transition at a time by sending the controlword the table names.
"""

import enum


class State(enum.Enum):
    """States of the CiA 402 power state machine."""

    NOT_READY_TO_SWITCH_ON = 'not ready to switch on'
    SWITCH_ON_DISABLED = 'switch on disabled'
    READY_TO_SWITCH_ON = 'ready to switch on'
    SWITCHED_ON = 'switched on'
    OPERATION_ENABLED = 'operation enabled'
    QUICK_STOP_ACTIVE = 'quick stop active'
    FAULT_REACTION_ACTIVE = 'fault reaction active'
    FAULT = 'fault'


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

# Device control commands (the low byte patterns of CiA 402).
SHUTDOWN = CW_ENABLE_VOLTAGE | CW_QUICK_STOP                                  # 0x06
SWITCH_ON = SHUTDOWN | CW_SWITCH_ON                                           # 0x07
ENABLE_OPERATION = SWITCH_ON | CW_ENABLE_OPERATION                            # 0x0F
DISABLE_VOLTAGE = 0x00
QUICK_STOP = CW_ENABLE_VOLTAGE                                                # 0x02
FAULT_RESET = CW_FAULT_RESET                                                  # 0x80

# (mask, value, state): the statusword coding of each state.
_STATE_CODING = (
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)

# The statusword bits (of 0x6F) each state shows; the drive simulator writes these.
STATE_BITS = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x21,
    State.SWITCHED_ON: 0x23,
    State.OPERATION_ENABLED: 0x27,
    State.QUICK_STOP_ACTIVE: 0x07,
    State.FAULT_REACTION_ACTIVE: 0x0F,
    State.FAULT: 0x08,
}


def decode_state(statusword):
    """Return the State a statusword reports, or None if the bits match no state."""
    for mask, value, state in _STATE_CODING:
        if statusword & mask == value:
            return state
    return None


# The next controlword on the way from a state to a target state (None: nothing to send, the
# drive moves by itself, or the target is reached). Only the targets the master uses appear.
_NEXT = {
    State.OPERATION_ENABLED: {
        State.SWITCH_ON_DISABLED: SHUTDOWN,
        State.READY_TO_SWITCH_ON: SWITCH_ON,
        State.SWITCHED_ON: ENABLE_OPERATION,
        State.OPERATION_ENABLED: None,
        State.QUICK_STOP_ACTIVE: ENABLE_OPERATION,
        State.FAULT: FAULT_RESET,
    },
    State.SWITCH_ON_DISABLED: {
        State.SWITCH_ON_DISABLED: None,
        State.READY_TO_SWITCH_ON: DISABLE_VOLTAGE,
        State.SWITCHED_ON: DISABLE_VOLTAGE,
        State.OPERATION_ENABLED: DISABLE_VOLTAGE,
        State.QUICK_STOP_ACTIVE: DISABLE_VOLTAGE,
        State.FAULT: FAULT_RESET,
    },
    State.QUICK_STOP_ACTIVE: {
        State.OPERATION_ENABLED: QUICK_STOP,
        State.QUICK_STOP_ACTIVE: None,
    },
}


def next_controlword(state, target):
    """
    Return the controlword that takes a drive in ``state`` one step toward ``target``.

    Returns None when nothing is to be sent: the target is reached, the drive is changing state
    by itself (not ready to switch on, fault reaction active), or there is no path (a quick stop
    can only be commanded from operation enabled).
    """
    return _NEXT.get(target, {}).get(state)
