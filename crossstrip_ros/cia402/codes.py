"""Human-readable meanings of CANopen EMCY error codes, error registers and SDO abort codes."""

from canopen.emcy import EmcyError
from canopen.sdo.exceptions import SdoAbortedError

# Emergency error codes of CiA 301 / CiA 402 that slide drives report.
EMCY_CODES = {
    0x0000: 'error reset or no error',
    0x1000: 'generic error',
    0x2310: 'continuous over-current',
    0x3210: 'DC link over-voltage',
    0x3220: 'DC link under-voltage',
    0x4310: 'excess temperature of the drive',
    0x5080: 'device hardware error',
    0x6100: 'internal software error',
    0x7305: 'incremental encoder 1 broken',
    0x8110: 'CAN overrun (objects lost)',
    0x8120: 'CAN in error passive mode',
    0x8130: 'life guard or heartbeat error',
    0x8140: 'recovered from bus off',
    0x8611: 'following error',
    0x8612: 'reference limit (homing failed)',
    0xFF00: 'device specific error',
}

_REGISTER_BITS = ('generic', 'current', 'voltage', 'temperature', 'communication',
                  'device profile', 'reserved', 'manufacturer')


def emcy_text(code, register=0):
    """Return e.g. 'EMCY 0x8611 following error (error register 0x21: generic, device profile)'."""
    meaning = EMCY_CODES.get(code)
    if meaning is None:
        meaning = EmcyError(code, register, b'', 0.0).get_desc().lower() or 'unknown error'
    bits = [name for bit, name in enumerate(_REGISTER_BITS) if register & (1 << bit)]
    register_text = f' (error register 0x{register:02X}: {", ".join(bits)})' if bits else ''
    return f'EMCY 0x{code:04X} {meaning}{register_text}'


def sdo_abort_text(code):
    """Return e.g. 'SDO abort 0x06020000: Object does not exist'."""
    meaning = SdoAbortedError.CODES.get(code, 'unknown abort code')
    return f'SDO abort 0x{code:08X}: {meaning}'
