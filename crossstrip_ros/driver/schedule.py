"""A fixed-rate loop for the driver's own threads (the control cycle, our heartbeat and SYNC)."""

import time


def run_on_schedule(stop, period, action, clock=time.monotonic):
    """
    Call ``action()`` every ``period()`` seconds until the event ``stop`` is set.

    The schedule is kept from one deadline to the next, so the rate holds however long each
    call takes; a call that comes late shifts the schedule instead of catching up in a burst
    (a stalled thread must not send a volley of heartbeats or steps). ``period`` is asked
    each time: it may change while the loop runs.
    """
    deadline = clock()
    while not stop.wait(max(0.0, deadline - clock())):
        action()
        deadline += period()
        now = clock()
        if deadline < now:
            deadline = now + period()
