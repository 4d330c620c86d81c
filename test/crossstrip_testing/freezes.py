"""
Machine freezes: spans in which the hypervisor ran none of this machine's CPUs.

A virtual machine's CPUs are threads of its host: a busy host can hold them all at once, and
the time shows as steal in /proc/stat. Nothing runs then, not the driver's
control cycle nor the simulated drives, and supervision trips as it must when a computer stands
still for that long. :class:`FreezeProbe` runs a process of its own that sleeps 10 ms at a time
and writes down each wake-up that came late; a freeze is one at least ``FREEZE_S`` late whose
span was mostly steal, so a process of ours that stalls (a lock, the GIL held in a C call, the
scheduler's share beside busy processes) is never taken for one. Times are CLOCK_MONOTONIC, one
clock for every process of the machine.

``python freezes.py PATH`` is the probe (run as a file: the package imports rclpy): one line
per wake-up at least ``RECORDED_S`` late, ``<start> <seconds late> <steal share>``.
"""

from pathlib import Path
import subprocess
import sys
import time

RECORDED_S = 0.1      # late by this much: written down (the freezes and what came near)
FREEZE_S = 0.2        # late by this much: longer than the tests' shortest supervision bound
STEAL_SHARE = 0.75    # of the span's CPU time taken by the host: both CPUs, not one


def _ticks():
    """Return (steal, all) CPU ticks since boot, over every CPU."""
    with open('/proc/stat') as stat:
        fields = [int(value) for value in stat.readline().split()[1:]]
    return fields[7], sum(fields)


def is_freeze(seconds_late, steal_share):
    """Return whether a late wake-up was a freeze of the machine."""
    return seconds_late >= FREEZE_S and steal_share >= STEAL_SHARE


def probe(path):
    """Record the machine's freezes in ``path`` until killed."""
    with open(path, 'a', buffering=1) as out:
        before, (steal, total) = time.monotonic(), _ticks()
        while True:
            time.sleep(0.01)                    # pace: the probe's, what it measures
            now, (steal_now, total_now) = time.monotonic(), _ticks()
            late = now - before - 0.01
            share = (steal_now - steal) / max(1, total_now - total)
            if late >= RECORDED_S:
                out.write(f'{before:.3f} {late:.3f} {share:.2f}\n')
            before, steal, total = now, steal_now, total_now


class FreezeProbe:
    """The probe process, and the freezes it saw."""

    def __init__(self, path):
        self.path = Path(path)
        self.path.write_text('')
        self._process = subprocess.Popen([sys.executable, __file__, str(self.path)])

    def late_wake_ups(self):
        """Return every (start, seconds late, steal share) written down so far."""
        return [tuple(float(value) for value in line.split())
                for line in self.path.read_text().splitlines()]

    def during(self, start, end):
        """Return the (start, seconds, steal share) of the freezes that overlap [start, end]."""
        return [(begun, seconds, share) for begun, seconds, share in self.late_wake_ups()
                if is_freeze(seconds, share) and begun <= end and begun + seconds >= start]

    def summary(self):
        """Say in a line what the probe saw: late wake-ups, the longest, the freezes."""
        late = self.late_wake_ups()
        if not late:
            return f'machine freezes: none (no wake-up of the probe {RECORDED_S} s late)'
        _, seconds, share = max(late, key=lambda wake_up: wake_up[1])
        freezes = sum(is_freeze(late_by, steal) for _, late_by, steal in late)
        return (f'machine freezes: {freezes}; {len(late)} wake-ups of the probe at least '
                f'{RECORDED_S} s late, the longest {seconds:.2f} s ({share:.0%} steal)')

    def close(self):
        """Stop the probe."""
        self._process.kill()
        self._process.wait()


if __name__ == '__main__':
    probe(sys.argv[1])
