"""
Every stop brings the slides to standstill under control -- mid-motion, at cruise speed.

slide_sim with its motion dynamics (the slides brake on their ramps, coast when the power stage
is switched off under them, and every such cut is logged), the driver and the trajectory node
as separate processes on a loopback hub, and a user's client here. The driver runs on its
defaults: 10 mm/s, profile deceleration 0.1 m/s^2, quick stop deceleration 0.5 m/s^2, and the
shipped dictionary's quick stop option code is CiA 402's default 2 (the driver writes 6).

For every stop path: no power cut while a slide moves, the distance after the request within
the braking distance of its ramp plus 0.15 s at cruise speed (no run-on to the old target),
and the next command after it succeeds.
"""

import os
import signal
import time

from crossstrip_ros.resources import shared_file
from crossstrip_testing import values
from crossstrip_testing.isolation import claim_domain
from crossstrip_testing.processes import command, Hub
from crossstrip_testing.stop_lab import allowed, CRUISE, MODEL, PROFILE_DECELERATION, \
    QUICK_STOP_DECELERATION, StopLab
import pytest
from std_srvs.srv import SetBool, Trigger
import yaml

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)


@pytest.fixture(scope='module')
def lab(tmp_path_factory):
    with Hub() as hub:
        made = StopLab(hub, ros_home=tmp_path_factory.mktemp('ros_home'))
        try:                    # a lab that never got ready leaves no process behind
            yield made.ready()
        finally:
            made.close()


@pytest.fixture
def ready_lab(lab):
    """Yield the shared lab, ready for motion with no cut so far; none after the test."""
    if lab.state() != 'ready':
        lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
    lab.ready()
    lab.at_rest()
    assert lab.power_cuts() == []
    yield lab
    assert lab.power_cuts() == [], 'the power stage was cut under a moving slide'


def test_cancel_of_a_tip_goal_brakes_to_a_hold_and_ends_at_rest(ready_lab):
    lab = ready_lab
    target, goal = lab.cruise_q2(goal=True)
    before = lab.joints()[0]
    answer = lab.call(Trigger, 'crossstrip_trajectory/cancel', Trigger.Request())
    assert answer.success, answer.message
    assert lab.until(lambda: lab.client.terminal(goal) is not None, 5.0)
    end = lab.client.terminal(goal)
    assert end.message == 'canceled'
    assert values(end)['reason'].startswith('canceled by request; stopped at q1 ')
    after = lab.check_stop(before, target, PROFILE_DECELERATION)
    # The terminal state came at standstill: where it says the slides were is where they rest.
    assert float(values(end)['q2']) == pytest.approx(after[1], abs=5e-5)
    assert lab.state() == 'ready'
    follow = lab.client.send_goal(*MODEL.tip(0.001, 0.035))
    assert lab.until(lambda: lab.client.terminal(follow) is not None, 30.0)
    assert lab.client.terminal(follow).message == 'succeeded'


def test_a_cancel_through_the_move_tip_action_brakes_as_the_cancel_service_does(ready_lab):
    from crossstrip_interfaces.action import MoveTip
    from rclpy.action import ActionClient

    lab = ready_lab
    action = ActionClient(lab.client.node, MoveTip, 'move_tip')
    try:
        assert lab.until(action.server_is_ready, 20.0)
        q = lab.at_rest()
        if abs(q[0]) < 0.001:
            lab.client.send_joints(['q1'], [0.002])
            assert lab.until(lambda: abs(lab.joints()[0][0] - 0.002) < 1e-6, 10.0)
            q = lab.at_rest()
        target = 0.020 if q[1] > 0.035 else 0.050
        goal = MoveTip.Goal()
        goal.target.header.frame_id = 'crossstrip_base'
        goal.target.point.x, goal.target.point.z = MODEL.tip(q[0], target)
        lab.mark_cruise(steady=False)
        sent = action.send_goal_async(goal)
        assert lab.until(sent.done, 10.0) and sent.result().accepted
        assert lab.until(lambda: abs(lab.joints()[1][1]) >= 0.95 * CRUISE, 10.0)
        before = lab.joints()[0]
        canceled = sent.result().cancel_goal_async()
        assert lab.until(canceled.done, 5.0) and len(canceled.result().goals_canceling) == 1
        lab.check_stop(before, target, PROFILE_DECELERATION)
        result = sent.result().get_result_async()
        assert lab.until(result.done, 5.0) and result.result().result.state == 'canceled'
    finally:
        action.destroy()
    assert lab.state() == 'ready'


def test_sigterm_and_sigint_to_the_trajectory_node_mid_goal_brake_the_slides(ready_lab):
    lab = ready_lab
    for signum in (signal.SIGTERM, signal.SIGINT):
        target, goal = lab.cruise_q2(goal=True)
        before = lab.joints()[0]
        lab.trajectory.send_signal(signum)
        assert lab.trajectory.wait(20.0) == 0
        lab.check_stop(before, target, PROFILE_DECELERATION)
        assert lab.until(lambda: lab.client.terminal(goal) is not None, 5.0)
        assert values(lab.client.terminal(goal))['reason'] == 'the trajectory node stopped'
        lab.start_trajectory()
    assert lab.state() == 'ready'


def test_an_empty_joint_trajectory_brakes_a_joint_command_to_a_hold(ready_lab):
    from trajectory_msgs.msg import JointTrajectory

    lab = ready_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    lab.client.joint_trajectory.publish(JointTrajectory(joint_names=['q1', 'q2']))
    lab.check_stop(before, target, PROFILE_DECELERATION)
    assert lab.state() == 'ready'
    lab.next_move_succeeds()


def test_enable_false_quick_stops_and_disables_at_standstill(ready_lab):
    lab = ready_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    answer = lab.call(SetBool, 'crossstrip_driver/enable', SetBool.Request(data=False))
    assert answer.success and 'both drives switch on disabled' in answer.message, answer.message
    lab.check_stop(before, target, QUICK_STOP_DECELERATION)
    answer = lab.call(SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True))
    assert answer.success, answer.message
    lab.ready()
    # The interrupted move's set-point is forgotten: no "no progress" trip on the next one.
    lab.next_move_succeeds()
    assert lab.state() == 'ready'


def test_halt_holds_although_the_dictionary_default_is_code_2(ready_lab):
    lab = ready_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    answer = lab.call(Trigger, 'crossstrip_driver/halt', Trigger.Request(), timeout=2.0)
    assert answer.success and answer.message == 'halt: both drives quick stop active'
    held = lab.check_stop(before, target, QUICK_STOP_DECELERATION)
    # Still in quick stop active, holding (the driver wrote 0x605A = 6 over the default 2).
    assert lab.until(lambda: all(s.get('cia402_state') == 'quick stop active'
                                 for s in lab.axis_states().values()), 5.0), lab.axis_states()
    lab.until(lambda: False, 0.5)               # window: it holds there
    assert lab.joints()[0] == pytest.approx(held, abs=2e-6)
    answer = lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
    assert answer.success, answer.message
    lab.next_move_succeeds()


def test_lifecycle_deactivate_stops_under_control(ready_lab):
    lab = ready_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    answer = lab.transition('TRANSITION_DEACTIVATE')
    assert answer.success
    lab.check_stop(before, target, QUICK_STOP_DECELERATION)
    assert lab.until(lambda: all(s.get('cia402_state') == 'switch on disabled'
                                 for s in lab.axis_states().values()), 5.0)
    answer = lab.transition('TRANSITION_ACTIVATE')
    assert answer.success
    lab.ready()
    lab.next_move_succeeds()


def test_a_fault_on_one_axis_brakes_the_other_on_its_quick_stop_ramp(ready_lab):
    lab = ready_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    command(lab.sim, 'fault 1 0x2310')
    assert lab.until(lambda: lab.state() == 'fault', 5.0)
    lab.check_stop(before, target, QUICK_STOP_DECELERATION)
    # halt with a drive in fault answers at once: that drive is stopped.
    answer = lab.call(Trigger, 'crossstrip_driver/halt', Trigger.Request(), timeout=2.0)
    assert answer.success, answer.message
    answer = lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
    assert answer.success, answer.message
    lab.next_move_succeeds()


# -- a drive whose quick stop cannot hold, signals and lifecycle shutdown ------------------

@pytest.fixture
def fixed_code_2(tmp_path):
    """Return the shipped dictionary with 0x605A fixed (const) at CiA 402's default 2."""
    text = open(shared_file('config/slide_drive.eds')).read()
    entry = text.index('[605A]')
    end = text.index('\n\n', entry)
    fixed = text[entry:end].replace('AccessType=rw', 'AccessType=const')
    assert 'DefaultValue=2' in fixed
    path = tmp_path / 'fixed_quick_stop.eds'
    path.write_text(text[:entry] + fixed + text[end:])
    return str(path)


def other_domain():
    """Return a ROS domain apart from the shared lab's (whose processes still run)."""
    return claim_domain()


@pytest.fixture
def own_lab(hub):
    """Yield a lab of the test's own (its driver is stopped or replaced by the test)."""
    made = StopLab(hub, domain=other_domain())
    try:
        yield made.ready()
    finally:
        made.close()


def test_halt_says_so_when_the_drives_cannot_hold(hub, fixed_code_2):
    lab = StopLab(hub, eds=fixed_code_2, domain=other_domain())
    try:
        lab.ready()
        assert lab.until(lambda: 'will not hold' in lab.axis_states().get('q1', {}).get(
            'warnings', ''), 5.0)
        assert 'is fixed (const) at 2' in lab.axis_states()['q1']['warnings']
        target, _ = lab.cruise_q2()
        before = lab.joints()[0]
        answer = lab.call(Trigger, 'crossstrip_driver/halt', Trigger.Request(), timeout=2.0)
        assert answer.success and 'will not hold its position' in answer.message
        lab.check_stop(before, target, QUICK_STOP_DECELERATION)
        # Code 2: switch on disabled once at standstill -- not a cut.
        assert lab.until(lambda: all(s.get('cia402_state') == 'switch on disabled'
                                     for s in lab.axis_states().values()), 5.0)
        assert lab.power_cuts() == []
        answer = lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
        assert answer.success, answer.message
        lab.next_move_succeeds()
    finally:
        lab.close()


def session_state():
    folder = os.path.join(os.environ['ROS_HOME'], 'crossstrip_ros')
    (name,) = [n for n in os.listdir(folder) if n.endswith('.session.yaml')]
    with open(os.path.join(folder, name)) as handle:
        return yaml.safe_load(handle)['state']


@pytest.mark.parametrize('signals', [[signal.SIGTERM], [signal.SIGINT, signal.SIGINT]])
def test_signals_stop_under_control_and_a_second_one_does_not_interrupt(own_lab, signals):
    lab = own_lab
    assert session_state() == 'running'
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    driver = lab.driver
    for signum in signals:
        driver.send_signal(signum)
        time.sleep(0.02)                      # duration: the second arrives during the stop
    assert driver.wait(20.0) == 0, lab.driver_log[-5:]
    assert lab.power_cuts() == []
    assert session_state() == 'stopped'       # written clean
    # Where the driver says the slides came to rest: within the quick stop's distance.
    assert lab.until(lambda: lab.stopped_at() is not None, 5.0), lab.driver_log[-5:]
    assert abs(lab.stopped_at()[1] - before[1]) <= allowed(QUICK_STOP_DECELERATION)
    if len(signals) == 2:
        assert any('SIGINT ignored: already stopping' in line for line in lab.driver_log)
    # A new driver starts the drives again (they are not faulted: nothing to recover).
    lab.start_driver()
    lab.client.driver_states.clear()
    lab.ready()
    lab.next_move_succeeds()


def test_lifecycle_shutdown_stops_under_control_and_ends_the_process(own_lab):
    lab = own_lab
    target, _ = lab.cruise_q2()
    before = lab.joints()[0]
    answer = lab.transition('TRANSITION_ACTIVE_SHUTDOWN')
    assert answer.success
    assert lab.driver.wait(10.0) == 0, lab.driver_log[-5:]     # the process ends by itself
    assert lab.power_cuts() == []
    assert session_state() == 'stopped'
    assert lab.until(lambda: lab.stopped_at() is not None, 5.0), lab.driver_log[-5:]
    assert abs(lab.stopped_at()[1] - before[1]) <= allowed(QUICK_STOP_DECELERATION)
