"""The Shadow-class hand in the simulated world: measured by physics, driven by the glove through the bridge.

World-level tests run the MuJoCo model in this process (the coupled distal
pair, holding, refused commands); the end-to-end test runs every hop as a
process on a real router: glove emulator -> glove bridge -> `cdf hand shadow`
-> sim/left/hand/command -> `cdf sim` -> sim/left/hand/state -> the bridge's
hand/left/state, which must be the physics' measurement, not its own target.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cdf_fabric.hands import SHADOW_JOINTS, hand_spec  # noqa: E402
from cdf_fabric.streams import HAND_COMMAND, HAND_STATE, NODE_STATUS  # noqa: E402
from workcell.hands import SHADOW  # noqa: E402
from workcell.world import World  # noqa: E402

from .conftest import wait_for_line  # noqa: E402
from .helpers.fabric import Collector  # noqa: E402
from .helpers.glove import start_bridge, start_glove_emulator  # noqa: E402

J = {name: i for i, name in enumerate(SHADOW_JOINTS)}
LO = np.array([lo for lo, _ in hand_spec("shadow").limits])
SPAN = np.array([hi - lo for lo, hi in hand_spec("shadow").limits])


def fractions(**rad: float) -> list[float]:
    """A command of joint range fractions: the named joints at these angles, every other one at 0 rad."""
    q = np.zeros(len(SHADOW_JOINTS))
    for name, value in rad.items():
        q[J[name]] = value
    return ((q - LO) / SPAN).tolist()


def measured(world: World, side: str = "left") -> np.ndarray:
    return LO + np.asarray(world.hand_state(side)["position"]) * SPAN


def test_world_rows_are_the_registry_joints():
    assert [r.joint for r in SHADOW] == list(SHADOW_JOINTS)
    world = World("shadow-gestures")
    assert world.model.nu == 2 * 20, "20 actuators per hand: the coupled pairs share one"
    assert len(world.hand_state("left")["position"]) == 24


def test_the_coupled_pair_actuates_the_sum_and_a_free_finger_splits_it():
    world = World("shadow-gestures")
    n = len(SHADOW_JOINTS)
    assert world.command_hand("left", fractions(FFJ3=0.5, FFJ2=0.8, FFJ1=0.2), [1.0] * n, [1.0] * n, [True] * n)
    world.step(600)                                            # 1.2 s of physics
    q = measured(world)
    assert q[J["FFJ3"]] == pytest.approx(0.5, abs=0.03)
    assert q[J["FFJ1"]] + q[J["FFJ2"]] == pytest.approx(1.0, abs=0.03), "J0 = J1 + J2 follows the summed target"
    assert abs(q[J["FFJ1"]] - q[J["FFJ2"]]) < 0.05, "one actuator: a free finger cannot bend DIP and PIP apart"
    assert world.counters.resets == 0


def test_bad_commands_are_refused_and_a_joint_that_loses_its_command_holds_where_it_is():
    world = World("shadow-gestures")
    n = len(SHADOW_JOINTS)
    assert not world.command_hand("right", [float("nan")] * n, [1.0] * n, [1.0] * n, [True] * n)
    assert not world.command_hand("right", fractions()[:20], [1.0] * 20, [1.0] * 20, [True] * 20)
    assert world.counters.refused_commands == 2
    assert world.command_hand("right", fractions(MFJ3=1.2, MFJ2=0.6, MFJ1=0.6), [1.0] * n, [1.0] * n, [True] * n)
    world.step(600)
    bent = measured(world, "right")
    assert bent[J["MFJ3"]] == pytest.approx(1.2, abs=0.03)
    # the same command with MF disabled (a fault, a lost command): MF holds bent, it does not fall open
    enabled = [not name.startswith("MF") for name in SHADOW_JOINTS]
    assert world.command_hand("right", fractions(), [1.0] * n, [1.0] * n, enabled)
    world.step(600)
    after = measured(world, "right")
    for name in ("MFJ3", "MFJ2", "MFJ1"):
        assert after[J[name]] == pytest.approx(bent[J[name]], abs=0.02), name
    assert after[J["FFJ3"]] == pytest.approx(0.0, abs=0.02), "the enabled joints took the new command"
    world.reset("test")
    world.step(300)
    assert np.allclose(measured(world, "right"), measured(World("shadow-gestures"), "right"), atol=0.02), \
        "after a reset every servo holds the start pose"


def test_the_model_file_has_the_registry_joint_ranges():
    """One joint table: the registry's limits (what the bridge scales by) are the model's ranges."""
    world = World("shadow-gestures")
    for i, name in enumerate(SHADOW_JOINTS):
        lo, hi = world.model.jnt_range[world.model.joint(f"left_{name}").id]
        assert (lo, hi) == pytest.approx(hand_spec("shadow").limits[i], abs=1e-3), name


def _shadow_rig(procs, router, tmp_path, zsession):
    """cdf sim (shadow-gestures) + a fist-holding glove emulator + glove bridge + `cdf hand shadow`, left side."""
    sim = procs.cdf("sim", "--scene", "shadow-gestures", "--connect", router)
    wait_for_line(sim, "running scene shadow-gestures")
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    start_bridge(procs, router, glove_link)
    hand = procs.cdf("hand", "shadow", "--side", "left", "--connect", router)
    wait_for_line(hand, "running")
    s = zsession(router)
    return sim, hand, s, Collector(s, HAND_STATE.key("left"), HAND_STATE), \
        Collector(s, HAND_COMMAND.key("left"), HAND_COMMAND)


FF3, FF2, FF1 = J["FFJ3"], J["FFJ2"], J["FFJ1"]


def _at_fist(commands):
    def reached(state) -> bool:                # the fist's index MCP, as the physics measured it
        target = commands.items[-1][1].target if commands.items else None
        return (target is not None and target[FF3] > 0.5
                and abs(state.position[FF3] - target[FF3]) < 0.05
                and abs(state.position[FF2] + state.position[FF1] - target[FF2] - target[FF1]) < 0.08)
    return reached


def test_glove_drives_the_simulated_shadow_and_its_state_is_measured(procs, router, tmp_path, zsession):
    sim, _, s, states, commands = _shadow_rig(procs, router, tmp_path, zsession)
    state = states.wait_for(_at_fist(commands), timeout=40, what="the simulated index finger at the fist's target")
    assert state.hand == "shadow" and not state.simulated, "a physics measurement, not the bridge's own target"
    # the world stops: the bridge has nothing measured to publish, and says so
    sim.send_signal(signal.SIGTERM)
    sim.wait(20)
    status = Collector(s, NODE_STATUS.key("left", device="hand"), NODE_STATUS)
    status.wait_for(lambda st: st.counters.get("no_world_state", 0) > 0 and st.health == "degraded", timeout=20,
                    what="the hand bridge reporting the lost world")


def test_a_stopping_bridge_lets_the_simulated_hand_go_where_it_is(procs, router, tmp_path, zsession):
    from cdf_fabric.streams import SIM_HAND_COMMAND

    _, hand, s, states, commands = _shadow_rig(procs, router, tmp_path, zsession)
    states.wait_for(_at_fist(commands), timeout=40, what="the simulated index finger at the fist's target")
    sent = Collector(s, SIM_HAND_COMMAND.key("left"), SIM_HAND_COMMAND)
    sent.wait(1, timeout=10)
    hand.send_signal(signal.SIGTERM)
    hand.wait(20)
    last = sent.wait_for(lambda cmd: not any(cmd.enabled), timeout=10, what="the bridge's release on exit")
    assert last.target[FF3] > 0.5, "released where the finger was, not opened"


def test_without_a_world_the_bridge_commands_nothing(procs, router, tmp_path, zsession):
    """A (re)started Shadow bridge reads the world before it drives it: no command until a world answers."""
    from cdf_fabric.streams import SIM_HAND_COMMAND

    s = zsession(router)
    sent = Collector(s, SIM_HAND_COMMAND.key("left"), SIM_HAND_COMMAND)
    status = Collector(s, NODE_STATUS.key("left", device="hand"), NODE_STATUS)
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    start_bridge(procs, router, glove_link)
    wait_for_line(procs.cdf("hand", "shadow", "--side", "left", "--connect", router), "running")
    status.wait_for(lambda st: st.counters.get("no_world_state", 0) > 0, timeout=20,
                    what="the bridge reporting that no world answers")
    assert sent.items == [], "glove samples came, but nothing may be commanded before the hand is read"
