"""The scripted film-roll transfer: both palms on the roll's end faces carry it into the target area.

The operator script (workcell.operator) is played here through the same
interpolation the tracker and glove emulators use (cdf_fabric.emulation.script)
into a world in this process, for several seeds (the roll's start pose and yaw
vary): the world's own detectors must see the roll lifted and placed.  The
whole chain (emulators, bridges, `cdf demo --sim film-roll`) ran the same
script: see docs/sim.md.
"""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from cdf_fabric.emulation.script import OperatorScript, write_script  # noqa: E402
from workcell.operator import keyframes, script_length_s  # noqa: E402
from workcell.world import World  # noqa: E402


@pytest.mark.parametrize("seed", [0, 3, 4])
def test_the_scripted_operator_places_the_roll(tmp_path, seed):
    frames = keyframes("film-roll", seed)
    path = str(tmp_path / "operator.json")
    start_ns = 1_000_000_000_000
    write_script(path, frames, start_ns=start_ns)
    script = OperatorScript(path)
    world = World("film-roll", seed)
    dt = float(world.model.opt.timestep)
    steps_per_pose = 10                          # the tracker's 100 Hz against 500 Hz physics
    seen: dict[str, bool] = {}
    for k in range(int((script_length_s(frames) + 1.0) / (dt * steps_per_pose))):
        now_ns = start_ns + int(k * steps_per_pose * dt * 1e9)
        for side in ("left", "right"):
            sample = script.sample(side, now_ns)
            assert sample.pose_a == sample.pose_b == "flat", "the carry is done with open hands"
            assert world.set_wrist(side, sample.pos, sample.quat)
            world.command_hand(side, [0.0] * 6, [3.0] * 6, [1.0] * 6, [True] * 6)   # flat: every motor open
        world.step(steps_per_pose)
        for name, ok in world.success().items():
            seen[name] = seen.get(name, False) or ok
    assert world.counters.resets == 0
    assert seen == {"roll_lifted": True, "roll_placed": True}
    assert world.success()["roll_placed"], "and it stays in the target area once the hands let go"
