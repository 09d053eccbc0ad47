<?xml version="1.0"?>
<!-- A Reach Alpha 5-style underwater manipulator (4 rotary joints and fixed jaws), written for
     this project from public figures, rounded: Reach Robotics' data sheet for the Alpha 5
     (about 0.4 m reach from the shoulder, about 1.2 kg in air, 40 mm diameter modules; the
     joint order base roll, shoulder bend, elbow bend, wrist roll) and the openly published
     alpha_5 xacro's inertials (e.g. its inline base module of 0.341 kg, centre of mass
     75 mm from the base). Simplified: each module is a tube along its link's +x (the
     project's link convention), inertias those of solid cylinders; not the vendor's file.
     Hydrodynamics: alpha5.yaml. -->
<robot name="alpha5">
  <link name="alpha_base_link"/>
  <!-- base roll: the inline base module turns about its own long axis -->
  <joint name="axis_e" type="continuous">
    <parent link="alpha_base_link"/>
    <child link="m3_inline_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <dynamics damping="0.05" friction="0.05"/>
  </joint>
  <link name="m3_inline_link">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.341"/>
      <inertia ixx="6.8e-05" iyy="0.000673" izz="0.000673" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <!-- shoulder bend -->
  <joint name="axis_d" type="revolute">
    <parent link="m3_inline_link"/>
    <child link="m2_upper_link"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.22" effort="9" velocity="0.5"/>
    <dynamics damping="0.05" friction="0.05"/>
  </joint>
  <link name="m2_upper_link">
    <inertial>
      <origin xyz="0.0725 0 0" rpy="0 0 0"/>
      <mass value="0.194"/>
      <inertia ixx="3.9e-05" iyy="0.000359" izz="0.000359" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <!-- elbow bend -->
  <joint name="axis_c" type="revolute">
    <parent link="m2_upper_link"/>
    <child link="m2_fore_link"/>
    <origin xyz="0.145 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.22" effort="9" velocity="0.5"/>
    <dynamics damping="0.05" friction="0.05"/>
  </joint>
  <link name="m2_fore_link">
    <inertial>
      <origin xyz="0.08 0 0" rpy="0 0 0"/>
      <mass value="0.429"/>
      <inertia ixx="8.6e-05" iyy="0.000958" izz="0.000958" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <!-- wrist roll: the jaws turn about the forearm's axis -->
  <joint name="axis_b" type="continuous">
    <parent link="m2_fore_link"/>
    <child link="m1_wrist_link"/>
    <origin xyz="0.16 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <dynamics damping="0.02" friction="0.02"/>
  </joint>
  <link name="m1_wrist_link">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.115"/>
      <inertia ixx="2.3e-05" iyy="3.6e-05" izz="3.6e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <!-- the jaws, fixed to the wrist: merged into m1_wrist_link by the parser -->
  <joint name="jaws_joint" type="fixed">
    <parent link="m1_wrist_link"/>
    <child link="jaws_link"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
  <link name="jaws_link">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.0e-05" iyy="2.0e-05" izz="2.0e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="jaws_link"/>
    <child link="tool_frame"/>
    <origin xyz="0.04 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_frame"/>
</robot>
