"""
The driver as a managed (lifecycle) node, driven through the lifecycle_msgs services.

configure opens the bus and boots and configures the drives (left disabled), activate enables
and homes them, deactivate quick-stops and disables, cleanup leaves them pre-operational with
the bus closed; commands and services are refused, with the reason, unless active.
"""

import re
import time

from crossstrip_ros.cia402.statemachine import State
from crossstrip_testing import call, sdo_writes, set_points, values
from lifecycle_msgs.msg import State as LifecycleState, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from std_srvs.srv import Trigger

NMT_OPERATIONAL, NMT_PRE_OPERATIONAL = 0x05, 0x7F


@pytest.fixture
def managed(rig):
    """Return a driver started with autostart false, its drives simulated on the channel."""
    return rig('driver', parameters={'autostart': False})


def lifecycle_state(rig):
    return call(rig, GetState, '/crossstrip_driver/get_state', GetState.Request()).current_state


def transition(rig, transition_id, timeout=30.0):
    request = ChangeState.Request(transition=Transition(id=transition_id))
    return call(rig, ChangeState, '/crossstrip_driver/change_state', request, timeout).success


def driver_state(rig, message, reason=''):
    """Wait for driver_state to say ``message`` (with a reason that starts so); its values."""
    states = rig.client.driver_states
    assert rig.until(lambda: states and states[-1].message == message and values(
        states[-1])['reason'].startswith(reason), 10.0), \
        states[-1] if states else 'no driver_state'
    return values(states[-1])


def last_rejection(rig):
    return rig.client.bus_status().get('last_rejection', '')


def test_unconfigured_until_configured(managed):
    rig = managed
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_UNCONFIGURED
    assert driver_state(rig, 'stopped')['reason'] == \
        'unconfigured (lifecycle): configure the node'
    assert rig.master is None
    # The drives came up by themselves (pre-operational); nobody configured or started them.
    assert [d.nmt_state for d in rig.drives] == [NMT_PRE_OPERATIONAL] * 2
    assert sdo_writes(rig.recorder, 1) == [] and sdo_writes(rig.recorder, 2) == []
    rig.client.send_joints(['q1'], [0.001])
    assert rig.until(lambda: last_rejection(rig) == 'joint_command rejected: motion refused: '
                     'unconfigured (lifecycle): configure the node')
    response = call(rig, Trigger, '/crossstrip_driver/recover', Trigger.Request())
    assert not response.success and 'unconfigured' in response.message


def test_configure_activate_deactivate_cleanup_and_again(managed):
    rig = managed
    assert transition(rig, Transition.TRANSITION_CONFIGURE)
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_INACTIVE
    # Booted and configured (SDO set-up on the bus), NMT operational, but not enabled.
    assert sdo_writes(rig.recorder, 1) and sdo_writes(rig.recorder, 2)
    assert [d.nmt_state for d in rig.drives] == [NMT_OPERATIONAL] * 2
    assert rig.until(lambda: all(d.state is State.SWITCH_ON_DISABLED for d in rig.drives))
    assert driver_state(rig, 'halted')['reason'] == \
        'inactive (lifecycle): activate the node to enable the drives'
    rig.client.send_joints(['q1'], [0.001])
    assert rig.until(lambda: last_rejection(rig).endswith(
        'motion refused: inactive (lifecycle): activate the node to enable the drives'))
    response = call(rig, Trigger, '/crossstrip_driver/home', Trigger.Request())
    assert not response.success and 'inactive (lifecycle)' in response.message
    assert call(rig, Trigger, '/crossstrip_driver/halt', Trigger.Request()).success

    assert transition(rig, Transition.TRANSITION_ACTIVATE)          # answers once ready
    assert rig.master.state.value == 'ready'
    # Its profile as the rig set it (FAST_MOTION), for planners to time trajectories by, and
    # its refusals (one joint_command while inactive, above).
    assert driver_state(rig, 'ready') == {
        'reason': '', 'q1_homed': 'true', 'q2_homed': 'true', 'profile_velocity': '0.02,0.02',
        'profile_acceleration': '0.5,0.5', 'rejected_commands': '1',
        'last_rejection': 'joint_command rejected: motion refused: inactive (lifecycle): '
                          'activate the node to enable the drives'}
    assert all(d.state is State.OPERATION_ENABLED for d in rig.drives)
    rig.client.send_joints(['q1'], [0.001])
    assert rig.until(lambda: set_points(rig.recorder, 1)[-1:] == [1000])

    assert transition(rig, Transition.TRANSITION_DEACTIVATE)
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_INACTIVE
    assert all(d.state is State.SWITCH_ON_DISABLED for d in rig.drives)
    assert driver_state(rig, 'halted')['reason'].startswith('inactive (lifecycle)')
    assert transition(rig, Transition.TRANSITION_ACTIVATE)
    assert driver_state(rig, 'ready')['reason'] == ''

    assert transition(rig, Transition.TRANSITION_DEACTIVATE)
    assert transition(rig, Transition.TRANSITION_CLEANUP)
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_UNCONFIGURED
    assert [d.nmt_state for d in rig.drives] == [NMT_PRE_OPERATIONAL] * 2
    assert rig.master is None
    assert driver_state(rig, 'stopped')['reason'].startswith('unconfigured (lifecycle)')

    # And again from the start: the bus is opened anew, the drives booted again.
    assert transition(rig, Transition.TRANSITION_CONFIGURE)
    assert transition(rig, Transition.TRANSITION_ACTIVATE)
    assert driver_state(rig, 'ready')['reason'] == ''
    assert transition(rig, Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_FINALIZED
    assert [d.nmt_state for d in rig.drives] == [NMT_PRE_OPERATIONAL] * 2


def test_configure_fails_when_the_drives_do_not_boot(rig):
    # No drive answers on node ids 5 and 6: the boot fails, configure fails with the reason,
    # the node stays unconfigured and says why.
    run = rig('driver', parameters={'autostart': False, 'node_ids': [5, 6],
                                    'boot_retries': 0, 'boot_timeout': 0.3})
    assert not transition(run, Transition.TRANSITION_CONFIGURE)
    assert lifecycle_state(run).id == LifecycleState.PRIMARY_STATE_UNCONFIGURED
    reason = driver_state(run, 'stopped', 'unconfigured (lifecycle): configure failed: ')[
        'reason']
    # Both boots time out together: either may be the one that fails first and trips.
    assert re.search(r'configure failed: fault: (q1: drive node 5|q2: drive node 6) did not '
                     r'answer: no boot-up message within 0\.3 s', reason), reason
    # What to check, not "call recover" (recover cannot configure a node).
    assert reason.endswith(f'; check the bus (virtual:{run.channel}), the node ids of the '
                           f'drives [5, 6] and their power, then configure again'), reason
    assert 'recover' not in reason


def test_autostart_configures_and_activates_by_itself(rig):
    run = rig('driver').ready()                    # autostart is the default
    # The activate transition ends once the cycle after "ready" has run: ask until it has.
    deadline = time.monotonic() + 10.0
    while lifecycle_state(run).id != LifecycleState.PRIMARY_STATE_ACTIVE:
        assert time.monotonic() < deadline, lifecycle_state(run)


def test_a_destroyed_driver_leaves_the_graph(context):
    # rclpy's LifecycleNode keeps its rcl node (and the DDS participant) alive through its
    # state machine; after gc.freeze() nothing would free it, and the leaked participants
    # broke discovery between later processes (localhost discovery probes low ids only).
    import gc

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from crossstrip_ros.nodes.driver_node import DriverNode
    from rclpy.parameter import Parameter

    probe = rclpy.create_node('graph_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)

    def seen(present):
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if ('crossstrip_driver' in probe.get_node_names()) == present:
                return True
        return False

    try:
        driver_context = rclpy.Context()
        rclpy.init(context=driver_context)
        driver = DriverNode(context=driver_context,
                            parameter_overrides=[Parameter('autostart', value=False)])
        assert seen(True)
        gc.freeze()
        driver.destroy_node()
        rclpy.try_shutdown(context=driver_context)
        assert seen(False)
    finally:
        executor.shutdown()
        probe.destroy_node()


TRANSITIONS = {Transition.TRANSITION_CONFIGURE: 'configure',
               Transition.TRANSITION_CLEANUP: 'cleanup',
               Transition.TRANSITION_ACTIVATE: 'activate',
               Transition.TRANSITION_DEACTIVATE: 'deactivate',
               Transition.TRANSITION_UNCONFIGURED_SHUTDOWN: 'shutdown',
               Transition.TRANSITION_INACTIVE_SHUTDOWN: 'shutdown',
               Transition.TRANSITION_ACTIVE_SHUTDOWN: 'shutdown'}
VALID = {LifecycleState.PRIMARY_STATE_UNCONFIGURED: {Transition.TRANSITION_CONFIGURE,
                                                     Transition.TRANSITION_UNCONFIGURED_SHUTDOWN},
         LifecycleState.PRIMARY_STATE_INACTIVE: {Transition.TRANSITION_CLEANUP,
                                                 Transition.TRANSITION_ACTIVATE,
                                                 Transition.TRANSITION_INACTIVE_SHUTDOWN},
         LifecycleState.PRIMARY_STATE_ACTIVE: {Transition.TRANSITION_DEACTIVATE,
                                               Transition.TRANSITION_ACTIVE_SHUTDOWN}}


def change(rig, transition_id=0, label=''):
    request = ChangeState.Request(transition=Transition(id=transition_id, label=label))
    return call(rig, ChangeState, '/crossstrip_driver/change_state', request).success


def test_every_invalid_transition_from_every_state_is_refused_and_the_driver_lives_on(
        managed, caplog):
    rig = managed
    for state, step in ((LifecycleState.PRIMARY_STATE_UNCONFIGURED,
                         Transition.TRANSITION_CONFIGURE),
                        (LifecycleState.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_ACTIVATE),
                        (LifecycleState.PRIMARY_STATE_ACTIVE, None)):
        assert lifecycle_state(rig).id == state
        for transition_id in sorted(set(TRANSITIONS) - VALID[state]):
            assert not change(rig, transition_id), (state, transition_id)
            # By label too (as `ros2 lifecycle set` may send it); a label valid from another
            # state, but not this one, is refused the same way.
            label = TRANSITIONS[transition_id]
            if not any(TRANSITIONS[valid] == label for valid in VALID[state]):
                assert not change(rig, label=label), (state, label)
            assert lifecycle_state(rig).id == state         # still here, in the same state
        if step is not None:
            assert change(rig, step)
    # Active all along: the drives were never touched by the refused requests.
    assert driver_state(rig, 'ready')
    assert [d.state for d in rig.drives] == [State.OPERATION_ENABLED] * 2
    assert change(rig, Transition.TRANSITION_DEACTIVATE)
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_INACTIVE


def test_a_refused_transition_says_the_state_and_the_valid_ones(managed):
    from crossstrip_ros.nodes.transitions import refusal

    node = managed.node
    assert refusal(node, Transition.TRANSITION_ACTIVATE, '') == (
        'transition 3 is not valid from state unconfigured; valid: configure, shutdown')
    assert refusal(node, 0, 'deactivate') == (
        "transition 'deactivate' is not valid from state unconfigured; valid: configure, "
        'shutdown')
    assert refusal(node, Transition.TRANSITION_CONFIGURE, '') == ''
    assert refusal(node, Transition.TRANSITION_CONFIGURE, '', 'autostart runs') == (
        'transition refused: autostart runs (state unconfigured)')


def test_an_unwritable_ros_home_fails_configure_with_the_reason(rig, tmp_path, monkeypatch):
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('')
    monkeypatch.setenv('ROS_HOME', str(blocker / 'ros_home'))
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'log'))      # rclpy's own logs elsewhere
    run = rig('driver', parameters={'autostart': False})
    assert not transition(run, Transition.TRANSITION_CONFIGURE)
    assert lifecycle_state(run).id == LifecycleState.PRIMARY_STATE_UNCONFIGURED
    # The state before the transition said 'stopped' too (configure the node): wait for this.
    reason = driver_state(run, 'stopped', 'unconfigured (lifecycle): configure failed: ')[
        'reason']
    assert 'not_a_directory' in reason, reason


def test_a_transition_that_raises_is_logged_and_leaves_the_drives_stopped(managed,
                                                                          monkeypatch):
    rig = managed
    assert transition(rig, Transition.TRANSITION_CONFIGURE)
    errors = []
    logger = rig.node.get_logger()
    monkeypatch.setattr(type(logger), 'error', lambda self, text, **kw: errors.append(text))
    monkeypatch.setattr(rig.master, 'enable',
                        lambda on: (_ for _ in ()).throw(RuntimeError('injected')))
    assert not transition(rig, Transition.TRANSITION_ACTIVATE)
    assert any(text.startswith('activate failed unexpectedly') and 'Traceback' in text
               and 'RuntimeError: injected' in text for text in errors), errors
    assert lifecycle_state(rig).id == LifecycleState.PRIMARY_STATE_UNCONFIGURED
    assert driver_state(rig, 'stopped')['reason'] == (
        'unconfigured (lifecycle): activate failed: RuntimeError: injected; the drives were '
        'stopped')
    assert rig.until(lambda: all(d.nmt_state == NMT_PRE_OPERATIONAL for d in rig.drives), 5.0)


NODE_THAT_FAILS_LATER = """
import sys
from crossstrip_ros.nodes.process import run
from rclpy.node import Node


class Failing(Node):
    def __init__(self):
        super().__init__('failing_later')
        self.create_timer(0.1, self.fail)

    def fail(self):
        raise ValueError('a bug after start-up')

    def close(self):
        pass


sys.exit(run(Failing, sys.argv, 'failing'))
"""


@pytest.mark.lab
def test_a_value_error_after_start_up_is_a_failure_exit_1_not_a_bad_parameter():
    import subprocess
    import sys
    from crossstrip_testing.processes import environment
    done = subprocess.run([sys.executable, '-c', NODE_THAT_FAILS_LATER], env=environment(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert 'ValueError: a bug after start-up' in done.stderr
    assert 'Traceback' in done.stderr                   # a bug shows where it is
    assert '[failing] error:' not in done.stderr        # not reported as a bad parameter


def test_before_autostart_configures_the_driver_says_it_is_starting(context, channel):
    # A goal or a client that comes while autostart has yet to configure hears that the driver
    # is on its way, not that someone must configure it. The driver node is never spun here,
    # so its autostart never runs; its control cycle publishes its state all the same.
    from crossstrip_ros.nodes import qos
    from crossstrip_ros.nodes.driver_node import DriverNode
    from crossstrip_testing import spin_until
    from diagnostic_msgs.msg import DiagnosticStatus
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    driver = DriverNode(context=context, parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel)])
    client = rclpy.create_node('starting_client', context=context)
    states = []
    client.create_subscription(DiagnosticStatus, 'driver_state', states.append,
                               qos.DRIVER_STATE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client)
    try:
        assert spin_until(executor, lambda: states, 10.0)
        assert (states[-1].message, values(states[-1])['reason']) == \
            ('starting', 'starting: configuring (autostart)')
    finally:
        executor.shutdown()
        client.destroy_node()
        driver.close()
        driver.destroy_node()


@pytest.mark.lab
def test_a_signal_while_autostart_waits_for_the_drives_ends_the_process_at_once(tmp_path):
    # No drive on the channel: the boot waits boot_timeout after each NMT reset, and configure
    # waits for the boot up to service_timeout. A SIGTERM meanwhile ends both waits.
    import signal
    import threading
    import uuid
    from crossstrip_testing.processes import start_node, stop

    driver = start_node('driver', '-p', 'can_interface:=virtual', '-p',
                        f'can_channel:=nobody-{uuid.uuid4().hex[:8]}', '-p', 'boot_timeout:=30.0',
                        env={'ROS_HOME': str(tmp_path)})
    lines, booting = [], threading.Event()

    def read():
        for line in driver.stderr:
            lines.append(line)
            if 'booting drives' in line:
                booting.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert booting.wait(30.0), lines
        signalled = time.monotonic()
        driver.send_signal(signal.SIGTERM)
        assert driver.wait(30.0) == 0, lines
        assert time.monotonic() - signalled < 10.0, lines    # not 30 s after each of 3 resets
        reader.join(5.0)
        assert any('stopped: drives quick-stopped, disabled at standstill and pre-operational '
                   '(no drive heard)' in line for line in lines), lines
    finally:
        stop(driver)


def test_a_failed_deactivate_leaves_the_node_active_and_halt_working(rig, monkeypatch):
    setup = rig('driver', parameters={'service_timeout': 0.5}).ready()
    # driver_state says ready before autostart's activate transition has returned: until it
    # has, a transition is refused (try again), which is not the failure judged here.
    assert setup.until(lambda: lifecycle_state(setup).id == LifecycleState.PRIMARY_STATE_ACTIVE)
    # A disable the drives never show (answered 'disabling', nothing happens): deactivate
    # waits for 'disabled' until its timeout and fails; rclpy takes the node back to active.
    monkeypatch.setattr(setup.master, 'enable', lambda on: (True, 'disabling at standstill'))
    assert not transition(setup, Transition.TRANSITION_DEACTIVATE)
    assert lifecycle_state(setup).id == LifecycleState.PRIMARY_STATE_ACTIVE
    answer = call(setup, Trigger, 'crossstrip_driver/halt', Trigger.Request())
    # Before: "halt: nothing to stop, the drives are disabled (inactive ...)" -- they were not.
    assert answer.success and answer.message == 'halt: both drives quick stop active', \
        answer.message
    assert all(drive.state is State.QUICK_STOP_ACTIVE for drive in setup.drives)


@pytest.mark.lab
def test_the_launch_files_lifecycle_events_take_a_driver_process_to_ready(hub):
    """
    What the launch file does with autostart:=false, as launch_ros's LifecycleNode does it.

    launch_ros subscribes to the node's transition_event, waits for its change_state service
    and calls it with configure; the launch file's OnStateTransition(goal_state='inactive')
    then emits activate (test_launch.py holds the launch file to this sequence).
    """
    import rclpy
    from crossstrip_ros.clients import spinning
    from crossstrip_ros.nodes import qos
    from crossstrip_testing.processes import driver_on_hub, start_slide_sim, stop
    from diagnostic_msgs.msg import DiagnosticStatus
    from lifecycle_msgs.msg import TransitionEvent
    from rclpy.executors import SingleThreadedExecutor

    sim = start_slide_sim(hub.url, stderr=None)
    driver = driver_on_hub(hub.url, '-p', 'autostart:=false', stderr=None)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('launch_ros_stand_in', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    events, states, asked = [], [], []
    client = node.create_client(ChangeState, '/crossstrip_driver/change_state')

    def ask(transition_id):
        asked.append(transition_id)
        client.call_async(ChangeState.Request(transition=Transition(id=transition_id)))

    def on_event(msg):
        events.append((msg.start_state.label, msg.goal_state.label))
        if msg.goal_state.label == 'inactive' and Transition.TRANSITION_ACTIVATE not in asked:
            ask(Transition.TRANSITION_ACTIVATE)
    node.create_subscription(TransitionEvent, '/crossstrip_driver/transition_event', on_event,
                             10)
    node.create_subscription(DiagnosticStatus, '/driver_state',
                             lambda msg: states.append(msg.message), qos.LATCHED)
    try:
        with spinning(executor):
            assert client.wait_for_service(timeout_sec=60.0), 'no change_state service'
            time.sleep(1.0)             # window: the driver stays unconfigured by itself
            assert not events and 'ready' not in states, (events, states)
            ask(Transition.TRANSITION_CONFIGURE)
            deadline = time.monotonic() + 60.0
            while not (states and states[-1] == 'ready') and time.monotonic() < deadline:
                time.sleep(0.05)        # pace: of checking, to a deadline
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop(driver)
        stop(sim)
    assert asked == [Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE]
    assert events == [('unconfigured', 'configuring'), ('configuring', 'inactive'),
                      ('inactive', 'activating'), ('activating', 'active')], events
    assert states and states[-1] == 'ready', states[-5:]
