"""The controlwords an axis sends and the times it allows (shared by the parts of Axis)."""

import logging

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm

# The parts of an axis log as one: crossstrip_ros.driver.axis.
_LOG = logging.getLogger('crossstrip_ros.driver.axis')

# Controlwords of profile position mode (enable operation plus mode bits).
_SET_POINT = sm.ENABLE_OPERATION | sm.CW_NEW_SET_POINT | sm.CW_CHANGE_SET_IMMEDIATELY   # 0x3F
_HALT = sm.ENABLE_OPERATION | sm.CW_CHANGE_SET_IMMEDIATELY | sm.CW_HALT                  # 0x12F
_HOLD_SET_POINT = sm.ENABLE_OPERATION | sm.CW_CHANGE_SET_IMMEDIATELY                     # 0x2F
_HOMING_START = sm.ENABLE_OPERATION | sm.CW_HOMING_START                                 # 0x1F
_RESEND_AFTER = 0.1       # s before an unanswered controlword is sent again
FAULT_RESET_PATIENCE = 0.5   # s of fault resets that leave the drive in fault: its cause stays
_PROGRESS_COUNTS = 5      # counts a slide must move to count as moving
_NMT_NAMES = {od.NMT_BOOT_UP: 'booting (it restarted)', od.NMT_STOPPED: 'stopped',
              od.NMT_PRE_OPERATIONAL_STATE: 'pre-operational'}
