"""
The ``move_tip`` action from a client process.

slide_sim, the driver and the trajectory node run as separate processes on a loopback hub;
rclpy's ActionClient runs here.
"""

import math
import time

from action_msgs.msg import GoalStatus
from crossstrip_interfaces.action import MoveTip
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes import qos
from crossstrip_ros.trajectory.tip_path import deviation
from crossstrip_testing import call, FAST_MOTION, values
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.isolation import claim_domain
from crossstrip_testing.processes import driver_on_hub, Hub, ros_args, start_node, \
    start_slide_sim
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

MODEL = CrossStripModel()
HOME = (0.0, 0.035)                 # where homing leaves the slides (q1, q2)
# Slow enough slides that a move is still under way when a test cancels or preempts it.
SLOW = {'profile_velocity': [0.004, 0.004], 'profile_acceleration': [0.5, 0.5],
        'profile_deceleration': [0.5, 0.5]}


class ActionLab(ClientLab):
    """slide_sim, driver and trajectory processes on a hub, an action client here."""

    def __init__(self, hub, motion):
        from rclpy.action import ActionClient

        self.sim = start_slide_sim(hub.url, stderr=None)
        # A domain of its own: the module shares this lab, and its other labs must not see it.
        domain = claim_domain()
        env = {'ROS_DOMAIN_ID': str(domain)}
        super().__init__('move_tip_client', domain)
        self.env = env
        self.start_trajectory()
        # The driver's own supervision values: the action is judged with what a lab runs.
        self.driver = driver_on_hub(hub.url, *ros_args(motion), stderr=None, env=env)
        self.action = ActionClient(self.client.node, MoveTip, 'move_tip')
        self.feedback = []
        self.joints = []            # every joint state (marks into it stay valid)
        self.client.node.create_subscription(JointState, 'joint_states', self._on_joints,
                                             qos.JOINT_STATES)

    def _on_joints(self, msg):
        self.joints.append(msg)

    def start_trajectory(self):
        """Start the trajectory node (again, after a test ended it)."""
        self.trajectory = start_node('trajectory', *ros_args({'goal_timeout': 60.0}),
                                     stderr=None, env=self.env)

    def processes(self):
        return [self.sim, self.trajectory, self.driver]

    def reset(self, motion=FAST_MOTION):
        """
        Make the lab as a new one: the driver ready, the slides home, ``motion``'s profile.

        Between tests, instead of new processes: the profile is a run-time parameter of the
        driver, a halt or fault is recovered, and the slides go back where homing left them.
        """
        if self.driver_state()[0] != 'ready':
            assert call(self, Trigger, 'crossstrip_driver/recover', Trigger.Request(),
                        30.0).success
            self.wait_state('ready')
        self.set_parameters('crossstrip_driver', FAST_MOTION)
        self.client.send_joints(['q1', 'q2'], HOME)
        assert self.until(lambda: self.joints and max(
            abs(a - b) for a, b in zip(self.joints[-1].position, HOME)) <= 1e-6 and
            max(abs(v) for v in self.joints[-1].velocity) == 0.0, 20.0), 'not home'
        if motion != FAST_MOTION:
            self.set_parameters('crossstrip_driver', motion)
        return self.ready()

    def ready(self):
        self.wait_state('ready')
        assert self.until(lambda: self.action.server_is_ready(), 20.0)
        # The trajectory node hears the driver on its own: probe with an unreachable goal
        # until it is refused as unreachable, not for the driver.
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            before = len(self.rejections())
            handle = self.send(0.0, 0.2)
            if handle.accepted:
                # Before the node's first driver_state a goal waits for it (ready_wait): it
                # is accepted, and its result says whether it was taken.
                status, result = self.result(handle)
                assert status == GoalStatus.STATUS_ABORTED and result.state == 'rejected'
                reason = result.reason
            else:
                assert self.until(lambda: len(self.rejections()) > before, 5.0)
                reason = values(self.rejections()[before])['reason']
            if reason.startswith('unreachable'):
                return self
            self.until(lambda: False, 0.2)          # backoff: before the probe again
        raise AssertionError('the trajectory node never saw the driver ready')

    def send(self, x, z, y=0.0, frame='crossstrip_base'):
        """Send a goal; return its goal handle once the server answered."""
        goal = MoveTip.Goal()
        goal.target.header.frame_id = frame
        goal.target.point.x, goal.target.point.y, goal.target.point.z = x, y, z
        for _ in range(5):
            # As send_goal does: a server that has not discovered this client yet cannot
            # answer (it cancels what it accepted); ask again.
            future = self.action.send_goal_async(goal, feedback_callback=self.feedback.append)
            if self.until(future.done, 2.0):
                return future.result()
        raise AssertionError('no answer to five goals')

    def result(self, handle, timeout=60.0):
        """Return (status, result) of an accepted goal."""
        future = handle.get_result_async()
        assert self.until(future.done, timeout)
        return future.result().status, future.result().result

    def refused(self, x, z, **target):
        """Send a goal the server must reject; return the reason goal_status gives."""
        before = len(self.rejections())
        assert not self.send(x, z, **target).accepted
        # goal_status is a topic of its own: its message may come after the answer.
        assert self.until(lambda: len(self.rejections()) > before, 5.0)
        return values(self.rejections()[before])['reason']

    def rejections(self):
        return [s for s in self.client.statuses if s.message == 'rejected']

    def feedback_of(self, goal_id):
        return [f.feedback for f in self.feedback if f.feedback.goal_id == goal_id]


@pytest.fixture(scope='module')
def shared_lab():
    """One lab for the module's tests: started once, made as new by each test (reset)."""
    with Hub() as hub:
        lab = ActionLab(hub, FAST_MOTION)
        try:
            yield lab.ready()
        finally:
            lab.close()


@pytest.fixture
def action_lab(shared_lab):
    """Return a factory of the shared lab, reset: driver ready, slides home, the motion asked."""
    return shared_lab.reset


def test_a_goal_succeeds_with_feedback_and_its_result(action_lab):
    lab = action_lab()
    x, z = (float(v) for v in MODEL.tip(0.002, 0.030))
    handle = lab.send(x, z)
    assert handle.accepted
    status, result = lab.result(handle)
    assert status == GoalStatus.STATUS_SUCCEEDED
    assert result.state == 'succeeded' and result.reason == ''
    assert result.tip_error <= 1e-4
    assert result.q1 == pytest.approx(0.002, abs=1e-5)
    assert result.q2 == pytest.approx(0.030, abs=1e-5)
    assert math.isnan(result.measured_error) and result.corrections == 0   # no tracker here
    # The same goal on goal_status, by the id the result names.
    assert lab.until(lambda: lab.client.terminal(result.goal_id) is not None, 5.0)
    assert lab.client.terminal(result.goal_id).message == 'succeeded'
    feedback = lab.feedback_of(result.goal_id)
    phases = []
    for each in feedback:
        if (each.phase, each.dither_cycle) not in phases:
            phases.append((each.phase, each.dither_cycle))
    assert phases[:6] == [('approaching', 0)] + [('dithering', c) for c in range(1, 6)]
    # The distance is the model tip's, of the joints measured: it falls to the goal.
    approach = [f.distance for f in feedback if f.phase == 'approaching']
    assert approach[0] > 1e-3 and min(f.distance for f in feedback) <= 1e-4
    last = feedback[-1]
    assert math.hypot(last.tip.x - x, last.tip.z - z) == pytest.approx(last.distance)


def test_goals_go_along_the_straight_segment_by_default(action_lab):
    lab = action_lab()
    first = MODEL.tip(0.003, 0.040)
    status, result = lab.result(lab.send(*(float(v) for v in first)))
    assert status == GoalStatus.STATUS_SUCCEEDED
    mark = len(lab.joints)
    goal = MODEL.tip(0.001, 0.030)
    status, result = lab.result(lab.send(*(float(v) for v in goal)))
    assert status == GoalStatus.STATUS_SUCCEEDED
    assert lab.until(lambda: lab.client.terminal(result.goal_id) is not None, 5.0)
    assert values(lab.client.terminal(result.goal_id))['path'] == 'straight'
    # Measured by the driver's joint states from the processes: the model tip within 0.5 mm
    # of the segment from the first goal's tip to the second's, the dither aside.
    joints = np.array([s.position[:2] for s in lab.joints[mark:]])
    moving = joints[:np.flatnonzero(np.abs(joints - (0.001, 0.030)).max(axis=1) <= 2e-6)[0] + 1]
    assert len(moving) > 10
    assert deviation(MODEL, moving, first, goal) <= 0.5e-3


def test_cancel_mid_move_stops_the_slides_short_of_the_goal(action_lab):
    lab = action_lab(SLOW)
    x, z = (float(v) for v in MODEL.tip(-0.003, 0.045))     # far from the start (0, 0.02)
    handle = lab.send(x, z)
    assert handle.accepted
    assert lab.until(lambda: any(f.feedback.phase == 'approaching' for f in lab.feedback), 10.0)
    cruise = SLOW['profile_velocity'][1]
    # Under way at its cruise speed (the joint states' velocity), then canceled.
    assert lab.until(lambda: lab.joints and abs(lab.joints[-1].velocity[1]) >= 0.9 * cruise,
                     10.0)
    at_cancel = lab.joints[-1].position[1]
    cancel = handle.cancel_goal_async()
    assert lab.until(cancel.done, 10.0)
    assert len(cancel.result().goals_canceling) == 1
    status, result = lab.result(handle)
    assert status == GoalStatus.STATUS_CANCELED
    assert result.state == 'canceled' and result.reason.startswith('canceled by request; '
                                                                   'stopped at q1 ')
    # Braked from where it was on the profile deceleration (16 um at 4 mm/s on 0.5 m/s^2),
    # within 0.15 s of cruise between the request and the ramp (before: q2 < 40 mm, 18 mm of
    # run-on allowed).
    allowed = cruise ** 2 / (2.0 * SLOW['profile_deceleration'][1]) + 0.15 * cruise
    assert abs(result.q2 - at_cancel) <= allowed, (result.q2 - at_cancel, allowed)
    assert result.tip_error > 3e-3            # short of the goal: q2 alone had 25 mm to go
    # And it stands there: the driver's joint states no longer change.
    states = lab.client.joint_states
    assert lab.until(lambda: len(states) > 5, 5.0)
    assert abs(states[-1].position[1] - result.q2) <= 1e-5


def test_a_new_goal_preempts_the_running_one(action_lab):
    lab = action_lab(SLOW)
    first = lab.send(*(float(v) for v in MODEL.tip(-0.003, 0.045)))
    assert lab.until(lambda: any(f.feedback.phase == 'approaching' for f in lab.feedback), 10.0)
    x, z = (float(v) for v in MODEL.tip(0.001, 0.025))
    second = lab.send(x, z)
    assert first.accepted and second.accepted
    status, result = lab.result(first)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.state == 'preempted' and result.reason.startswith('preempted by goal ')
    # The preemption is judged: the second goal's rest (its dither) at the fast profile.
    lab.set_parameters('crossstrip_driver', FAST_MOTION)
    status, result = lab.result(second)
    assert status == GoalStatus.STATUS_SUCCEEDED and result.tip_error <= 1e-4


def test_goals_are_rejected_at_once_while_the_driver_is_halted(action_lab):
    lab = action_lab()
    assert call(lab, Trigger, 'crossstrip_driver/halt', Trigger.Request(), 30.0).success
    lab.wait_state('halted')
    x, z = (float(v) for v in MODEL.tip(0.001, 0.03))
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:      # until the trajectory node has heard it too
        before = len(lab.rejections())
        handle = lab.send(x, z)
        if not handle.accepted:
            break
        lab.result(handle)
    assert lab.until(lambda: len(lab.rejections()) > before, 5.0)
    assert values(lab.rejections()[before])['reason'] == \
        'driver not ready: halted; call enable or recover'


def test_an_unreachable_or_malformed_goal_is_rejected_with_its_reason(action_lab):
    lab = action_lab()
    assert lab.refused(0.2, 0.0).startswith('unreachable: goal (x=0.2, z=0) m is outside')
    assert lab.refused(0.0, 0.07, frame='world') == \
        "frame 'world' is not 'crossstrip_base' (or empty)"
    assert lab.refused(math.nan, 0.07) == 'goal (nan, 0.0, 0.07) is not finite'


class TrajectoryOnlyLab(ClientLab):
    """The trajectory node alone: no driver ever comes."""

    def __init__(self):
        from rclpy.action import ActionClient

        # A domain of its own: the module's shared lab has a driver on the suite's domain.
        domain = claim_domain()
        super().__init__('move_tip_client', domain)
        self.trajectory = start_node('trajectory', *ros_args({'ready_wait': 0.5}), stderr=None,
                                     env={'ROS_DOMAIN_ID': str(domain)})
        self.action = ActionClient(self.client.node, MoveTip, 'move_tip')

    def processes(self):
        return [self.trajectory]


def test_a_goal_that_waits_for_a_driver_that_never_comes_ends_rejected_in_its_result():
    lab = TrajectoryOnlyLab()
    try:
        assert lab.until(lambda: lab.action.server_is_ready(), 20.0)
        for _ in range(5):          # see ActionLab.send
            future = lab.action.send_goal_async(MoveTip.Goal())
            if lab.until(future.done, 2.0):
                break
        assert future.done() and future.result().accepted
        done = future.result().get_result_async()
        assert lab.until(done.done, 10.0)
        assert done.result().status == GoalStatus.STATUS_ABORTED
        result = done.result().result
        assert result.state == 'rejected'
        assert result.reason == ('driver not ready: no driver_state received yet (is the '
                                 'driver running?) (waited 0.5 s)')
    finally:
        lab.close()


def test_a_goal_moves_only_once_accepted_and_a_rejected_one_never(context):
    # rclpy.action's convention (and joint_trajectory_controller's): the goal callback judges,
    # the execution begins once the goal is accepted. Before, the goal callback started it.
    from crossstrip_ros.nodes.trajectory_node import TrajectoryNode
    from rclpy.action import GoalResponse

    node = TrajectoryNode(context=context)
    try:
        published = []
        for publisher in (node.joint_command, node.joint_trajectory):
            publisher.publish = published.append
        node.goals.on_driver_state(True, '', time.monotonic())
        node.goals.on_joint_state(0.0, 0.035, 0.0, 0.0, time.monotonic())
        goal = MoveTip.Goal()
        goal.target.header.frame_id = 'crossstrip_base'
        goal.target.point.x, goal.target.point.z = MODEL.tip(0.002, 0.030)
        assert node.move_tip._on_goal(goal) is GoalResponse.ACCEPT
        assert node.goals.active is None and published == []        # judged, not begun
        far = MoveTip.Goal()
        far.target.header.frame_id = 'crossstrip_base'
        far.target.point.x, far.target.point.z = 0.2, 0.0
        node.move_tip._taking = None
        assert node.move_tip._on_goal(far) is GoalResponse.REJECT
        assert node.goals.active is None and published == []
    finally:
        node.destroy_node()


def test_send_goal_ends_within_a_second_when_its_server_goes_away(action_lab):
    # Before, it waited out its --timeout (60 s) and Ctrl-C did not help.
    import subprocess
    import sys

    from crossstrip_testing.processes import environment, stop

    lab = action_lab(SLOW)
    x, z = (float(v) for v in MODEL.tip(-0.003, 0.045))
    run = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.clients.send_goal', str(x),
                            str(z), '--timeout', '60'], env=environment(**lab.env),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert lab.until(lambda: lab.joints and abs(lab.joints[-1].velocity[1]) > 0.0, 30.0)
        stop(lab.trajectory)             # SIGTERM: it stops the slides and leaves the graph
        gone = time.monotonic()
        assert lab.until(lambda: run.poll() is not None, 10.0)
        assert time.monotonic() - gone < 1.5
        out, err = run.communicate()
        assert run.returncode == 1, (out, err)
        assert err.strip().endswith('the move_tip server went away during goal '
                                    f"{out.split()[2].rstrip(':')}: is crossstrip_trajectory "
                                    'still running?'), (out, err)
    finally:
        if run.poll() is None:
            run.kill()
        lab.start_trajectory()           # the module's lab goes on with a trajectory node
