<!--
  RRFbR SCARA-like arm with elastic balancing (Bruzzone & Nodehi 2022, Table 1, Figures 1-2).
  Masses and lengths are the paper's; inertias, the parallelogram height (0.10 m) and the
  vertical placement of the centres of mass are our choices (docs/scara.md).
  The vertical four-bar (links 2-3-5-4) is a real closed chain: links 3 and 4 hinge on
  link 2, link 5 hinges on link 3, and a connect constraint closes link 4 onto link 5.
  Joint 3 carries the balancing spring: tau = -k3 (theta3 - theta3p), k3 = 247.3 N m/rad,
  theta3p = -15 deg (eq. 10).
-->
<mujoco model="scara_rrfbr">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="RK4"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" density="0" rgba="0.6 0.6 0.65 1"/>
  </default>
  <worldbody>
    <light pos="0.5 -1 2" dir="-0.3 0.6 -1"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.05" rgba="0.85 0.85 0.85 1"/>
    <!-- link 0: the column, l1 = 0.900 m -->
    <geom name="column" type="cylinder" fromto="0 0 0 0 0 0.9" size="0.06" rgba="0.3 0.3 0.35 1"/>
    <camera name="overview" pos="1.6 -1.4 1.4" xyaxes="0.66 0.75 0 -0.35 0.31 0.88"/>
    <body name="link1" pos="0 0 0.9">
      <joint name="theta1" type="hinge" axis="0 0 1"/>
      <!-- m1 = 10 kg, l_G1 = 0.165 m; box 0.33 x 0.08 x 0.06 m -->
      <inertial pos="0.165 0 0" mass="10" diaginertia="0.008333 0.093750 0.096083"/>
      <geom type="box" pos="0.165 0 0" size="0.165 0.04 0.03" rgba="0.2 0.45 0.8 1"/>
      <body name="link2" pos="0.33 0 0">
        <joint name="theta2" type="hinge" axis="0 0 1"/>
        <!-- m2 = 5 kg on the joint-2 axis; block 0.08 x 0.08 x 0.15 m -->
        <inertial pos="0 0 -0.05" mass="5" diaginertia="0.012042 0.012042 0.005333"/>
        <geom type="box" pos="0 0 -0.05" size="0.04 0.04 0.075" rgba="0.2 0.45 0.8 1"/>
        <body name="link3" pos="0 0 0">
          <joint name="theta3" type="hinge" axis="0 1 0" stiffness="247.3" springref="-0.2617993877991494"/>
          <!-- m3 = 5 kg, l_G3 = 0.165 m; bar 0.33 x 0.04 x 0.04 m -->
          <inertial pos="0.165 0 0" mass="5" diaginertia="0.001333 0.046042 0.046042"/>
          <geom type="box" pos="0.165 0 0" size="0.165 0.02 0.02" rgba="0.9 0.5 0.2 1"/>
          <body name="link5" pos="0.33 0 0">
            <joint name="link5_hinge" type="hinge" axis="0 1 0"/>
            <!-- m5 = 12 kg (vertical link of the parallelogram, carries motor 4) -->
            <inertial pos="0 0 -0.15" mass="12" diaginertia="0.096400 0.096400 0.012800"/>
            <geom type="box" pos="0 0 -0.15" size="0.04 0.04 0.15" rgba="0.2 0.45 0.8 1"/>
            <body name="link6" pos="0 0 -0.30">
              <joint name="theta4" type="hinge" axis="0 0 1"/>
              <!-- m6 = 3 kg end-effector; cylinder r = 0.04 m, h = 0.10 m -->
              <inertial pos="0 0 -0.04" mass="3" diaginertia="0.015 0.015 0.028125"/>
              <geom type="cylinder" pos="0 0 -0.04" size="0.04 0.05" rgba="0.8 0.2 0.2 1"/>
              <!-- point E: l4 = 0.387 m below the level of link 1 when theta3 = 0 -->
              <site name="E" pos="0 0 -0.087" size="0.01" rgba="1 1 0 1"/>
              <site name="E_dir" pos="0.05 0 -0.087" size="0.005"/>
            </body>
          </body>
        </body>
        <body name="link4" pos="0 0 -0.10">
          <joint name="link4_hinge" type="hinge" axis="0 1 0"/>
          <!-- m4 = 5 kg, l_G4 = 0.165 m -->
          <inertial pos="0.165 0 0" mass="5" diaginertia="0.001333 0.046042 0.046042"/>
          <geom type="box" pos="0.165 0 0" size="0.165 0.02 0.02" rgba="0.9 0.5 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <!-- closes the parallelogram: the tip of link 4 is pinned to link 5 -->
    <connect name="four_bar" body1="link4" body2="link5" anchor="0.33 0 0" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>
  <actuator>
    <motor name="tau_1" joint="theta1"/>
    <motor name="tau_2" joint="theta2"/>
    <motor name="tau_3" joint="theta3"/>
    <motor name="tau_4" joint="theta4"/>
  </actuator>
</mujoco>
