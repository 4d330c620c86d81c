"""
Start crossstrip_ros: the hardware set-up (driver + kinematics + trajectory) or the testbed.

  ros2 launch crossstrip_ros crossstrip.launch.py                       # real slides
  ros2 launch crossstrip_ros crossstrip.launch.py params_file:=/path/lab.yaml
  ros2 launch crossstrip_ros crossstrip.launch.py testbed:=true         # simulated drives
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'crossstrip_ros'


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    testbed = LaunchConfiguration('testbed')
    hardware = [
        Node(package=PACKAGE, executable=executable, name=name, parameters=[params_file],
             output='screen', emulate_tty=True, condition=UnlessCondition(testbed))
        for executable, name in (('driver', 'crossstrip_driver'),
                                 ('kinematics', 'crossstrip_kinematics'),
                                 ('trajectory', 'crossstrip_trajectory'))
    ]
    simulated = Node(package=PACKAGE, executable='testbed', parameters=[params_file],
                     output='screen', emulate_tty=True, condition=IfCondition(testbed))
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', description='parameter YAML for every node (ros__parameters)',
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), 'config',
                                                'crossstrip.yaml'])),
        DeclareLaunchArgument(
            'testbed', default_value='false',
            description='true: simulated drives and all nodes in one process (testbed)'),
        *hardware,
        simulated,
    ])
