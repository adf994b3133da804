<!--
  Shadow-class dexterous hand (24 joints, 20 actuators), RIGHT hand, written for
  this project (not Shadow's model files). The left hand is this file mirrored
  in y by workcell/build.py, as for the RY-H2.

  Known (the Shadow Dexterous Hand's published joint table): joints WRJ2, WRJ1;
  FF/MF/RF J4 (spread), J3, J2, J1; LF J5 (metacarpal), J4..J1; TH J5..J1, with
  their ranges in rad (below, the same numbers as cdf_fabric/hands.py);
  J1 and J2 of each long finger are coupled: one actuator (J0) drives their sum.
  ASSUMED (not published here; documented in docs/sim.md, change here only):
  - frame as the RY-H2 model: origin at the wrist mount, fingers along +x, palm
    (grasping side) facing -z, thumb on +y (right hand). Positive angles flex
    towards the palm; WRJ2, FFJ4 and MFJ4 positive towards the thumb side,
    RFJ4 and LFJ4 positive away from it (spreading the hand, as on the real hand).
  - wrist: WRJ2 (deviation, axis z) 0.020 m from the mount, WRJ1 (flexion,
    axis y) 0.010 m further; palm 0.095 long x 0.084 wide x 0.022 thick, 0.30 kg.
  - long fingers at the palm's far edge, 0.022 m apart (FF +0.033 .. LF -0.033);
    links proximal / middle / distal 0.045 / 0.025 / 0.026 m (LF 0.040 / 0.022 /
    0.024), radius 0.0095, 0.015 kg each. LF's metacarpal (LFJ5, axis x) starts
    0.035 m from the palm's base.
  - thumb at (0.030, 0.040, -0.008), links 0.038 / 0.032 / 0.028 m along +y:
    THJ5 rotates it under the palm (axis -x), THJ4 towards the fingers (axis -z),
    THJ3 and THJ2 at its middle joint, THJ1 flexes the tip (axis -x).
  - the coupled pair: J0 = J1 + J2 is a fixed tendon with a position servo;
    J1 and J2 carry equal small stiffness (0.02 N m/rad), so a free finger
    splits J0 evenly and a middle phalanx stopped by contact lets the distal one
    take the rest.
  - position servos kp 2 N m/rad (wrist 6), damping ratio 1, force range +-1.5
    N m (wrist +-6); joint damping 0.01 N m s/rad, armature 0.0005 kg m^2;
    friction 1.0, condim 4; hand geoms collide with the world only (contype 2,
    conaffinity 1), like the RY-H2.
-->
<mujoco model="shadow-class">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="shadow">
      <joint damping="0.01" armature="0.0005" limited="true"/>
      <geom type="capsule" contype="2" conaffinity="1" condim="4" friction="1.0 0.02 0.001" rgba="0.30 0.30 0.33 1" mass="0.015"/>
      <position kp="2" dampratio="1" forcelimited="true" forcerange="-1.5 1.5"/>
      <default class="coupled">
        <joint stiffness="0.02"/>
      </default>
      <default class="wrist">
        <position kp="6" forcerange="-6 6"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="hand" childclass="shadow" gravcomp="1">
      <geom name="forearm" fromto="0 0 0 0.015 0 0" size="0.018" mass="0.10" rgba="0.15 0.15 0.17 1"/>
      <body name="carpals" pos="0.020 0 0" gravcomp="1">
        <joint name="WRJ2" axis="0 0 1" range="-0.524 0.175"/>
        <geom fromto="0 0 0 0.008 0 0" size="0.016" mass="0.05" rgba="0.15 0.15 0.17 1"/>
        <body name="palm" pos="0.010 0 0" gravcomp="1">
          <joint name="WRJ1" axis="0 1 0" range="-0.698 0.489"/>
          <geom name="palm" type="box" size="0.0475 0.042 0.011" pos="0.0475 0 0" mass="0.30" rgba="0.2 0.2 0.22 1"/>
          <site name="palm_center" pos="0.0475 0 -0.011" size="0.005"/>
          <body name="ff_proximal" pos="0.095 0.033 0" gravcomp="1">
            <joint name="FFJ4" axis="0 0 1" range="-0.349 0.349"/>
            <joint name="FFJ3" axis="0 1 0" range="-0.262 1.571"/>
            <geom fromto="0 0 0 0.045 0 0" size="0.0095"/>
            <body name="ff_middle" pos="0.045 0 0" gravcomp="1">
              <joint name="FFJ2" class="coupled" axis="0 1 0" range="0 1.571"/>
              <geom fromto="0 0 0 0.025 0 0" size="0.0095"/>
              <body name="ff_distal" pos="0.025 0 0" gravcomp="1">
                <joint name="FFJ1" class="coupled" axis="0 1 0" range="0 1.571"/>
                <geom name="ff_tip" fromto="0 0 0 0.026 0 0" size="0.009"/>
              </body>
            </body>
          </body>
          <body name="mf_proximal" pos="0.095 0.011 0" gravcomp="1">
            <joint name="MFJ4" axis="0 0 1" range="-0.349 0.349"/>
            <joint name="MFJ3" axis="0 1 0" range="-0.262 1.571"/>
            <geom fromto="0 0 0 0.045 0 0" size="0.0095"/>
            <body name="mf_middle" pos="0.045 0 0" gravcomp="1">
              <joint name="MFJ2" class="coupled" axis="0 1 0" range="0 1.571"/>
              <geom fromto="0 0 0 0.025 0 0" size="0.0095"/>
              <body name="mf_distal" pos="0.025 0 0" gravcomp="1">
                <joint name="MFJ1" class="coupled" axis="0 1 0" range="0 1.571"/>
                <geom name="mf_tip" fromto="0 0 0 0.026 0 0" size="0.009"/>
              </body>
            </body>
          </body>
          <body name="rf_proximal" pos="0.095 -0.011 0" gravcomp="1">
            <joint name="RFJ4" axis="0 0 -1" range="-0.349 0.349"/>
            <joint name="RFJ3" axis="0 1 0" range="-0.262 1.571"/>
            <geom fromto="0 0 0 0.045 0 0" size="0.0095"/>
            <body name="rf_middle" pos="0.045 0 0" gravcomp="1">
              <joint name="RFJ2" class="coupled" axis="0 1 0" range="0 1.571"/>
              <geom fromto="0 0 0 0.025 0 0" size="0.0095"/>
              <body name="rf_distal" pos="0.025 0 0" gravcomp="1">
                <joint name="RFJ1" class="coupled" axis="0 1 0" range="0 1.571"/>
                <geom name="rf_tip" fromto="0 0 0 0.026 0 0" size="0.009"/>
              </body>
            </body>
          </body>
          <body name="lf_metacarpal" pos="0.035 -0.033 0" gravcomp="1">
            <joint name="LFJ5" axis="1 0 0" range="0 0.785"/>
            <geom fromto="0 0 0.004 0.055 0 0.004" size="0.008" mass="0.02"/>
            <body name="lf_proximal" pos="0.060 0 0" gravcomp="1">
              <joint name="LFJ4" axis="0 0 -1" range="-0.349 0.349"/>
              <joint name="LFJ3" axis="0 1 0" range="-0.262 1.571"/>
              <geom fromto="0 0 0 0.040 0 0" size="0.0095"/>
              <body name="lf_middle" pos="0.040 0 0" gravcomp="1">
                <joint name="LFJ2" class="coupled" axis="0 1 0" range="0 1.571"/>
                <geom fromto="0 0 0 0.022 0 0" size="0.0095"/>
                <body name="lf_distal" pos="0.022 0 0" gravcomp="1">
                  <joint name="LFJ1" class="coupled" axis="0 1 0" range="0 1.571"/>
                  <geom name="lf_tip" fromto="0 0 0 0.024 0 0" size="0.009"/>
                </body>
              </body>
            </body>
          </body>
          <body name="th_proximal" pos="0.030 0.040 -0.008" gravcomp="1">
            <joint name="THJ5" axis="-1 0 0" range="-1.047 1.047"/>
            <joint name="THJ4" axis="0 0 -1" range="0 1.222"/>
            <geom fromto="0 0 0 0 0.038 0" size="0.010"/>
            <body name="th_middle" pos="0 0.038 0" gravcomp="1">
              <joint name="THJ3" axis="0 0 -1" range="-0.209 0.209"/>
              <joint name="THJ2" axis="-1 0 0" range="-0.698 0.698"/>
              <geom fromto="0 0 0 0 0.032 0" size="0.0095"/>
              <body name="th_distal" pos="0 0.032 0" gravcomp="1">
                <joint name="THJ1" axis="-1 0 0" range="-0.262 1.571"/>
                <geom name="th_tip" fromto="0 0 0 0 0.028 0" size="0.009"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="palm" body2="lf_proximal"/>
    <exclude body1="palm" body2="th_middle"/>
    <exclude body1="hand" body2="palm"/>
  </contact>
  <tendon>
    <fixed name="FFJ0"><joint joint="FFJ1" coef="1"/><joint joint="FFJ2" coef="1"/></fixed>
    <fixed name="MFJ0"><joint joint="MFJ1" coef="1"/><joint joint="MFJ2" coef="1"/></fixed>
    <fixed name="RFJ0"><joint joint="RFJ1" coef="1"/><joint joint="RFJ2" coef="1"/></fixed>
    <fixed name="LFJ0"><joint joint="LFJ1" coef="1"/><joint joint="LFJ2" coef="1"/></fixed>
  </tendon>
  <actuator>
    <position name="A_WRJ2" class="wrist" joint="WRJ2" ctrlrange="-0.524 0.175"/>
    <position name="A_WRJ1" class="wrist" joint="WRJ1" ctrlrange="-0.698 0.489"/>
    <position name="A_FFJ4" class="shadow" joint="FFJ4" ctrlrange="-0.349 0.349"/>
    <position name="A_FFJ3" class="shadow" joint="FFJ3" ctrlrange="-0.262 1.571"/>
    <position name="A_FFJ0" class="shadow" tendon="FFJ0" ctrlrange="0 3.142"/>
    <position name="A_MFJ4" class="shadow" joint="MFJ4" ctrlrange="-0.349 0.349"/>
    <position name="A_MFJ3" class="shadow" joint="MFJ3" ctrlrange="-0.262 1.571"/>
    <position name="A_MFJ0" class="shadow" tendon="MFJ0" ctrlrange="0 3.142"/>
    <position name="A_RFJ4" class="shadow" joint="RFJ4" ctrlrange="-0.349 0.349"/>
    <position name="A_RFJ3" class="shadow" joint="RFJ3" ctrlrange="-0.262 1.571"/>
    <position name="A_RFJ0" class="shadow" tendon="RFJ0" ctrlrange="0 3.142"/>
    <position name="A_LFJ5" class="shadow" joint="LFJ5" ctrlrange="0 0.785"/>
    <position name="A_LFJ4" class="shadow" joint="LFJ4" ctrlrange="-0.349 0.349"/>
    <position name="A_LFJ3" class="shadow" joint="LFJ3" ctrlrange="-0.262 1.571"/>
    <position name="A_LFJ0" class="shadow" tendon="LFJ0" ctrlrange="0 3.142"/>
    <position name="A_THJ5" class="shadow" joint="THJ5" ctrlrange="-1.047 1.047"/>
    <position name="A_THJ4" class="shadow" joint="THJ4" ctrlrange="0 1.222"/>
    <position name="A_THJ3" class="shadow" joint="THJ3" ctrlrange="-0.209 0.209"/>
    <position name="A_THJ2" class="shadow" joint="THJ2" ctrlrange="-0.698 0.698"/>
    <position name="A_THJ1" class="shadow" joint="THJ1" ctrlrange="-0.262 1.571"/>
  </actuator>
</mujoco>
