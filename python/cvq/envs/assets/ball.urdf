<?xml version="1.0"?>
<!-- RoboCup-style ball, 0.11 m radius, 0.43 kg, hollow-sphere inertia (2/3 m r^2).
     Orange: no other object in the scene is orange, so colour segmentation finds it. -->
<robot name="cvq_ball">
  <link name="ball">
    <inertial>
      <mass value="0.43"/>
      <inertia ixx="0.00347" ixy="0" ixz="0" iyy="0.00347" iyz="0" izz="0.00347"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.11"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material>
    </visual>
    <collision><geometry><sphere radius="0.11"/></geometry></collision>
  </link>
</robot>
