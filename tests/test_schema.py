"""Schema encode/decode: round trips, and every kind of malformed payload rejected."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdf_fabric import messages as m
from cdf_fabric.errors import MessageError
from cdf_fabric.schema import decode
from cdf_fabric.streams import STREAMS


def sample_messages() -> list[m.Message]:
    """One valid instance of every schema in the registry."""
    return [
        m.GloveRaw(words=list(range(500, 521))),
        m.GloveJoints(angles=[0.01 * i for i in range(20)], calib_hash="abcd"),
        m.GloveServo(position=[0.1] * 5, target=[0.2] * 5, mode=[1, 1, 2, 0, 1], torque=[0, 0, 500, 0, 0]),
        m.HapticsCommand(level=[0, 1, 2, 3, 0], lra_mode=[255, 1, 1, 255, 255, 255], lra_gain=[255, 54, 90, 255, 255, 255],
                         ff_mode=[1, 1, 1, 2, 1], ff_tension=[0, 0, 0, 0.5, 0], force=[0, 0.2, 0.7, 1.5, 0],
                         released=False, reason=""),
        m.HapticsRelease(reason="manual", detail="operator"),
        m.HandCommand(hand="ry-h2", target=[0.1] * 6, motor=[100] * 6),
        m.HandCommand(hand="shadow-sim", target=[0.0] * 24, motor=[]),
        m.HandState(hand="ry-h1", position=[0.2] * 15, velocity=[0.0] * 15, status=[0] * 15, pressure=[0] * 15),
        m.HandCurrent(hand="ry-h1", current=[0.065] * 16, force=[1.0] * 16),
        m.TrackerPose(position=[0.1, 0.2, 0.3], quat=[0, 0, 0, 1], lin_vel=[0, 0, 0], ang_vel=[0, 0, 0],
                      frame="robot_base", valid=True, serial="LHR-1234"),
        m.NodeStatus(node="glove/left", health="ok", counters={"crc_errors": 2}, stats={"loop_hz": 200.0},
                     config_hash="ff", uptime_s=1.5),
    ]


def test_every_registered_schema_has_a_sample():
    assert {type(x) for x in sample_messages()} == {s.schema for s in STREAMS}


@pytest.mark.parametrize("msg", sample_messages(), ids=lambda x: x.SCHEMA)
def test_round_trip(msg):
    msg.seq, msg.src_ns, msg.pub_ns = 7, 1_700_000_000_000_000_000, 1_700_000_000_000_100_000
    back = decode(type(msg), msg.encode())
    assert back == msg


def _mutate(msg: m.Message, **changes) -> bytes:
    data = msg.to_dict()
    data.update(changes)
    return msgpack.packb(data, use_bin_type=True)


JOINTS = m.GloveJoints(angles=[0.0] * 20, calib_hash="")


@pytest.mark.parametrize("payload, reason", [
    (b"", "malformed"),
    (b"\xc1", "malformed"),
    (msgpack.packb([1, 2, 3]), "not_a_map"),
    (_mutate(JOINTS, v=2), "version"),
    (_mutate(JOINTS, v=True), "version"),
    (_mutate(JOINTS, angles=[0.0] * 19), "length"),
    (_mutate(JOINTS, angles=[0.0] * 19 + [math.nan]), "non_finite"),
    (_mutate(JOINTS, angles=[0.0] * 19 + [math.inf]), "non_finite"),
    (_mutate(JOINTS, angles=[0.0] * 19 + [4.0]), "range"),
    (_mutate(JOINTS, angles=[0.0] * 19 + ["x"]), "type"),
    (_mutate(JOINTS, angles=[0.0] * 19 + [True]), "type"),
    (_mutate(JOINTS, angles="0" * 20), "type"),
    (_mutate(JOINTS, seq=-1), "range"),
    (_mutate(JOINTS, calib_hash=5), "type"),
    (_mutate(JOINTS, extra=1), "unknown_field"),
    (msgpack.packb({"v": 1, "seq": 0}), "missing_field"),
])
def test_malformed_payloads_raise_message_error(payload, reason):
    with pytest.raises(MessageError) as info:
        decode(m.GloveJoints, payload)
    assert info.value.reason == reason


def test_cross_field_rules():
    bad_quat = m.TrackerPose(position=[0, 0, 0], quat=[0, 0, 0, 0.5], lin_vel=[0] * 3, ang_vel=[0] * 3,
                             frame="w", valid=True, serial="")
    with pytest.raises(MessageError, match="quat"):
        bad_quat.encode()
    with pytest.raises(MessageError, match="ry-h2"):
        m.HandCommand(hand="ry-h2", target=[0.0] * 15, motor=[]).encode()
    with pytest.raises(MessageError, match="velocity"):
        m.HandState(hand="ry-h2", position=[0.0] * 6, velocity=[0.0] * 5, status=[0] * 6, pressure=[0] * 6).encode()


def test_encode_refuses_invalid_content():
    with pytest.raises(MessageError):
        m.GloveJoints(angles=[math.nan] * 20, calib_hash="").encode()


msgpack_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | st.floats() | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda children: st.lists(children, max_size=25) | st.dictionaries(st.text(max_size=8), children, max_size=8),
    max_leaves=40,
)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_escape_as_other_errors(payload):
    for spec in STREAMS:
        try:
            decode(spec.schema, payload)
        except MessageError:
            pass


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(sample_messages()), st.data())
def test_mutated_fields_are_rejected_or_valid(msg, data):
    """Replace one field with a random value: decode either rejects it or returns a fully valid message."""
    fields = list(msg.to_dict())
    name = data.draw(st.sampled_from(fields))
    value = data.draw(msgpack_values)
    payload = _mutate(msg, **{name: value})
    try:
        back = decode(type(msg), payload)
    except MessageError:
        return
    # Accepted: it must re-encode (i.e. pass every check) and carry only finite numbers.
    back.encode()
