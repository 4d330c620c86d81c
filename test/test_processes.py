"""
The stack as a lab runs it, every part a process of its own.

slide_sim, the driver and the trajectory node as separate processes on a loopback
python-can-remote hub, and a user's client in this process.

What a client must be able to rely on: the driver's state reaches it (goals end at once, with
the driver's reason, when the driver is not ready or leaves ready; a dead driver aborts a goal
within a second), services answer when what they started is over, a jammed slide ends a goal
within 5 s, homing never re-zeroes silently after an unclean stop, every goal gets an id of its
own, rejected commands show on diagnostics -- and a driver paused by a busy machine for longer
than its stale timeout neither trips nor loses a goal, while a real fault is still detected.
"""

import signal
import time

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing import FAST_MOTION, values
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.processes import command, dds_threads, driver_on_hub, ros_args, \
    start_node, start_slide_sim, stop
import pytest
from std_srvs.srv import SetBool, Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

MODEL = CrossStripModel()
# joint_states_timeout: beside busy processes a driver process has gone 0.8 s without a cycle
# (around a halt, in a run of the whole suite); these tests are about the driver's state
# reaching the trajectory node, not about lost joint states (the dead driver's test keeps the
# default).
# dither_enabled: what these tests judge is the driver's state, services and supervision
# around goals, not the dither (tested on the bus, test_system.py): 2-3 s a goal saved.
TRAJECTORY = {'goal_timeout': 30.0, 'joint_states_timeout': 2.0, 'dither_enabled': False}


class Lab(ClientLab):
    """slide_sim, driver and trajectory processes on a hub, and a client node here."""

    def __init__(self, hub, **trajectory):
        self.hub = hub
        self.sim = start_slide_sim(hub.url, commands=True, stderr=None)
        self.driver = self.trajectory = None
        super().__init__('lab_client')
        self.trajectory = start_node('trajectory', *ros_args(dict(TRAJECTORY, **trajectory)),
                                     stderr=None)
        self.start_driver()

    def processes(self):
        return [self.sim, self.trajectory, self.driver]

    def start_driver(self, **parameters):
        self.driver = driver_on_hub(self.hub.url, *ros_args(dict(FAST_MOTION, **parameters)),
                                    stderr=None)

    def ready(self):
        self.wait_state('ready')
        # The trajectory node hears driver_state and joint_states on its own; ask it with an
        # unreachable goal: 'unreachable' is checked only after the driver is ready and its
        # joint states are current, so that rejection says the node's view has caught up.
        assert self.until(lambda: self.client.goals.get_subscription_count() > 0)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            probe = self.client.send_goal(0.0, 0.2)
            assert self.until(lambda: self.client.terminal(probe) is not None)
            if values(self.client.terminal(probe))['reason'].startswith('unreachable'):
                return self
            self.until(lambda: False, 0.2)       # backoff: between probes, discovery's time
        raise AssertionError('the trajectory node never saw the driver ready')

    def rejects_with(self, reason, timeout=20.0):
        """Send goals until one is rejected with ``reason`` (the trajectory's view caught up)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            end = self.terminal(self.goal(0.001, 0.03))
            if end.message == 'rejected' and values(end)['reason'].startswith(reason):
                return True
            self.until(lambda: False, 0.2)       # backoff: between probes, discovery's time
        return False

    def call(self, service_type, name, request, timeout=60.0):
        """Call until answered (a killed driver's service may linger in discovery)."""
        client = self.client.service(service_type, name)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not client.service_is_ready():
                self.until(client.service_is_ready, 1.0)
                continue
            future = client.call_async(request)
            if self.until(future.done, min(30.0, deadline - time.monotonic())):
                return future.result()
        raise AssertionError(f'{name} never answered')

    def goal(self, q1, q2, **kwargs):
        return self.client.send_goal(*MODEL.tip(q1, q2), **kwargs)

    def terminal(self, goal_id, timeout=30.0):
        assert self.until(lambda: self.client.terminal(goal_id) is not None, timeout), \
            self.client.states(goal_id)
        return self.client.terminal(goal_id)

    def bus(self):
        """Return the values of the driver's bus status in the latest diagnostics."""
        return self.client.bus_status()


@pytest.fixture
def lab(hub):
    made = Lab(hub)
    yield made
    made.close()


@pytest.fixture
def joint_lab(hub):
    """Return a lab whose goals are joint moves: one set-point each, the slides on their own."""
    made = Lab(hub, tip_path='joint', joint_states_timeout=0.5)
    yield made
    made.close()


def test_the_driver_state_ends_goals_at_once(lab):
    lab.ready()
    homed = lab.driver_state()[1]
    assert homed['q1_homed'] == 'true' and homed['q2_homed'] == 'true'
    # Halted: a goal is rejected at once, with the driver's reason.
    answer = lab.call(Trigger, 'crossstrip_driver/halt', Trigger.Request())
    assert answer.success and answer.message == 'halt: both drives quick stop active'
    lab.wait_state('halted')
    # Once the trajectory node has the state too (its own subscription), at once:
    assert lab.rejects_with('driver not ready: halted; call enable or recover')
    sent = time.monotonic()
    rejected = lab.terminal(lab.goal(0.002, 0.03))
    assert time.monotonic() - sent < 1.0
    assert rejected.message == 'rejected'
    assert values(rejected)['reason'] == 'driver not ready: halted; call enable or recover'
    # enable answers once the drives are ready for motion: a command right after is taken.
    answer = lab.call(SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True))
    assert answer.success and answer.message == 'enable: ready for motion'
    rejections = lab.bus().get('rejected_commands', '0')
    lab.client.send_joints(['q1'], [0.001])
    assert lab.until(lambda: lab.client.joint_states and abs(
        lab.client.joint_states[-1].position[0] - 0.001) < 1e-9)
    assert lab.bus().get('rejected_commands', '0') == rejections
    # A goal executing when the driver leaves ready is aborted at once, with the reason.
    lab.ready()
    goal = lab.goal(0.003, 0.045)
    assert lab.until(lambda: 'executing' in lab.client.states(goal))
    lab.call(Trigger, 'crossstrip_driver/halt', Trigger.Request())
    aborted = lab.terminal(goal, 2.0)
    assert aborted.message == 'aborted'
    assert values(aborted)['reason'] == 'driver not ready: halted; call enable or recover'


def test_recover_answers_when_ready_and_home_logs_the_positions(lab):
    lab.ready()
    command(lab.sim, 'fault 2 0x4310')
    lab.wait_state('fault')
    assert 'q2: drive reported EMCY 0x4310' in lab.driver_state()[1]['reason']
    rejected = lab.terminal(lab.goal(0.001, 0.03))
    assert values(rejected)['reason'].startswith('driver not ready: fault: q2: drive reported')
    answer = lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
    assert answer.success and answer.message == 'recover: ready for motion'
    lab.client.send_joints(['q2'], [0.04])     # at once: accepted, not "enabling"
    assert lab.until(lambda: abs(lab.client.joint_states[-1].position[1] - 0.04) < 1e-9)
    answer = lab.call(Trigger, 'crossstrip_driver/home', Trigger.Request())
    # Homing again on the current position: the answer says how far q2's frame moved.
    assert answer.success and answer.message == (
        'home: ready for motion (q2: homing method 35 makes zero where the slide stands: its '
        'joint frame shifts by +5.000 mm (it reads 0.040000 m now, 0.035000 m after))')

    def last_homing():
        return [values(s).get('last_homing', '') for a in list(lab.client.diagnostics)[-1:]
                for s in a.status if s.name == 'crossstrip_driver: q2']

    assert lab.until(lambda: last_homing() == [
        'q2: homed with method 35: the position read 40.000 mm before and 35.000 mm after'])


def test_a_jammed_slide_ends_the_goal_within_5_s(lab):
    lab.ready()
    command(lab.sim, 'jam 2')
    sent = time.monotonic()
    aborted = lab.terminal(lab.goal(0.002, 0.045), 10.0)
    assert time.monotonic() - sent < 5.0
    reason = values(aborted)['reason']
    assert aborted.message == 'aborted' and 'no progress on q2: it has not moved for' in reason

    def stalled():
        return [values(s)['stalled'] for a in list(lab.client.diagnostics)[-1:]
                for s in a.status if s.name == 'crossstrip_driver: q2']

    assert lab.until(lambda: stalled() and stalled()[0].startswith('it has not moved for'))
    command(lab.sim, 'unjam 2')
    assert lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request()).success
    lab.ready()
    assert lab.terminal(lab.goal(0.002, 0.045)).message == 'succeeded'


def test_a_dead_driver_aborts_the_goal_past_its_pause_and_its_successor_does_not_home(joint_lab):
    # A joint move: the drives go on to its one set-point after the driver died, until they
    # miss its heartbeat (a straight move's set-points stop with the driver).
    lab = joint_lab
    lab.ready()
    goal = lab.goal(-0.003, 0.025)
    assert lab.until(lambda: 'executing' in lab.client.states(goal))
    assert lab.until(lambda: abs(lab.client.joint_states[-1].velocity[0]) > 0.0)
    killed = time.monotonic()
    stop(lab.driver, signal.SIGKILL)
    aborted = lab.terminal(goal, 5.0)
    # The goal pauses (joint states late 0.5 s, or the driver's state lapsed) and, nothing
    # coming back, ends past joint_states_pause (1 s): 1.5 s, and a margin for the process.
    assert time.monotonic() - killed < 0.5 + 1.0 + 0.5
    assert aborted.message == 'aborted'
    reason = values(aborted)['reason']
    assert reason.startswith(('driver not ready: driver gone', 'joint states lost')), reason
    assert '; paused 1.' in reason and reason.endswith('the slides were told to stop'), reason
    # The slides stop by themselves (the drives miss our heartbeat) part-way through the move.
    # A new driver must not re-zero them where they stand: not homed, motion refused.
    lab.start_driver()
    lab.wait_state('fault')          # the drives faulted on the missing heartbeat
    answer = lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())
    assert not answer.success and 'not homed (q1: the previous driver (pid' in answer.message
    assert 'did not stop cleanly' in answer.message
    state, said = lab.driver_state()
    assert state == 'halted' and said['q1_homed'] == 'false' and said['q2_homed'] == 'false'
    # Still where they stopped, not re-zeroed to the home values (0, 35 mm).
    position = lab.client.joint_states[-1].position
    assert position[0] < -0.0015 and position[1] < 0.030
    # The trajectory node discovers the new driver on its own: once it has, it says why.
    assert lab.rejects_with('driver not ready: not homed (q1: the previous driver')
    answer = lab.call(Trigger, 'crossstrip_driver/home', Trigger.Request())
    assert answer.success
    lab.ready()
    assert lab.terminal(lab.goal(0.001, 0.03)).message == 'succeeded'


def test_goals_without_a_stamp_get_ids_of_their_own_and_rejections_show(lab):
    lab.ready()
    first = lab.goal(0.001, 0.03, stamp=0)
    second = lab.goal(0.002, 0.03, stamp=0)
    assert lab.until(lambda: len({s.hardware_id for s in lab.client.statuses
                                  if s.message in ('preempted', 'succeeded')}) >= 2)
    ids = {s.hardware_id for s in lab.client.statuses if s.message == 'accepted'}
    assert len(ids) >= 2 and '0.000000000' not in ids
    del first, second
    before = int(lab.bus().get('rejected_commands', '0'))
    lab.client.send_joints(['q1'], [0.0041])
    assert lab.until(lambda: int(lab.bus().get('rejected_commands', '0')) == before + 1)
    assert lab.bus()['last_rejection'] == ('joint_command rejected: q1: position 0.0041 m is '
                                           'outside its limits [-0.004, 0.004] m')


@pytest.fixture
def dithering_lab(hub):
    """Return a lab whose goals dither: motion long enough for two pauses in each."""
    made = Lab(hub, dither_enabled=True)
    yield made
    made.close()


def test_a_paused_driver_keeps_its_goals_and_still_sees_a_real_fault(dithering_lab):
    """
    Pause the driver (SIGSTOP/SIGCONT) for 150 ms, twice per goal.

    Longer than its stale timeout (0.1 s), shorter than the drives' consumer time (0.4 s).
    """
    lab = dithering_lab
    lab.ready()
    for number, (q1, q2) in enumerate([(0.003, 0.045), (-0.002, 0.025), (0.001, 0.035)]):
        goal = lab.goal(q1, q2)
        assert lab.until(lambda: 'executing' in lab.client.states(goal))
        for pause in range(2):
            # Moving, by joint states that came after the last pause: the backlog a paused
            # driver sends at once would put the second pause right after the first, and the
            # two would be one pause of 0.3 s and more.
            mark = lab.client.joint_state_count
            assert lab.until(lambda: lab.client.joint_state_count >= mark + 10 and abs(
                lab.client.joint_states[-1].velocity[0]) + abs(
                lab.client.joint_states[-1].velocity[1]) > 0.0, 10.0), f'pause {pause}: at rest'
            lab.driver.send_signal(signal.SIGSTOP)
            time.sleep(0.15)          # duration: the pause itself, what the test is about
            lab.driver.send_signal(signal.SIGCONT)
        done = lab.terminal(goal)
        assert done.message == 'succeeded', values(done)
    assert lab.driver_state()[0] == 'ready'
    assert float(lab.bus()['longest_cycle_gap']) >= 0.15
    # A real fault right after is still detected within its timeout plus a margin.
    command(lab.sim, 'freeze 1')
    sent = time.monotonic()
    lab.wait_state('fault', 5.0)
    assert time.monotonic() - sent < 0.1 + 0.4     # stale timeout + hub and process margins
    assert 'q1: feedback stale' in lab.driver_state()[1]['reason']


@pytest.fixture
def production_lab(hub):
    """Return a lab whose trajectory node watches the joint states as it does by default."""
    made = Lab(hub, joint_states_timeout=0.5)
    yield made
    made.close()


def done_at(lab, q1, q2):
    position = lab.client.joint_states[-1].position
    return abs(position[0] - q1) <= 1e-5 and abs(position[1] - q2) <= 1e-5


def moving_goal(lab, q1, q2):
    """Send a goal; return its id once the slides move for it."""
    goal = lab.goal(q1, q2)
    assert lab.until(lambda: 'executing' in lab.client.states(goal))
    assert lab.until(lambda: abs(lab.client.joint_states[-1].velocity[1]) > 0.0, 10.0)
    return goal


def test_a_stalled_trajectory_node_or_driver_keeps_its_goal(production_lab):
    lab = production_lab
    lab.ready()
    # The driver and the trajectory node talk UDP only (config/fastdds_driver_loopback.xml):
    # no reader of theirs is in shared memory, where a stopped process can hold a publish.
    # This process (plain LOCALHOST) has the shared-memory transport: the check sees it.
    import os
    assert any(name.startswith('dds.shm') for name in dds_threads(os.getpid()))
    for process in (lab.driver, lab.trajectory):
        threads = dds_threads(process.pid)
        assert any(name.startswith('dds.udp') for name in threads), threads
        assert not any(name.startswith('dds.shm') for name in threads), threads
    # The trajectory node's own process stalls for 1 s mid-goal (a busy lab PC): when it runs
    # again its joint states are 1 s old. Before, the goal was lost ("joint states lost");
    # now it pauses, the slides hold, and it goes on from where they stand.
    goal = moving_goal(lab, 0.003, 0.045)
    lab.trajectory.send_signal(signal.SIGSTOP)
    time.sleep(1.0)                 # duration: the stall itself, what the test is about
    lab.trajectory.send_signal(signal.SIGCONT)
    done = lab.terminal(goal)
    assert done.message == 'succeeded', values(done)
    assert done_at(lab, 0.003, 0.045)
    # The driver stalls 0.25 s mid-move (shorter than the drives' consumer time, 0.4 s), and
    # the trajectory node calls joint states late after 0.12 s: the goal surely pauses, the
    # slides are told to hold, and it resumes and ends where it was going.
    lab.set_parameters('crossstrip_trajectory', {'joint_states_timeout': 0.12})
    goal = moving_goal(lab, -0.002, 0.025)
    lab.driver.send_signal(signal.SIGSTOP)
    time.sleep(0.25)                # duration: the stall itself, what the test is about
    lab.driver.send_signal(signal.SIGCONT)
    done = lab.terminal(goal)
    assert done.message == 'succeeded', values(done)
    said = [values(s).get('reason', '') for s in lab.client.history(goal)]
    assert any(r.startswith('paused: joint states late: none for ') for r in said), said
    assert any(r.startswith('resumed after ') for r in said), said
    assert done_at(lab, -0.002, 0.025)
    assert lab.driver_state()[0] == 'ready'


def test_a_calibration_rides_through_a_stalled_trajectory_node(production_lab, tmp_path):
    # calibrate as a user runs it, against a trajectory node whose process stalls for 1 s in
    # the middle of the second pose's goal: the goal completes, and the calibration keeps every
    # pose with no try again (before, such a stall aborted the goal and, with it, the run).
    import subprocess
    import sys
    from crossstrip_ros.nodes import qos
    from crossstrip_testing.processes import environment
    from geometry_msgs.msg import PointStamped

    lab = production_lab
    lab.ready()
    tracker = lab.client.node.create_publisher(PointStamped, 'tip_measured', qos.JOINT_STATES)

    def frame():
        msg = PointStamped()
        msg.header.stamp = lab.client.node.get_clock().now().to_msg()
        msg.header.frame_id = 'crossstrip_base'
        msg.point.x, msg.point.z = 0.001, 0.077
        tracker.publish(msg)
    lab.client.node.create_timer(1.0 / 60.0, frame)       # a tracker at 60 Hz
    before = {s.hardware_id for s in lab.client.statuses}
    out = tmp_path / 'lab.csv'
    with open(tmp_path / 'calibrate.log', 'w') as log:
        run = subprocess.Popen(
            [sys.executable, '-m', 'crossstrip_ros.clients.calibrate', '--grid', '1x3',
             '--samples', '5', '--folds', '0', '--out', str(out)],
            env=environment(), stdout=log, stderr=subprocess.STDOUT)
        try:
            def executing():
                return sorted({s.hardware_id for s in lab.client.statuses
                               if s.message == 'executing'} - before)
            assert lab.until(lambda: len(executing()) >= 2, 60.0), \
                (tmp_path / 'calibrate.log').read_text()
            stalled = executing()[1]
            lab.trajectory.send_signal(signal.SIGSTOP)
            mid_goal = lab.client.terminal(stalled) is None
            lab.until(lambda: False, 1.0)   # duration: the stall itself (the tracker goes on)
            lab.trajectory.send_signal(signal.SIGCONT)
            assert lab.until(lambda: run.poll() is not None, 120.0)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
    said = (tmp_path / 'calibrate.log').read_text()
    assert run.returncode == 0, said
    assert said.count('] q1 =') == 3 and 'skipped' not in said and 'again' not in said, said
    # The stall came in the middle of that goal, and the goal succeeded: paused on the gap,
    # or, when the node's first work after the stall was the joint states that came in the
    # meantime, without seeing one (which comes first after SIGCONT is the executor's).
    reasons = [values(s).get('reason', '') for s in lab.client.history(stalled)]
    assert mid_goal and lab.client.terminal(stalled).message == 'succeeded', reasons
    assert (tmp_path / 'lab.yaml').is_file()
