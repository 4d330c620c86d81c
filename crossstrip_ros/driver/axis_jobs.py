"""
One axis's SDO work on a worker thread of its own: boot, mode switches, profile writes, reads.

canopen's SDO client is not thread-safe, and an SDO transfer waits for the drive (up to its
timeout): the work runs on one worker thread per axis, so neither the control cycle nor the
receive thread ever waits for a drive to answer. The worker never touches the axis's state:
the control cycle collects each job's outcome and applies it -- the boot's and the mode
switch's through :meth:`SdoJobs.result`, a profile write's through its :class:`ProfileWrite`.

A stop comes before SDO work: :meth:`SdoJobs.cancel_queued` drops the profile writes (and
reads) still waiting for the worker; the one it is running cannot be interrupted, and it
needs no bus time a stop needs (a stop goes out by PDO from the cycle).
"""

from concurrent.futures import CancelledError, Future, ThreadPoolExecutor
import threading


class ProfileWrite:
    """
    A new motion profile on its way to a drive.

    ``job`` is the worker's write; ``done`` is completed by the control cycle once the axis
    moves by the new profile (its result the AxisConfig), or failed with the reason.
    ``abandoned`` is set by whoever waited for it and gave up: if the write still lands, the
    cycle writes the old profile back (``undo``), so that the drive, the axis and the
    parameters never disagree for long.
    """

    def __init__(self, config, old, job, undo=False):
        self.config = config
        self.old = old
        self.job = job
        self.undo = undo
        self.done = Future()
        self.abandoned = False

    def abandon(self):
        """Its caller gave up waiting (the control cycle's): it must not land unnoticed."""
        self.abandoned = True
        self.job.cancel()           # not yet begun: it never lands


class SdoJobs:
    """The SDO worker of one axis, and the jobs the control cycle waits for."""

    def __init__(self, joint):
        self._worker = ThreadPoolExecutor(1, thread_name_prefix=f'sdo-{joint}')
        self._job = None               # the boot's or a mode switch's Future
        self._name = ''
        self._queued = []              # other work that a stop may drop while it waits
        self._lock = threading.Lock()
        self.closing = threading.Event()     # close(): a boot waiting for its drive gives up

    def submit(self, name, function):
        """Run ``function`` as the job the axis waits for (a boot, a mode switch)."""
        self._name = name
        self._job = self._worker.submit(function)

    def result(self):
        """Return None while the job runs (or none ran), else (name, its exception or None)."""
        if self._job is None or not self._job.done():
            return None
        job, self._job = self._job, None
        return self._name, job.exception()

    @property
    def busy(self):
        """Return True while the job the axis waits for runs."""
        return self._job is not None

    @property
    def waiting(self):
        """Return how many jobs of :meth:`run` wait for the worker (not yet started)."""
        with self._lock:
            return sum(1 for future in self._queued if not future.running() and not future.done())

    def run(self, function, *args):
        """Run other work (a profile write, a read); return its Future (a stop may cancel it)."""
        future = self._worker.submit(function, *args)
        with self._lock:
            self._queued = [f for f in self._queued if not f.done()] + [future]
        return future

    def cancel_queued(self):
        """Drop the work that waits for the worker (a stop came); return how many were."""
        with self._lock:
            queued, self._queued = self._queued, []
        return sum(1 for future in queued if future.cancel())

    def close(self):
        """End the worker: what waits is dropped, a boot under way gives up, the rest ends."""
        self.closing.set()
        self._worker.shutdown(wait=True, cancel_futures=True)


def outcome(future):
    """Return a done Future's exception, CancelledError included (None when it succeeded)."""
    try:
        return future.exception(timeout=0)
    except CancelledError as cancelled:
        return cancelled
