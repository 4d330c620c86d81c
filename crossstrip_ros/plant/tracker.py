"""
A simulated optical tracker (Polaris-class) and the link from the simulated slides to the plant.

:class:`Tracker` samples the plant's tip at its frame rate with Gaussian noise of a given RMS
(in 3-D: each axis gets rms / sqrt(3)) and hands each sample out after its latency, stamped with
the time it was taken. :class:`SlideLink` drives the plant from the simulated slides' true
positions (not their encoders), on every tick of the drives' host.
"""

from collections import deque
import math
import threading

import numpy as np


class SlideLink:
    """
    Feed the plant the slides' physical joints: q = slide counts / counts_per_meter + offset.

    The slides start at the reference (counts 0 at power-on), where homing puts them at the
    joint offsets; a slide homed elsewhere later shifts its encoder, not this.
    """

    def __init__(self, plant, drives, counts_per_meter, offsets):
        self.plant = plant
        self.drives = list(drives)
        self.scales = [(float(c), float(o)) for c, o in zip(counts_per_meter, offsets)]
        self.lock = threading.Lock()
        self(None)

    def joints(self):
        """Return the physical joints of the slides (m)."""
        return [drive.slide_position / scale + offset
                for drive, (scale, offset) in zip(self.drives, self.scales)]

    def __call__(self, now):
        """Update the plant (the drives' host calls this after every tick)."""
        q1, q2 = self.joints()
        with self.lock:
            if (q1, q2) != (self.plant.q1, self.plant.q2):
                self.plant.update(q1, q2)

    def tip(self):
        """Return the plant's tip now (x, y, z)."""
        with self.lock:
            return self.plant.tip()

    def marks(self, s_nominal):
        """Return the plant's points at nominal arc lengths (the paper's marks)."""
        with self.lock:
            return self.plant.marks(s_nominal)


class Tracker:
    """
    Samples a tip at a frame rate, with noise and latency.

    Parameters
    ----------
    measure : callable
        Returns the true tip (x, y, z) now.
    rate : float
        Frames per second (Polaris Spectra: 60).
    noise : float
        RMS of the 3-D error (m; 0.25 mm for a Polaris-class single marker).
    latency : float
        s from a frame's acquisition to its delivery.
    seed : int or None

    """

    def __init__(self, measure, rate=60.0, noise=0.00025, latency=0.02, seed=None):
        self.measure = measure
        self.period = 1.0 / rate
        self.sigma = noise / math.sqrt(3.0)
        self.latency = latency
        self.rng = np.random.default_rng(seed)
        self._pending = deque()

    def acquire(self, stamp):
        """Take a frame now, stamped ``stamp`` (the clock the consumer reads)."""
        tip = np.asarray(self.measure(), dtype=float)
        self._pending.append((stamp, tip + self.rng.normal(0.0, self.sigma, 3)))

    def probe(self, points):
        """Return points digitised with the tracker's noise (the paper's marks, by a probe)."""
        points = np.asarray(points, dtype=float)
        return points + self.rng.normal(0.0, self.sigma, points.shape)

    def due(self, stamp):
        """Return the frames [(acquired at, (x, y, z))] whose latency has passed at ``stamp``."""
        out = []
        while self._pending and self._pending[0][0] + self.latency <= stamp + 1e-9:
            out.append(self._pending.popleft())
        return out
