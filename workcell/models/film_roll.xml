<!--
  Plastic film roll transfer (the paper's second bimanual task), written for this project.
  ASSUMED: the roll is a solid cylinder lying on its side (radius 0.045 m,
  length 0.14 m, mass 0.15 kg, friction 0.8); the target area is a 0.16 x
  0.16 m square marked on the table (visual only) centred at (0.55, 0.20).
-->
<mujoco model="film-roll">
  <worldbody>
    <body name="roll" pos="0.55 -0.20 0.795" quat="0.7071068 0.7071068 0 0">
      <freejoint name="roll"/>
      <geom name="roll" type="cylinder" size="0.045 0.07" mass="0.15" condim="4" friction="0.8 0.02 0.001"
            rgba="0.85 0.85 0.95 1"/>
    </body>
    <site name="target_area" type="box" pos="0.55 0.20 0.7505" size="0.08 0.08 0.0005" rgba="0.2 0.8 0.3 0.6"/>
  </worldbody>
</mujoco>
