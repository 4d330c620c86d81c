"""
The stack beside busy processes (python3 -c 'while True: pass'), as on a lab PC or in CI.

For each load (0, 1, 2 and 4 busy processes by default):

- random reachable tip goals on the testbed (one process) and on the separate-process set-up
  (slide_sim, driver and trajectory processes on a loopback python-can-remote hub): false trips
  (driver faults with no fault injected; each is recovered and counted) and goals that did not
  succeed, the longest gap between two of our heartbeats on the bus, and the driver's longest
  control-cycle gap;
- the fault campaign on the testbed: every kind's detection time, from the fault's first sign
  on the bus (its last heartbeat, its last TPDO, its EMCY ...) to the driver's trip, against
  its supervision timeout + 50 ms.

Prints markdown tables with PASS/MISS against the targets (0 false trips with 2 busy processes;
detection within timeout + 50 ms).
Run: python bench/bench_load.py [--goals 50] [--loads 0 2] [--quick]
"""

import argparse
import os
import random
import signal
import subprocess
import sys
import time
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
import can  # noqa: E402
from crossstrip_ros.driver.state import DriverState  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_testing import call, campaign, Client, FAST_MOTION, Recorder, Rig, \
    spin_until, values, wait_terminal  # noqa: E402
from crossstrip_testing.processes import busy, driver_on_hub, Hub, ros_args, start_node, \
    start_slide_sim, stop  # noqa: E402
from crossstrip_testing.rig import TIGHT_SUPERVISION  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, detail, quiet_logs, Table,  # noqa: E402
                                         verdict)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

MODEL = CrossStripModel()


def random_goals(seed, count):
    rng = random.Random(seed)
    return [tuple(float(v) for v in MODEL.tip(rng.uniform(-0.004, 0.004),
                                              rng.uniform(0.02, 0.05))) for _ in range(count)]


def heartbeat_gap(stamps):
    return float(np.max(np.diff(stamps))) if len(stamps) > 1 else float('nan')


def testbed_goals(goals):
    """Run the goals on the testbed; return (false trips, failed goals, gaps)."""
    rig = Rig(f'load-{uuid.uuid4().hex[:8]}', 'system', parameters=FAST_MOTION,
              fast_supervision=False).ready(30.0)
    trips, failed = [], 0
    try:
        for x, z in goals:
            end = wait_terminal(rig, rig.client.send_goal(x, z), 60.0)
            failed += end.message != 'succeeded'
            if rig.master.state is DriverState.FAULT:
                trips.append(rig.master.fault)
                call(rig, Trigger, 'crossstrip_driver/recover', Trigger.Request())
                rig.ready(30.0)
        gap = heartbeat_gap([stamp for stamp, _ in rig.recorder.stamped(0x77F)])
        cycle = rig.master.awake.longest_gap
    finally:
        rig.close()
    return trips, failed, gap, cycle


def separate_goals(goals):
    """Run the goals with slide_sim, driver and trajectory as processes on a hub."""
    with Hub() as hub:
        sim = start_slide_sim(hub.url, stderr=subprocess.DEVNULL)
        trajectory = start_node('trajectory', stderr=subprocess.DEVNULL)
        driver = driver_on_hub(hub.url, *ros_args(FAST_MOTION), stderr=subprocess.DEVNULL)
        bus = can.Bus(interface='remote', channel=hub.url)
        recorder = Recorder()
        notifier = can.Notifier(bus, [recorder], timeout=0.05)
        context = rclpy.Context()
        rclpy.init(context=context)
        client = Client(context, 'load_client')
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(client.node)
        trips, failed, cycle = [], 0, float('nan')
        try:
            _ready(executor, client)
            for x, z in goals:
                goal = client.send_goal(x, z)
                if not spin_until(executor, lambda: client.terminal(goal) is not None, 60.0):
                    failed += 1
                    continue
                end = client.terminal(goal)
                failed += end.message != 'succeeded'
                if client.driver_states[-1].message == 'fault':
                    trips.append(values(client.driver_states[-1])['reason'])
                    recover = client.service(Trigger, 'crossstrip_driver/recover')
                    future = recover.call_async(Trigger.Request())
                    spin_until(executor, future.done, 60.0)
                    _ready(executor, client)
            bus_values = [values(s) for a in list(client.diagnostics)[-1:] for s in a.status
                          if s.name == 'crossstrip_driver: bus']
            cycle = float(bus_values[0]['longest_cycle_gap']) if bus_values else cycle
            gap = heartbeat_gap([stamp for stamp, _ in recorder.stamped(0x77F)])
        finally:
            executor.shutdown()
            client.node.destroy_node()
            rclpy.try_shutdown(context=context)
            notifier.stop()
            bus.shutdown()
            for process in (driver, trajectory, sim):
                stop(process, signal.SIGINT)
    return trips, failed, gap, cycle


def _ready(executor, client):
    """Wait until the driver says ready and the trajectory node agrees (a probe it rejects)."""
    spin_until(executor, lambda: client.driver_ready, 30.0)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        probe = client.send_goal(0.0, 0.07, y=0.01)
        spin_until(executor, lambda: client.terminal(probe) is not None, 10.0)
        end = client.terminal(probe)
        if end is not None and 'out of the bending plane' in values(end)['reason']:
            return


def campaign_rows(kinds):
    rows = []
    for kind in kinds:
        rig = Rig(f'load-faults-{uuid.uuid4().hex[:8]}', 'system',
                  parameters=TIGHT_SUPERVISION).ready(30.0)
        try:
            rows.append(campaign.run_row(rig, kind))
        finally:
            rig.close()
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=50, help='goals per set-up and load')
    parser.add_argument('--loads', type=int, nargs='+', default=[0, 1, 2, 4],
                        help='numbers of busy processes')
    add_quick_option(parser)
    args = parser.parse_args()
    kinds = list(campaign.KINDS)
    if args.quick:
        args.goals, args.loads, kinds = 2, [0], kinds[:2]
    quiet_logs()
    # A SIGTERM (a killed job) unwinds like Ctrl-C so that the busy processes are killed too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    goals = random_goals(2015, args.goals)
    trip_rows, fault_rows = [], {}
    for load in args.loads:
        hogs = busy(load)
        try:
            for name, run in (('testbed', testbed_goals), ('separate processes',
                                                           separate_goals)):
                trips, failed, gap, cycle = run(goals)
                trip_rows.append((name, load, len(goals), trips, failed, gap, cycle))
                detail(f'{name}, {load} busy: {len(trips)} false trips, {failed} failed goals '
                       f'of {len(goals)}; heartbeat gap {gap * 1e3:.0f} ms, cycle gap '
                       f'{cycle * 1e3:.0f} ms')
                for trip in trips:
                    detail(f'  trip: {trip}')
            fault_rows[load] = campaign_rows(kinds)
        finally:
            for hog in hogs:
                hog.kill()
                hog.wait()
    trips_table = Table('set-up', 'busy processes', 'goals', 'false trips per 100 goals',
                        'goals not succeeded', 'longest heartbeat gap', 'longest cycle gap',
                        'target')
    for name, load, count, trips, failed, gap, cycle in trip_rows:
        per_100 = 100.0 * len(trips) / count
        shown = verdict(not trips) if load <= 2 else '(no target)'
        trips_table.add(name, load, count, f'{per_100:.0f}', failed, f'{gap * 1e3:.0f} ms',
                        f'{cycle * 1e3:.0f} ms', f'0 with 2 busy: {shown}')
    print()
    trips_table.show()
    loads = list(fault_rows)
    faults_table = Table('fault (testbed, mid-goal)', 'timeout',
                         *(f'detected, {load} busy' for load in loads),
                         'target timeout + 50 ms')
    for index, kind in enumerate(kinds):
        rows = [fault_rows[load][index] for load in loads]
        timeout = rows[0].timeout
        shown = verdict(all(r.onset <= r.timeout + 0.05 for r in rows))
        faults_table.add(kind, f'{timeout * 1e3:.0f} ms',
                         *(f'{r.onset * 1e3:.0f} ms' for r in rows), shown)
    print()
    faults_table.show()


if __name__ == '__main__':
    main()
