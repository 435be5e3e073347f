<?xml version="1.0"?>
<!--
  Parachute-class quadrotor, X configuration, for the pytest-cpsprop example.

  base_link: central box 0.16 x 0.16 x 0.06 m (1.0 kg: frame plate, 4S pack,
  avionics, parachute pack) plus two crossed arm bars 0.5 m x 0.02 m x 0.02 m
  (0.05 kg each) at +/-45 degrees. Inertia about the link origin, from the
  shapes (constants.base_link_inertia):
    Ixx = Iyy = m_box (0.16^2 + 0.06^2) / 12 + 2 [ (I_axial + I_perp) / 2 ]
    Izz       = m_box (0.16^2 + 0.16^2) / 12 + 2 I_perp
    I_axial = m_bar (2 w^2) / 12, I_perp = m_bar (L^2 + w^2) / 12
  rotor1..4: motor bell, solid cylinder r = 0.02 m, h = 0.03 m, 0.10 kg each
  (motor, 10-inch propeller, ESC share), on top of the arms at
  (+/-0.1768, +/-0.1768, 0.045) m. The propeller disc is drawn but massless.
  Only the central box collides (the vehicle lands on it).
  Total mass 1.5 kg. tests/test_example_flight.py checks these numbers against
  constants.py.
-->
<robot name="cpsprop_quadrotor">
  <material name="frame"><color rgba="0.2 0.2 0.2 1"/></material>
  <material name="arm"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="motor"><color rgba="0.7 0.1 0.1 1"/></material>
  <material name="prop"><color rgba="0.8 0.8 0.8 0.4"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.00348" ixy="0" ixz="0" iyy="0.00348" iyz="0" izz="0.0063533333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.16 0.06"/></geometry>
      <material name="frame"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0.7853981634"/>
      <geometry><box size="0.5 0.02 0.02"/></geometry>
      <material name="arm"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 -0.7853981634"/>
      <geometry><box size="0.5 0.02 0.02"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.16 0.06"/></geometry>
    </collision>
  </link>

  <link name="rotor1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.75e-05" ixy="0" ixz="0" iyy="1.75e-05" iyz="0" izz="2.0e-05"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.127" length="0.004"/></geometry>
      <material name="prop"/>
    </visual>
  </link>
  <joint name="arm1" type="fixed">
    <parent link="base_link"/>
    <child link="rotor1"/>
    <origin xyz="0.1767767 0.1767767 0.045" rpy="0 0 0"/>
  </joint>

  <link name="rotor2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.75e-05" ixy="0" ixz="0" iyy="1.75e-05" iyz="0" izz="2.0e-05"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.127" length="0.004"/></geometry>
      <material name="prop"/>
    </visual>
  </link>
  <joint name="arm2" type="fixed">
    <parent link="base_link"/>
    <child link="rotor2"/>
    <origin xyz="-0.1767767 0.1767767 0.045" rpy="0 0 0"/>
  </joint>

  <link name="rotor3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.75e-05" ixy="0" ixz="0" iyy="1.75e-05" iyz="0" izz="2.0e-05"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.127" length="0.004"/></geometry>
      <material name="prop"/>
    </visual>
  </link>
  <joint name="arm3" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3"/>
    <origin xyz="-0.1767767 -0.1767767 0.045" rpy="0 0 0"/>
  </joint>

  <link name="rotor4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.75e-05" ixy="0" ixz="0" iyy="1.75e-05" iyz="0" izz="2.0e-05"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.127" length="0.004"/></geometry>
      <material name="prop"/>
    </visual>
  </link>
  <joint name="arm4" type="fixed">
    <parent link="base_link"/>
    <child link="rotor4"/>
    <origin xyz="0.1767767 -0.1767767 0.045" rpy="0 0 0"/>
  </joint>
</robot>
