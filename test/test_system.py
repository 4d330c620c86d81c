"""The whole system end to end: tip goals through IK, CAN, simulated drives and kinematics."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing import call, set_points, spin_until, values, wait_terminal
from crossstrip_testing.processes import start_node, stop
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

MODEL = CrossStripModel()


@pytest.fixture
def system(rig):
    def make(**parameters):
        return rig('system', parameters=parameters).ready()
    return make


def test_goal_succeeds_with_the_dither_on_the_bus(system):
    run = system(tip_path='joint')          # one set-point for the move: exact on the bus
    x, z = MODEL.tip(0.0025, 0.032)
    goal_id = run.client.send_goal(x, z)
    done = wait_terminal(run, goal_id)
    assert done.message == 'succeeded' and done.level == DiagnosticStatus.OK
    result = values(done)
    assert float(result['tip_error']) <= 1e-4
    assert float(result['goal_x']) == pytest.approx(x, abs=1e-7) and result['reason'] == ''
    states = run.client.states(goal_id)
    assert states[:2] == ['accepted', 'executing'] and states.count('succeeded') == 1
    phases = [(values(s)['phase'], values(s)['dither_cycle'])
              for s in run.client.history(goal_id) if s.message == 'executing']
    assert phases[:6] == [('approaching', '0')] + [('dithering', str(c)) for c in range(1, 6)]
    assert set(phases[6:]) <= {('measuring', '5')}        # with the tracker: measured after
    # q1's set-points on the bus: the move, five +/-1 mm cycles, the set point (counts = um).
    q1 = round(float(result['q1']) * 1e6)
    assert set_points(run.recorder, 1) == [q1] + [q1 + 1000, q1 - 1000] * 5 + [q1]
    # The backbone: backbone_points poses from the origin along +z to the tip pose. The
    # kinematics node may publish the final joint state's shape just after the success.

    paths, tips = run.client.paths, run.client.tips

    def at_goal():
        tip = paths[-1].poses[-1].pose.position
        return math.hypot(tip.x - x, tip.z - z) <= 1e-4

    assert run.until(at_goal, 1.0)
    path = paths[-1]
    assert len(path.poses) == 50 and path.header.frame_id == 'crossstrip_base'
    first, last = path.poses[0].pose, path.poses[-1].pose
    assert (first.position.x, first.position.y, first.position.z) == (0.0, 0.0, 0.0)
    assert (first.orientation.y, first.orientation.w) == (0.0, 1.0)
    # The tip pose published for the same joint state is the path's last pose.
    assert run.until(lambda: any(t.header.stamp == path.header.stamp for t in tips), 1.0)
    assert last == next(t for t in tips if t.header.stamp == path.header.stamp).pose
    assert math.hypot(last.position.x - x, last.position.z - z) <= 1e-4


def test_preemption_cancel_and_bad_goals(system):
    run = system()
    client = run.client
    first = client.send_goal(*MODEL.tip(0.003, 0.045))
    assert run.until(lambda: 'executing' in client.states(first))
    second = client.send_goal(*MODEL.tip(-0.002, 0.03))
    assert wait_terminal(run, first).message == 'preempted'
    assert values(client.terminal(first))['reason'] == f'preempted by goal {second}'
    assert run.until(lambda: 'executing' in client.states(second))
    assert call(run, Trigger, 'crossstrip_trajectory/cancel', Trigger.Request()).success
    canceled = wait_terminal(run, second)
    assert canceled.message == 'canceled' and canceled.level == DiagnosticStatus.WARN
    reasons = {}
    for goal, reason in (((0.03, 0.076), 'unreachable: goal (x=0.03, z=0.076) m is outside'),
                         ((math.nan, 0.07), 'goal (nan, 0.0, 0.07) is not finite'),
                         ((0.0, 0.07, 0.0, 'world'), "frame 'world' is not 'crossstrip_base'"),
                         ((0.0, 0.07, 0.002), 'goal is out of the bending plane: y = 0.002 m')):
        goal_id = client.send_goal(*goal)
        rejected = wait_terminal(run, goal_id)
        assert rejected.message == 'rejected' and rejected.level == DiagnosticStatus.ERROR
        reasons[reason] = values(rejected)['reason']
        assert reasons[reason].startswith(reason), reasons[reason]
    unreachable = next(r for k, r in reasons.items() if k.startswith('unreachable'))
    assert 'nearest reachable tip (x=' in unreachable and unreachable.endswith(' m away')


def test_drive_fault_mid_goal_aborts(system):
    run = system()
    goal_id = run.client.send_goal(*MODEL.tip(0.003, 0.045))
    assert run.until(lambda: 'executing' in run.client.states(goal_id))
    run.inject(1, lambda drive, now: drive.inject_fault(0x2310, now))
    aborted = wait_terminal(run, goal_id)
    assert aborted.message == 'aborted'
    assert values(aborted)['reason'].startswith(
        'driver not ready: fault: q2: drive reported EMCY 0x2310 continuous over-current')
    rejected = wait_terminal(run, run.client.send_goal(*MODEL.tip(0.001, 0.03)))
    assert rejected.message == 'rejected'
    assert values(rejected)['reason'].startswith('driver not ready: fault: q2: drive reported')


@pytest.mark.lab
def test_testbed_process_takes_goals_from_another_process():
    """`ros2 run crossstrip_ros testbed` in its own process; the goal comes from this one."""
    from crossstrip_testing import Client
    process = start_node('testbed', '-p', 'profile_velocity:=[0.02, 0.02]',
                         '-p', 'profile_acceleration:=[0.5, 0.5]',
                         '-p', 'profile_deceleration:=[0.5, 0.5]', stderr=None)
    context = rclpy.Context()
    rclpy.init(context=context)
    client = Client(context, 'other_process')
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client.node)

    try:
        # Ready: the driver says so on driver_state, and the trajectory node listens.
        assert spin_until(executor, lambda: client.driver_ready
                          and client.goals.get_subscription_count() > 0, 30.0)
        # The trajectory node hears the same driver_state on its own: a goal sent in the same
        # instant can still meet the state before, and is then rejected at once. Resend then.
        for stamp in (42, 43, 44):
            goal_id = client.send_goal(*MODEL.tip(-0.002, 0.03), stamp=stamp)
            assert spin_until(executor, lambda: client.terminal(goal_id) is not None, 30.0)
            end = client.terminal(goal_id)
            if not values(end)['reason'].startswith('driver not ready'):
                break
        assert end.message == 'succeeded', values(end)
    finally:
        status = stop(process)
        executor.shutdown()
        client.node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert status == 0


@pytest.mark.lab
def test_two_testbeds_in_two_namespaces_each_take_their_own_goal():
    """Two robots on one graph: namespaces and frame prefixes keep them apart."""
    from crossstrip_testing import Client
    from crossstrip_testing.diagnostic_config import matching
    robots = ('left', 'right')
    processes = [start_node('testbed', '-r', f'__ns:=/{robot}',
                            '-p', f'base_frame:={robot}/crossstrip_base',
                            '-p', 'profile_velocity:=[0.02, 0.02]',
                            '-p', 'profile_acceleration:=[0.5, 0.5]',
                            '-p', 'dither_enabled:=false', stderr=None)   # namespaces judged
                 for robot in robots]
    context = rclpy.Context()
    rclpy.init(context=context)
    clients = {robot: Client(context, 'user', namespace=robot) for robot in robots}
    executor = SingleThreadedExecutor(context=context)
    for client in clients.values():
        executor.add_node(client.node)
    try:
        for robot, client in clients.items():
            assert spin_until(executor, lambda: client.driver_ready
                              and client.goals.get_subscription_count() > 0, 60.0), robot
        # Each robot to its own target, at once, in its own frame.
        targets = {'left': (0.002, 0.03), 'right': (-0.002, 0.04)}
        goals = {robot: client.send_goal(*MODEL.tip(*targets[robot]), stamp=7,
                                         frame=f'{robot}/crossstrip_base')
                 for robot, client in clients.items()}
        for robot, client in clients.items():
            assert spin_until(executor, lambda: client.terminal(goals[robot]) is not None,
                              60.0), robot
            end = values(client.terminal(goals[robot]))
            assert client.terminal(goals[robot]).message == 'succeeded', (robot, end)
            assert float(end['q1']) == pytest.approx(targets[robot][0], abs=2e-6)
            # Each namespace saw one goal only: its own.
            assert {s.hardware_id for s in client.statuses} == {goals[robot]}
            # Its diagnostics name their robot, so one global aggregator keeps them apart,
            # and each falls to an analyzer of config/diagnostic_aggregator.yaml.
            names = {s.name for array in client.diagnostics for s in array.status}
            assert {f'{robot}/crossstrip_driver: q1', f'{robot}/crossstrip_driver: bus'} \
                <= names, names
            assert all(name.startswith(f'{robot}/crossstrip_') and matching(name)
                       for name in names), names
        # A goal in the other robot's frame is refused.
        wrong = clients['left'].send_goal(*MODEL.tip(0.0, 0.03), stamp=8,
                                          frame='right/crossstrip_base')
        assert spin_until(executor, lambda: clients['left'].terminal(wrong) is not None, 30.0)
        assert values(clients['left'].terminal(wrong))['reason'] == (
            "frame 'right/crossstrip_base' is not 'left/crossstrip_base' (or empty)")
    finally:
        statuses = [stop(process) for process in processes]
        executor.shutdown()
        for client in clients.values():
            client.node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert statuses == [0, 0]
