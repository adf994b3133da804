"""Ruiyan codec, frame scanner, hand models, retargeting, smoothing, emulated motors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glove_bridge.emulator.operator_hand import named_poses
from hand_bridges import ruiyan
from hand_bridges.emulator.hand import EmulatedHand, HandEmulatorConfig
from hand_bridges.models import RY_H1, RY_H1_16, RY_H2, SHADOW
from hand_bridges.retarget import load_retargeter
from hand_bridges.smoothing import SmoothingConfig, TargetSmoother

VECTOR = bytes.fromhex("A5 02 01 08 AA 00 E7 03 00 04 00 00 48")
POSES = named_poses()


def test_vendor_test_vector():
    can_id, data = ruiyan.parse_frame(VECTOR)
    assert can_id == 0x102
    r = ruiyan.decode_reply_data(can_id - ruiyan.REPLY_ID_OFFSET, data)
    assert (r.motor, r.instr, r.status, r.position, r.velocity, r.current, r.pressure) == (2, 0xAA, 0, 999, 0, 4, 0)
    assert ruiyan.reply_frame(r) == VECTOR
    assert ruiyan.checksum(VECTOR[:12]) == 0x48


def test_control_command_layout():
    f = ruiyan.frame(3, ruiyan.control_payload(4095, 3000, 1000))
    assert f[:4] == bytes([0xA5, 3, 0, 8])
    assert f[4:12] == bytes([0xAA, 0xFF, 0x0F, 0xB8, 0x0B, 0xE8, 0x03, 0x00])
    assert f[12] == sum(f[:12]) & 0xFF



replies = st.builds(ruiyan.Reply, motor=st.integers(1, 16), instr=st.sampled_from([0xAA, 0xA0, 0xA5]),
                    status=st.integers(0, 255), position=st.integers(0, 4095), velocity=st.integers(-2048, 2047),
                    current=st.integers(-2048, 2047), pressure=st.integers(0, 4095))


@given(replies)
def test_reply_round_trip(r):
    can_id, data = ruiyan.parse_frame(ruiyan.reply_frame(r))
    assert ruiyan.decode_reply_data(can_id - 0x100, data) == r


@settings(max_examples=200, deadline=None)
@given(st.lists(replies, min_size=1, max_size=8), st.data())
def test_scanner_resyncs_on_garbage_and_split_buffers(rs, data):
    """Garbage between frames, corrupted frames, arbitrary chunking: every intact frame is recovered."""
    stream = b""
    intact = []
    for r in rs:
        f = ruiyan.reply_frame(r)
        stream += data.draw(st.binary(max_size=5), label="garbage")
        if data.draw(st.booleans(), label="corrupt"):
            bad = bytearray(f)
            bad[data.draw(st.integers(4, 11))] ^= 0x10
            stream += bytes(bad)
        else:
            stream += f
            intact.append(r)
    scanner = ruiyan.FrameScanner()
    got = []
    pos = 0
    while pos < len(stream):
        n = data.draw(st.integers(1, 20), label="chunk")
        got += scanner.feed(stream[pos:pos + n])
        pos += n
    decoded = [ruiyan.decode_reply_data(cid - 0x100, d) for cid, d in got]
    # garbage can by chance form a valid frame; every intact frame must be found, in order
    it = iter(decoded)
    assert all(any(r == x for x in it) for r in intact)


def test_scanner_never_splits_blindly():
    scanner = ruiyan.FrameScanner()
    frames = scanner.feed(b"\x00\x13" + VECTOR + VECTOR[:5])
    assert len(frames) == 1 and scanner.skipped == 2
    assert len(scanner.feed(VECTOR[5:])) == 1


# models and retargeting --------------------------------------------------
def test_ry_h1_differential_pair_and_left_swap():
    q = np.zeros(15)
    q[3], q[4] = math.radians(10), math.radians(45)   # index swing 10, proximal 45
    right = RY_H1.joints_to_motors(q, "right")
    left = RY_H1.joints_to_motors(q, "left")
    k = 4095 / 90
    assert right[3] == round(k * (5 + 45)) and right[4] == round(k * (-5 + 45))
    assert (left[3], left[4]) == (right[4], right[3])
    assert np.allclose(RY_H1.motors_to_joints(right, "right")[3:6], q[3:6], atol=math.radians(0.05))
    assert np.allclose(RY_H1.motors_to_joints(left, "left")[3:6], q[3:6], atol=math.radians(0.05))
    q16 = np.zeros(16)
    q16[15] = math.radians(55)
    assert RY_H1_16.joints_to_motors(q16, "right")[15] == round(4095 / 110 * 55)


# (swing, proximal) commanded -> (swing, proximal) the motors reach, degrees; the swing is kept
PAIR_EDGES = [((0, 0), (0, 0)), ((12, 0), (12, 6)), ((-12, 0), (-12, 6)), ((20, 0), (20, 10)),
              ((-20, 3), (-20, 10)), ((30, 0), (20, 10)), ((12, 90), (12, 84)), ((-20, 90), (-20, 80)),
              ((5, 45), (5, 45)), ((0, 90), (0, 90)), ((8, -5), (8, 4))]


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("commanded,reached", PAIR_EDGES)
def test_ry_h1_pair_clipped_in_joint_space(side, commanded, reached):
    q = np.zeros(15)
    q[3:5] = np.radians(commanded)            # index swing, proximal
    q[5] = math.radians(30)
    words = RY_H1.joints_to_motors(q, side)
    assert words.min() >= 0 and words.max() <= 4095
    back = np.degrees(RY_H1.motors_to_joints(words, side))
    assert back[3:5] == pytest.approx(reached, abs=0.05), f"motors reach {back[3:5]}"
    assert np.degrees(RY_H1.clip(q)[3:5]) == pytest.approx(reached, abs=1e-9)
    assert back[5] == pytest.approx(30, abs=0.05)
    assert np.array_equal(RY_H1.clip(RY_H1.clip(q)), RY_H1.clip(q))


@pytest.mark.parametrize("side", ["left", "right"])
def test_golden_ry_h2(side):
    r = load_retargeter(RY_H2, side)
    assert np.allclose(r(POSES["flat"]), 0.0, atol=1e-6)
    fist = np.degrees(r(POSES["fist"]))
    assert fist[2:] == pytest.approx([84.0, 84.0, 84.0, 84.0])     # 70 deg DIP x 1.2, fingers closed
    assert fist[1] == pytest.approx(30.0)                           # thumb bend: IP 50 x 0.6 = 30 (stroke)
    pinch = np.degrees(r(POSES["pinch"]))
    assert pinch[2] == pytest.approx(48.0) and pinch[0] == pytest.approx(75.0)   # index DIP 40; TM split 25 x 3
    assert RY_H2.joints_to_motors(r(POSES["fist"]), side)[2] == 4095


@pytest.mark.parametrize("side", ["left", "right"])
def test_golden_ry_h1(side):
    r = load_retargeter(RY_H1, side)
    assert np.allclose(r(POSES["flat"]), 0.0, atol=math.radians(0.5))
    fist = np.degrees(r(POSES["fist"]))
    assert fist[4] == pytest.approx(85.0)                                   # index proximal = MCP
    assert fist[5] == pytest.approx((70.0 + (70.0 + 0.23) / 0.989) / 2, abs=0.01)   # mean of PIP, DIP
    spread = np.degrees(r(POSES["spread"]))
    assert spread[3] == pytest.approx(12.0 if side == "right" else -12.0)   # index swing, mirrored on the left
    reached = np.degrees(RY_H1.motors_to_joints(RY_H1.joints_to_motors(r(POSES["spread"]), side), side))
    assert abs(reached[3]) == pytest.approx(12.0, abs=0.05) and reached[4] == pytest.approx(6.0, abs=0.05)


def test_golden_shadow_drives_pip_and_dip_separately():
    r = load_retargeter(SHADOW, "right")
    fist = r(POSES["fist"])
    names = list(SHADOW.joints)
    assert fist[names.index("FFJ1")] == pytest.approx(math.radians(70))
    assert fist[names.index("FFJ2")] == pytest.approx(math.radians((70 + 0.23) / 0.989))
    assert np.all(fist >= np.asarray(SHADOW.lo) - 1e-9) and np.all(fist <= np.asarray(SHADOW.hi) + 1e-9)
    assert fist[names.index("THJ2")] == pytest.approx(0.698)                # clamped to the Shadow limit


def test_smoother_bounds_step_and_converges():
    s = TargetSmoother(1, SmoothingConfig(max_velocity=8.0, max_acceleration=60.0))
    s.reset(np.zeros(1))
    dt = 1 / 200
    positions = [s.step(np.ones(1), dt)[0] for _ in range(200)]
    steps = np.diff([0.0, *positions])
    assert np.max(np.abs(steps)) <= 8.0 * dt + 1e-9
    assert positions[-1] == pytest.approx(1.0, abs=1e-6)
    assert max(positions) <= 1.0 + 1e-9, "must not overshoot"


# emulated motors -----------------------------------------------------------
def _control(hand: EmulatedHand, motor: int, pos: int, now: float, limit: int = 1000):
    reply = hand.handle(ruiyan.frame(motor, ruiyan.control_payload(pos, 3000, limit)), now)
    cid, data = ruiyan.parse_frame(reply)
    return ruiyan.decode_reply_data(cid - 0x100, data)


def test_object_blocks_finger_and_current_rises_with_push():
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6, objects={"index": 0.5}))
    _control(hand, 3, 4095, 0.0)
    r = _control(hand, 3, 4095, 2.0)
    assert r.position == round(0.5 * 4095)
    assert 190 < r.current < 220      # 2047 counts of push x 0.1 mA + 5 mA free current
    _control(hand, 3, round(0.5 * 4095) + 100, 2.1)     # a reply reports the state before its command
    small = _control(hand, 3, round(0.5 * 4095) + 100, 2.11)
    assert small.current == pytest.approx(5 + 0.1 * 100, abs=1)    # 15 mA: below 1 N
    free = _control(hand, 4, 4095, 2.2)
    assert free.current <= 5
    _control(hand, 3, 4095, 2.3, limit=100)
    assert _control(hand, 3, 4095, 2.31, limit=100).current <= 100     # current limit respected


def test_faults_and_clear():
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6, faults={3: (5, 0.0)}, silent_motors=(4,)))
    r = _control(hand, 3, 3000, 0.0)
    assert r.status == 5
    assert _control(hand, 3, 3000, 1.0).position == 0, "a motor in fault does not move"
    assert hand.handle(ruiyan.frame(4, ruiyan.control_payload(1, 1, 1)), 1.0) is None
    hand.handle(ruiyan.frame(3, ruiyan.simple_payload(ruiyan.Instr.CLEAR_FAULT)), 1.1)
    assert _control(hand, 3, 3000, 1.2).status == 0
    assert hand.handle(b"\xa5" + bytes(12), 1.3) is None            # bad checksum: silence
