<?xml version="1.0"?>
<!-- medvs_arm6: a small 6-DOF arm of medvs (shoulder pan, shoulder lift, elbow, and a wrist of three
     axes y, x, z), 0.15 m base column, 0.35 m upper arm, 0.30 m forearm, 0.08 + 0.07 m between the wrist
     joints, then a flange 0.03 m beyond the last joint (the default effector). Straight up (q = 0) it is
     singular: the arm stretched out, the pan and the flange axes on one line. Centres of mass sit
     in the middle of each link, off the joint origins, as on a real arm. No collision shapes: the
     simulation needs the kinematics and the dynamics, not contacts. -->
<robot name="medvs_arm6">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.075"/><mass value="5.0"/><inertia ixx="0.017375" ixy="0" ixz="0" iyy="0.017375" iyz="0" izz="0.016"/></inertial>
    <visual><origin xyz="0 0 0.075"/><geometry><cylinder length="0.15" radius="0.08"/></geometry></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="150" velocity="2.0"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.05"/><mass value="3.0"/><inertia ixx="0.0052" ixy="0" ixz="0" iyy="0.0052" iyz="0" izz="0.0054"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder length="0.1" radius="0.06"/></geometry></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="150" velocity="2.0"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.175"/><mass value="4.0"/><inertia ixx="0.0433333" ixy="0" ixz="0" iyy="0.0433333" iyz="0" izz="0.005"/></inertial>
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder length="0.35" radius="0.05"/></geometry></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6179938780" upper="2.6179938780" effort="80" velocity="2.5"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.15"/><mass value="2.5"/><inertia ixx="0.01975" ixy="0" ixz="0" iyy="0.01975" iyz="0" izz="0.002"/></inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder length="0.3" radius="0.04"/></geometry></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="30" velocity="3.0"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.04"/><mass value="1.0"/><inertia ixx="0.000839583" ixy="0" ixz="0" iyy="0.000839583" iyz="0" izz="0.0006125"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder length="0.08" radius="0.035"/></geometry></visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="30" velocity="3.0"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 0.03"/><mass value="0.8"/><inertia ixx="0.000506667" ixy="0" ixz="0" iyy="0.000506667" iyz="0" izz="0.00036"/></inertial>
    <visual><origin xyz="0 0 0.035"/><geometry><cylinder length="0.07" radius="0.03"/></geometry></visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="20" velocity="3.0"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 0 0.015"/><mass value="0.4"/><inertia ixx="0.00012" ixy="0" ixz="0" iyy="0.00012" iyz="0" izz="0.00018"/></inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><cylinder length="0.03" radius="0.03"/></geometry></visual>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/><child link="flange"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0 0 0.005"/><mass value="0.1"/><inertia ixx="2.33333e-05" ixy="0" ixz="0" iyy="2.33333e-05" iyz="0" izz="4.5e-05"/></inertial>
  </link>
</robot>
