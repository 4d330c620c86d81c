"""
Telling a silent drive from a late master (pure logic; no bus, no threads).

A drive is judged by the bus, not by the master's wall clock. Every frame carries the receive
timestamp its interface gave it (the kernel's for SocketCAN, the hub's for python-can-remote,
the sender's for the virtual bus), and the frames of one interface share one clock. So the
silence of drive *i* is the newest timestamp of any frame from any drive minus the timestamp of
*i*'s last heartbeat (or TPDO): frames queue while the master is paused and arrive in order,
so a master that was not scheduled for 0.3 s finds, once it runs, that nobody was silent.

A bus time that jumps, though, is not a drive falling silent. When the frames of all drives
stop at once and then come again -- the simulated drives' host or the python-can-remote hub
was not scheduled (it stamps frames as it forwards them), a USB adapter delivered a burst --
the first frame after the gap comes from one drive, and at that instant every other drive
looks silent for the whole gap. So silence is counted on :class:`BusClock`, the bus time with
every gap between consecutive frames (of any drive) cut to at most ``late``: a drive is
silent for as long as the others were heard on schedule without it.

A silence of the whole bus is judged apart. When no frame arrives from any drive at all (both
silent, a cable cut), the master counts how long it has itself been running on schedule since
the last frame (:class:`AwakeClock`): a step that comes more than ``late`` after the previous
one adds only ``late``, because a master that was not running has seen nothing.

With TPDOs on SYNC, a drive's feedback is stale when it answered none of the last SYNCs the
master sent; a master that sends no SYNC (because it was paused) expects no TPDO.
"""

import threading
from typing import NamedTuple, Optional


class AwakeClock:
    """Seconds the master ran on schedule: gaps between steps count up to ``late`` each."""

    def __init__(self, late=0.05):
        self.late = late
        self.awake = 0.0
        self.longest_gap = 0.0
        self._last = None

    def tick(self, now):
        """Count the time since the previous tick; return it (the step's gap)."""
        gap = 0.0 if self._last is None else max(0.0, now - self._last)
        self._last = now
        self.awake += min(gap, self.late)
        self.longest_gap = max(self.longest_gap, gap)
        return gap


def frame_time(timestamp, arrival):
    """Return the bus time of a frame: its interface timestamp, or its arrival without one."""
    return timestamp if timestamp else arrival


def bus_clock_late(feedback_period):
    """
    Return the longest gap (s) between frames of a bus whose drives talk: four TPDO periods.

    With every drive sending a TPDO each ``feedback_period``, a longer gap means nobody spoke.
    """
    return max(4.0 * feedback_period, 0.01)


class BusClock:
    """
    Bus time with the silences of the whole bus cut short: the clock drive silence is judged by.

    Fed the bus time of every frame from any drive of one bus, in the order they are received
    (from the receive thread); each gap between consecutive frames advances it by at most
    ``late``. Starts at the first frame's bus time.
    """

    def __init__(self, late):
        self.late = late
        self._bus = None             # bus time of the newest frame
        self._time = None            # the same instant on this clock
        self._lock = threading.Lock()

    def at(self, bus_time):
        """Return this clock's time of a frame at ``bus_time``, advancing the clock."""
        with self._lock:
            if self._bus is None:
                self._bus = self._time = bus_time
            elif bus_time > self._bus:
                self._time += min(bus_time - self._bus, self.late)
                self._bus = bus_time
            else:                    # stamped before the newest one: that far back, cut too
                return self._time - min(self._bus - bus_time, self.late)
            return self._time


class LinkTimes(NamedTuple):
    """When a drive was last heard, on the bus's BusClock (None before any)."""

    heartbeat: Optional[float] = None
    feedback: Optional[float] = None
    latest: Optional[float] = None
    syncs_at_feedback: int = 0      # SYNCs the master had sent when the last TPDO came

    def heard(self, time, heartbeat=False, feedback=False, syncs=0):
        """Return these times with a frame heard at bus time ``time``."""
        latest = time if self.latest is None else max(self.latest, time)
        return LinkTimes(time if heartbeat else self.heartbeat,
                         time if feedback else self.feedback, latest,
                         syncs if feedback else self.syncs_at_feedback)


class LinkMonitor:
    """
    One drive's link as the master judges it: when it was heard (:class:`LinkTimes`), from when.

    The times are those of the bus's :class:`BusClock`. The receive side keeps the times
    (:class:`~crossstrip_ros.driver.axis_inbox.AxisInbox`); the control cycle takes them here
    (:meth:`take`) and judges silence and stale feedback from them.
    """

    def __init__(self):
        self.times = LinkTimes()
        self._watch_from = None      # silence before this bus time does not count
        self._syncs_from = 0         # SYNCs sent by then: none of them is owed an answer

    @property
    def heartbeat(self):
        """Return the bus time of the last heartbeat of the drive, or None before any."""
        return self.times.heartbeat

    @property
    def feedback(self):
        """Return the bus time of the last TPDO (None before any)."""
        return self.times.feedback

    @property
    def latest(self):
        """Return the bus time of the latest frame of any kind (None before any)."""
        return self.times.latest

    def take(self, times):
        """Take the drive's latest LinkTimes."""
        self.times = times

    def heard(self, time, heartbeat=False, feedback=False, syncs=0):
        """Note a frame from the drive at bus time ``time``."""
        self.times = self.times.heard(time, heartbeat, feedback, syncs)

    def restart(self, bus_now, syncs=0):
        """Start judging afresh from ``bus_now`` (after a boot or a recover)."""
        self._watch_from = bus_now
        self._syncs_from = syncs

    def silence(self, bus_now):
        """Return (heartbeat silence, feedback silence) in s at bus time ``bus_now``."""
        return self._since(self.heartbeat, bus_now), self._since(self.feedback, bus_now)

    def _since(self, heard, bus_now):
        if bus_now is None:
            return 0.0
        start = heard if self._watch_from is None else max(heard or self._watch_from,
                                                           self._watch_from)
        return 0.0 if start is None else max(0.0, bus_now - start)

    def unanswered_syncs(self, syncs):
        """Return how many SYNCs the master sent since the drive's last TPDO."""
        return syncs - max(self.times.syncs_at_feedback, self._syncs_from)


class ProgressWatch:
    """
    Whether a slide makes progress toward its set-point, by bus time (a jam trips no drive).

    Two rules, both from the motion profile (velocity v, acceleration a, deceleration d) and a
    step ``epsilon`` (m) that counts as motion:

    - a slide with a set-point farther than ``epsilon`` must move by ``epsilon`` within
      ``sqrt(2 epsilon / a) + slack`` (from rest it covers epsilon in sqrt(2 epsilon / a));
    - it must get ``epsilon`` closer to the same set-point within ``v / d`` more (a new
      set-point behind a moving slide first brakes it, for at most v / d).

    ``slack`` covers the feedback period and the drive's own settling. Fed one position (m) at
    a time with its bus time; :meth:`stalled` says why not, or ''.

    A new set-point is watched from the first feedback that shows the drive acknowledged it
    (statusword bit 12): frames stamped before the drive took it -- a drive whose frames come
    late, or a backlog at the master -- show the slide standing still for no fault of its own.
    """

    def __init__(self, velocity, acceleration, deceleration, epsilon, slack):
        self.epsilon = epsilon
        self.slack = slack
        self.set_profile(velocity, acceleration, deceleration)
        self.clear()

    def set_profile(self, velocity, acceleration, deceleration):
        """Take a new motion profile; the set-point watched so far stays."""
        self.move_within = (2.0 * self.epsilon / acceleration) ** 0.5 + self.slack
        self.approach_within = self.move_within + velocity / deceleration

    def clear(self):
        """No set-point to watch (reached, halted, homing)."""
        self.target = None
        self._moved = self._closer = None      # (position or distance, bus time)
        self._taken = False                    # the drive acknowledged the set-point

    def set_point(self, target):
        """Watch a new set-point (m), from the drive's acknowledgement of it on."""
        if target != self.target:
            self.target = target
            self._closer = None
            self._taken = False

    def update(self, position, time, acknowledged=True):
        """Take a position (m) at bus time ``time``; ``acknowledged``: statusword bit 12."""
        if self.target is None:
            return
        if not self._taken:
            if not acknowledged:
                return
            self._taken = True
            self._moved = None
        distance = abs(self.target - position)
        if distance <= self.epsilon:
            self.clear()                          # arrived
            return
        if self._moved is None or abs(position - self._moved[0]) > self.epsilon:
            self._moved = (position, time)
        if self._closer is None or distance < self._closer[0] - self.epsilon:
            self._closer = (distance, time)

    def stalled(self, time):
        """Return why the slide makes no progress at bus time ``time``, or ''."""
        if self.target is None or self._moved is None or not self._taken:
            return ''
        still = time - self._moved[1]
        if still > self.move_within:
            return (f'it has not moved for {still:.3f} s ({self.move_within:.3f} s allowed), '
                    f'{abs(self.target - self._moved[0]) * 1e3:.3f} mm from its set-point')
        away = 0.0 if self._closer is None else time - self._closer[1]
        if away > self.approach_within:
            return (f'it has come no closer to its set-point for {away:.3f} s '
                    f'({self.approach_within:.3f} s allowed), {self._closer[0] * 1e3:.3f} mm '
                    f'away')
        return ''
