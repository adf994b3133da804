<!--
  RY-H1 (Ruiyan, 15 motors), RIGHT hand, written for this project. The left hand
  is this file mirrored in y by workcell/build.py, with motors 1 and 2 of each
  finger swapped (the vendor's "left hands swap m1 and m2").

  Known (Ruiyan): three motors per finger in finger order thumb..pinky (IDs
  1..15): swing, proximal, distal. Swing and proximal form a differential
  pair, m1 = K (swing / 2 + prox), m2 = K (-swing / 2 + prox), K = 4095 / 90
  per degree; distal 4095 / 75 per degree; ranges swing +-20 deg, proximal
  0..90, distal 0..75. Here each pair motor is a position servo on a fixed
  tendon (0.5 swing + prox, -0.5 swing + prox; its 0..90 deg is the motor's
  0..4095), the distal motor one on the PIP joint. The optional 16th motor is
  not modelled.
  ASSUMED (not published; documented in docs/sim.md, change here only):
  - frame, palm and finger spacing as the RY-H2 model (ry_h2.xml): origin at
    the wrist mount, fingers +x, palm facing -z, thumb +y; palm 0.090 long x
    0.080 wide x 0.024 thick, 0.30 kg.
  - long fingers: proximal / middle / distal links (m): index 0.045/0.025/0.022,
    middle 0.048/0.027/0.023, ring 0.045/0.025/0.022, pinky 0.038/0.021/0.019;
    the DIP follows the PIP 1:1 (joint equality); 0.015 kg per link.
  - thumb at (0.030, 0.040, -0.006): swing about the palm's long axis, then
    proximal, distal (PIP, DIP coupled 1:1); links 0.040 / 0.032 / 0.026.
  - servos, damping, armature, friction and collisions as the RY-H2 model.
-->
<mujoco model="ry-h1">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="ryh1">
      <joint damping="0.0002" armature="0.00005" limited="true"/>
      <geom type="capsule" contype="2" conaffinity="1" condim="4" friction="1.0 0.02 0.001" rgba="0.80 0.80 0.82 1" mass="0.015"/>
      <position kp="4" dampratio="1" forcelimited="true" forcerange="-1.5 1.5"/>
    </default>
  </default>
  <worldbody>
    <body name="hand" childclass="ryh1" gravcomp="1">
      <geom name="palm" type="box" size="0.045 0.040 0.012" pos="0.060 0 0" mass="0.30" rgba="0.2 0.2 0.22 1"/>
      <site name="palm_center" pos="0.060 0 -0.012" size="0.005"/>
      <body name="index_prox" pos="0.105 0.027 0" gravcomp="1">
        <joint name="index_swing" axis="0 0 1" range="-0.3491 0.3491"/>
        <joint name="index_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.045 0 0" size="0.009"/>
        <body name="index_mid" pos="0.045 0 0" gravcomp="1">
          <joint name="index_pip" axis="0 1 0" range="0 1.3090"/>
          <geom fromto="0 0 0 0.025 0 0" size="0.0085"/>
          <body name="index_dist" pos="0.025 0 0" gravcomp="1">
            <joint name="index_dip" axis="0 1 0" range="0 1.3090"/>
            <geom name="index_tip" fromto="0 0 0 0.022 0 0" size="0.008"/>
          </body>
        </body>
      </body>
      <body name="middle_prox" pos="0.105 0.009 0" gravcomp="1">
        <joint name="middle_swing" axis="0 0 1" range="-0.3491 0.3491"/>
        <joint name="middle_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.048 0 0" size="0.009"/>
        <body name="middle_mid" pos="0.048 0 0" gravcomp="1">
          <joint name="middle_pip" axis="0 1 0" range="0 1.3090"/>
          <geom fromto="0 0 0 0.027 0 0" size="0.0085"/>
          <body name="middle_dist" pos="0.027 0 0" gravcomp="1">
            <joint name="middle_dip" axis="0 1 0" range="0 1.3090"/>
            <geom name="middle_tip" fromto="0 0 0 0.023 0 0" size="0.008"/>
          </body>
        </body>
      </body>
      <body name="ring_prox" pos="0.105 -0.009 0" gravcomp="1">
        <joint name="ring_swing" axis="0 0 1" range="-0.3491 0.3491"/>
        <joint name="ring_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.045 0 0" size="0.009"/>
        <body name="ring_mid" pos="0.045 0 0" gravcomp="1">
          <joint name="ring_pip" axis="0 1 0" range="0 1.3090"/>
          <geom fromto="0 0 0 0.025 0 0" size="0.0085"/>
          <body name="ring_dist" pos="0.025 0 0" gravcomp="1">
            <joint name="ring_dip" axis="0 1 0" range="0 1.3090"/>
            <geom name="ring_tip" fromto="0 0 0 0.022 0 0" size="0.008"/>
          </body>
        </body>
      </body>
      <body name="pinky_prox" pos="0.105 -0.027 0" gravcomp="1">
        <joint name="pinky_swing" axis="0 0 1" range="-0.3491 0.3491"/>
        <joint name="pinky_mcp" axis="0 1 0" range="0 1.5708"/>
        <geom fromto="0 0 0 0.038 0 0" size="0.009"/>
        <body name="pinky_mid" pos="0.038 0 0" gravcomp="1">
          <joint name="pinky_pip" axis="0 1 0" range="0 1.3090"/>
          <geom fromto="0 0 0 0.021 0 0" size="0.0085"/>
          <body name="pinky_dist" pos="0.021 0 0" gravcomp="1">
            <joint name="pinky_dip" axis="0 1 0" range="0 1.3090"/>
            <geom name="pinky_tip" fromto="0 0 0 0.019 0 0" size="0.008"/>
          </body>
        </body>
      </body>
      <body name="thumb_prox" pos="0.030 0.040 -0.006" gravcomp="1">
        <joint name="thumb_swing" axis="-1 0 0" range="-0.3491 0.3491"/>
        <joint name="thumb_mcp" axis="0 0 -1" range="0 1.5708"/>
        <geom fromto="0 0 0 0 0.040 0" size="0.010"/>
        <body name="thumb_mid" pos="0 0.040 0" gravcomp="1">
          <joint name="thumb_pip" axis="0 0 -1" range="0 1.3090"/>
          <geom fromto="0 0 0 0 0.032 0" size="0.009"/>
          <body name="thumb_dist" pos="0 0.032 0" gravcomp="1">
            <joint name="thumb_dip" axis="0 0 -1" range="0 1.3090"/>
            <geom name="thumb_tip" fromto="0 0 0 0 0.026 0" size="0.0085"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="hand" body2="thumb_prox"/>
    <exclude body1="hand" body2="index_prox"/>
    <exclude body1="hand" body2="middle_prox"/>
    <exclude body1="hand" body2="ring_prox"/>
    <exclude body1="hand" body2="pinky_prox"/>
  </contact>
  <tendon>
    <fixed name="thumb_pair1"><joint joint="thumb_swing" coef="0.5"/><joint joint="thumb_mcp" coef="1"/></fixed>
    <fixed name="thumb_pair2"><joint joint="thumb_swing" coef="-0.5"/><joint joint="thumb_mcp" coef="1"/></fixed>
    <fixed name="index_pair1"><joint joint="index_swing" coef="0.5"/><joint joint="index_mcp" coef="1"/></fixed>
    <fixed name="index_pair2"><joint joint="index_swing" coef="-0.5"/><joint joint="index_mcp" coef="1"/></fixed>
    <fixed name="middle_pair1"><joint joint="middle_swing" coef="0.5"/><joint joint="middle_mcp" coef="1"/></fixed>
    <fixed name="middle_pair2"><joint joint="middle_swing" coef="-0.5"/><joint joint="middle_mcp" coef="1"/></fixed>
    <fixed name="ring_pair1"><joint joint="ring_swing" coef="0.5"/><joint joint="ring_mcp" coef="1"/></fixed>
    <fixed name="ring_pair2"><joint joint="ring_swing" coef="-0.5"/><joint joint="ring_mcp" coef="1"/></fixed>
    <fixed name="pinky_pair1"><joint joint="pinky_swing" coef="0.5"/><joint joint="pinky_mcp" coef="1"/></fixed>
    <fixed name="pinky_pair2"><joint joint="pinky_swing" coef="-0.5"/><joint joint="pinky_mcp" coef="1"/></fixed>
  </tendon>
  <equality>
    <joint joint1="thumb_dip" joint2="thumb_pip" polycoef="0 1 0 0 0"/>
    <joint joint1="index_dip" joint2="index_pip" polycoef="0 1 0 0 0"/>
    <joint joint1="middle_dip" joint2="middle_pip" polycoef="0 1 0 0 0"/>
    <joint joint1="ring_dip" joint2="ring_pip" polycoef="0 1 0 0 0"/>
    <joint joint1="pinky_dip" joint2="pinky_pip" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <position name="m1" class="ryh1" tendon="thumb_pair1" ctrlrange="0 1.5708"/>
    <position name="m2" class="ryh1" tendon="thumb_pair2" ctrlrange="0 1.5708"/>
    <position name="m3" class="ryh1" joint="thumb_pip" ctrlrange="0 1.3090"/>
    <position name="m4" class="ryh1" tendon="index_pair1" ctrlrange="0 1.5708"/>
    <position name="m5" class="ryh1" tendon="index_pair2" ctrlrange="0 1.5708"/>
    <position name="m6" class="ryh1" joint="index_pip" ctrlrange="0 1.3090"/>
    <position name="m7" class="ryh1" tendon="middle_pair1" ctrlrange="0 1.5708"/>
    <position name="m8" class="ryh1" tendon="middle_pair2" ctrlrange="0 1.5708"/>
    <position name="m9" class="ryh1" joint="middle_pip" ctrlrange="0 1.3090"/>
    <position name="m10" class="ryh1" tendon="ring_pair1" ctrlrange="0 1.5708"/>
    <position name="m11" class="ryh1" tendon="ring_pair2" ctrlrange="0 1.5708"/>
    <position name="m12" class="ryh1" joint="ring_pip" ctrlrange="0 1.3090"/>
    <position name="m13" class="ryh1" tendon="pinky_pair1" ctrlrange="0 1.5708"/>
    <position name="m14" class="ryh1" tendon="pinky_pair2" ctrlrange="0 1.5708"/>
    <position name="m15" class="ryh1" joint="pinky_pip" ctrlrange="0 1.3090"/>
  </actuator>
</mujoco>
