"""
The busy lab PC (issue 36's targets): our testbed beside a second testbed and a busy process.

As a user runs it (README): the testbed process with config/crossstrip.yaml, ``calibrate``
against it (the paper's grid as goals, the CLI in a process of its own) three times, then the
testbed again with a calibration's YAML and ``closed_loop:=true``, and random reachable tip
goals of the physical robot. All the while a second testbed (in a domain of its own) and one
CPU-bound process (``python3 -c 'while True: pass'``) run beside it.

Printed: the calibrations completed (each with its YAML) and their poses; the goals that
succeeded; and from every goal's terminal ``goal_status``, ``joint_states_gap`` -- the longest
the trajectory node waited for a joint state while the goal ran. Targets: 3 of 3 calibrations,
30 of 30 goals, and no goal's longest gap at 250 ms or more (stricter than the issue's
99.9th percentile of the gaps: this is every goal's worst).
Run: python bench/bench_busy_lab.py [--goals 30] [--calibrations 3] [--quick]
"""

import argparse
from contextlib import ExitStack
import os
import subprocess
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.interpreter import SWITCH_INTERVAL  # noqa: E402
from crossstrip_testing import values  # noqa: E402
from crossstrip_testing.isolation import claim_domain  # noqa: E402
from crossstrip_testing.plant_loop import reachable_goals  # noqa: E402
from crossstrip_testing.processes import busy, environment, SOURCE_ROOT, start_node, \
    stop, testbed_process_client  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, quiet_logs, report  # noqa: E402

GAP_TARGET = 0.25                       # s: the longest wait for a joint state, any goal
PARAMS = os.path.join(SOURCE_ROOT, 'config', 'crossstrip.yaml')


def load():
    """Start the load: a second testbed in a domain of its own and one busy process."""
    return [start_node('testbed', '--params-file', PARAMS, stderr=subprocess.DEVNULL,
                       env={'ROS_DOMAIN_ID': str(claim_domain())}),
            *busy(1)]


class Lab:
    """Our testbed process and a client node here, in this process's domain."""

    def __init__(self, stack, *ros_args):
        self.client = testbed_process_client(stack, 'busy_lab_client', '--params-file', PARAMS,
                                             *ros_args)

    def gaps(self, since=0):
        """Return the joint_states_gap (s) of every terminal goal_status since index ``since``."""
        return [float(values(s)['joint_states_gap']) for s in self.client.statuses[since:]
                if s.message in ('succeeded', 'rejected', 'aborted', 'preempted', 'canceled')
                and 'joint_states_gap' in values(s)]


def calibrations(count, grid, folder):
    """Run calibrate ``count`` times on the open-loop testbed; return (runs, gaps, a YAML)."""
    runs, gaps, yaml = [], [], None
    with ExitStack() as stack:
        lab = Lab(stack)
        for run in range(count):
            since = len(lab.client.statuses)
            out = os.path.join(folder, f'calibration_{run}.csv')
            started = time.monotonic()
            done = subprocess.run(
                [sys.executable, '-m', 'crossstrip_ros.clients.calibrate', '--grid', grid,
                 '--out', out], env=environment(), stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, text=True)
            written = out[:-len('.csv')] + '.yaml'
            complete = done.returncode == 0 and os.path.isfile(written)
            poses = done.stdout.count('] q1 =')
            again = done.stdout.count('again')
            runs.append((complete, poses, again, time.monotonic() - started,
                         done.stdout.strip().splitlines()[-1:] if not complete else []))
            gaps += lab.gaps(since)
            if complete:
                yaml = written
    return runs, gaps, yaml


def calibrated_model(yaml_path):
    """Return the model a calibration's YAML describes (the nominal one without a YAML)."""
    import yaml

    from crossstrip_ros.nodes.parameters import model_from
    values = {'length': 0.078, 'sheath_inner_diameter': 0.004, 'length_change': 0.0,
              'q1_offset': 0.0, 'q2_offset': 0.0, 'base_rotation': 0.0, 'friction_bias': 0.0,
              'contact_loss': 0.0, 'contact_length': 0.004}
    if yaml_path:
        with open(yaml_path) as text:
            values.update(yaml.safe_load(text)['/**']['ros__parameters'])
    return model_from(values)


def closed_loop_goals(count, yaml):
    """Run ``count`` closed-loop goals on the calibrated testbed; return (outcomes, gaps)."""
    extra = ['--params-file', yaml] if yaml else []
    outcomes = []
    # Goals the robot reaches and the node's (calibrated) model does too: a goal its IK
    # rejects as out of the workspace says nothing about the load.
    goals = reachable_goals(count, seed=36, models=(calibrated_model(yaml),))
    with ExitStack() as stack:
        lab = Lab(stack, *extra, '-p', 'closed_loop:=true')
        for x, z in goals:
            goal = lab.client.send_goal(x, z)
            deadline = time.monotonic() + 90.0
            while lab.client.terminal(goal) is None and time.monotonic() < deadline:
                time.sleep(0.01)            # pace: of the probe
            terminal = lab.client.terminal(goal)
            outcomes.append(terminal.message if terminal is not None else 'no outcome')
            if terminal is not None and terminal.message != 'succeeded':
                outcomes[-1] += f": {values(terminal).get('reason', '')}"
        return outcomes, lab.gaps()


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=30, help='closed-loop goals (default 30)')
    parser.add_argument('--calibrations', type=int, default=3, help='calibrate runs (default 3)')
    add_quick_option(parser)
    arguments = parser.parse_args()
    quiet_logs()
    sys.setswitchinterval(SWITCH_INTERVAL)      # this client receives as our nodes do
    goals, count, grid = (3, 1, '2x3') if arguments.quick else \
        (arguments.goals, arguments.calibrations, 'paper')
    import tempfile
    with tempfile.TemporaryDirectory() as folder, ExitStack() as stack:
        beside = load()
        stack.callback(lambda: [stop(process) for process in beside])
        time.sleep(5.0)                     # window: the load's own start-up is not measured
        runs, gaps, yaml = calibrations(count, grid, folder)
        outcomes, goal_gaps = closed_loop_goals(goals, yaml)
    completed = sum(1 for run in runs if run[0])
    report(f'calibrate beside a second testbed and a busy process: {completed} of {len(runs)} '
           f'runs completed', f'{len(runs)} of {len(runs)}', completed == len(runs))
    for number, (complete, poses, again, seconds, said) in enumerate(runs, start=1):
        print(f'  run {number}: {"complete" if complete else "stopped"}, {poses} poses, '
              f'{again} tried again, {seconds:.0f} s {" ".join(said)}')
    succeeded = outcomes.count('succeeded')
    report(f'closed-loop goals (calibrated testbed) beside the same load: {succeeded} of '
           f'{len(outcomes)} succeeded', f'{len(outcomes)} of {len(outcomes)}',
           succeeded == len(outcomes))
    for outcome in sorted(set(outcomes) - {'succeeded'}):
        print(f'  {outcomes.count(outcome)} x {outcome}')
    every = gaps + goal_gaps
    worst = max(every, default=float('nan'))
    over = sum(1 for gap in every if gap >= GAP_TARGET)
    report(f"joint_states gap at the trajectory node, every goal's longest ({len(every)} goals):"
           f' worst {worst * 1e3:.0f} ms, {over} at {GAP_TARGET * 1e3:.0f} ms or more',
           f'none >= {GAP_TARGET * 1e3:.0f} ms', bool(every) and over == 0)


if __name__ == '__main__':
    main()
