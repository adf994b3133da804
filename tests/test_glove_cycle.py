"""The glove bridge's per-cycle code: the compiled model equals the reference, the write policy.

CycleModel (glove_bridge/cycle_model.py) folds kinematics and calibration
into plain-float rows for the board loop; it must give what the readable
reference gives (counts_to_joints + GloveCalibration.apply) for any counts
and any calibration.  The cable follower's plain-float chain must agree
with eq. 7 evaluated literally.  `targets_due` decides when 0x0002 goes on
the line now that the loop runs at the line's pace.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cdf_fabric.caps import FF_FOLLOW, FF_LOCK, FF_OFF
from cdf_fabric.joints import FINGERS, GLOVE_JOINTS
from glove_bridge.cable import CableConfig, CableFollower, cable_length_matrix, finger_chain
from glove_bridge.calibration import GloveCalibration, JointCalibration
from glove_bridge.cycle_model import CycleModel
from glove_bridge.kinematics import KinematicsConfig, counts_from_words, counts_to_joints, words_to_counts
from glove_bridge.outputs import Outputs, targets_due
from glove_bridge.registers import SERVO_TICKS_PER_TURN

KIN = KinematicsConfig()
counts21 = st.lists(st.integers(-3000, 3000), min_size=21, max_size=21)


def odd_calibration(seed: int) -> GloveCalibration:
    rng = np.random.default_rng(seed)
    cal = GloveCalibration(side="left")
    for n in GLOVE_JOINTS:
        lo = float(rng.uniform(-4.0, 0.5))
        cal.joints[n] = JointCalibration(scale=float(rng.uniform(0.5, 1.6)), offset=float(rng.uniform(-0.2, 0.2)),
                                         lo=lo, hi=lo + float(rng.uniform(0.1, 5.0)))
    return cal


@settings(max_examples=200, deadline=None)
@given(counts21, st.integers(0, 3))
def test_cycle_model_equals_the_reference(counts, seed):
    cal = odd_calibration(seed) if seed else GloveCalibration(side="left")
    model = CycleModel(KIN, cal)
    want = cal.apply(counts_to_joints(np.array(counts), KIN), KIN)
    got = model.angles(counts)
    assert all(type(v) is float for v in got)
    assert np.allclose(got, want, atol=1e-9, rtol=0), np.abs(np.asarray(got) - want).max()


@given(st.lists(st.integers(0, 65535), min_size=21, max_size=21))
def test_plain_counts_equal_the_array_version(words):
    assert counts_from_words(words) == words_to_counts(words).tolist()


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-0.3, 1.7), min_size=20, max_size=20))
def test_servo_ticks_follow_eq7_literally(joints):
    cfg = CableConfig()
    follower = CableFollower(cfg)
    got = follower.servo_ticks(joints)
    assert all(type(t) is int for t in got)
    for i, f in enumerate(FINGERS):
        flat = cable_length_matrix((0.0, 0.0, 0.0), cfg.geometry[f], 0.0)
        length = cable_length_matrix(finger_chain(np.asarray(joints), f), cfg.geometry[f], cfg.sigma)
        want = (length - flat) / cfg.r_s * SERVO_TICKS_PER_TURN / (2 * math.pi)
        assert abs(got[i] - want) <= 0.5 + 1e-6, (f, got[i], want)


def written(targets, modes, at):
    return Outputs(targets=list(targets), modes=list(modes), targets_at=at)


def test_moving_follow_targets_wait_for_the_follow_period():
    modes = [FF_FOLLOW] * 5
    out = written([100] * 5, modes, at=10.0)
    assert not targets_due([101] * 5, modes, out, now=10.004, follow_period=0.01)
    assert targets_due([101] * 5, modes, out, now=10.011, follow_period=0.01)


def test_unmoved_targets_are_not_rewritten():
    modes = [FF_FOLLOW] * 5
    out = written([100] * 5, modes, at=10.0)
    assert not targets_due([100] * 5, modes, out, now=20.0, follow_period=0.01)


def test_a_mode_change_is_written_at_once():
    before = [FF_FOLLOW] * 5
    out = written([100] * 5, before, at=10.0)
    lock = [FF_FOLLOW, FF_LOCK, FF_FOLLOW, FF_FOLLOW, FF_FOLLOW]
    assert targets_due([100] * 5, lock, out, now=10.001, follow_period=0.01)
    # a finger newly driven (off -> follow) too
    out = written([None, 100, 100, 100, 100], [FF_OFF] + before[1:], at=10.0)
    assert targets_due([100] * 5, before, out, now=10.001, follow_period=0.01)
    # nothing written yet
    assert targets_due([100] * 5, before, Outputs(), now=0.0, follow_period=0.01)


def test_off_fingers_never_make_a_write_due():
    modes = [FF_OFF, FF_FOLLOW, FF_OFF, FF_OFF, FF_OFF]
    out = written([None, 100, None, None, None], modes, at=10.0)
    assert not targets_due([None, 100, None, None, None], modes, out, now=30.0, follow_period=0.01)
