"""The simulated drive's expedited SDO server (CiA 301), with its abort codes."""

import struct

from crossstrip_ros.slide_sim.store import INTEGER_SIZES

ABORT_COMMAND = 0x05040001
ABORT_UNSUPPORTED = 0x06010000
ABORT_WRITE_ONLY = 0x06010001
ABORT_READ_ONLY = 0x06010002
ABORT_LENGTH = 0x06070010

_HEADER = struct.Struct('<BHB')
_ANSWER = struct.Struct('<BHBI')


class SdoServer:
    """
    Answers expedited upload and download requests from an ObjectStore.

    Parameters
    ----------
    store : ObjectStore
    check : callable
        ``check(index, subindex, value)`` returns the abort code for a value the device
        refuses (0 to accept).
    write : callable
        ``write(index, subindex, value)`` applies an accepted download.

    """

    def __init__(self, store, check, write):
        self.store = store
        self._check = check
        self._write = write

    def answer(self, data):
        """Return the response to one request (8 bytes), or None for none (client abort)."""
        command = data[0] >> 5
        index, subindex = _HEADER.unpack_from(data)[1:]
        if command == 4:                       # abort from the client
            return None
        if command == 1 and data[0] & 0x02:    # expedited download
            size = 4 - (data[0] >> 2 & 0x3) if data[0] & 0x01 else None
            code = self._download(index, subindex, data[4:8], size)
            return _ANSWER.pack(0x80 if code else 0x60, index, subindex, code)
        if command == 2:                       # upload
            return self._upload(index, subindex)
        return _ANSWER.pack(0x80, index, subindex, ABORT_COMMAND)

    def _upload(self, index, subindex):
        variable, code = self.store.variable(index, subindex)
        if not code and not variable.readable:
            code = ABORT_WRITE_ONLY
        size = None if code else INTEGER_SIZES.get(variable.data_type)
        if not code and size is None:
            code = ABORT_UNSUPPORTED
        if code:
            return _ANSWER.pack(0x80, index, subindex, code)
        header = 0x43 | (4 - size) << 2
        return _HEADER.pack(header, index, subindex) + self.store.encode(variable).ljust(4, b'\0')

    def _download(self, index, subindex, payload, size):
        variable, code = self.store.variable(index, subindex)
        if code:
            return code
        if not variable.writable:
            return ABORT_READ_ONLY
        expected = INTEGER_SIZES.get(variable.data_type)
        if expected is None:
            return ABORT_UNSUPPORTED
        if size is not None and size != expected:
            return ABORT_LENGTH
        value = self.store.decode(variable, payload[:expected])
        code = self._check(index, subindex, value)
        if code:
            return code
        self._write(index, subindex, value)
        return 0
