<?xml version="1.0"?>
<!-- A 60 m x 60 m flat floor, top face at z = 0, in a grey that no segmentation rule
     confuses with the orange ball. -->
<robot name="cvq_floor">
  <link name="floor">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual>
      <origin xyz="0 0 -0.05"/>
      <geometry><box size="60 60 0.1"/></geometry>
      <material name="floor"><color rgba="0.55 0.57 0.55 1"/></material>
    </visual>
    <collision>
      <!-- an implicit plane: contacts with it cost a fraction of box contacts -->
      <geometry><plane normal="0 0 1"/></geometry>
    </collision>
  </link>
</robot>
