"""
The paper's experiment through the whole stack: tip goals -> IK -> CAN -> drives -> kinematics.

:func:`run_experiment` starts the testbed (simulated drives and the three nodes) in this process
with a client node that sends each configuration's model tip as a goal on ``tip_goal`` and
collects goal_status and backbone, exactly as a user's stack would.
"""

from dataclasses import dataclass
import math
import time

from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.lifecycle import Spinner
from crossstrip_ros.trajectory.goals import GoalState, TERMINAL
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.parameter import Parameter

# The demo's slides move faster than the driver's defaults, so 35 goals take about a minute.
DEMO_PARAMETERS = {'profile_velocity': [0.02, 0.02], 'profile_acceleration': [0.5, 0.5],
                   'profile_deceleration': [0.5, 0.5]}


@dataclass
class GoalResult:
    """What one goal of the experiment did."""

    q1_paper: float
    q2_paper: float
    goal: tuple
    state: str
    reached: tuple
    tip_error: float
    q1: float
    q2: float
    dither_cycles: int
    seconds: float
    backbone: np.ndarray
    reason: str = ''


class _Client:
    def __init__(self, context):
        self.node = rclpy.create_node('paper_experiment', context=context)
        self.statuses, self.path = [], None
        self.node.create_subscription(DiagnosticStatus, 'goal_status', self.statuses.append,
                                      qos.GOAL_STATUS)
        self.node.create_subscription(Path, 'backbone', self._on_path, qos.LATCHED)
        self.goals = self.node.create_publisher(PointStamped, 'tip_goal', qos.COMMANDS)

    def _on_path(self, msg):
        self.path = msg


def _spin_until(executor, predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not predicate():
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def run_experiment(configurations, progress=print, goal_timeout=60.0, parameters=None):
    """Run the (q1, q2) configurations as tip goals; return a list of GoalResult."""
    from crossstrip_ros.demo.testbed import Testbed  # here: the model-only path needs no ROS

    model = CrossStripModel()
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [Parameter(k, value=v) for k, v in (parameters or DEMO_PARAMETERS).items()]
    testbed = Testbed(context=context, parameter_overrides=overrides)
    client = _Client(context)
    executor = Spinner(testbed.nodes + [client.node], context)
    results = []
    try:
        if not _spin_until(executor, lambda: testbed.driver.master.state is DriverState.READY
                           and testbed.trajectory.goals.driver_ready, 10.0):
            raise RuntimeError(f'the testbed did not get ready: '
                               f'{testbed.driver.master.reason}')
        for number, (q1, q2) in enumerate(configurations, start=1):
            x, z = (float(v) for v in model.tip(q1, q2))
            goal = PointStamped()
            goal.header.stamp.sec, goal.header.frame_id = number, 'crossstrip_base'
            goal.point.x, goal.point.z = x, z
            goal_id = f'{number}.000000000'
            start = time.monotonic()
            client.goals.publish(goal)

            def mine():
                return [s for s in client.statuses if s.hardware_id == goal_id]

            _spin_until(executor, lambda: any(s.message in TERMINAL for s in mine()),
                        goal_timeout)
            seconds = time.monotonic() - start
            history = mine()
            end = next((s for s in history if s.message in TERMINAL), None)
            values = {kv.key: kv.value for kv in end.values} if end else {}
            if end is not None and end.message == GoalState.SUCCEEDED:
                # The backbone of the final joint state comes just after the success.
                final = model.tip(float(values['q1']), float(values['q2']))
                _spin_until(executor, lambda: client.path is not None and math.hypot(
                    client.path.poses[-1].pose.position.x - final[0],
                    client.path.poses[-1].pose.position.z - final[1]) < 1e-6, 1.0)
            cycles = [int(kv.value) for s in history if s.message == 'executing'
                      for kv in s.values if kv.key == 'dither_cycle']
            tip = client.path.poses[-1].pose.position if client.path else None
            backbone = np.array([(p.pose.position.x, p.pose.position.z)
                                 for p in client.path.poses]) if client.path else np.empty((0, 2))
            result = GoalResult(
                q1, q2, (x, z), end.message if end else 'no answer',
                (tip.x, tip.z) if tip else (math.nan, math.nan),
                float(values.get('tip_error', 'nan')), float(values.get('q1', 'nan')),
                float(values.get('q2', 'nan')), max(cycles, default=0), seconds, backbone,
                values.get('reason', ''))
            results.append(result)
            progress(f'[{number:2d}/{len(configurations)}] q2 = {q2 * 1e3:4.1f} mm, '
                     f'q1 = {q1 * 1e3:+4.1f} mm: {result.state} in {seconds:.2f} s, '
                     f'tip error {result.tip_error * 1e6:.2f} um')
    finally:
        testbed.close()
        executor.shutdown()
        for node in testbed.nodes + [client.node]:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return results


def format_results(results):
    """Return the experiment's table (mm, um, s)."""
    lines = [f'{"goal x [mm]":>11} {"goal z [mm]":>11} {"reached x":>10} {"reached z":>10} '
             f'{"error [um]":>10} {"q1 [mm]":>8} {"q2 [mm]":>8} {"dither":>6} {"time [s]":>8}'
             f'  state']
    for r in results:
        lines.append(f'{r.goal[0] * 1e3:11.3f} {r.goal[1] * 1e3:11.3f} '
                     f'{r.reached[0] * 1e3:10.3f} {r.reached[1] * 1e3:10.3f} '
                     f'{r.tip_error * 1e6:10.3f} {r.q1 * 1e3:8.3f} {r.q2 * 1e3:8.3f} '
                     f'{r.dither_cycles:6d} {r.seconds:8.2f}  {r.state}')
    errors = [r.tip_error for r in results if r.state == GoalState.SUCCEEDED]
    if errors:
        lines.append(f'{len(errors)}/{len(results)} succeeded; '
                     f'tip error mean {np.mean(errors) * 1e6:.3f} um, worst '
                     f'{np.max(errors) * 1e6:.3f} um; total '
                     f'{sum(r.seconds for r in results):.1f} s')
    return '\n'.join(lines)


def plot_results(results, path):
    """Draw the backbone shapes per q2 in the manner of the paper's Fig. 7; return the path."""
    from crossstrip_ros.measured.figures import finish_shapes, pyplot_module, shape_axes

    pyplot = pyplot_module()
    figure, panels = shape_axes(pyplot, sorted({r.q2_paper for r in results}))
    colours = {-0.004: 'tab:blue', -0.002: 'tab:cyan', 0.0: 'black', 0.002: 'tab:orange',
               0.004: 'tab:red'}
    for q2, axis in panels.items():
        for r in (r for r in results if r.q2_paper == q2 and len(r.backbone)):
            colour = colours.get(round(r.q1_paper, 6), 'tab:gray')
            axis.plot(r.backbone[:, 0] * 1e3, r.backbone[:, 1] * 1e3, color=colour,
                      label=f'q1 = {r.q1_paper * 1e3:g} mm')
            axis.plot(r.goal[0] * 1e3, r.goal[1] * 1e3, 'o', mfc='none', color=colour)
    finish_shapes(figure, panels,
                  'Backbones from the published backbone paths (circles: the tip goals)')
    figure.savefig(path, dpi=110)
    pyplot.close(figure)
    return path
