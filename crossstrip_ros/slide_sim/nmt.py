"""The simulated drive's NMT slave: state, boot-up, heartbeat producer and consumer."""

import enum
import math

from crossstrip_ros.cia402 import objects as od

# A frame is due at its time, not a float rounding later (a host at rest ticks exactly then).
_DUE_SLACK = 1e-9


class Reset(enum.Enum):
    """What an NMT reset command resets (CiA 301): the object ranges it restores."""

    NODE = (0x0000, 0xFFFF)             # the application too: power state, motion
    COMMUNICATION = (0x1000, 0x1FFF)    # communication objects only; the slide keeps going


class NmtSlave:
    """
    NMT state and heartbeats of one node.

    ``state`` is the NMT state byte heartbeats carry, or None before the boot-up message.
    """

    def __init__(self, node_id, store, now):
        self.node_id = node_id
        self.store = store
        self.state = None
        self.boot_at = now
        self.last_heartbeat = now
        self.master_heartbeat = None       # time of the master's last heartbeat

    def command(self, data):
        """Apply an NMT command frame; return the Reset it asks for, or None."""
        if len(data) < 2 or data[1] not in (0, self.node_id):
            return None
        command = data[0]
        if command == od.NMT_RESET_NODE:
            return Reset.NODE
        if command == od.NMT_RESET_COMMUNICATION:
            return Reset.COMMUNICATION
        if self.state is not None:
            self.state = {od.NMT_START: od.NMT_OPERATIONAL, od.NMT_STOP: od.NMT_STOPPED,
                          od.NMT_PRE_OPERATIONAL: od.NMT_PRE_OPERATIONAL_STATE}.get(
                command, self.state)
        return None

    def reboot(self, now):
        """Start over: silent until the boot-up message."""
        self.state = None
        self.boot_at = now
        self.master_heartbeat = None

    def boot(self, now):
        """Enter pre-operational; return the boot-up frame."""
        self.state = od.NMT_PRE_OPERATIONAL_STATE
        self.last_heartbeat = now
        return od.HEARTBEAT_BASE + self.node_id, bytes([od.NMT_BOOT_UP])

    def next_due(self):
        """Return when the next heartbeat is due or the master's expires, s (inf: never)."""
        due = math.inf
        period = self.store.get(od.PRODUCER_HEARTBEAT_TIME) / 1000.0
        if period > 0.0 and self.state is not None:
            due = self.last_heartbeat + period
        timeout = (self.store.get(od.CONSUMER_HEARTBEAT_TIME, 1) & 0xFFFF) / 1000.0
        if timeout > 0.0 and self.master_heartbeat is not None:
            due = min(due, self.master_heartbeat + timeout)
        return due

    def heartbeat_due(self, now):
        """Return True when the producer heartbeat time (0x1017) has passed since the last."""
        period = self.store.get(od.PRODUCER_HEARTBEAT_TIME) / 1000.0
        if period > 0.0 and now - self.last_heartbeat >= period - _DUE_SLACK:
            self.last_heartbeat = now
            return True
        return False

    def heartbeat(self):
        """Return the heartbeat frame of the current state."""
        return od.HEARTBEAT_BASE + self.node_id, bytes([self.state])

    def on_heartbeat(self, producer, now):
        """Note a heartbeat of another node; the consumer (0x1016:01) watches the master's."""
        if self.store.get(od.CONSUMER_HEARTBEAT_TIME, 1) >> 16 & 0x7F == producer:
            self.master_heartbeat = now

    def consumer_expired(self, now):
        """Return True once when the master's heartbeat is older than the consumer time."""
        timeout = (self.store.get(od.CONSUMER_HEARTBEAT_TIME, 1) & 0xFFFF) / 1000.0
        if timeout > 0.0 and self.master_heartbeat is not None \
                and now - self.master_heartbeat > timeout:
            self.master_heartbeat = None          # one event per loss
            return True
        return False
