<!--
  agibot-like: a 7-DoF bimanual humanoid upper body with a vertical lift, of the
  AgiBot class the CDF-Glove paper drives. Written for this project; AgiBot's exact
  numbers are not public, so every dimension below is ASSUMED (see robots/README.md):
  shoulder width 0.40 m, upper arm 0.30 m, forearm 0.28 m, wrist-to-flange 0.08 m,
  shoulders 0.35 m above the lift carriage, carriage 0.65 m above the base at lift 0,
  lift travel 0..0.45 m. Frames: base x forward, y left, z up (robot_base).
  Arm chain per side (shoulder-elbow-wrist): shoulder pitch (y), roll (x), yaw (z),
  elbow (y), wrist yaw (z), pitch (y), roll (x). With all joints at 0 the arm hangs
  straight down; the end-effector site `<side>_ee` is the hand mount (flange face).
-->
<mujoco model="agibot-like">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <default>
    <joint limited="true" damping="2" armature="0.05"/>
    <geom contype="0" conaffinity="0" density="800"/>
  </default>
  <worldbody>
    <body name="base">
      <geom type="box" size="0.18 0.22 0.05" pos="0 0 0.05" rgba="0.25 0.25 0.28 1"/>
      <geom type="cylinder" fromto="0 0 0.1 0 0 0.65" size="0.05" rgba="0.4 0.4 0.45 1"/>
      <body name="carriage" pos="0 0 0.65">
        <joint name="lift" type="slide" axis="0 0 1" range="0 0.45" damping="50"/>
        <geom type="box" size="0.10 0.17 0.20" pos="0 0 0.20" rgba="0.85 0.85 0.9 1"/>
        <geom type="sphere" size="0.09" pos="0 0 0.50" rgba="0.9 0.9 0.95 1"/>
        <body name="left_shoulder" pos="0 0.20 0.35">
          <joint name="left_shoulder_pitch" axis="0 1 0" range="-3.0 1.2"/>
          <geom type="sphere" size="0.055" rgba="0.35 0.35 0.4 1"/>
          <body name="left_shoulder_link">
                    <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
            <joint name="left_shoulder_roll" axis="1 0 0" range="-0.5 2.8"/>
            <body name="left_upper_arm">
              <joint name="left_shoulder_yaw" axis="0 0 1" range="-2.9 2.9"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.045" rgba="0.8 0.8 0.82 1"/>
              <body name="left_forearm" pos="0 0 -0.30">
                <joint name="left_elbow" axis="0 1 0" range="-2.6 0.0"/>
                <geom type="capsule" fromto="0 0 0 0 0 -0.28" size="0.04" rgba="0.8 0.8 0.82 1"/>
                <body name="left_wrist" pos="0 0 -0.28">
                  <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
                  <joint name="left_wrist_yaw" axis="0 0 1" range="-2.9 2.9"/>
                  <body name="left_wrist_link">
                    <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
                    <joint name="left_wrist_pitch" axis="0 1 0" range="-1.2 1.2"/>
                    <body name="left_flange">
                      <joint name="left_wrist_roll" axis="1 0 0" range="-1.5 1.5"/>
                      <geom type="cylinder" fromto="0 0 0 0 0 -0.08" size="0.035" rgba="0.3 0.3 0.3 1"/>
                      <site name="left_ee" pos="0 0 -0.08" size="0.01" rgba="1 0.2 0.2 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="right_shoulder" pos="0 -0.20 0.35">
          <joint name="right_shoulder_pitch" axis="0 1 0" range="-3.0 1.2"/>
          <geom type="sphere" size="0.055" rgba="0.35 0.35 0.4 1"/>
          <body name="right_shoulder_link">
                    <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
            <joint name="right_shoulder_roll" axis="1 0 0" range="-2.8 0.5"/>
            <body name="right_upper_arm">
              <joint name="right_shoulder_yaw" axis="0 0 1" range="-2.9 2.9"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.30" size="0.045" rgba="0.8 0.8 0.82 1"/>
              <body name="right_forearm" pos="0 0 -0.30">
                <joint name="right_elbow" axis="0 1 0" range="-2.6 0.0"/>
                <geom type="capsule" fromto="0 0 0 0 0 -0.28" size="0.04" rgba="0.8 0.8 0.82 1"/>
                <body name="right_wrist" pos="0 0 -0.28">
                  <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
                  <joint name="right_wrist_yaw" axis="0 0 1" range="-2.9 2.9"/>
                  <body name="right_wrist_link">
                    <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 4e-4"/>
                    <joint name="right_wrist_pitch" axis="0 1 0" range="-1.2 1.2"/>
                    <body name="right_flange">
                      <joint name="right_wrist_roll" axis="1 0 0" range="-1.5 1.5"/>
                      <geom type="cylinder" fromto="0 0 0 0 0 -0.08" size="0.035" rgba="0.3 0.3 0.3 1"/>
                      <site name="right_ee" pos="0 0 -0.08" size="0.01" rgba="1 0.2 0.2 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="lift" joint="lift" kp="5000" ctrllimited="false"/>
    <position name="left_shoulder_pitch" joint="left_shoulder_pitch" kp="300" ctrllimited="false"/>
    <position name="left_shoulder_roll" joint="left_shoulder_roll" kp="300" ctrllimited="false"/>
    <position name="left_shoulder_yaw" joint="left_shoulder_yaw" kp="300" ctrllimited="false"/>
    <position name="left_elbow" joint="left_elbow" kp="300" ctrllimited="false"/>
    <position name="left_wrist_yaw" joint="left_wrist_yaw" kp="60" ctrllimited="false"/>
    <position name="left_wrist_pitch" joint="left_wrist_pitch" kp="60" ctrllimited="false"/>
    <position name="left_wrist_roll" joint="left_wrist_roll" kp="60" ctrllimited="false"/>
    <position name="right_shoulder_pitch" joint="right_shoulder_pitch" kp="300" ctrllimited="false"/>
    <position name="right_shoulder_roll" joint="right_shoulder_roll" kp="300" ctrllimited="false"/>
    <position name="right_shoulder_yaw" joint="right_shoulder_yaw" kp="300" ctrllimited="false"/>
    <position name="right_elbow" joint="right_elbow" kp="300" ctrllimited="false"/>
    <position name="right_wrist_yaw" joint="right_wrist_yaw" kp="60" ctrllimited="false"/>
    <position name="right_wrist_pitch" joint="right_wrist_pitch" kp="60" ctrllimited="false"/>
    <position name="right_wrist_roll" joint="right_wrist_roll" kp="60" ctrllimited="false"/>
  </actuator>
</mujoco>
