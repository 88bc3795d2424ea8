<!--
  The purely inertial axis of Bruzzone & Bozzini, Section 2 (Figure 1, eq. 4):
  theta(s)/tau(s) = 1/(J s^2). One hinge about z, no gravity, no friction, no damping,
  no armature. J is set at run time (body inertia about z; InertialAxis.set_inertia).
  RK4 integrates a constant torque exactly (theta is then a quadratic in time), so the
  MuJoCo loop equals the closed-form ZOH discretization to round-off.
-->
<mujoco model="inertial_axis">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" gravity="0 0 0" integrator="RK4"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" density="0"/>
  </default>
  <worldbody>
    <light pos="0 -1 2" dir="0 0.5 -1"/>
    <geom name="floor" type="plane" size="1 1 0.05" rgba="0.85 0.85 0.85 1"/>
    <geom name="hub" type="cylinder" fromto="0 0 0 0 0 0.1" size="0.05" rgba="0.3 0.3 0.35 1"/>
    <camera name="overview" pos="0 -1.2 1.2" xyaxes="1 0 0 0 0.7 0.7"/>
    <body name="rotor" pos="0 0 0.15">
      <joint name="theta" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom name="arm" type="box" pos="0.25 0 0" size="0.25 0.025 0.02" rgba="0.2 0.45 0.8 1"/>
      <geom name="tip" type="sphere" pos="0.5 0 0" size="0.04" rgba="0.8 0.2 0.2 1"/>
    </body>
    <!-- marks theta = 0 -->
    <geom name="zero_mark" type="box" pos="0.45 0 0.1" size="0.05 0.005 0.005" rgba="0.1 0.6 0.1 1"/>
  </worldbody>
  <actuator>
    <motor name="tau" joint="theta"/>
  </actuator>
</mujoco>
