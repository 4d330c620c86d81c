"""The simulated drive's object values: defaults from its dictionary, packed by canopen."""

import canopen
from canopen.objectdictionary import ODVariable

# SDO abort codes (CiA 301) of the lookups.
ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUBINDEX = 0x06090011

# Data types whose values the store keeps as integers (what a slide drive's objects are).
INTEGER_SIZES = {canopen.objectdictionary.INTEGER8: 1, canopen.objectdictionary.UNSIGNED8: 1,
                 canopen.objectdictionary.INTEGER16: 2, canopen.objectdictionary.UNSIGNED16: 2,
                 canopen.objectdictionary.INTEGER32: 4, canopen.objectdictionary.UNSIGNED32: 4}


class ObjectStore:
    """
    The current value of every object of a dictionary, keyed by (index, subindex).

    Values are integers; bytes on the bus come from, and go to, canopen's own
    ``ODVariable.encode_raw`` / ``decode_raw``.
    """

    def __init__(self, dictionary):
        self.dictionary = dictionary
        self._values = {}
        self.reset(0x0000, 0xFFFF)

    def reset(self, first, last):
        """Set every object with an index in [first, last] to its default."""
        for index in self.dictionary:
            if first <= index <= last:
                for variable in self._variables_of(self.dictionary[index]):
                    default = variable.default
                    self._values[(variable.index, variable.subindex)] = (
                        int(default) if isinstance(default, (int, float)) else 0)

    @staticmethod
    def _variables_of(entry):
        return [entry] if isinstance(entry, ODVariable) else list(entry.values())

    def __contains__(self, key):
        return key in self._values

    def get(self, index, subindex=0, default=None):
        """Return the value of an object; ``default`` if given and the dictionary lacks it."""
        if default is not None:
            return self._values.get((index, subindex), default)
        return self._values[(index, subindex)]

    def put(self, index, subindex, value):
        """Store a value (no access check: the device's own writes)."""
        self._values[(index, subindex)] = value

    def variable(self, index, subindex):
        """Return (ODVariable, 0), or (None, SDO abort code) if there is no such object."""
        if index not in self.dictionary:
            return None, ABORT_NO_OBJECT
        entry = self.dictionary[index]
        if isinstance(entry, ODVariable):
            return (entry, 0) if subindex == 0 else (None, ABORT_NO_SUBINDEX)
        if subindex not in entry:
            return None, ABORT_NO_SUBINDEX
        return entry[subindex], 0

    def encode(self, variable):
        """Return the bytes of a variable's current value."""
        return variable.encode_raw(self._values[(variable.index, variable.subindex)])

    @staticmethod
    def decode(variable, raw):
        """Return the value of a variable from its bytes."""
        return variable.decode_raw(bytes(raw))
