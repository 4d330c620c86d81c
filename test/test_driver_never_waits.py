"""
The driver keeps supervising, answering and reporting whatever its clients leave waiting.

slide_sim and the driver as processes of their own on a loopback hub, a client here: service
calls that wait (homing, recovering) hold no thread the control cycle or halt need, so joint
states keep their rate, halt answers at once and an EMCY is reported within a second; calls
beyond a small bound are refused as busy; a fault that fault resets cannot clear ends a
recover with its cause instead of a timeout; and a subscriber that joins late hears the
driver's state within a second.
"""

import time

from crossstrip_ros.nodes.driver_node import MAX_WAITING_CALLS
from crossstrip_ros.nodes.qos import DRIVER_STATE
from crossstrip_testing import FAST_MOTION, spin_until, values
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.processes import command, driver_on_hub, ros_args, \
    start_slide_sim, stop
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

# Homing that lasts: method 17 searches the limit switch 50 mm away at 10 mm/s (5 s).
SLOW_HOMING = dict(FAST_MOTION, homing_method=17, homing_speed=0.01, home_on_start=False,
                   homing_timeout=30.0)


class Lab(ClientLab):
    """slide_sim and the driver as processes, and a client node here."""

    def __init__(self, hub, **parameters):
        self.sim = start_slide_sim(hub.url, commands=True, stderr=None)
        super().__init__('waiting_client')
        self.driver = driver_on_hub(hub.url, *ros_args(parameters), stderr=None)

    def processes(self):
        return [self.sim, self.driver]

    def calls(self, name, count):
        """Send ``count`` Trigger calls at once; return their futures."""
        service = self.client.service(Trigger, f'crossstrip_driver/{name}')
        assert self.until(service.service_is_ready)
        return [service.call_async(Trigger.Request()) for _ in range(count)]

    def answer_time(self, name, timeout=10.0):
        """Call once; return (seconds to the answer, the answer)."""
        future = self.calls(name, 1)[0]
        start = time.monotonic()
        assert self.until(future.done, timeout), f'{name} not answered in {timeout} s'
        return time.monotonic() - start, future.result()

    def joint_state_rate(self, seconds):
        """Return the joint_states rate over ``seconds`` here, by the messages' stamps."""
        states = self.client.joint_states
        self.until(lambda: False, 0.1)          # window: what was on the way has come
        start = len(states)
        self.until(lambda: False, seconds)      # duration: the rate's span
        stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
                  for s in list(states)[start:]]
        return (len(stamps) - 1) / (stamps[-1] - stamps[0])

    def axis(self, joint):
        for array in reversed(self.client.diagnostics):
            for status in array.status:
                if status.name == f'crossstrip_driver: {joint}':
                    return values(status)
        return {}


@pytest.fixture
def lab(hub):
    made = Lab(hub, **SLOW_HOMING)
    yield made
    made.close()


def busy(future):
    return future.done() and future.result().message.startswith('home: busy: ')


def test_waiting_calls_leave_the_cycle_halt_and_emcy_reports_alone(lab):
    lab.wait_state('ready')
    idle_rate = lab.joint_state_rate(1.0)
    homes = lab.calls('home', MAX_WAITING_CALLS + 2)
    # The calls beyond the bound are refused at once, naming what waits.
    assert lab.until(lambda: sum(busy(f) for f in homes) == 2, 3.0), \
        [f.result().message for f in homes if f.done()]
    refusal = next(f.result().message for f in homes if busy(f))
    assert refusal == ('home: busy: home, home, home and home waiting to be answered; call '
                       'again once one has answered')
    waiting = [f for f in homes if not busy(f)]
    lab.wait_state('homing', 5.0)
    assert not any(f.done() for f in waiting)
    # Joint states keep their rate while four calls wait (100 Hz; 90 % of the idle figure).
    rate = lab.joint_state_rate(1.5)
    assert rate > 0.9 * idle_rate and rate > 60.0, (rate, idle_rate)
    # An EMCY of q2 reaches diagnostics within a second (it trips the driver: homing ends).
    start = time.monotonic()
    command(lab.sim, 'fault 2 0x4310')
    assert lab.until(lambda: lab.axis('q2').get('last_emcy', '').startswith(
        'EMCY 0x4310 excess temperature'), 1.0)
    emcy_seen = time.monotonic() - start
    assert lab.until(lambda: all(f.done() for f in waiting), 3.0)
    assert all(not f.result().success and 'fault: q2: drive reported EMCY 0x4310' in
               f.result().message for f in waiting)
    print(f'joint_states {rate:.0f} Hz while {len(waiting)} calls waited (idle '
          f'{idle_rate:.0f} Hz); EMCY on diagnostics after {emcy_seen:.3f} s')


def test_halt_answers_at_once_while_calls_wait(lab):
    lab.wait_state('ready')
    homes = lab.calls('home', MAX_WAITING_CALLS)
    lab.wait_state('homing', 5.0)
    seconds, answer = lab.answer_time('halt')
    assert answer.success and answer.message == 'halt: both drives quick stop active', answer
    assert seconds < 1.0, seconds
    assert lab.until(lambda: all(f.done() for f in homes), 3.0)
    assert all(not f.result().success for f in homes)
    print(f'halt answered after {seconds:.3f} s with {len(homes)} home calls waiting')


def test_a_fault_resets_cannot_clear_ends_every_recover_with_its_cause(lab):
    lab.wait_state('ready')
    command(lab.sim, 'persistent-fault 1 0x7305')
    lab.wait_state('fault', 5.0)
    start = time.monotonic()
    recovers = lab.calls('recover', MAX_WAITING_CALLS)
    assert lab.until(lambda: all(f.done() for f in recovers), 5.0)
    answered = time.monotonic() - start
    for future in recovers:
        answer = future.result()
        assert not answer.success
        assert 'q1: the drive stays in fault after 0.5 s of fault resets: its cause persists' \
            in answer.message or answer.message.startswith('recover: fault: q1'), answer
    # The same while an EMCY of the other axis comes: reported, the cycle never waited.
    command(lab.sim, 'fault 2 0x2310')
    assert lab.until(lambda: lab.axis('q2').get('last_emcy', '').startswith('EMCY 0x2310'),
                     1.0)
    command(lab.sim, 'clear-cause 1')
    seconds, answer = lab.answer_time('recover', 30.0)
    assert answer.success and answer.message == 'recover: ready for motion', answer
    print(f'{len(recovers)} recovers of a persistent fault answered within {answered:.2f} s')


def test_a_subscriber_that_joins_late_hears_the_driver_state_within_a_second(lab):
    lab.wait_state('ready')
    lab.until(lambda: False, 3.0)             # duration: the state last changed seconds ago
    times = []
    for _ in range(3):
        context = rclpy.Context()             # a process of its own: a new DDS participant
        rclpy.init(context=context)
        node = rclpy.create_node('late_joiner', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        heard = []
        start = time.monotonic()
        node.create_subscription(DiagnosticStatus, 'driver_state',
                                 lambda msg: heard.append(msg), DRIVER_STATE)
        try:
            assert spin_until(executor, lambda: heard, 5.0), 'no driver_state in 5 s'
            times.append(time.monotonic() - start)
            assert heard[0].message == 'ready'
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    assert max(times) < 1.0, times
    print('late joiners heard driver_state after ' + ', '.join(f'{t:.3f}' for t in times)
          + ' s')


def test_a_trajectory_node_started_late_takes_its_first_goal(lab):
    from crossstrip_ros.kinematics import CrossStripModel
    from crossstrip_testing.processes import start_node
    lab.wait_state('ready')
    lab.until(lambda: False, 2.0)             # duration: the driver's state is seconds old
    # Without the dither: what is judged is that the first goal is taken and ends.
    trajectory = start_node('trajectory', '-p', 'dither_enabled:=false', stderr=None)
    try:
        # The first goal as soon as the new node listens: it waits for the driver's state
        # (ready_wait) instead of being rejected for not having heard it yet.
        assert lab.until(lambda: lab.client.goals.get_subscription_count() > 0, 30.0)
        goal = lab.client.send_goal(*CrossStripModel().tip(0.001, 0.03))
        assert lab.until(lambda: lab.client.terminal(goal) is not None, 30.0)
        end = lab.client.terminal(goal)
        assert end.message == 'succeeded', (end.message, values(end))
    finally:
        stop(trajectory)
