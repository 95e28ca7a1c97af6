<?xml version="1.0"?>
<!--
  A four-finger, sixteen-joint robot hand written for gforce's problem files.

  Source of the dimensions: the published description of the Wonik Robotics
  Allegro Hand v4, right hand (the allegro_hand_description URDF of the
  allegro_hand_ros package): palm-to-finger joint offsets and axes, link lengths
  (16.4, 54.0, 38.4 and 26.7 mm for the index, middle and ring fingers; 17.7, 51.4
  and 42.3 mm after the thumb's two base joints), joint limits and link masses.
  This file is not a copy of that description: its geometry is simple boxes and
  spheres for drawing only, there are no collision elements and no meshes, and
  every inertia is recomputed as that of a uniform box (links: 19.6 x 27.5 mm
  cross-section) or solid sphere (fingertips, radius 12 mm) of the listed mass.

  Frames: palm_link at the base of the fingers, z along the fingers, x towards
  the back of the hand; fingertip frames link_3.0_tip, link_7.0_tip,
  link_11.0_tip (index, middle, ring) and link_15.0_tip (thumb) at the centres of
  the fingertip spheres.  Units: m, kg, rad.
-->
<robot name="four_finger_hand">
  <link name="palm_link">
    <visual><origin xyz="-0.0093 0 -0.0475"/><geometry><box size="0.0408 0.113 0.095"/></geometry></visual>
    <inertial><origin xyz="-0.0093 0 -0.0475"/><mass value="0.4154"/>
      <inertia ixx="7.543e-04" ixy="0" ixz="0" iyy="3.700e-04" iyz="0" izz="4.996e-04"/></inertial>
  </link>
  <link name="link_0.0">
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/>
      <inertia ixx="1.016667e-06" ixy="0" ixz="0" iyy="6.476773e-07" iyz="0" izz="1.130907e-06"/></inertial>
  </link>
  <link name="link_1.0">
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/>
      <inertia ixx="1.989135e-05" ixy="0" ixz="0" iyy="1.787587e-05" iyz="0" izz="6.177221e-06"/></inertial>
  </link>
  <link name="link_2.0">
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/>
      <inertia ixx="6.599480e-06" ixy="0" ixz="0" iyy="5.498713e-06" iyz="0" izz="3.373713e-06"/></inertial>
  </link>
  <link name="link_3.0">
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <inertial><origin xyz="0 0 0.01335"/><mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.776400e-07" iyz="0" izz="9.123280e-07"/></inertial>
  </link>
  <link name="link_3.0_tip">
    <visual><geometry><sphere radius="0.012"/></geometry></visual>
    <inertial><mass value="0.0168"/>
      <inertia ixx="9.676800e-07" ixy="0" ixz="0" iyy="9.676800e-07" iyz="0" izz="9.676800e-07"/></inertial>
  </link>
  <joint name="joint_0.0" type="revolute">
    <parent link="palm_link"/><child link="link_0.0"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_1.0" type="revolute">
    <parent link="link_0.0"/><child link="link_1.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_2.0" type="revolute">
    <parent link="link_1.0"/><child link="link_2.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_3.0" type="revolute">
    <parent link="link_2.0"/><child link="link_3.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_3.0_tip" type="fixed">
    <parent link="link_3.0"/><child link="link_3.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <link name="link_4.0">
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/>
      <inertia ixx="1.016667e-06" ixy="0" ixz="0" iyy="6.476773e-07" iyz="0" izz="1.130907e-06"/></inertial>
  </link>
  <link name="link_5.0">
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/>
      <inertia ixx="1.989135e-05" ixy="0" ixz="0" iyy="1.787587e-05" iyz="0" izz="6.177221e-06"/></inertial>
  </link>
  <link name="link_6.0">
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/>
      <inertia ixx="6.599480e-06" ixy="0" ixz="0" iyy="5.498713e-06" iyz="0" izz="3.373713e-06"/></inertial>
  </link>
  <link name="link_7.0">
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <inertial><origin xyz="0 0 0.01335"/><mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.776400e-07" iyz="0" izz="9.123280e-07"/></inertial>
  </link>
  <link name="link_7.0_tip">
    <visual><geometry><sphere radius="0.012"/></geometry></visual>
    <inertial><mass value="0.0168"/>
      <inertia ixx="9.676800e-07" ixy="0" ixz="0" iyy="9.676800e-07" iyz="0" izz="9.676800e-07"/></inertial>
  </link>
  <joint name="joint_4.0" type="revolute">
    <parent link="palm_link"/><child link="link_4.0"/>
    <origin xyz="0 0 0.0007" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_5.0" type="revolute">
    <parent link="link_4.0"/><child link="link_5.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_6.0" type="revolute">
    <parent link="link_5.0"/><child link="link_6.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_7.0" type="revolute">
    <parent link="link_6.0"/><child link="link_7.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_7.0_tip" type="fixed">
    <parent link="link_7.0"/><child link="link_7.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <link name="link_8.0">
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/>
      <inertia ixx="1.016667e-06" ixy="0" ixz="0" iyy="6.476773e-07" iyz="0" izz="1.130907e-06"/></inertial>
  </link>
  <link name="link_9.0">
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/>
      <inertia ixx="1.989135e-05" ixy="0" ixz="0" iyy="1.787587e-05" iyz="0" izz="6.177221e-06"/></inertial>
  </link>
  <link name="link_10.0">
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/>
      <inertia ixx="6.599480e-06" ixy="0" ixz="0" iyy="5.498713e-06" iyz="0" izz="3.373713e-06"/></inertial>
  </link>
  <link name="link_11.0">
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <inertial><origin xyz="0 0 0.01335"/><mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.776400e-07" iyz="0" izz="9.123280e-07"/></inertial>
  </link>
  <link name="link_11.0_tip">
    <visual><geometry><sphere radius="0.012"/></geometry></visual>
    <inertial><mass value="0.0168"/>
      <inertia ixx="9.676800e-07" ixy="0" ixz="0" iyy="9.676800e-07" iyz="0" izz="9.676800e-07"/></inertial>
  </link>
  <joint name="joint_8.0" type="revolute">
    <parent link="palm_link"/><child link="link_8.0"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_9.0" type="revolute">
    <parent link="link_8.0"/><child link="link_9.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_10.0" type="revolute">
    <parent link="link_9.0"/><child link="link_10.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_11.0" type="revolute">
    <parent link="link_10.0"/><child link="link_11.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_11.0_tip" type="fixed">
    <parent link="link_11.0"/><child link="link_11.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <link name="link_12.0">
    <visual><origin xyz="0 0 0.00885"/><geometry><box size="0.0196 0.0275 0.0177"/></geometry></visual>
    <inertial><origin xyz="0 0 0.00885"/><mass value="0.0176"/>
      <inertia ixx="1.568659e-06" ixy="0" ixz="0" iyy="1.022927e-06" iyz="0" izz="1.672601e-06"/></inertial>
  </link>
  <link name="link_13.0">
    <visual><origin xyz="0 0 0.00885"/><geometry><box size="0.0196 0.0275 0.0177"/></geometry></visual>
    <inertial><origin xyz="0 0 0.00885"/><mass value="0.0119"/>
      <inertia ixx="1.060627e-06" ixy="0" ixz="0" iyy="6.916379e-07" iyz="0" izz="1.130907e-06"/></inertial>
  </link>
  <link name="link_14.0">
    <visual><origin xyz="0 0 0.0257"/><geometry><box size="0.0196 0.0275 0.0514"/></geometry></visual>
    <inertial><origin xyz="0 0 0.0257"/><mass value="0.038"/>
      <inertia ixx="1.076100e-05" ixy="0" ixz="0" iyy="9.582713e-06" iyz="0" izz="3.611298e-06"/></inertial>
  </link>
  <link name="link_15.0">
    <visual><origin xyz="0 0 0.02115"/><geometry><box size="0.0196 0.0275 0.0423"/></geometry></visual>
    <inertial><origin xyz="0 0 0.02115"/><mass value="0.0388"/>
      <inertia ixx="8.230579e-06" ixy="0" ixz="0" iyy="7.027488e-06" iyz="0" izz="3.687326e-06"/></inertial>
  </link>
  <link name="link_15.0_tip">
    <visual><geometry><sphere radius="0.012"/></geometry></visual>
    <inertial><mass value="0.0168"/>
      <inertia ixx="9.676800e-07" ixy="0" ixz="0" iyy="9.676800e-07" iyz="0" izz="9.676800e-07"/></inertial>
  </link>
  <joint name="joint_12.0" type="revolute">
    <parent link="palm_link"/><child link="link_12.0"/>
    <origin xyz="-0.0182 0.019333 -0.045987" rpy="0 -1.65806278845 -1.5707963259"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.263" upper="1.396" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_13.0" type="revolute">
    <parent link="link_12.0"/><child link="link_13.0"/>
    <origin xyz="-0.027 0.005 0.0399" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.105" upper="1.163" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_14.0" type="revolute">
    <parent link="link_13.0"/><child link="link_14.0"/>
    <origin xyz="0 0 0.0177" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_15.0" type="revolute">
    <parent link="link_14.0"/><child link="link_15.0"/>
    <origin xyz="0 0 0.0514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" effort="0.7" velocity="6.283"/>
  </joint>
  <joint name="joint_15.0_tip" type="fixed">
    <parent link="link_15.0"/><child link="link_15.0_tip"/>
    <origin xyz="0 0 0.0423" rpy="0 0 0"/>
  </joint>
</robot>
