"""Glove kinematics (eq. 1-3), cable following (eq. 4-7), calibration, RTU framing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdf_fabric.errors import ConfigError
from cdf_fabric.joints import GLOVE_JOINT_INDEX as J
from cdf_fabric.joints import GLOVE_JOINTS
from glove_bridge import rtu
from glove_bridge.cable import CableConfig, CableFollower, CableGeometry, cable_length, cable_length_matrix
from glove_bridge.calibration import GloveCalibration, fit_calibration, load_calibration
from glove_bridge.emulator.operator_hand import named_poses
from glove_bridge.kinematics import (
    DEG,
    KinematicsConfig,
    counts_to_joints,
    joints_to_counts,
    pip_from_dip,
    words_to_counts,
    words_to_joints,
)
from glove_bridge.registers import encode_offset_word, signed_offset_word

KIN = KinematicsConfig()


def bitwise_crc(data: bytes) -> bytes:
    """Independent Modbus CRC-16 (init 0xFFFF, poly 0xA001), low byte first."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return bytes([crc & 0xFF, crc >> 8])


def test_crc_known_vector_and_independent_implementation():
    assert rtu.crc16(bytes.fromhex("010300000001")) == bytes.fromhex("840A")
    for body in (b"\x01\x03\x00\x01\x00\x15", bytes(range(40))):
        assert rtu.crc16(body) == bitwise_crc(body)


def test_request_and_reply_shapes():
    assert rtu.read_request(0x0001, 21).hex() == "0103000100" + "15" + bitwise_crc(bytes.fromhex("010300010015")).hex()
    reply = rtu.read_reply(list(range(21)))
    assert len(reply) == 47 and reply[:3] == b"\x01\x03\x2a"
    assert rtu.parse_read_reply(reply, 21) == list(range(21))
    wm = rtu.write_multiple_request(0x0002, [1, 2, 3, 4, 5])
    assert len(wm) == 9 + 10 and wm[6] == 10 and rtu.request_length(wm) == len(wm)
    assert rtu.request_length(rtu.read_request(1, 1)) == 8
    assert rtu.request_length(b"\x01\x2b\x00") is None
    with pytest.raises(ValueError, match="CRC"):
        rtu.parse_read_reply(reply[:-1] + bytes([reply[-1] ^ 1]), 21)


@given(st.integers(-4095, 4095))
def test_offset_word_wraps_and_decodes_signed(delta):
    word = encode_offset_word(delta)
    assert 0 <= word <= 0xFFFF
    assert signed_offset_word(word) == delta


def test_wrapped_word_is_negative_not_a_spike():
    # 600 counts below zero: raw - zero + 500 = -100, reported as 65436; it must decode as -600
    assert encode_offset_word(-600) == 65436
    assert signed_offset_word(65436) == -600
    assert signed_offset_word(65000) == 65000 - 65536 - 500


def test_flat_hand_maps_to_about_zero():
    angles = words_to_joints([500] * 21)
    assert np.all(np.abs(angles) < 0.5 * DEG)


def test_eq1_mcp_by_hand():
    # 512 counts on the index MCP cable: theta_em = 512 * 2pi/4096 = pi/4; theta1 = r_g * theta_em / r1
    counts = np.zeros(21, dtype=np.int64)
    counts[6] = 512
    angles = counts_to_joints(counts, KIN)
    assert angles[J["index_mcp"]] == pytest.approx(18.0 * (math.pi / 4) / 16.25)


def test_eq3_dip_with_coupling_by_hand():
    # Put only the DIP cable: r_g*theta_ed = r2'*theta2 + r3'*theta3, theta2_deg = (theta3_deg + 0.23)/0.989
    theta3 = 40 * DEG
    theta2 = (40 + 0.230) / 0.989 * DEG
    cable_mm = 19.31 * theta2 + 17.42 * theta3
    counts = np.zeros(21, dtype=np.int64)
    counts[7] = round(cable_mm / 18.0 / (2 * math.pi / 4096))
    angles = counts_to_joints(counts, KIN)
    assert angles[J["index_dip"]] == pytest.approx(theta3, abs=0.1 * DEG)
    assert angles[J["index_pip"]] == pytest.approx(theta2, abs=0.1 * DEG)
    assert pip_from_dip(0.0, KIN) == pytest.approx(0.230 / 0.989 * DEG)


@pytest.mark.parametrize("pose", ["flat", "fist", "pinch", "grasp", "spread"])
def test_inverse_model_round_trip(pose):
    joints = named_poses()[pose]
    counts = joints_to_counts(joints, KIN)
    words = [500] * 21
    for w, c in counts.items():
        words[w] = encode_offset_word(round(c))
    back = words_to_joints(words, KIN)
    assert np.max(np.abs(back - joints)) < 0.2 * DEG


def test_words_length_checked():
    with pytest.raises(ValueError):
        words_to_counts([500] * 20)


# cable following ---------------------------------------------------------
GEOM = CableGeometry()


def test_straight_finger_is_straight_path_plus_sigma():
    straight = GEOM.guides["C2"][0] * -1 + GEOM.l0 + GEOM.l1 + GEOM.l2 - (GEOM.l0 - GEOM.margin)
    assert cable_length((0, 0, 0), GEOM, 2.0) == pytest.approx(straight + 2.0)
    follower = CableFollower(CableConfig(r_s=10.0, sigma=2.0))
    # straight finger: the servo pays out exactly sigma
    assert follower.servo_angles(np.zeros(20))[1] == pytest.approx(2.0 / 10.0)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_length_grows_monotonically_with_flexion(joint):
    lengths = []
    for deg in range(0, 111, 5):
        theta = [0.0, 0.0, 0.0]
        theta[joint] = deg * DEG
        lengths.append(cable_length(tuple(theta), GEOM, 2.0))
    assert all(b > a for a, b in zip(lengths, lengths[1:], strict=False))


def test_two_poses_by_hand():
    # One joint bent: the path changes only across that joint. Before joint B (PIP) the guide is at
    # (d, h) from the joint, after it R(theta)(-d, h); the rest of the path is unchanged.
    d, h = GEOM.margin, GEOM.height
    for theta in (30 * DEG, 90 * DEG):
        across = math.hypot(d + d * math.cos(theta) + h * math.sin(theta), h - (-d * math.sin(theta) + h * math.cos(theta)))
        expected = cable_length((0, 0, 0), GEOM, 2.0) - 2 * d + across
        assert cable_length((0, theta, 0), GEOM, 2.0) == pytest.approx(expected)


@settings(max_examples=200, deadline=None)
@given(st.tuples(*[st.floats(-0.3, 1.9)] * 3))
def test_unrolled_chain_equals_eq7_matrices(theta):
    assert cable_length(theta, GEOM, 2.0) == pytest.approx(cable_length_matrix(theta, GEOM, 2.0))


# calibration -------------------------------------------------------------
def _poses_scaled(scale: float):
    poses = named_poses()
    return poses["flat"], poses["fist"] * scale, poses["spread"] * scale


def test_fit_recovers_scale():
    flat, fist, spread = _poses_scaled(0.8)  # a glove whose cables read 80 % of the true motion
    cal = fit_calibration("left", flat, fist, spread)
    assert cal.joints["index_mcp"].scale == pytest.approx(1 / 0.8)
    corrected = cal.apply(fist, KIN)
    assert corrected[J["index_mcp"]] == pytest.approx(85 * DEG)
    assert corrected[J["index_pip"]] == pytest.approx(pip_from_dip(corrected[J["index_dip"]], KIN))


def test_fit_refuses_a_fist_that_did_not_move():
    flat = named_poses()["flat"]
    with pytest.raises(ConfigError, match="fist"):
        fit_calibration("left", flat, flat, flat)


def test_calibration_file_round_trip_and_hash(tmp_path):
    cal = fit_calibration("right", *_poses_scaled(1.1))
    path = tmp_path / "c.json"
    digest = cal.save(path)
    back = load_calibration(path)
    assert back.hash == digest == cal.hash
    assert back.joints == cal.joints
    assert GloveCalibration("right").hash != digest


def test_edited_or_foreign_calibration_rejected(tmp_path):
    path = tmp_path / "c.json"
    fit_calibration("left", *_poses_scaled(1.0)).save(path)
    data = json.loads(path.read_text())
    data["joints"]["index_mcp"]["scale"] = 2.0
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="hash"):
        load_calibration(path)
    data["version"] = 99
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="version"):
        load_calibration(path)
    path.write_text("{not json")
    with pytest.raises(ConfigError):
        load_calibration(path)


def test_apply_clips_to_range():
    cal = GloveCalibration("left")
    cal.joints["index_mcp"].hi = 1.0
    out = cal.apply(np.full(len(GLOVE_JOINTS), 1.5), KIN)
    assert out[J["index_mcp"]] == 1.0
