<?xml version="1.0"?>
<!--
  Turtlebot 2 (Kobuki base, hexagon stack, Kinect v1) built from primitives.

  One source of truth: PyBullet loads this file for collisions and sim.robot
  parses the same <visual> elements to build the render meshes.
  Frames: base_link is the footprint (on the floor, x forward, z up);
  camera_optical is the Kinect colour camera in the OpenCV optical frame
  (z forward = base x, x right = base -y, y down = base -z), 0.50 m above the floor.
  Heights (floor = 0): Kobuki shell 0.015-0.105 (d = 0.354), plates at
  0.130/0.185/0.405 (bottom faces), Kinect bar centre 0.500.
-->
<robot name="turtlebot2">
  <material name="kobuki_grey"><color rgba="0.18 0.18 0.19 1"/></material>
  <material name="tyre"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="caster"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="plate"><color rgba="0.08 0.08 0.08 1"/></material>
  <material name="aluminium"><color rgba="0.75 0.75 0.77 1"/></material>
  <material name="kinect_black"><color rgba="0.03 0.03 0.03 1"/></material>

  <!-- Kobuki base: footprint frame on the floor, shell 1.5 cm above it -->
  <link name="base_link">
    <!-- inertial origin at the link frame: PyBullet places a base by its inertial frame -->
    <inertial><mass value="2.4"/><inertia ixx="0.019" ixy="0" ixz="0" iyy="0.019" iyz="0" izz="0.036"/></inertial>
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.177" length="0.09"/></geometry><material name="kobuki_grey"/></visual>
    <collision><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.177" length="0.09"/></geometry></collision>
  </link>

  <!-- drive wheels: radius 0.035, track 0.23 -->
  <link name="wheel_left_link">
    <inertial><mass value="0.1"/><inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00004" iyz="0" izz="0.00006"/></inertial>
    <visual><geometry><cylinder radius="0.035" length="0.021"/></geometry><material name="tyre"/></visual>
    <collision><geometry><cylinder radius="0.035" length="0.021"/></geometry></collision>
  </link>
  <joint name="wheel_left_joint" type="fixed">
    <parent link="base_link"/><child link="wheel_left_link"/><origin xyz="0 0.115 0.035" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <link name="wheel_right_link">
    <inertial><mass value="0.1"/><inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00004" iyz="0" izz="0.00006"/></inertial>
    <visual><geometry><cylinder radius="0.035" length="0.021"/></geometry><material name="tyre"/></visual>
    <collision><geometry><cylinder radius="0.035" length="0.021"/></geometry></collision>
  </link>
  <joint name="wheel_right_joint" type="fixed">
    <parent link="base_link"/><child link="wheel_right_link"/><origin xyz="0 -0.115 0.035" rpy="-1.5707963267948966 0 0"/>
  </joint>

  <!-- casters -->
  <link name="caster_front_link">
    <inertial><mass value="0.01"/><inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <visual><geometry><sphere radius="0.0125"/></geometry><material name="caster"/></visual>
    <collision><geometry><sphere radius="0.0125"/></geometry></collision>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/><child link="caster_front_link"/><origin xyz="0.115 0 0.0125"/>
  </joint>
  <link name="caster_back_link">
    <inertial><mass value="0.01"/><inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <visual><geometry><sphere radius="0.0125"/></geometry><material name="caster"/></visual>
    <collision><geometry><sphere radius="0.0125"/></geometry></collision>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/><child link="caster_back_link"/><origin xyz="-0.135 0 0.0125"/>
  </joint>

  <!-- bottom plate (0.130-0.136) on four short standoffs from the Kobuki top (0.105) -->
  <link name="plate_bottom_link">
    <inertial><mass value="0.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.004"/></inertial>
    <visual><geometry><cylinder radius="0.16" length="0.006"/></geometry><material name="plate"/></visual>
    <visual><origin xyz="0.11 0.082 -0.0155"/><geometry><cylinder radius="0.006" length="0.025"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="0.11 -0.082 -0.0155"/><geometry><cylinder radius="0.006" length="0.025"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.065 0.12 -0.0155"/><geometry><cylinder radius="0.006" length="0.025"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.065 -0.12 -0.0155"/><geometry><cylinder radius="0.006" length="0.025"/></geometry><material name="aluminium"/></visual>
    <collision><geometry><cylinder radius="0.16" length="0.006"/></geometry></collision>
  </link>
  <joint name="plate_bottom_joint" type="fixed">
    <parent link="base_link"/><child link="plate_bottom_link"/><origin xyz="0.01 0 0.133"/>
  </joint>

  <!-- middle plate (0.185-0.191) on 0.049 m standoffs -->
  <link name="plate_middle_link">
    <inertial><mass value="0.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.004"/></inertial>
    <visual><geometry><cylinder radius="0.16" length="0.006"/></geometry><material name="plate"/></visual>
    <visual><origin xyz="0.05364 0.12 -0.0275"/><geometry><cylinder radius="0.006" length="0.049"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="0.05364 -0.12 -0.0275"/><geometry><cylinder radius="0.006" length="0.049"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.05636 0.12 -0.0275"/><geometry><cylinder radius="0.006" length="0.049"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.05636 -0.12 -0.0275"/><geometry><cylinder radius="0.006" length="0.049"/></geometry><material name="aluminium"/></visual>
    <collision><geometry><cylinder radius="0.16" length="0.006"/></geometry></collision>
  </link>
  <joint name="plate_middle_joint" type="fixed">
    <parent link="base_link"/><child link="plate_middle_link"/><origin xyz="-0.01364 0 0.188"/>
  </joint>

  <!-- top plate (0.405-0.411) on 0.214 m standoffs -->
  <link name="plate_top_link">
    <inertial><mass value="0.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.004"/></inertial>
    <visual><geometry><cylinder radius="0.16" length="0.006"/></geometry><material name="plate"/></visual>
    <visual><origin xyz="0.05364 0.12 -0.110"/><geometry><cylinder radius="0.006" length="0.214"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="0.05364 -0.12 -0.110"/><geometry><cylinder radius="0.006" length="0.214"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.05636 0.12 -0.110"/><geometry><cylinder radius="0.006" length="0.214"/></geometry><material name="aluminium"/></visual>
    <visual><origin xyz="-0.05636 -0.12 -0.110"/><geometry><cylinder radius="0.006" length="0.214"/></geometry><material name="aluminium"/></visual>
    <collision><geometry><cylinder radius="0.16" length="0.006"/></geometry></collision>
    <collision><origin xyz="0 0 -0.110"/><geometry><cylinder radius="0.14" length="0.214"/></geometry></collision>
  </link>
  <joint name="plate_top_joint" type="fixed">
    <parent link="base_link"/><child link="plate_top_link"/><origin xyz="-0.01364 0 0.408"/>
  </joint>

  <!-- Kinect v1 at the front of the top plate: bar 0.07 x 0.28 x 0.05 (centre 0.50 m), neck, base -->
  <link name="kinect_link">
    <inertial><origin xyz="0 0 -0.03"/><mass value="0.56"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.004"/></inertial>
    <visual><geometry><box size="0.07 0.28 0.05"/></geometry><material name="kinect_black"/></visual>
    <visual><origin xyz="0 0 -0.0445"/><geometry><cylinder radius="0.012" length="0.039"/></geometry><material name="kinect_black"/></visual>
    <visual><origin xyz="0 0 -0.0765"/><geometry><box size="0.07 0.10 0.025"/></geometry><material name="kinect_black"/></visual>
    <collision><geometry><box size="0.07 0.28 0.05"/></geometry></collision>
    <collision><origin xyz="0 0 -0.0765"/><geometry><box size="0.07 0.10 0.025"/></geometry></collision>
  </link>
  <joint name="kinect_joint" type="fixed">
    <parent link="plate_top_link"/><child link="kinect_link"/><origin xyz="0.12364 0 0.092"/>
  </joint>

  <!-- colour camera on the bar's front face, 12.5 mm right of centre; OpenCV optical frame -->
  <link name="camera_optical">
    <inertial><mass value="0.001"/><inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0000001" iyz="0" izz="0.0000001"/></inertial>
  </link>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="kinect_link"/><child link="camera_optical"/><origin xyz="0.035 -0.0125 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
</robot>
