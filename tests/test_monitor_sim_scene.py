"""The monitor draws the simulated workcell from sim/both/world: every visible geom where the world put it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

import rerun as rr  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

from cdf_fabric import messages as m  # noqa: E402
from rig_monitor.rerun_log import RigLogger  # noqa: E402
from rig_monitor.sim_scene import SimScene  # noqa: E402
from workcell.world import World  # noqa: E402


def world_message(world: World) -> m.SimWorld:
    poses, joints = world.snapshot()
    return m.SimWorld(scene=world.scene, sim_time=float(world.data.time), bodies=world.free_bodies, poses=poses,
                      joints=joints, rtf=1.0, resets=0, success=world.success(), src_ns=1)


def test_the_scene_is_drawn_where_the_world_has_its_bodies():
    world = World("cups", seed=3)
    world.step(200)
    msg = world_message(world)
    shapes = SimScene().shapes(msg)
    assert shapes is not None and {"box", "capsule", "cylinder"} <= set(shapes)
    centres = shapes["cylinder"]["pos"]
    for cup in ("cup_a", "cup_b"):
        where = np.asarray(msg.pose(cup)[:3])
        assert np.min(np.linalg.norm(centres - where, axis=1)) < 1e-6, f"{cup} drawn where the world has it"
    # a finger link follows its hinge: bending the index moves its capsules
    before = shapes["capsule"]["pos"].copy()
    bent = dict(msg.joints)
    bent["left_index_mcp"] = 1.2
    moved = SimScene().shapes(m.SimWorld(**{**{f: getattr(msg, f) for f in msg.__struct_fields__}, "joints": bent}))
    assert np.sum(np.linalg.norm(moved["capsule"]["pos"] - before, axis=1) > 1e-3) >= 2


def test_the_shadow_scene_is_drawn_and_the_layout_is_sent_once(tmp_path):
    rrd = tmp_path / "sim.rrd"
    rr.init("sim_scene_test", spawn=False)
    rr.save(str(rrd))
    logger = RigLogger()
    layouts = []
    logger.on_first_sim_world = lambda: layouts.append(1)
    world = World("shadow-gestures")
    for i in range(4):
        world.step(10)
        msg = world_message(world)
        logger.handle("sim/both/world", msg, 1_000_000_000 * (i + 1))
    rr.disconnect()
    rows: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows.get("/world/sim/capsules", 0) == 4 and rows.get("/world/sim/boxes", 0) == 4, sorted(rows)
    assert layouts == [1], "the layout with the scene view is sent when the first world shows up, once"


def test_a_world_running_another_hand_than_its_scene_is_drawn_with_that_hand():
    """`cdf sim --scene cups --hand shadow`: the world state's hinges say Shadow, and the Shadow is drawn."""
    world = World("cups", seed=1, hand="shadow")
    shadow = SimScene().shapes(world_message(world))
    ry_h2 = SimScene().shapes(world_message(World("cups", seed=1)))
    assert len(shadow["capsule"]["pos"]) > len(ry_h2["capsule"]["pos"]), "the Shadow has more finger links"
