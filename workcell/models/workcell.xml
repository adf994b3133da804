<!--
  The workcell every scene shares, written for this project. World frame = the
  frame the wrist poses arrive in (robot_base: x forward, y left, z up).
  ASSUMED dimensions (documented in docs/sim.md, change here only):
  - table: top 0.60 (x) by 1.00 (y) m, top surface at z 0.75 m, centred at
    x 0.60 (front edge 0.30 m in front of the robot base), friction 0.8.
  - head camera (RealSense D455, 87 x 58 deg colour FOV -> fovy 58): at
    (0.05, 0, 1.40), looking at the table centre.
  - physics: 2 ms step (500 Hz), implicitfast integrator, elliptic friction
    cones (impratio 10, for grasps that do not creep).
  Wrist cameras (D405, fovy 58) ride on the hands (added by workcell/build.py).
-->
<mujoco model="workcell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="table" rgba="0.55 0.42 0.3 1"/>
  </asset>
  <worldbody>
    <light pos="0.5 0 2.5" dir="0 0 -1" directional="true" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor"/>
    <body name="table" pos="0.60 0 0.375">
      <geom name="table_top" type="box" size="0.30 0.50 0.375" material="table" friction="0.8 0.01 0.001"/>
    </body>
    <camera name="head" pos="0.05 0 1.40" xyaxes="0 -1 0 0.763 0 0.646" fovy="58"/>
  </worldbody>
</mujoco>
