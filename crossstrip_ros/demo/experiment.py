"""
The paper's experiment on the testbed: joint configurations in, the tracker's tip out.

:func:`run_experiment` starts the testbed in this process -- simulated drives, the physical
robot behind them, the simulated tracker, the driver, kinematics and trajectory nodes -- and a
client node that commands each configuration on ``joint_command`` as the paper did (the
configuration itself, not a tip goal that would pick the IK solution nearest the current
joints), reaches it with the hysteresis dither, averages ``tip_measured`` and digitises the
paper's marks along the sheath with the tracker's probe. The result is the measurement data
``model_report`` reads.
"""

from contextlib import contextmanager
from dataclasses import dataclass
import time

from crossstrip_ros.clients import JointClient, spinning
from crossstrip_ros.clients.goal_client import GoalClient, status_values
from crossstrip_ros.clients.grid import measure_poses
from crossstrip_ros.measured.synthetic import PAPER_MARKS
from crossstrip_ros.nodes.process import Spinner
import numpy as np
import rclpy
from rclpy.parameter import Parameter

# The demo's slides move faster than the driver's defaults, so 35 poses take about a minute.
DEMO_PARAMETERS = {'profile_velocity': [0.02, 0.02], 'profile_acceleration': [0.5, 0.5],
                   'profile_deceleration': [0.5, 0.5]}


@contextmanager
def testbed_client(parameters=None):
    """
    Start the testbed and a JointClient on a node of its own, all spinning in a thread.

    Yields (client, testbed) once the driver is ready; stops everything after. The node also
    carries a GoalClient (``client.goals``) for tip goals. ``parameters`` (name -> value)
    override the nodes' (DEMO_PARAMETERS are the default motion; e.g. ``{'plant':
    'ideal'}``, ``{'tracker_seed': 1}``, ``{'closed_loop': True}``).
    """
    from crossstrip_ros.demo.testbed import Testbed  # here: the model-only path needs no ROS

    context = rclpy.Context()
    rclpy.init(context=context)
    values = dict(DEMO_PARAMETERS, **(parameters or {}))
    testbed = node = spinner = None
    try:
        testbed = Testbed(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        node = rclpy.create_node('paper_experiment', context=context)
        client = JointClient(node)
        client.goals = GoalClient(node)
        spinner = Spinner(testbed.nodes + [node], context)
        with spinning(spinner):
            client.wait_ready(30.0)
            yield client, testbed
    finally:
        if testbed is not None:
            testbed.close()
        if spinner is not None:
            # Its executors and their threads end before the nodes go: an executor left to
            # the interpreter's exit (its C++ side still running) crashed it there.
            spinner.shutdown()
        for each in (testbed.nodes if testbed else []) + ([node] if node else []):
            each.destroy_node()
        rclpy.try_shutdown(context=context)


def run_experiment(poses, parameters=None, samples=30, dither=(0.001, 5), approach=None,
                   marks=PAPER_MARKS, on_pose=None):
    """
    Measure each (q1, q2) on the testbed: the tip by the tracker, the marks by its probe.

    Yields each Pose as it is measured (the testbed runs while the generator does).
    """
    with testbed_client(parameters) as (client, testbed):
        for pose in measure_poses(client, poses, samples, dither, approach):
            points = testbed.tracker.probe_marks(marks)
            pose.marks = np.array([(s, *point) for s, point in zip(marks, points)])
            yield pose


@dataclass
class GoalOutcome:
    """One tip goal on the testbed: its end, the tracked and the true errors (m), its time."""

    goal: tuple
    state: str
    reason: str
    measured_error: float
    true_error: float
    out_of_plane: float
    iterations: int
    seconds: float


def run_goals(client, testbed, goals, timeout=60.0):
    """
    Send each (x, z) as a tip goal and wait for its end; yield a GoalOutcome for each.

    The true error is the plant's: its tip (``testbed.tracker.link``) against the goal, in
    the bending plane, when the goal ended.
    """
    for x, z in goals:
        start = time.monotonic()
        end = client.goals.wait(client.goals.send(x, z), timeout)
        seconds = time.monotonic() - start
        tip = testbed.tracker.link.tip()
        found = status_values(end) if end is not None else {}
        yield GoalOutcome((x, z), end.message if end is not None else 'no answer',
                          found.get('reason', ''), float(found.get('measured_error', 'nan')),
                          float(np.hypot(tip[0] - x, tip[2] - z)), float(tip[1]),
                          int(found.get('iterations', 0)), seconds)


def format_goals(outcomes, title):
    """Return a table of goal outcomes (mm, s) and its summary line."""
    lines = [title, f'{"goal x":>8} {"goal z":>8} {"state":>9} {"measured":>9} {"true":>7} '
                    f'{"y":>6} {"iter":>4} {"time":>5}   [mm, s]']
    for o in outcomes:
        lines.append(f'{o.goal[0] * 1e3:8.3f} {o.goal[1] * 1e3:8.3f} {o.state:>9} '
                     f'{o.measured_error * 1e3:9.3f} {o.true_error * 1e3:7.3f} '
                     f'{o.out_of_plane * 1e3:6.2f} {o.iterations:4d} {o.seconds:5.2f}')
    lines.append(summarize_goals(outcomes))
    return '\n'.join(lines)


def summarize_goals(outcomes):
    """Return one line: succeeded, mean and worst true in-plane error, iterations, time."""
    true = np.array([o.true_error for o in outcomes])
    done = sum(o.state == 'succeeded' for o in outcomes)
    return (f'{done}/{len(outcomes)} succeeded; true in-plane tip error mean '
            f'{true.mean() * 1e3:.3f} mm, worst {true.max() * 1e3:.3f} mm; iterations mean '
            f'{np.mean([o.iterations for o in outcomes]):.1f}; goal time mean '
            f'{np.mean([o.seconds for o in outcomes]):.2f} s')
