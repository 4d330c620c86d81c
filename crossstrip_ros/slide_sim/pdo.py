"""The simulated drive's PDOs: RPDO1 in, TPDO1 out, as the master has mapped them."""

import math

from crossstrip_ros.cia402 import objects as od

# A frame is due at its time, not a float rounding later (a host at rest ticks exactly then).
_DUE_SLACK = 1e-9

_EVENT_DRIVEN = 254        # transmission types 254 and 255: event timer / on change


class Pdo:
    """One PDO's communication and mapping parameters, read from the object store."""

    def __init__(self, store, communication, mapping):
        self.store = store
        self.communication = communication
        self.mapping_index = mapping

    @property
    def cob_id(self):
        """Return the PDO's COB-ID, or None while it is invalid (being configured)."""
        cob_id = self.store.get(self.communication, 1)
        return None if cob_id & od.PDO_INVALID else cob_id & 0x7FF

    @property
    def transmission_type(self):
        """Return the transmission type (0x1800:02 / 0x1400:02)."""
        return self.store.get(self.communication, 2)

    def mapping(self):
        """Return [(index, subindex, bits)] of the mapped objects, in order."""
        entries = []
        for sub in range(1, self.store.get(self.mapping_index, 0) + 1):
            entry = self.store.get(self.mapping_index, sub)
            entries.append((entry >> 16, entry >> 8 & 0xFF, entry & 0xFF))
        return entries

    def unpack(self, data):
        """Return the [(index, subindex, value)] an RPDO's bytes carry; None if too short."""
        entries = self.mapping()
        if len(data) < sum(bits for _, _, bits in entries) // 8:
            return None
        offset, written = 0, []
        for index, subindex, bits in entries:
            variable, code = self.store.variable(index, subindex)
            raw = data[offset:offset + bits // 8]
            offset += bits // 8
            if not code:
                written.append((index, subindex, self.store.decode(variable, raw)))
        return written

    def pack(self):
        """Return the bytes of the mapped objects' current values."""
        raw = b''
        for index, subindex, bits in self.mapping():
            variable, code = self.store.variable(index, subindex)
            raw += bytes(bits // 8) if code else self.store.encode(variable)[:bits // 8]
        return raw


class TransmitPdo(Pdo):
    """TPDO1: sent on its event timer and on a change of its first object, or on SYNC."""

    def __init__(self, store, communication=od.TPDO1_COMMUNICATION, mapping=od.TPDO1_MAPPING):
        super().__init__(store, communication, mapping)
        self.last_time = 0.0
        self.last_data = None
        self._last_first = None      # the first mapped object's value in the last frame
        self._sync_count = 0

    @property
    def event_driven(self):
        """Return True for transmission types 254/255 (event timer and on change)."""
        return self.transmission_type >= _EVENT_DRIVEN

    def due(self, now):
        """Return True if an event-driven TPDO is to be sent at ``now``."""
        if not self.event_driven:
            return False
        period = self.store.get(self.communication, 5) / 1000.0
        if period > 0.0 and now - self.last_time >= period - _DUE_SLACK:
            return True
        return self._first_value() != self._last_first

    def next_due(self):
        """Return when the event timer next sends this TPDO, s (inf: never)."""
        period = self.store.get(self.communication, 5) / 1000.0 if self.event_driven else 0.0
        return self.last_time + period if period > 0.0 else math.inf

    def _first_value(self):
        # The first object (the statusword) decides "on change"; reading it is cheaper than
        # packing the frame on every tick.
        entries = self.mapping()
        return self.store.get(entries[0][0], entries[0][1], 0) if entries else None

    def on_sync(self):
        """Count a SYNC; return True if a SYNC-driven TPDO is to be sent."""
        kind = self.transmission_type
        if not 1 <= kind <= 240:
            return False
        self._sync_count += 1
        return self._sync_count % kind == 0

    def frame(self, now):
        """Return the TPDO frame, (cob_id, data) of the current values; note its time."""
        self.last_time = now
        self.last_data = self.pack()
        self._last_first = self._first_value()
        return self.cob_id, self.last_data
