"""The hand registry (cdf_fabric.hands): one spec per hand type, read by every consumer.

A test-only hand is registered and each consumer must pick it up with no other
edit: the hand model and retargeting, the haptics force mapping, the recorder
layout and features, the monitor, and the CLI's hand choices; the wire schemas
too, when the hand is registered before cdf_fabric.messages is imported.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from cdf_fabric import hands
from cdf_fabric.hands import HandSpec, hand_spec, hand_types
from cdf_fabric.joints import GLOVE_JOINT_INDEX

TEST_HAND = "test-h7"
JOINTS = ("thumb_rot", "thumb_flex", "index", "middle", "ring", "pinky", "wrist")
SPEC_ARGS = dict(
    name=TEST_HAND, joints=JOINTS, limits=tuple((0.0, math.radians(90.0)) for _ in JOINTS), joint_counts=(7,),
    motor_ids=tuple(range(21, 28)), bus="ruiyan", motor_map="stroke", force_motors=(1, 2, 3, 4, 5),
    skeleton=(("thumb_tm_split", "thumb_rot", 1.0), ("index_dip", "index", 0.5)))


@pytest.fixture
def test_hand(tmp_path):
    """The test-only hand, registered for one test, with its own retarget file."""
    retarget = tmp_path / "test-h7.json"
    retarget.write_text(json.dumps({"hand": TEST_HAND, "joints": [
        {"joint": "index", "sources": {"index_dip": 1.0}, "scale": 2.0}]}))
    spec = hands.register(HandSpec(**SPEC_ARGS, retarget=str(retarget)))
    yield spec
    hands.unregister(TEST_HAND)


def test_builtin_hands_are_the_wire_contracts():
    assert hand_types() == ("ry-h2", "ry-h1", "shadow", "shadow-sim")
    assert hand_types(bus="ruiyan") == ("ry-h2", "ry-h1")
    assert hand_spec("ry-h1").joint_names(15)[-1] == "pinky_distal"
    assert hand_spec("ry-h1").joint_names(16)[-1] == "thumb_second"
    with pytest.raises(KeyError, match="known: ry-h2, ry-h1, shadow, shadow-sim"):
        hand_spec("ry-h9")
    with pytest.raises(KeyError, match="not 7"):
        hand_spec("ry-h2").joint_names(7)


def test_a_second_spec_of_a_name_and_inconsistent_specs_are_refused():
    with pytest.raises(ValueError, match="already registered"):
        hands.register(hand_spec("ry-h2"))
    for bad in (dict(limits=((0.0, 1.0),)), dict(motor_ids=(1, 2)), dict(joint_counts=(6,)),
                dict(force_motors=(1, 2, 9)), dict(skeleton=(("index_dip", "nope", 1.0),))):
        with pytest.raises(ValueError, match=TEST_HAND):
            HandSpec(**{**SPEC_ARGS, **bad})
    assert TEST_HAND not in hand_types()


def test_hand_model_and_retargeting_read_the_spec(test_hand):
    from hand_bridges.models import hand_model
    from hand_bridges.retarget import load_retargeter

    model = hand_model(TEST_HAND)
    assert model.joints == JOINTS and model.motor_ids == tuple(range(21, 28))
    assert model.hi == (math.radians(90.0),) * 7
    words = model.joints_to_motors(np.full(7, math.radians(45.0)), "left")
    assert list(words) == [2048] * 7                  # the "stroke" map: half of 0..4095 over 0..90 deg
    glove = np.zeros(len(GLOVE_JOINT_INDEX))
    glove[GLOVE_JOINT_INDEX["index_dip"]] = 0.2
    glove[GLOVE_JOINT_INDEX["middle_dip"]] = 0.3      # no source of this hand's file
    target = load_retargeter(model, "right")(glove)   # the spec's default retarget file
    assert target[JOINTS.index("index")] == pytest.approx(0.4)
    assert np.count_nonzero(target) == 1


def test_haptics_force_reads_the_force_motors(test_hand):
    from haptics.force import ForceConfig, ForceEstimator

    est = ForceEstimator(ForceConfig(amps_per_newton=0.1, tau_s=0.0))
    current = [0.9, 0.1, 0.2, 0.3, 0.4, 0.5, 0.9]      # motors 0 and 6 carry no fingertip force
    assert est.update(TEST_HAND, current, 0.0) == pytest.approx([1.0, 2.0, 3.0, 4.0, 5.0])
    assert est.update("shadow-sim", [0.0] * 24, 0.0) is None


def test_recorder_layout_names_the_joints(test_hand):
    from episode_recorder.layout import features_of, layout

    feats = {f.name: f.names for f in features_of(layout(TEST_HAND, 7))}
    assert "left.hand.wrist" in feats["action"] and "right.hand.thumb_rot" in feats["observation.state"]
    assert "left.force.pinky" in feats["observation.force"]
    with pytest.raises(KeyError):
        layout(TEST_HAND, 6)


def test_monitor_draws_the_hand(test_hand):
    from rig_monitor.robot_pose import glove_like

    pose = glove_like(TEST_HAND, [0.1, 0.0, 0.8, 0.0, 0.0, 0.0, 0.0])
    assert pose[GLOVE_JOINT_INDEX["thumb_tm_split"]] == pytest.approx(0.1)
    assert pose[GLOVE_JOINT_INDEX["index_dip"]] == pytest.approx(0.4)
    assert np.count_nonzero(pose) == 2
    assert glove_like(TEST_HAND, [0.1] * 6) is None


def test_cli_offers_the_hand(test_hand, tmp_path):
    from cdf_cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["hand", TEST_HAND, "--side", "left"]).hand == TEST_HAND
    assert parser.parse_args(["emulate", "hand", TEST_HAND, "--link", str(tmp_path / "h")]).hand == TEST_HAND
    assert parser.parse_args(["record", "--hands", TEST_HAND, "--out", str(tmp_path)]).hands == TEST_HAND
    assert parser.parse_args(["demo", "--hands", TEST_HAND]).hands == TEST_HAND
    hands.unregister(TEST_HAND)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["hand", TEST_HAND, "--side", "left"])


# The wire schemas are made when cdf_fabric.messages is imported: a fresh interpreter registers the
# test hand first, then sends its messages through encode/decode and the monitor's logger.
WIRE_AND_MONITOR = """
import json, sys
import rerun as rr
from rerun.chunk import RrdReader
from cdf_fabric import hands
hands.register(hands.HandSpec(**json.loads(sys.argv[1])))
from cdf_fabric import messages as m
from cdf_fabric.errors import MessageError
from cdf_fabric.schema import decode
from rig_monitor.rerun_log import RigLogger
hand = hands.hand_types()[-1]
cmd = m.HandCommand(hand=hand, target=[0.2] * 7, motor=[900] * 7, src_ns=1)
cur = m.HandCurrent(hand=hand, current=[0.1] * 7, force=[1.0] * 7, src_ns=1)
cmd, cur = (decode(type(x), x.encode()) for x in (cmd, cur))
try:
    m.HandCommand(hand=hand, target=[0.2] * 6, motor=[])
    refused = ""
except MessageError as exc:
    refused = str(exc)
rr.init("cdf-hand-registry-test")
rr.save(sys.argv[2])
logger = RigLogger()
logger.handle("hand/left/command", cmd, 10**9)
logger.handle("hand/left/current", cur, 10**9)
rr.disconnect()
print(json.dumps({"hand": cmd.hand, "motor": len(cmd.motor), "refused": refused,
                  "entities": sorted({c.entity_path for c in RrdReader(sys.argv[2]).stream().collect().stream()})}))
"""


def test_wire_and_monitor_carry_a_hand_registered_before_import(tmp_path):
    out = subprocess.run([sys.executable, "-c", WIRE_AND_MONITOR, json.dumps(SPEC_ARGS), str(tmp_path / "m.rrd")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["hand"] == TEST_HAND and got["motor"] == 7
    assert "7" in got["refused"], "a length the hand does not have is refused"
    assert {"/left/hand/position_rad/command", "/world/left/robot", "/left/hand/force_N"} <= set(got["entities"])
