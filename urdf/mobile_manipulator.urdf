<?xml version="1.0"?>
<!--
  The mobile manipulator of "Robust Decoupling Control for Mobile Manipulators
  Based on Disturbance Observer", Table 1, in SI units.

  Frames (docs/design.md, section 2): base_link sits on the ground plane right
  below the axle midpoint P0, x forward, y left, z up. Wheels at (0, -+b) with
  axes +y, so a positive wheel angle rolls the platform forward. The platform
  centre of mass Pc and arm joint 1 are at (d, 0). Arm joint axes are +z, each
  link lies along its own +x with its centre of mass at mid-length, and the end
  effector is the tip of link 2.

  The numbers of Table 1 (b = 0.168 m, d = 0.100 m, r = 0.051 m,
  l1 = l2 = 0.508 m, mc = 17.25 kg, mw = 0.1 kg, m1 = m2 = 1.07 kg) are the only
  source of truth for the package: the wheel radius is read from the wheel
  collision cylinders and the half-track from the wheel joint origins.

  Torque limits (<limit effort>, N m), used only when a scenario models the
  actuators: 12 N m at each wheel and 20 N m / 10 N m at the arm joints.
  Table 1 gives none; these are an engineering estimate of the drives such a
  robot carries: a brushless motor of about 100 W through a gear of about
  50:1 gives some 10-15 N m of continuous output torque, which accelerates
  this 19 kg platform at up to about 2.5 m/s^2 on 0.051 m wheels; the shoulder
  carries both links and the payload, so it gets the larger drive. They are
  sized so that steady tracking (peaks below 7 N m, results table) stays
  inside them while the paper's 2 m initial error (peaks of 35-60 N m) does
  not.

  Inertias: Table 1 prints Ic = 3e-5, I1 = I2 = 2.6e-4 in kg mm^2, which is not
  physically plausible for these masses and sizes (a 1.07 kg, 0.508 m rod has
  about 2.3e-2 kg m^2). They are read here as kg m^2 about each body's own centre
  of mass and the yaw axis (izz). Only yaw inertias and the wheels' inertias
  matter: the motion is planar and the arm joint axes are vertical, so the
  other moments never enter the reduced dynamics. For the links they are set
  equal to izz, so that the tensors are physically valid.
  The platform's roll and pitch moments matter on a free-floating base (the
  MuJoCo plant, docs/design.md "The MuJoCo plant"): they come from its box
  (0.46 x 0.28 x 0.10 m, 17.25 kg), whose own moments would be
  ixx = m (0.28^2 + 0.10^2) / 12 = 0.1271 and iyy = m (0.46^2 + 0.10^2) / 12
  = 0.3186 kg m^2. With the paper's izz = 3e-5 the triangle inequality of
  principal moments (ixx + izz >= iyy, iyy + izz >= ixx) allows
  |ixx - iyy| <= 3e-5 only, so both are set to the box's mean,
  ixx = iyy = m (0.28^2 + 0.46^2 + 2 0.10^2) / 24 = 0.2228125 kg m^2 (the box's
  sum ixx + iyy kept): the body of these moments is a vertical rod, the only
  one whose yaw moment is that small.
  Wheels are uniform discs: mw r^2 / 2 = 1.3005e-4 about the axle (iyy) and
  mw r^2 / 4 = 6.5025e-5 about a diameter (ixx, izz).

  Casters: two frictionless spheres of radius 0.025 m under the platform's
  box on its centre line keep a free-floating platform level. The front one
  (x = 0.25 m) touches the ground: with the wheels it makes a tripod, whose
  loads statics alone decides (the centre of mass is ahead of the axle, so
  the front caster carries a share of the weight whatever the contacts'
  stiffness). The rear one (x = -0.13 m) is 2 mm clear of the ground, a stop
  that touches only when the platform pitches back by more than 15 mrad: a
  fourth support on the ground would make the loads depend on the contact
  model's compliance and take weight, so traction, off the wheels. Their
  links carry no inertial and hang from fixed joints, so Pinocchio's model
  (masses, inertias, joints) is the same with or without them; only the
  MuJoCo plant collides them with the ground.
-->
<robot name="mobile_manipulator">
  <material name="platform_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="wheel_black"><color rgba="0.10 0.10 0.10 1.0"/></material>
  <material name="arm_orange"><color rgba="0.95 0.50 0.10 1.0"/></material>
  <material name="arm_blue"><color rgba="0.15 0.40 0.85 1.0"/></material>
  <material name="ee_red"><color rgba="0.90 0.10 0.10 1.0"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0.100 0 0.120" rpy="0 0 0"/>
      <mass value="17.25"/>
      <inertia ixx="0.2228125" ixy="0" ixz="0" iyy="0.2228125" iyz="0" izz="3e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.060 0 0.120" rpy="0 0 0"/>
      <geometry><box size="0.46 0.28 0.10"/></geometry>
      <material name="platform_grey"/>
    </visual>
    <collision>
      <origin xyz="0.060 0 0.120" rpy="0 0 0"/>
      <geometry><box size="0.46 0.28 0.10"/></geometry>
    </collision>
  </link>

  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.168 0.051" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="12" velocity="40"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.5025e-5" ixy="0" ixz="0" iyy="1.3005e-4" iyz="0" izz="6.5025e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.051" length="0.03"/></geometry>
      <material name="wheel_black"/>
    </visual>
    <visual>
      <!-- a spoke, so that the wheel can be seen to turn -->
      <origin xyz="0 -0.016 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.004 0.012"/></geometry>
      <material name="platform_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.051" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.168 0.051" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="12" velocity="40"/>
  </joint>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.5025e-5" ixy="0" ixz="0" iyy="1.3005e-4" iyz="0" izz="6.5025e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.051" length="0.03"/></geometry>
      <material name="wheel_black"/>
    </visual>
    <visual>
      <origin xyz="0 0.016 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.004 0.012"/></geometry>
      <material name="platform_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.051" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.250 0 0.025" rpy="0 0 0"/>
  </joint>
  <link name="front_caster">
    <!-- no inertial: a massless frame in Pinocchio -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="wheel_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>

  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.130 0 0.027" rpy="0 0 0"/>
  </joint>
  <link name="rear_caster">
    <!-- no inertial: a massless frame in Pinocchio -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="wheel_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>

  <joint name="arm_joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="arm_link_1"/>
    <origin xyz="0.100 0 0.200" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="20" velocity="10"/>
  </joint>
  <link name="arm_link_1">
    <inertial>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <mass value="1.07"/>
      <inertia ixx="2.6e-4" ixy="0" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.06"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <visual>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <geometry><box size="0.508 0.04 0.04"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <geometry><box size="0.508 0.04 0.04"/></geometry>
    </collision>
  </link>

  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/>
    <child link="arm_link_2"/>
    <origin xyz="0.508 0 0.04" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="10" velocity="10"/>
  </joint>
  <link name="arm_link_2">
    <inertial>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <mass value="1.07"/>
      <inertia ixx="2.6e-4" ixy="0" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.05"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <visual>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <geometry><box size="0.508 0.035 0.035"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision>
      <origin xyz="0.254 0 0" rpy="0 0 0"/>
      <geometry><box size="0.508 0.035 0.035"/></geometry>
    </collision>
  </link>

  <joint name="end_effector_joint" type="fixed">
    <parent link="arm_link_2"/>
    <child link="end_effector"/>
    <origin xyz="0.508 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_effector">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
