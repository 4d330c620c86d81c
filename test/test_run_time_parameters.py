"""
Run-time parameters, as ``ros2 param set`` sets them: checked by the start-up rules.

Per settable parameter a valid value takes effect and an invalid one is refused with the
reason (leaving the old value); every other parameter is read-only.
"""

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes import driver_node, kinematics_node, trajectory_node
from crossstrip_ros.trajectory.executor import GoalExecutor, Settings
from crossstrip_ros.trajectory.goals import TipGoal
from crossstrip_testing import sdo_writes
import pytest
from rclpy.parameter import Parameter

MODEL = CrossStripModel()

# Settable parameter -> (a valid value, an invalid value, words of the refusal).
TRAJECTORY = {
    'dither_enabled': (False, 'yes', 'type'),
    'dither_amplitude': (0.002, 0.5, 'out of range'),
    'dither_cycles': (2, 1001, 'out of range'),
    'position_tolerance': (1e-5, 0.0, 'out of range'),
    'velocity_tolerance': (1e-3, 2.0, 'out of range'),
    'settle_time': (0.1, -1.0, 'out of range'),
    'goal_timeout': (10.0, 0.0, 'out of range'),
    'joint_states_timeout': (1.0, 100.0, 'out of range'),
    'joint_states_pause': (2.0, -1.0, 'out of range'),
    'ready_wait': (2.0, -1.0, 'out of range'),
    'unreachable_policy': ('nearest', 'closest', "'reject' or 'nearest'"),
    'out_of_plane_tolerance': (0.002, float('nan'), 'out of range'),
    'closed_loop': (True, 1, 'type'),
    'closed_loop_tolerance': (0.0005, 0.0, 'out of range'),
    'closed_loop_iterations': (3, 0, 'out of range'),
    'closed_loop_samples': (30, 0, 'out of range'),
    'closed_loop_timeout': (2.0, 0.0, 'out of range'),
    'closed_loop_outlier': (0.003, 0.0, 'out of range'),
    'tip_path': ('joint', 'curved', "'straight' or 'joint'"),
    'tip_path_fallback': ('reject', 'nearest', "'joint' or 'reject'"),
    'profile_velocity': ([0.02, 0.005], [-0.01, 0.01], 'two positive numbers'),
    'profile_acceleration': ([0.2, 0.3], [0.1], 'two positive numbers'),
    'dither_max_sweep': (0.002, -0.001, 'out of range'),
    'servo_timeout': (0.2, 0.0, 'out of range'),
    'servo_max_speed': (0.005, 2.0, 'out of range'),
}
KINEMATICS = {'backbone_points': (7, 1, 'out of range'),
              'max_rate': (5.0, 0.0, 'out of range')}
DRIVER = {'profile_velocity': ([0.02, 0.005], [-0.01, 0.01], 'q1: velocity must be'),
          'profile_acceleration': ([0.2, 0.3], [0.1], 'one value per joint'),
          'profile_deceleration': ([0.4, 0.5], [0.1, float('inf')], 'q2: deceleration'),
          'state_rate': (50.0, 0.5, 'out of range'),
          'diagnostics_rate': (4.0, 1000.0, 'out of range')}
NODES = {'driver': (driver_node.PARAMETERS, DRIVER),
         'kinematics': (kinematics_node.PARAMETERS, KINEMATICS),
         'trajectory': (trajectory_node.PARAMETERS, TRAJECTORY)}


@pytest.fixture
def trajectory(context):
    node = trajectory_node.TrajectoryNode(context=context)
    yield node
    node.destroy_node()


def set_one(node, name, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


@pytest.mark.parametrize('node_name', sorted(NODES))
def test_exactly_the_documented_parameters_are_settable(node_name):
    specs, settable = NODES[node_name]
    assert {spec.name for spec in specs if not spec.read_only} == set(settable)


def test_every_other_parameter_is_read_only(context, trajectory):
    kinematics = kinematics_node.KinematicsNode(context=context)
    try:
        for node, specs in ((trajectory, trajectory_node.PARAMETERS),
                            (kinematics, kinematics_node.PARAMETERS)):
            for spec in specs:
                if spec.read_only:
                    result = set_one(node, spec.name, spec.default)
                    assert not result.successful, spec.name
                    assert result.reason == f'Trying to set a read-only parameter: {spec.name}.'
    finally:
        kinematics.destroy_node()


@pytest.mark.parametrize('name', sorted(TRAJECTORY))
def test_trajectory_parameter_set_while_running(trajectory, name):
    valid, invalid, refusal = TRAJECTORY[name]
    before = getattr(trajectory.goals.settings, name)
    result = set_one(trajectory, name, invalid)
    assert not result.successful and refusal in result.reason
    assert getattr(trajectory.goals.settings, name) == before
    assert set_one(trajectory, name, valid).successful
    # Lists (one value per joint) are kept as tuples in the settings.
    assert getattr(trajectory.goals.settings, name) == (
        tuple(valid) if isinstance(valid, list) else valid)
    assert trajectory.get_parameter(name).value == valid


def test_new_settings_apply_from_the_next_goal():
    executor = GoalExecutor(MODEL, Settings())
    executor.on_driver_state(True, '', 0.0)
    executor.on_joint_state(0.0, 0.03, 0.0, 0.0, 0.0)
    x, z = MODEL.tip(0.001, 0.03)
    executor.submit(TipGoal('1.0', x, 0.0, z, ''), 0.0)
    executor.reconfigure(Settings(dither_cycles=2, dither_amplitude=0.0005))
    assert len(executor._active.set_points) == 1 + 2 * 5 + 1     # the running goal's plan
    executor.submit(TipGoal('2.0', x, 0.0, z, ''), 0.1)
    points = executor._active.set_points
    assert len(points) == 1 + 2 * 2 + 1
    assert [q1 for q1, _ in points[1:3]] == pytest.approx([0.0015, 0.0005])


@pytest.fixture
def kinematics(rig):
    run = rig('kinematics')
    client = run.client
    publisher = client.publish_joint_state(['q1', 'q2'], [0.0, 0.03], sec=1)
    assert run.until(lambda: publisher.get_subscription_count() > 0)
    client.publish_joint_state(['q1', 'q2'], [0.0, 0.03], sec=2)
    assert run.until(lambda: client.paths)
    return run


def test_backbone_points_set_while_running(kinematics):
    node, client = kinematics.node, kinematics.client
    result = set_one(node, 'backbone_points', 1)
    assert not result.successful and 'out of range' in result.reason
    assert set_one(node, 'backbone_points', 7).successful
    client.publish_joint_state(['q1', 'q2'], [0.002, 0.04], sec=3)
    assert kinematics.until(lambda: client.paths[-1].header.stamp.sec == 3
                            and client.markers[-1].markers[0].header.stamp.sec == 3)
    assert len(client.paths[-1].poses) == 7
    assert len(client.markers[-1].markers[0].points) == 7
    assert (client.paths[-1].poses[-1].pose.position.x,
            client.paths[-1].poses[-1].pose.position.z) == pytest.approx(MODEL.tip(0.002, 0.04))


def test_max_rate_set_while_running(kinematics):
    node, client = kinematics.node, kinematics.client
    result = set_one(node, 'max_rate', 0.0)
    assert not result.successful and 'out of range' in result.reason
    assert set_one(node, 'max_rate', 5.0).successful        # at most one per 0.2 s of stamps

    def last():
        stamp = client.paths[-1].header.stamp
        return stamp.sec, stamp.nanosec

    # backbone is latched with depth 1: wait for each output before the next joint state.
    # (Joints that moved: ones that stand still are published once a second whatever the rate.)
    client.publish_joint_state(['q1', 'q2'], [0.0005, 0.03], sec=10)
    assert kinematics.until(lambda: last() == (10, 0))
    client.publish_joint_state(['q1', 'q2'], [0.001, 0.03], sec=10, nanosec=100_000_000)
    # Absence takes a while to show: at 100 Hz it would be out in a few milliseconds.
    assert not kinematics.until(lambda: last() != (10, 0), timeout=0.5)
    client.publish_joint_state(['q1', 'q2'], [0.002, 0.03], sec=10, nanosec=210_000_000)
    assert kinematics.until(lambda: last() == (10, 210_000_000))
    assert client.paths[-1].poses[-1].pose.position.x == pytest.approx(MODEL.tip(0.002, 0.03)[0])


def test_an_undeclared_name_is_refused_naming_it_and_the_nearest(kinematics):
    # Through the node's own services, as `ros2 param set` calls them; rclpy's words alone
    # were "Invalid access to undeclared parameter(s): []".
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically
    from crossstrip_testing import call

    def request(service_type, **values):
        return service_type.Request(parameters=[
            ParameterMsg(name=name, value=Parameter(name, value=value).get_parameter_value())
            for name, value in values.items()])

    each = call(kinematics, SetParameters, '/crossstrip_kinematics/set_parameters',
                request(SetParameters, backbone_ponits=7, max_rate=5.0, zzz=1))
    assert [(r.successful, r.reason) for r in each.results] == [
        (False, 'backbone_ponits is not a parameter of crossstrip_kinematics; did you mean '
                'backbone_points? (ros2 param list shows its parameters)'),
        (True, ''),
        (False, 'zzz is not a parameter of crossstrip_kinematics (ros2 param list shows its '
                'parameters)')]
    atomic = call(kinematics, SetParametersAtomically,
                  '/crossstrip_kinematics/set_parameters_atomically',
                  request(SetParametersAtomically, max_rate=4.0, max_rte=3.0))
    assert not atomic.result.successful and atomic.result.reason == (
        'max_rte is not a parameter of crossstrip_kinematics; did you mean max_rate? (ros2 '
        'param list shows its parameters)')
    assert kinematics.node.get_parameter('max_rate').value == 5.0      # all or nothing


def test_joints_that_stand_still_are_published_once_a_second(kinematics):
    client = kinematics.client

    def last():
        stamp = client.paths[-1].header.stamp
        return stamp.sec, stamp.nanosec

    client.publish_joint_state(['q1', 'q2'], [0.001, 0.03], sec=20)
    assert kinematics.until(lambda: last() == (20, 0))
    for nanosec in (100_000_000, 500_000_000, 900_000_000):    # the same joints: held
        client.publish_joint_state(['q1', 'q2'], [0.001, 0.03], sec=20, nanosec=nanosec)
    assert not kinematics.until(lambda: last() != (20, 0), timeout=0.5)
    client.publish_joint_state(['q1', 'q2'], [0.001, 0.03], sec=21, nanosec=10_000_000)
    assert kinematics.until(lambda: last() == (21, 10_000_000))     # a second on: again
    client.publish_joint_state(['q1', 'q2'], [0.0011, 0.03], sec=21, nanosec=50_000_000)
    assert kinematics.until(lambda: last() == (21, 50_000_000))     # moved: at max_rate


@pytest.fixture
def driver(rig):
    return rig('driver').ready()


def test_driver_read_only_parameters(driver):
    for spec in driver_node.PARAMETERS:
        if spec.read_only:
            result = set_one(driver.node, spec.name, spec.default)
            assert result.reason == f'Trying to set a read-only parameter: {spec.name}.'


@pytest.mark.parametrize('name, index', [('profile_velocity', od.PROFILE_VELOCITY),
                                         ('profile_acceleration', od.PROFILE_ACCELERATION),
                                         ('profile_deceleration', od.PROFILE_DECELERATION)])
def test_driver_profile_set_while_running_is_written_to_the_drives(driver, name, index):
    valid, invalid, refusal = DRIVER[name]
    written = [len(sdo_writes(driver.recorder, node_id)) for node_id in (1, 2)]
    result = set_one(driver.node, name, invalid)
    assert not result.successful and refusal in result.reason
    assert [len(sdo_writes(driver.recorder, node_id)) for node_id in (1, 2)] == written
    assert set_one(driver.node, name, valid).successful
    for node_id, drive, value, before in zip((1, 2), driver.drives, valid, written):
        counts = round(value * 1e6)               # counts per metre: 1e6
        assert drive.value(index) == counts       # the write was answered before the reply
        # The recorder hears the frames on a thread of its own, maybe later on a busy machine.
        assert driver.until(
            lambda: (index, 0, counts) in sdo_writes(driver.recorder, node_id)[before:])
    # And the drives move by it: a q2 move at the new profile still ends where commanded.
    driver.client.send_joints(['q1', 'q2'], [0.0, 0.04])
    assert driver.until(lambda: driver.client.joint_states and list(
        driver.client.joint_states[-1].position) == pytest.approx([0.0, 0.04], abs=1e-9),
        timeout=20.0)


@pytest.mark.parametrize('name, topic', [('state_rate', 'joint_states'),
                                         ('diagnostics_rate', 'diagnostics')])
def test_driver_rates_set_while_running(driver, name, topic):
    valid, invalid, refusal = DRIVER[name]
    result = set_one(driver.node, name, invalid)
    assert not result.successful and refusal in result.reason
    assert set_one(driver.node, name, valid).successful
    # The new rate on the topic, by the messages' stamps over a second of bus time.
    received = getattr(driver.client, topic)
    driver.for_bus_time(0.3)           # what was on the way at the old rate has come
    start = len(received)
    driver.for_bus_time(1.5 if name == 'state_rate' else 2.5)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
              for s in list(received)[start:]]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    if name == 'state_rate':
        assert 35.0 < rate < 60.0, rate                 # 50 Hz
    else:
        assert 3.0 < rate < 5.0, rate                   # 4 Hz, the drives at rest


@pytest.mark.parametrize('name, value, refusal', [
    ('profile_velocity', [5.0, 5.0], 'q1: velocity must be at most 1.0 m/s, got 5.0'),
    ('profile_velocity', [0.01, 0.5], "q2: profile_velocity 0.5 exceeds the drive's 0x607F max "
                                      'profile velocity (0.2 in SI units)'),
    ('profile_acceleration', [1000.0, 1000.0], 'q1: acceleration must be at most 100.0 m/s^2'),
    ('profile_deceleration', [8.0, 0.1], "q1: profile_deceleration 8 exceeds the drive's "
                                         '0x60C6 max deceleration (5 in SI units)'),
])
def test_driver_profile_beyond_a_sane_range_or_the_drives_maxima_is_refused_unwritten(
        driver, name, value, refusal):
    written = [len(sdo_writes(driver.recorder, node_id)) for node_id in (1, 2)]
    configs = [axis.config for axis in driver.master.axes]
    values = list(driver.node.values[name])
    result = set_one(driver.node, name, value)
    assert not result.successful and refusal in result.reason, result.reason
    driver.for_bus_time(0.1)
    assert [len(sdo_writes(driver.recorder, node_id)) for node_id in (1, 2)] == written
    assert [axis.config for axis in driver.master.axes] == configs
    assert list(driver.node.values[name]) == values


def test_a_profile_that_one_drive_does_not_take_leaves_both_as_they_were(driver):
    # q2 falls off the bus: its writes time out, q1 (written first) is written back.
    before = list(driver.node.values['profile_velocity'])
    driver.inject(1, lambda drive, now: setattr(drive.faults, 'disconnected', True))
    result = set_one(driver.node, 'profile_velocity', [0.015, 0.015])
    assert not result.successful
    assert result.reason.startswith('writing the profile to the drives failed: q2: ')
    assert 'the old profile is kept' in result.reason
    assert list(driver.node.values['profile_velocity']) == before
    assert [axis.config.velocity for axis in driver.master.axes] == before
    assert driver.drives[0].value(od.PROFILE_VELOCITY) == round(before[0] * 1e6)

    def last_two():
        return [value for index, _, value in sdo_writes(driver.recorder, 1)
                if index == od.PROFILE_VELOCITY][-2:]
    # The new, then the old again (the recorder hears the frames on a thread of its own).
    assert driver.until(lambda: last_two() == [15000, round(before[0] * 1e6)]), last_two()


def test_a_profile_beyond_the_drives_maximum_stops_the_driver_at_start(rig):
    from crossstrip_ros.nodes.process import StartupError
    setup = rig('driver', parameters={'profile_velocity': [0.3, 0.01]})
    assert setup.until(lambda: setup.node.failure is not None, 10.0)
    assert isinstance(setup.node.failure, StartupError)
    assert str(setup.node.failure) == ("q1: profile_velocity 0.3 exceeds the drive's 0x607F max "
                                       'profile velocity (0.2 in SI units); lower the parameter')


def _drives_hold(driver, index, counts):
    return [drive.value(index) for drive in driver.drives] == counts


def test_a_profile_write_that_times_out_and_lands_later_is_written_back(driver):
    # q2's worker is busy with slow reads when the write is queued: the parameter call gives
    # up while the write runs, and the write lands after "the old profile is kept" was said.
    before = list(driver.node.values['profile_velocity'])
    old_counts = [round(v * 1e6) for v in before]
    q2 = driver.master.axes[1]
    driver.inject(1, lambda drive, now: setattr(drive.faults, 'sdo_delay', 0.2))
    reads = [q2.read_object(0x1000) for _ in range(6)]          # 1.2 s of the worker's time
    result = set_one(driver.node, 'profile_velocity', [0.015, 0.015])   # 1.5 s deadline
    assert not result.successful and 'q2: no answer within 1.5 s' in result.reason, \
        result.reason
    assert 'the old profile is kept' in result.reason
    assert all(read.result(5.0) for read in reads)
    # The write landed (0.015 on q2), then the old profile went back: the drives, the axes
    # and the parameters agree again.
    assert driver.until(lambda: (od.PROFILE_VELOCITY, 0, 15000) in sdo_writes(
        driver.recorder, 2), 5.0)
    assert driver.until(lambda: _drives_hold(driver, od.PROFILE_VELOCITY, old_counts) and [
        value for index, _, value in sdo_writes(driver.recorder, 2)
        if index == od.PROFILE_VELOCITY][-1] == old_counts[1], 5.0)
    assert [axis.config.velocity for axis in driver.master.axes] == before
    assert list(driver.node.values['profile_velocity']) == before


def test_a_stop_is_not_held_up_by_a_profile_write_to_a_drive_that_stopped_answering(driver):
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from trajectory_msgs.msg import JointTrajectory

    client = driver.client.node.create_client(SetParameters,
                                              '/crossstrip_driver/set_parameters')
    assert driver.until(client.service_is_ready, 5.0)
    driver.client.send_joints(['q2'], [0.050])                  # 15 mm at 20 mm/s
    assert driver.until(lambda: driver.client.joint_states and
                        driver.client.joint_states[-1].velocity[1] >= 0.019, 5.0)
    driver.inject(1, lambda drive, now: setattr(drive.faults, 'deaf_objects',
                                                {od.PROFILE_VELOCITY}))
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                           double_array_value=[0.015, 0.015])
    answer = client.call_async(SetParameters.Request(parameters=[
        ParameterMsg(name='profile_velocity', value=value)]))
    driver.until(lambda: False, 0.1)       # window: the write gets under way, waiting for q2
    at_stop = driver.drives[1].slide_position
    driver.client.joint_trajectory.publish(JointTrajectory())
    # Braked on the profile deceleration (0.5 m/s^2: 0.4 mm from 20 mm/s) within a few cycles;
    # before, the stop waited behind the parameter call and the slide ran on to its target.
    assert driver.until(lambda: driver.drives[1].velocity_actual == 0.0, 3.0)
    assert driver.drives[1].slide_position - at_stop < 1500, \
        driver.drives[1].slide_position - at_stop
    assert driver.until(answer.done, 5.0) and not answer.result().results[0].successful
