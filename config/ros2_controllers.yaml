# ros2_control for the crossstrip robot through JointStateTopicSystem (doc/ros2_control.md):
# joint_trajectory_controller on the slides' position interfaces. The hardware is our driver,
# reached through joint_command (set-points) and joint_states (feedback); see
# urdf/crossstrip.urdf.xacro with use_ros2_control:=true.
#
# No joint_state_broadcaster: it would publish joint_states beside the driver, on the topic the
# hardware interface reads. Remap it (e.g. to controller_joint_states) if you want it.
controller_manager:
  ros__parameters:
    update_rate: 100                  # Hz: the driver's state_rate
    joint_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController

joint_trajectory_controller:
  ros__parameters:
    joints: [q1, q2]
    command_interfaces: [position]
    state_interfaces: [position, velocity]
    # The slides are profile-position drives: each set-point is chased on the drive's own
    # ramp. Measured through a stand-in for JointStateTopicSystem (doc/ros2_control.md): the
    # slides trail the stream by 36-46 ms and keep to it within 15-32 um once that delay is
    # taken out; they rest within 2 um of the last command.
    allow_partial_joints_goal: false
    open_loop_control: false
    constraints:
      stopped_velocity_tolerance: 0.0002      # m/s
      goal_time: 1.0                          # s a goal may take beyond its last point
      q1: {trajectory: 0.0005, goal: 0.00002}
      q2: {trajectory: 0.0005, goal: 0.00002}
