<?xml version="1.0"?>
<!-- Two-wheeled differential-drive robot for cvq/BallChase-v0.
     Base link origin: midpoint of the wheel axle, 0.05 m above the floor (the wheel radius).
     The camera is not a link: its optical centre is 0.3274 m above the floor straight above
     the axle midpoint (see cvq/camera.py); the mast and housing sit behind and below it so
     they stay out of its field of view. Front and rear ball casters are separate links so
     the env can make them frictionless. -->
<robot name="cvq_diffdrive">
  <material name="body"><color rgba="0.15 0.25 0.65 1"/></material>
  <material name="tyre"><color rgba="0.08 0.08 0.08 1"/></material>
  <material name="metal"><color rgba="0.6 0.6 0.65 1"/></material>

  <link name="base_link">
    <inertial>
      <!-- at the link origin: pybullet reports a base's pose at its inertial frame -->
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0118" ixy="0" ixz="0" iyy="0.0107" iyz="0" izz="0.0206"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><box size="0.26 0.24 0.08"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin xyz="-0.05 0 0.16"/>
      <geometry><box size="0.02 0.02 0.18"/></geometry>
      <material name="metal"/>
    </visual>
    <visual>
      <origin xyz="-0.04 0 0.2774"/>
      <geometry><box size="0.05 0.06 0.04"/></geometry>
      <material name="metal"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.03"/>
      <geometry><box size="0.26 0.24 0.08"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001875" iyz="0" izz="0.0001"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <!-- a sphere: one clean point contact with the floor, far cheaper than a cylinder -->
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.15 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001875" iyz="0" izz="0.0001"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <!-- a sphere: one clean point contact with the floor, far cheaper than a cylinder -->
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.15 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="front_caster">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="0.000003" ixy="0" ixz="0" iyy="0.000003" iyz="0" izz="0.000003"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="metal"/></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.1 0 -0.03"/>
  </joint>

  <link name="rear_caster">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="0.000003" ixy="0" ixz="0" iyy="0.000003" iyz="0" izz="0.000003"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="metal"/></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.1 0 -0.03"/>
  </joint>
</robot>
