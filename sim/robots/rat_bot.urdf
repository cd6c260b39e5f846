<?xml version="1.0"?>
<!--
  rat_bot: a small differential-drive robot sized like a ROS education robot.
  Chassis 0.20 m across (0.255 m over the wheels), two driven wheels of radius 0.04 m on an
  axle 0.23 m long, one ball caster behind. The base_link frame sits on the wheel axle,
  0.04 m above the floor; x points forward, z up. Sensor mounts are massless-looking fixed
  links with no collision shape, so the LiDAR and camera never see the robot itself.
  The chassis plate sits 0.065 m above the floor, so the robot clears the 0.025 m road
  bumpers even when its caster is on a bar and the front pitches down (by asin(0.025/0.085)
  = 17 deg). The wheels collide as spheres of the wheel radius: Bullet's cylinder contact
  chatters when rolling on a plane (a vibration of ~9 m/s^2 on flat floor), a sphere rolls
  smoothly.
-->
<robot name="rat_bot">
  <material name="body"><color rgba="0.15 0.35 0.75 1"/></material>
  <material name="tyre"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="sensor"><color rgba="0.2 0.2 0.2 1"/></material>
  <material name="lens"><color rgba="0.9 0.9 0.2 1"/></material>

  <link name="base_link">
    <inertial>
      <!-- a low battery pack behind the axle: even pitched onto its nose (36 deg) the
           centre of mass stays behind the wheels, so the robot rights itself -->
      <origin xyz="-0.035 0 0.025"/>
      <mass value="1.4"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.0045" iyz="0" izz="0.007"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055"/>
      <geometry><cylinder radius="0.10" length="0.06"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055"/>
      <geometry><cylinder radius="0.10" length="0.06"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="0.08"/>
      <inertia ixx="3.6e-5" ixy="0" ixz="0" iyy="6.4e-5" iyz="0" izz="3.6e-5"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.04" length="0.025"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.115 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="0.08"/>
      <inertia ixx="3.6e-5" ixy="0" ixz="0" iyy="6.4e-5" iyz="0" izz="3.6e-5"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.04" length="0.025"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.115 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="caster_link">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="3e-6" ixy="0" ixz="0" iyy="3e-6" iyz="0" izz="3e-6"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="sensor"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_link"/>
    <origin xyz="-0.085 0 -0.02"/>
  </joint>

  <link name="lidar_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.035" length="0.035"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="lidar_joint" type="fixed">
    <parent link="base_link"/>
    <child link="lidar_link"/>
    <origin xyz="0 0 0.1025"/>
  </joint>

  <link name="camera_link">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="-0.01 0 0"/>
      <geometry><box size="0.02 0.06 0.025"/></geometry>
      <material name="lens"/>
    </visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.1 0 0.065"/>
  </joint>

  <link name="imu_link">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="0 0 0.01"/>
  </joint>
</robot>
