"""Watching a CAN channel in tests: every frame recorded, and waits on frames to come."""

import struct
import threading
import time

import can


class Recorder(can.Listener):
    """
    Every frame seen on a channel, with its arrival time (time.monotonic()).

    ``stamps`` keeps, for each frame, the timestamp its interface gave it (the bus's clock).
    """

    def __init__(self):
        self.frames = []
        self.stamps = []
        self._arrived = threading.Condition()

    def on_message_received(self, msg):
        with self._arrived:
            self.frames.append((time.monotonic(), msg.arbitration_id, bytes(msg.data)))
            self.stamps.append(msg.timestamp)
            self._arrived.notify_all()

    def stamped(self, can_id):
        """Return [(bus timestamp, data)] of one CAN id, in order."""
        with self._arrived:
            return [(stamp, frame[2]) for frame, stamp in zip(self.frames, self.stamps)
                    if frame[1] == can_id]

    def snapshot(self, can_id=None, since=0.0):
        """Return [(time, can_id, data)] since ``since``, optionally only of one CAN id."""
        with self._arrived:
            frames = list(self.frames)
        return [f for f in frames if (can_id is None or f[1] == can_id) and f[0] >= since]

    def data(self, can_id, since=0.0):
        """Return the payloads of one CAN id, in order."""
        return [data for _, _, data in self.snapshot(can_id, since)]

    def wait_for(self, predicate, timeout):
        """Wait until ``predicate()`` holds, re-checking on every frame; return it."""
        with self._arrived:
            return self._arrived.wait_for(predicate, timeout)

    def wait_frames(self, can_id, count, timeout):
        """Wait until ``count`` more frames of ``can_id`` have arrived (bus time passing)."""
        start = len(self.snapshot(can_id))
        return self.wait_for(lambda: len(self.snapshot(can_id)) >= start + count, timeout)


def sdo_writes(recorder, node_id):
    """Return the (index, subindex, value) of every SDO download request to a node."""
    writes = []
    for data in recorder.data(0x600 + node_id):
        if data[0] & 0xE0 == 0x20:
            size = 4 - (data[0] >> 2 & 3)
            index, subindex = struct.unpack_from('<HB', data, 1)
            writes.append((index, subindex, int.from_bytes(data[4:4 + size], 'little',
                                                           signed=False)))
    return writes


def set_points(recorder, node_id, since=0.0):
    """
    Return the target positions (counts) of the new set-points sent: controlword 0x3F.

    A new set-point is bit 4's rising edge: a frame sent again unchanged (the master repeats an
    unanswered controlword on a busy machine) is the same set-point, counted once.
    """
    points, previous = [], None
    for data in recorder.data(0x200 + node_id, since):
        if len(data) != 6:
            continue
        if data[0] == 0x3F and data != previous:
            points.append(struct.unpack('<Hi', data)[1])
        previous = data
    return points


def open_recorder(channel):
    """Return (bus, recorder, notifier) recording a virtual channel; close with close_all."""
    bus = can.Bus(interface='virtual', channel=channel)
    recorder = Recorder()
    notifier = can.Notifier(bus, [recorder], timeout=0.02)
    return bus, recorder, notifier


def close_recorder(bus, notifier):
    """Stop a recorder opened by :func:`open_recorder`."""
    notifier.stop()
    bus.shutdown()
