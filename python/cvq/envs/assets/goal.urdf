<?xml version="1.0"?>
<!-- The goal of cvq/BallShoot-v0, fixed at the middle of its goal line (the link origin, on
     the floor). The mouth is 1.0 m wide between the posts' inner faces (y = -0.5 .. 0.5),
     0.5 m high and 0.4 m deep. The camera sees one thing: the yellow back panel, 1.1 m x 0.5 m,
     2 mm thick, its front face at x = 0.4 (a colour no segmentation rule confuses with the
     orange ball, the grey floor or the blue robot). The posts, the crossbar and the back are
     collision boxes without visuals, so that nothing hides the panel's edges: the analytic
     camera projects the panel alone. -->
<robot name="cvq_goal">
  <link name="goal">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual>
      <origin xyz="0.401 0 0.25"/>
      <geometry><box size="0.002 1.1 0.5"/></geometry>
      <material name="goal"><color rgba="0.95 0.85 0.1 1"/></material>
    </visual>
    <!-- the posts, the goal line to the back -->
    <collision>
      <origin xyz="0.2 0.525 0.25"/>
      <geometry><box size="0.4 0.05 0.5"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.2 -0.525 0.25"/>
      <geometry><box size="0.4 0.05 0.5"/></geometry>
    </collision>
    <!-- the crossbar -->
    <collision>
      <origin xyz="0.2 0 0.525"/>
      <geometry><box size="0.4 1.1 0.05"/></geometry>
    </collision>
    <!-- the back, behind the panel -->
    <collision>
      <origin xyz="0.45 0 0.25"/>
      <geometry><box size="0.1 1.1 0.5"/></geometry>
    </collision>
  </link>
</robot>
