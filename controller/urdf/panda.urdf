<?xml version="1.0"?>
<!-- Franka-Panda-like 7-DoF arm with a parallel two-finger gripper (0-8 cm), written for LaNE-LCM.
     Kinematics from the published modified-DH parameters (Craig convention):
       j   a_{i-1}   d_i     alpha_{i-1}
       1   0         0.333   0
       2   0         0       -pi/2
       3   0         0.316   pi/2
       4   0.0825    0       pi/2
       5   -0.0825   0.384   -pi/2
       6   0         0       pi/2
       7   0.088     0       pi/2
       F   0         0.107   0        (flange)
     each joint origin is xyz = (a, -sin(alpha) d, cos(alpha) d), rpy = (alpha, 0, 0).
     Joint position/velocity/torque limits as published by Franka; masses and centres of mass from
     the published dynamic identification (Gaz et al. 2019), inertia tensors reduced to their
     diagonal. Inertial frames are never rotated (rpy = 0): the loader requires it.
     Collision = visual = simple primitives (cylinders, boxes). Fingers are 0.1 kg (the real
     ones are 15 g) so the contact solver stays well conditioned at 500 Hz. -->
<robot name="lane_panda">
  <material name="arm"><color rgba="0.92 0.92 0.95 1"/></material>
  <material name="joint"><color rgba="0.55 0.57 0.62 1"/></material>
  <material name="hand"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="finger"><color rgba="0.10 0.35 0.95 1"/></material>

  <link name="panda_link0">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.14"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.14"/></geometry></collision>
  </link>

  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link1">
    <inertial><origin xyz="0.003875 0.002081 -0.04762" rpy="0 0 0"/><mass value="4.970684"/>
      <inertia ixx="0.70337" ixy="0" ixz="0" iyy="0.70661" iyz="0" izz="0.009117"/></inertial>
    <visual><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.19"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.19"/></geometry></collision>
  </link>

  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link2">
    <inertial><origin xyz="-0.003141 -0.02872 0.003495" rpy="0 0 0"/><mass value="0.646926"/>
      <inertia ixx="0.007962" ixy="0" ixz="0" iyy="0.02811" iyz="0" izz="0.025995"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.062" length="0.12"/></geometry><material name="joint"/></visual>
    <visual><origin xyz="0 -0.17 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.055" length="0.22"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 -0.17 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.055" length="0.22"/></geometry></collision>
  </link>

  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link3">
    <inertial><origin xyz="0.027518 0.039252 -0.066502" rpy="0 0 0"/><mass value="3.228604"/>
      <inertia ixx="0.037242" ixy="0" ixz="0" iyy="0.036155" iyz="0" izz="0.01083"/></inertial>
    <visual><origin xyz="0.04 0 -0.04" rpy="0 0 0"/><geometry><box size="0.11 0.11 0.13"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0.04 0 -0.04" rpy="0 0 0"/><geometry><box size="0.11 0.11 0.13"/></geometry></collision>
  </link>

  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link4">
    <inertial><origin xyz="-0.05317 0.104419 0.027454" rpy="0 0 0"/><mass value="3.587895"/>
      <inertia ixx="0.025853" ixy="0" ixz="0" iyy="0.019552" iyz="0" izz="0.028323"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.062" length="0.12"/></geometry><material name="joint"/></visual>
    <visual><origin xyz="-0.07 0.2 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.05" length="0.26"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="-0.07 0.2 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.05" length="0.26"/></geometry></collision>
  </link>

  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link5">
    <inertial><origin xyz="-0.011953 0.041065 -0.038437" rpy="0 0 0"/><mass value="1.225946"/>
      <inertia ixx="0.035549" ixy="0" ixz="0" iyy="0.029474" iyz="0" izz="0.008627"/></inertial>
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>

  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link6">
    <inertial><origin xyz="0.060149 -0.014117 -0.010517" rpy="0 0 0"/><mass value="1.666555"/>
      <inertia ixx="0.001964" ixy="0" ixz="0" iyy="0.004354" iyz="0" izz="0.005433"/></inertial>
    <visual><origin xyz="0.044 0 0" rpy="0 0 0"/><geometry><box size="0.13 0.08 0.08"/></geometry><material name="joint"/></visual>
    <collision><origin xyz="0.044 0 0" rpy="0 0 0"/><geometry><box size="0.13 0.08 0.08"/></geometry></collision>
  </link>

  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link7">
    <inertial><origin xyz="0.010517 -0.004252 0.061597" rpy="0 0 0"/><mass value="0.735522"/>
      <inertia ixx="0.012516" ixy="0" ixz="0" iyy="0.010027" iyz="0" izz="0.004815"/></inertial>
    <visual><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry><material name="arm"/></visual>
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry></collision>
  </link>

  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link7"/><child link="panda_hand"/>
    <origin xyz="0 0 0.107" rpy="0 0 -0.7853981634"/>
  </joint>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.73"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0025"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.055"/></geometry><material name="hand"/></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.055"/></geometry></collision>
  </link>

  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
  </joint>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.01 0.027" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="3e-5" ixy="0" ixz="0" iyy="3e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="0 0.01 0.027" rpy="0 0 0"/><geometry><box size="0.022 0.02 0.054"/></geometry><material name="finger"/></visual>
    <collision><origin xyz="0 0.01 0.027" rpy="0 0 0"/><geometry><box size="0.022 0.02 0.054"/></geometry></collision>
  </link>

  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
  </joint>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 -0.01 0.027" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="3e-5" ixy="0" ixz="0" iyy="3e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="0 -0.01 0.027" rpy="0 0 0"/><geometry><box size="0.022 0.02 0.054"/></geometry><material name="finger"/></visual>
    <collision><origin xyz="0 -0.01 0.027" rpy="0 0 0"/><geometry><box size="0.022 0.02 0.054"/></geometry></collision>
  </link>

  <!-- Tool centre point between the finger pads; massless, no geometry. -->
  <joint name="panda_tcp_joint" type="fixed">
    <parent link="panda_hand"/><child link="panda_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <link name="panda_tcp"/>
</robot>
