"""Helpers shared by the CAN tests: a frame recorder and a polling wait."""

import threading
import time

import can


class Recorder(can.Listener):
    """Every frame seen on a channel, with its arrival time."""

    def __init__(self):
        self.frames = []
        self._lock = threading.Lock()

    def on_message_received(self, msg):
        with self._lock:
            self.frames.append((time.monotonic(), msg.arbitration_id, bytes(msg.data)))

    def snapshot(self, can_id=None):
        """Return [(time, can_id, data)], optionally only of one CAN id."""
        with self._lock:
            frames = list(self.frames)
        return [f for f in frames if can_id is None or f[1] == can_id]


def wait_until(predicate, timeout, step=None, interval=0.005):
    """Call step() (if given) until predicate() holds or timeout s pass; return predicate()."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if step is not None:
            step()
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


def numeric_jacobian(model, q1, q2, h1=1e-7, h2=1e-6):
    """Return the tip Jacobian of a model by central differences, (2, 2) like tip_jacobian."""
    import numpy as np
    return np.column_stack((
        (model.tip(q1 + h1, q2) - model.tip(q1 - h1, q2)) / (2 * h1),
        (model.tip(q1, q2 + h2) - model.tip(q1, q2 - h2)) / (2 * h2)))
