<?xml version="1.0"?>
<!--
  The crossed-elastic-strip robot (Remirez & Webster, DSCC 2015) for robot_state_publisher,
  RViz's RobotModel, MoveIt and ros2_control (doc/robot_description.md).

  What is here: the base (the frame crossstrip_base, z along the straight robot, the bending
  plane x-z), and the two slides as prismatic joints, q1 (the strip's insertion) and q2 (the
  crossover disc's position), with the limits the driver and the trajectory node use. What is
  not: the backbone. It bends with both joints at once (a closed-form curve, not a chain of
  rigid links), so the kinematics node draws it (backbone, backbone_markers) in the same frame.
  The slides' carriages are drawn under the base at nominal places (boxes): where they sit in a
  given actuation unit is not modelled.

  Arguments (xacro crossstrip.urdf.xacro name:=value):
    prefix           put before every link name (robot_state_publisher's frame_prefix does the
                     same for tf; our nodes' frame_prefix), e.g. left/
    namespace        the robot's namespace, for the ros2_control topics, e.g. left
    q1_name, q2_name the joint names (the driver's joint_names)
    q1_limits, q2_limits             the joint limits as the nodes' parameters give them, e.g.
                                     "[-0.004, 0.004]" (m); or each end alone:
    q1_min, q1_max, q2_min, q2_max   (used where q1_limits / q2_limits is not given)
    velocity         the slides' velocity limit (m/s; the driver's profile_velocity)
    use_ros2_control true: a <ros2_control> block for JointStateTopicSystem on our topics
-->
<robot name="crossstrip" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:arg name="namespace" default=""/>
  <xacro:arg name="q1_name" default="q1"/>
  <xacro:arg name="q2_name" default="q2"/>
  <xacro:arg name="q1_min" default="-0.004"/>
  <xacro:arg name="q1_max" default="0.004"/>
  <xacro:arg name="q2_min" default="0.02"/>
  <xacro:arg name="q2_max" default="0.05"/>
  <xacro:arg name="q1_limits" default=""/>
  <xacro:arg name="q2_limits" default=""/>
  <xacro:arg name="velocity" default="0.01"/>
  <xacro:arg name="use_ros2_control" default="false"/>

  <xacro:property name="prefix" value="$(arg prefix)"/>
  <!-- "[low, high]" as a parameter file writes it, else the two ends. -->
  <xacro:property name="q1_range" value="${[float(v) for v in '$(arg q1_limits)'.strip('[] ').split(',')] if '$(arg q1_limits)'.strip() else [float('$(arg q1_min)'), float('$(arg q1_max)')]}"/>
  <xacro:property name="q2_range" value="${[float(v) for v in '$(arg q2_limits)'.strip('[] ').split(',')] if '$(arg q2_limits)'.strip() else [float('$(arg q2_min)'), float('$(arg q2_max)')]}"/>
  <xacro:property name="namespace" value="$(arg namespace)"/>
  <!-- '' -> /joint_command; left -> /left/joint_command -->
  <xacro:property name="topics" value="${'/' + namespace.strip('/') if namespace.strip('/') else ''}"/>
  <!-- The sheath's root as drawn at the base (m); the rest of it is the markers'. -->
  <xacro:property name="sheath_outer_diameter" value="0.0045"/>

  <material name="housing"><color rgba="0.55 0.57 0.6 1.0"/></material>
  <material name="carriage"><color rgba="0.85 0.45 0.1 1.0"/></material>

  <link name="${prefix}crossstrip_base">
    <visual>
      <!-- The actuation unit's top plate, under the base frame. -->
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.01"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0025" rpy="0 0 0"/>
      <geometry><cylinder radius="${sheath_outer_diameter / 2}" length="0.005"/></geometry>
      <material name="housing"/>
    </visual>
  </link>

  <xacro:macro name="slide" params="name lower upper x">
    <link name="${prefix}${name}_carriage">
      <visual>
        <geometry><box size="0.008 0.012 0.006"/></geometry>
        <material name="carriage"/>
      </visual>
    </link>
    <!-- Along -z under the base: a positive joint value pushes toward the robot (+z). -->
    <joint name="${name}" type="prismatic">
      <parent link="${prefix}crossstrip_base"/>
      <child link="${prefix}${name}_carriage"/>
      <origin xyz="${x} 0 -0.04" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${lower}" upper="${upper}" velocity="$(arg velocity)" effort="0"/>
    </joint>
  </xacro:macro>

  <xacro:slide name="$(arg q1_name)" lower="${q1_range[0]}" upper="${q1_range[1]}" x="-0.01"/>
  <xacro:slide name="$(arg q2_name)" lower="${q2_range[0]}" upper="${q2_range[1]}" x="0.01"/>

  <xacro:if value="$(arg use_ros2_control)">
    <!-- ros2_control through our topics (doc/ros2_control.md): a Python driver cannot be a
         hardware interface, JointStateTopicSystem talks to it. The threshold -1 sends every
         command (its default 1e-5 holds back a command that equals the state). -->
    <ros2_control name="${prefix}crossstrip" type="system">
      <hardware>
        <plugin>joint_state_topic_hardware_interface/JointStateTopicSystem</plugin>
        <param name="joint_commands_topic">${topics}/joint_command</param>
        <param name="joint_states_topic">${topics}/joint_states</param>
        <param name="trigger_joint_command_threshold">-1</param>
      </hardware>
      <joint name="$(arg q1_name)">
        <command_interface name="position">
          <param name="min">${q1_range[0]}</param>
          <param name="max">${q1_range[1]}</param>
        </command_interface>
        <state_interface name="position"/>
        <state_interface name="velocity"/>
      </joint>
      <joint name="$(arg q2_name)">
        <command_interface name="position">
          <param name="min">${q2_range[0]}</param>
          <param name="max">${q2_range[1]}</param>
        </command_interface>
        <state_interface name="position"/>
        <state_interface name="velocity"/>
      </joint>
    </ros2_control>
  </xacro:if>
</robot>
