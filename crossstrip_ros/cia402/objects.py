"""Object dictionary indices, PDO and NMT constants of CiA 301 / CiA 402 used here."""

# CiA 301 communication objects.
ERROR_REGISTER = 0x1001
CONSUMER_HEARTBEAT_TIME = 0x1016
PRODUCER_HEARTBEAT_TIME = 0x1017
RPDO1_COMMUNICATION = 0x1400
RPDO1_MAPPING = 0x1600
TPDO1_COMMUNICATION = 0x1800
TPDO1_MAPPING = 0x1A00

# CiA 402 drive objects.
ABORT_CONNECTION_OPTION_CODE = 0x6007
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
SHUTDOWN_OPTION_CODE = 0x605B
DISABLE_OPERATION_OPTION_CODE = 0x605C
HALT_OPTION_CODE = 0x605D
FAULT_REACTION_OPTION_CODE = 0x605E
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL_VALUE = 0x6064
FOLLOWING_ERROR_WINDOW = 0x6065
VELOCITY_ACTUAL_VALUE = 0x606C
TARGET_POSITION = 0x607A
HOME_OFFSET = 0x607C
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_PROFILE_VELOCITY = 0x607F
PROFILE_VELOCITY = 0x6081
PROFILE_ACCELERATION = 0x6083
PROFILE_DECELERATION = 0x6084
QUICK_STOP_DECELERATION = 0x6085
HOMING_METHOD = 0x6098
HOMING_SPEEDS = 0x6099
HOMING_ACCELERATION = 0x609A
MAX_ACCELERATION = 0x60C5
MAX_DECELERATION = 0x60C6

# Quick stop option codes (0x605A): 0 disables the drive function at once (the slide coasts);
# 1-4 brake (on the profile deceleration, the quick stop deceleration, or at the current or
# voltage limit) and end in switch on disabled; 5-8 brake the same ways and stay in quick stop
# active, holding the position. 2 is CiA 402's default; 6 is what the master writes.
QUICK_STOP_HOLDING_CODES = (5, 6, 7, 8)
QUICK_STOP_ON_PROFILE_RAMP = (1, 5)
QUICK_STOP_HOLD = 6

# The drive's own reactions, as the master sets them at configure: (object, name, the value
# written, the values that brake -- any other lets the slide coast or run on).
#   0x605E fault reaction: 0 disables the drive function (coasts); 1 the profile
#          deceleration, 2 the quick stop ramp, 3 and 4 the current / voltage limit.
#   0x6007 abort connection (the master's heartbeat lost, bus-off, NMT stopped ...): 0 no
#          action (the slide runs on to its target), 1 fault (then the fault reaction),
#          2 disable voltage (coasts), 3 quick stop.
#   0x605B shutdown, 0x605C disable operation (a power stage switched off while enabled):
#          0 at once (coasts), 1 after braking on the profile deceleration.
#   0x605D halt (the halt bit): 1 the profile deceleration, 2 the quick stop ramp, 3 and 4
#          the current / voltage limit; each stays in operation enabled, holding.
DRIVE_REACTIONS = (
    (FAULT_REACTION_OPTION_CODE, 'fault reaction option code', 2, (1, 2, 3, 4)),
    (ABORT_CONNECTION_OPTION_CODE, 'abort connection option code', 1, (1, 3)),
    (SHUTDOWN_OPTION_CODE, 'shutdown option code', 1, (1,)),
    (DISABLE_OPERATION_OPTION_CODE, 'disable operation option code', 1, (1,)),
    (HALT_OPTION_CODE, 'halt option code', 1, (1, 2, 3, 4)),
)

# Objects without which the master cannot drive a slide (contract: stop with an error).
MANDATORY_OBJECTS = {CONTROLWORD: 'controlword', STATUSWORD: 'statusword',
                     MODES_OF_OPERATION: 'modes of operation',
                     MODES_OF_OPERATION_DISPLAY: 'modes of operation display',
                     POSITION_ACTUAL_VALUE: 'position actual value',
                     TARGET_POSITION: 'target position'}

# Modes of operation (0x6060).
PROFILE_POSITION_MODE = 1
HOMING_MODE = 6

# Homing methods the simulated drive implements.
HOMING_ON_CURRENT_POSITION = 35
HOMING_ON_CURRENT_POSITION_2017 = 37     # the same, as CiA 402 (2017) numbers it
HOMING_ON_NEGATIVE_LIMIT_SWITCH = 17

# PDO mapping entries: index << 16 | subindex << 8 | bit length.
RPDO1_ENTRIES = ((CONTROLWORD, 0, 16), (TARGET_POSITION, 0, 32))
TPDO1_ENTRIES = ((STATUSWORD, 0, 16), (POSITION_ACTUAL_VALUE, 0, 32))
PDO_INVALID = 0x80000000
TRANSMISSION_EVENT = 255   # asynchronous, event timer / on change (manufacturer specific 254)
TRANSMISSION_SYNC = 1      # on every SYNC

# COB-ID bases (CiA 301 predefined connection set).
NMT_COB_ID = 0x000
SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
RPDO1_BASE = 0x200
SDO_TX_BASE = 0x580        # server -> client
SDO_RX_BASE = 0x600        # client -> server
HEARTBEAT_BASE = 0x700

# NMT commands and states (heartbeat byte).
NMT_START = 0x01
NMT_STOP = 0x02
NMT_PRE_OPERATIONAL = 0x80
NMT_RESET_NODE = 0x81
NMT_RESET_COMMUNICATION = 0x82
NMT_BOOT_UP = 0x00
NMT_STOPPED = 0x04
NMT_OPERATIONAL = 0x05
NMT_PRE_OPERATIONAL_STATE = 0x7F
