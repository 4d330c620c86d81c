"""
The interpreter settings every one of our processes runs with, nodes or not (no rclpy here).

``freeze_garbage()`` at the end of start-up: the ROS nodes (``nodes.process.run``), slide_sim
and the loopback hub, so that a thread of any of them waits as briefly for the interpreter.
"""

import sys


# The interpreter is handed on after this long when another thread asks for it (Python's
# default: 5 ms). Each hand-off along a chain of our threads (an executor's, a pool worker's,
# the control cycle's, canopen's receive thread, the simulated drives') waits up to this long
# for the thread that holds it, and a thread can lose several rounds in a row to those that
# take the interpreter back at once: measured in one process with client, driver and drives,
# joint_command to RPDO took p90 40 ms and p99 70-130 ms at 1 ms, with the control cycle late
# past its stall limit 4-13 times in 30 s; at 0.1 ms p90 4 ms, p99 9-10 ms, never late. The
# idle testbed costs the same (0.14 of a core at either).
SWITCH_INTERVAL = 0.0001        # s


def freeze_garbage():
    """
    Move everything built so far out of the garbage collector's reach (``gc.freeze``).

    Also shorten the interpreter's thread switch interval to ``SWITCH_INTERVAL`` (see there).

    A full collection walks every object the process holds -- rclpy's, canopen's, numpy's --
    and stops every thread while it does: measured in the testbed, 100-170 ms of nothing, our
    heartbeat thread included. What exists after start-up lives until the end anyway.
    """
    import gc

    gc.collect()
    gc.freeze()
    sys.setswitchinterval(SWITCH_INTERVAL)


# How much an observer (record, live_view) lowers its own CPU priority by default: not at all.
# Measured beside two busy processes on two cores (bench/bench_record.py, doc/recording.md):
# at 10 the driver's cycle was no better within the runs' spread (one run's longest gap was
# the worst of all, 220 ms), and it cost the observer (the recorder kept 99.5 % of the joint
# states in one run, the viewer got up to 10 % fewer messages). A recording's first duty is
# to be whole; --nice is there for a lab that wants otherwise.
OBSERVER_NICENESS = 0


def yield_to_the_robot(niceness=OBSERVER_NICENESS):
    """Lower this process's CPU priority by ``niceness`` (0 leaves it); return the new one."""
    import os

    return os.nice(niceness)
