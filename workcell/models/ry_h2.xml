<!--
  RY-H2 (Ruiyan, 6 motors), RIGHT hand, written for this project. The left hand
  is this file mirrored in y by workcell/build.py (one source for both).

  Known (Ruiyan): motor 1 thumb rotation, 2 thumb bend, 3 index, 4 middle,
  5 ring, 6 pinky; full strokes about 110, 30, 84, 90, 90, 88 degrees
  (1.9199, 0.5236, 1.4661, 1.5708, 1.5708, 1.5359 rad below);
  position word 0 = open, 4095 = closed.
  ASSUMED (not published; documented in docs/sim.md, change here only):
  - frame: origin at the wrist mount, fingers along +x, palm (grasping side)
    facing -z, thumb on +y (right hand).
  - palm 0.090 long (x 0.015..0.105), 0.080 wide, 0.024 thick; mass 0.30 kg.
  - each long finger: proximal + distal link (RY-H2 fingers are one-motor
    linkages); the motor's stroke is the MCP angle and the distal (PIP) joint
    follows it 1:1 (joint equality); link lengths (proximal / distal, m):
    index 0.045/0.040, middle 0.048/0.043, ring 0.045/0.040,
    pinky 0.038/0.034; radius 0.009; finger mass 0.02 kg per link.
  - thumb: rotation about the palm's long axis (110 deg swings it from beside
    the palm to under it), bend (30 deg) at its base, IP coupled 1:1;
    links 0.040 / 0.035.
  - position servo per motor: kp 4 N m/rad (a finger stiff enough to hold a
    cup; contact force shows up as the servo's tracking torque), damping
    ratio 1, armature 0.00005 kg m^2 (reflected rotor inertia), joint damping
    0.0002 N m s/rad (a free finger at full speed reads a few mA, as a real one);
    forcerange is set from each motor's commanded current limit at run time.
  - friction 1.0 (rubber finger pads), condim 4.
  - hand geoms collide with the world (table, objects) but not with each
    other or the other hand (contype 2, conaffinity 1): neighbouring fingers
    0.018 m apart would otherwise rub and read as contact current.
-->
<mujoco model="ry-h2">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="ryh2">
      <joint damping="0.0002" armature="0.00005" limited="true"/>
      <geom type="capsule" contype="2" conaffinity="1" condim="4" friction="1.0 0.02 0.001" rgba="0.75 0.75 0.78 1" mass="0.02"/>
      <position kp="4" dampratio="1" forcelimited="true" forcerange="-1.5 1.5"/>
    </default>
  </default>
  <worldbody>
    <body name="hand" childclass="ryh2" gravcomp="1">
      <geom name="palm" type="box" size="0.045 0.040 0.012" pos="0.060 0 0" mass="0.30" rgba="0.2 0.2 0.22 1"/>
      <site name="palm_center" pos="0.060 0 -0.012" size="0.005"/>
      <body name="index_prox" pos="0.105 0.027 0" gravcomp="1">
        <joint name="index_mcp" axis="0 1 0" range="0 1.4661"/>
        <geom fromto="0 0 0 0.045 0 0" size="0.009"/>
        <body name="index_dist" pos="0.045 0 0" gravcomp="1">
          <joint name="index_pip" axis="0 1 0" range="0 1.4661"/>
          <geom name="index_tip" fromto="0 0 0 0.040 0 0" size="0.009"/>
        </body>
      </body>
      <body name="middle_prox" pos="0.105 0.009 0" gravcomp="1">
        <joint name="middle_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.048 0 0" size="0.009"/>
        <body name="middle_dist" pos="0.048 0 0" gravcomp="1">
          <joint name="middle_pip" axis="0 1 0" range="0 1.5708"/>
          <geom name="middle_tip" fromto="0 0 0 0.043 0 0" size="0.009"/>
        </body>
      </body>
      <body name="ring_prox" pos="0.105 -0.009 0" gravcomp="1">
        <joint name="ring_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.045 0 0" size="0.009"/>
        <body name="ring_dist" pos="0.045 0 0" gravcomp="1">
          <joint name="ring_pip" axis="0 1 0" range="0 1.5708"/>
          <geom name="ring_tip" fromto="0 0 0 0.040 0 0" size="0.009"/>
        </body>
      </body>
      <body name="pinky_prox" pos="0.105 -0.027 0" gravcomp="1">
        <joint name="pinky_mcp" axis="0 1 0" range="0 1.5359"/>
        <geom fromto="0 0 0 0.038 0 0" size="0.009"/>
        <body name="pinky_dist" pos="0.038 0 0" gravcomp="1">
          <joint name="pinky_pip" axis="0 1 0" range="0 1.5359"/>
          <geom name="pinky_tip" fromto="0 0 0 0.034 0 0" size="0.009"/>
        </body>
      </body>
      <body name="thumb_base" pos="0.030 0.040 -0.006" gravcomp="1">
        <joint name="thumb_rot" axis="-1 0 0" range="0 1.9199"/>
        <geom fromto="0 0 0 0 0.015 0" size="0.010"/>
        <body name="thumb_prox" pos="0 0.015 0" gravcomp="1">
          <joint name="thumb_mcp" axis="0 0 -1" range="0 0.5236"/>
          <geom fromto="0 0 0 0 0.040 0" size="0.009"/>
          <body name="thumb_dist" pos="0 0.040 0" gravcomp="1">
            <joint name="thumb_ip" axis="0 0 -1" range="0 0.5236"/>
            <geom name="thumb_tip" fromto="0 0 0 0 0.035 0" size="0.009"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="hand" body2="index_prox"/>
    <exclude body1="hand" body2="middle_prox"/>
    <exclude body1="hand" body2="ring_prox"/>
    <exclude body1="hand" body2="pinky_prox"/>
    <exclude body1="hand" body2="thumb_base"/>
    <exclude body1="thumb_base" body2="thumb_prox"/>
  </contact>
  <equality>
    <joint joint1="index_pip" joint2="index_mcp" polycoef="0 1 0 0 0"/>
    <joint joint1="middle_pip" joint2="middle_mcp" polycoef="0 1 0 0 0"/>
    <joint joint1="ring_pip" joint2="ring_mcp" polycoef="0 1 0 0 0"/>
    <joint joint1="pinky_pip" joint2="pinky_mcp" polycoef="0 1 0 0 0"/>
    <joint joint1="thumb_ip" joint2="thumb_mcp" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <position name="m1" class="ryh2" joint="thumb_rot" ctrlrange="0 1.9199"/>
    <position name="m2" class="ryh2" joint="thumb_mcp" ctrlrange="0 0.5236"/>
    <position name="m3" class="ryh2" joint="index_mcp" ctrlrange="0 1.4661"/>
    <position name="m4" class="ryh2" joint="middle_mcp" ctrlrange="0 1.5708"/>
    <position name="m5" class="ryh2" joint="ring_mcp" ctrlrange="0 1.5708"/>
    <position name="m6" class="ryh2" joint="pinky_mcp" ctrlrange="0 1.5359"/>
  </actuator>
</mujoco>
