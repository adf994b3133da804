<!--
  Paper-cup stacking (the paper's first bimanual task), written for this project.
  ASSUMED: a cup is a SOLID cylinder (radius 0.036 m, height 0.090 m, mass
  0.030 kg, friction 0.9), so "stacked" means resting on top of another cup,
  not nested inside it (nesting needs a hollow, thin-walled cup: not modelled).
  Start poses are set per episode by workcell/scenes.py (seeded).
-->
<mujoco model="cups">
  <default>
    <default class="cup">
      <geom type="cylinder" size="0.036 0.045" mass="0.030" condim="4" friction="0.9 0.02 0.001"/>
    </default>
  </default>
  <worldbody>
    <body name="cup_a" pos="0.55 -0.12 0.795">
      <freejoint name="cup_a"/>
      <geom name="cup_a" class="cup" rgba="0.9 0.3 0.25 1"/>
    </body>
    <body name="cup_b" pos="0.55 0.12 0.795">
      <freejoint name="cup_b"/>
      <geom name="cup_b" class="cup" rgba="0.25 0.5 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
