"""
Start crossstrip_ros: the hardware set-up, the simulated drives as processes, or the testbed.

  ros2 launch crossstrip_ros crossstrip.launch.py                       # real slides
  ros2 launch crossstrip_ros crossstrip.launch.py params_file:=/path/lab.yaml
  ros2 launch crossstrip_ros crossstrip.launch.py sim:=true             # slide_sim + 3 nodes
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true         # all in one process
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true namespace:=left frame_prefix:=left/
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true record:=session.mcap
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true live_view:=true  # Foxglove
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true robot_description:=true  # URDF, tf
  ros2 launch crossstrip_ros crossstrip.launch.py sim:=true autostart:=false  # lifecycle events

``sim:=true`` starts a python-can-remote hub on 127.0.0.1:``hub_port``, ``slide_sim`` on it
and the driver, kinematics and trajectory nodes as separate processes, the driver on the hub
(``can_interface: remote``). Logs carry no ANSI colour codes unless ``colorized_output:=1``
(they are often redirected to files). ``namespace`` puts every node and topic of one robot
under it, ``frame_prefix`` is put before ``crossstrip_base`` in every frame: two robots on one
graph (doc/driver.md, *Two robots*). The driver is a lifecycle node: with ``autostart:=true``
(the default) it configures and activates itself; with ``autostart:=false`` this launch drives
it through configure and activate by lifecycle events, as the ros2/demos lifecycle launch
does (doc/driver.md, *Lifecycle*).
"""

import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, ExecuteProcess, LogInfo, \
    RegisterEventHandler, SetEnvironmentVariable, TimerAction
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import Command, LaunchConfiguration, PathJoinSubstitution, \
    PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

PACKAGE = 'crossstrip_ros'
# s the hub and slide_sim run on after a Ctrl-C, which ros2 launch sends every process at
# once: the driver's shutdown stop (a quick stop, the disable, NMT) needs the bus and the
# drives for up to about 0.7 s; without it the driver recorded an unclean stop and the next
# start was not homed.
LINGER = '2.0'


def lifecycle_events(driver, condition):
    """
    Return the actions that take ``driver`` through configure and activate, under condition.

    As the ros2/demos lifecycle launch does: configure is asked at once (launch_ros waits for
    the node's change_state service); once the node is inactive, activate.
    """
    return [
        RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=driver, goal_state='inactive',
            entities=[
                LogInfo(msg='crossstrip_driver configured (inactive): activating'),
                EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(driver),
                                            transition_id=Transition.TRANSITION_ACTIVATE)),
            ]), condition=condition),
        EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(driver),
                                    transition_id=Transition.TRANSITION_CONFIGURE),
                  condition=condition),
    ]


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    testbed = LaunchConfiguration('testbed')
    sim = LaunchConfiguration('sim')
    hub_port = LaunchConfiguration('hub_port')
    hub_url = ['ws://127.0.0.1:', hub_port, '/']
    namespace = LaunchConfiguration('namespace')
    frames = {'base_frame': [LaunchConfiguration('frame_prefix'), 'crossstrip_base']}

    def when(expression):
        return IfCondition(PythonExpression(expression))

    hardware = when(["'", testbed, "' != 'true' and '", sim, "' != 'true'"])
    simulated = when(["'", sim, "' == 'true' and '", testbed, "' != 'true'"])
    not_testbed = when(["'", testbed, "' != 'true'"])
    record = LaunchConfiguration('record')
    recording = when(["'", record, "' != ''"])
    # The URDF (doc/robot_description.md), its links under frame_prefix as our frames are.
    description = ParameterValue(Command([
        'xacro ', PathJoinSubstitution([FindPackageShare(PACKAGE), 'urdf',
                                        'crossstrip.urdf.xacro']),
        ' prefix:=', LaunchConfiguration('frame_prefix'), ' namespace:=', namespace,
        ' use_ros2_control:=', LaunchConfiguration('use_ros2_control')]),
        value_type=str)
    autostart = LaunchConfiguration('autostart')
    # The driver taken through its transitions by this launch (autostart:=false).
    hardware_by_events = when(["'", testbed, "' != 'true' and '", sim, "' != 'true' and '",
                               autostart, "' != 'true'"])
    simulated_by_events = when(["'", sim, "' == 'true' and '", testbed, "' != 'true' and '",
                                autostart, "' != 'true'"])
    # A lifecycle node either way: with autostart it takes its transitions itself.
    driver = LifecycleNode(package=PACKAGE, executable='driver', name='crossstrip_driver',
                           namespace=namespace, output='screen',
                           parameters=[params_file, {'autostart': autostart}],
                           condition=hardware)
    sim_driver = LifecycleNode(package=PACKAGE, executable='driver', name='crossstrip_driver',
                               namespace=namespace, output='screen',
                               parameters=[params_file, {'can_interface': 'remote',
                                                         'can_channel': hub_url,
                                                         'autostart': autostart}],
                               condition=simulated)
    nodes = [
        driver,
        Node(package=PACKAGE, executable='kinematics', name='crossstrip_kinematics',
             namespace=namespace, parameters=[params_file, frames], output='screen',
             condition=not_testbed),
        Node(package=PACKAGE, executable='trajectory', name='crossstrip_trajectory',
             namespace=namespace, parameters=[params_file, frames], output='screen',
             condition=not_testbed),
        Node(package=PACKAGE, executable='testbed', namespace=namespace,
             parameters=[params_file, frames], output='screen',
             condition=IfCondition(testbed)),
        # The session into an MCAP file beside whichever set-up (doc/recording.md).
        Node(package=PACKAGE, executable='record', name='crossstrip_record',
             namespace=namespace, parameters=[params_file], output='screen',
             arguments=['--out', record], condition=recording),
        # The topics to Foxglove on 127.0.0.1:live_view_port (doc/recording.md).
        Node(package=PACKAGE, executable='live_view', name='crossstrip_live_view',
             namespace=namespace, parameters=[params_file], output='screen',
             arguments=['--port', LaunchConfiguration('live_view_port')],
             condition=IfCondition(LaunchConfiguration('live_view'))),
        # The robot description on robot_description, the slides' tf from joint_states.
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             namespace=namespace, output='screen',
             parameters=[{'robot_description': description}],
             condition=IfCondition(LaunchConfiguration('robot_description'))),
    ]
    # Our quiet wrapper of python-can-remote's server (its own main logs at DEBUG).
    hub = ExecuteProcess(
        cmd=[sys.executable, '-m', 'crossstrip_ros.slide_sim.hub', '--channel', 'crossstrip',
             '--port', hub_port, '--linger', LINGER], output='screen', condition=simulated)
    # The hub listens within a second; the drives and the driver connect to it after.
    on_hub = TimerAction(period=1.5, actions=[
        Node(package=PACKAGE, executable='slide_sim', output='screen', condition=simulated,
             arguments=['--interface', 'remote', '--channel', hub_url, '--linger', LINGER]),
        sim_driver,
        *lifecycle_events(sim_driver, simulated_by_events),
    ])
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', description='parameter YAML for every node (ros__parameters)',
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), 'config',
                                                'crossstrip.yaml'])),
        DeclareLaunchArgument(
            'testbed', default_value='false',
            description='true: simulated drives and all nodes in one process (testbed)'),
        DeclareLaunchArgument(
            'sim', default_value='false',
            description='true: slide_sim and the three nodes as processes on a loopback hub'),
        DeclareLaunchArgument('hub_port', default_value='29536',
                              description='port of the loopback CAN hub (sim:=true)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description="one robot's namespace (nodes and topics), e.g. left"),
        DeclareLaunchArgument('frame_prefix', default_value='',
                              description='put before crossstrip_base in every frame, e.g. '
                                          "'left/'"),
        DeclareLaunchArgument('colorized_output', default_value='0',
                              description="1: ANSI colours in the nodes' logs"),
        DeclareLaunchArgument('record', default_value='',
                              description='an MCAP file: record the session into it (record)'),
        DeclareLaunchArgument('live_view', default_value='false',
                              description='true: serve the topics to Foxglove (live_view)'),
        DeclareLaunchArgument('live_view_port', default_value='8765',
                              description="live_view's port on 127.0.0.1"),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='true: the driver configures and activates itself; '
                                          'false: by lifecycle events from this launch'),
        DeclareLaunchArgument('robot_description', default_value='false',
                              description='true: robot_state_publisher with the URDF '
                                          '(urdf/crossstrip.urdf.xacro)'),
        DeclareLaunchArgument('use_ros2_control', default_value='false',
                              description="true: the URDF's <ros2_control> block for "
                                          'JointStateTopicSystem (doc/ros2_control.md)'),
        SetEnvironmentVariable('RCUTILS_COLORIZED_OUTPUT',
                               LaunchConfiguration('colorized_output')),
        *nodes,
        *lifecycle_events(driver, hardware_by_events),
        hub,
        on_hub,
    ])
