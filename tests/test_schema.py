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

from .helpers.messages import sample_messages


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
    (_mutate(JOINTS, v=JOINTS.VERSION + 1), "version"),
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
    (msgpack.packb({"v": JOINTS.VERSION, "seq": 0}), "missing_field"),
])
def test_malformed_payloads_raise_message_error(payload, reason):
    with pytest.raises(MessageError) as info:
        decode(m.GloveJoints, payload)
    assert info.value.reason == reason


def test_cross_field_rules():
    """Cross-field rules run in __post_init__: on construction, and on decode of foreign bytes."""
    with pytest.raises(MessageError, match="quat"):
        m.TrackerPose(position=[0, 0, 0], quat=[0, 0, 0, 0.5], lin_vel=[0] * 3, ang_vel=[0] * 3,
                      frame="w", valid=True, serial="")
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


def _header_less(msg: m.Message, *names: str) -> bytes:
    data = msg.to_dict()
    for name in names:
        del data[name]
    return msgpack.packb(data, use_bin_type=True)


@pytest.mark.parametrize("name, reason", [("v", "version"), ("seq", "missing_field"), ("src_ns", "missing_field"),
                                          ("pub_ns", "missing_field"), ("calib_hash", "missing_field")])
def test_every_field_is_required_on_the_wire(name, reason):
    """Header fields have constructor defaults, but a payload without one is refused."""
    with pytest.raises(MessageError) as info:
        decode(m.GloveJoints, _header_less(JOINTS, name))
    assert info.value.reason == reason


STATUS = m.NodeStatus(node="n", health="ok", counters={}, stats={}, config_hash="", uptime_s=0.0)


@pytest.mark.parametrize("msg, changes, reason", [
    (STATUS, {"uptime_s": math.inf}, "non_finite"),          # a float bounded on one side only
    (STATUS, {"uptime_s": math.nan}, "non_finite"),
    (STATUS, {"uptime_s": -1.0}, "range"),
    (STATUS, {"stats": {"hz": math.nan}}, "non_finite"),     # map values
    (STATUS, {"stats": {"hz": -math.inf}}, "non_finite"),
    (STATUS, {"counters": {"x": -1}}, "range"),
    (STATUS, {"counters": {f"c{i}": 0 for i in range(129)}}, "length"),
    (STATUS, {"counters": {"x" * 257: 0}}, "length"),
    (STATUS, {"node": "x" * 257}, "length"),
    (STATUS, {"health": "fine"}, "range"),
    (JOINTS, {"seq": 2**64 - 1}, None),                       # seq spans uint64, beyond int64
    (JOINTS, {"src_ns": 2**63}, "range"),
    (JOINTS, {"angles": [0.0] * 65}, "length"),
    (JOINTS, {"angles": [0.0] * 19 + [-math.inf]}, "non_finite"),
    (JOINTS, {"angles": [0.0] * 19 + [-4.0]}, "range"),
    (JOINTS, {"calib_hash": b"ab"}, "type"),
])
def test_limits_and_reasons(msg, changes, reason):
    payload = _mutate(msg, **changes)
    if reason is None:
        decode(type(msg), payload)
        return
    with pytest.raises(MessageError) as info:
        decode(type(msg), payload)
    assert info.value.reason == reason


def test_too_large_is_refused_before_decoding():
    with pytest.raises(MessageError) as info:
        decode(m.GloveJoints, b"\x80" + b"\x00" * 70_000)
    assert info.value.reason == "too_large"


def test_cross_field_rules_on_decode():
    """Foreign bytes that break a cross-field rule are refused with the rule's reason."""
    pose = m.TrackerPose(position=[0, 0, 0], quat=[0, 0, 0, 1], lin_vel=[0] * 3, ang_vel=[0] * 3,
                         frame="w", valid=True, serial="")
    cases = [
        (pose, {"quat": [0, 0, 0, 0.5]}, "range"),
        (m.HandState(hand="ry-h2", position=[0.0] * 6, velocity=[0.0] * 6, status=[0] * 6, pressure=[0] * 6),
         {"velocity": [0.0] * 5}, "length"),
        (m.HandCommand(hand="ry-h2", target=[0.0] * 6, motor=[0] * 6), {"target": [0.0] * 15, "motor": []}, "length"),
        (m.HandCommand(hand="ry-h2", target=[0.0] * 6, motor=[0] * 6), {"motor": [0] * 15}, "length"),
    ]
    for msg, changes, reason in cases:
        with pytest.raises(MessageError) as info:
            decode(type(msg), _mutate(msg, **changes))
        assert info.value.reason == reason, changes


def test_encode_refuses_what_receivers_refuse():
    """Producer-side checks: construction does not validate values, encode does (msgspec would pack them)."""
    cases = [
        (m.GloveJoints(angles=[0.0] * 20, calib_hash="", seq=2**64), "range"),
        (m.GloveJoints(angles=[0.0] * 20, calib_hash="", src_ns=-1), "range"),
        (m.GloveJoints(angles=[0.0] * 19 + [math.inf], calib_hash=""), "non_finite"),
        (m.GloveJoints(angles=[0.0] * 20, calib_hash=object()), "type"),
        (m.GloveJoints(angles=[0.0] * 21, calib_hash=""), "length"),
        (m.HapticsCommand(level=[0] * 5, lra_mode=[255] * 6, lra_gain=[256] * 6, ff_mode=[0] * 5,
                          ff_tension=[0.0] * 5, force=[0.0] * 5, released=False, reason=""), "range"),
    ]
    for msg, reason in cases:
        with pytest.raises(MessageError) as info:
            msg.encode()
        assert info.value.reason == reason, msg


def test_numpy_values_encode_as_plain_numbers():
    np = pytest.importorskip("numpy")
    msg = m.GloveServo(position=np.zeros(5), target=[np.float64(0.5)] * 5, mode=np.array([1, 1, 2, 0, 1]),
                       torque=[np.int64(0)] * 5)
    back = decode(m.GloveServo, msg.encode())
    assert back.position == [0.0] * 5 and back.mode == [1, 1, 2, 0, 1]
    assert msg.to_dict()["target"] == [0.5] * 5


def test_every_field_is_bounded():
    """Every float has both bounds (so NaN/inf never pass) and every string, array and map a size limit."""
    import msgspec

    def walk(t, where):
        t = getattr(t, "type", t) if isinstance(t, msgspec.inspect.Metadata) else t
        if isinstance(t, msgspec.inspect.FloatType):
            assert t.ge is not None and t.le is not None, f"{where}: float without both bounds"
        elif isinstance(t, msgspec.inspect.StrType):
            assert t.max_length is not None and t.max_length <= 256, f"{where}: string without a limit"
        elif isinstance(t, msgspec.inspect.ListType):
            assert t.max_length is not None and t.max_length <= 64, f"{where}: array without a limit"
            walk(t.item_type, f"{where}[]")
        elif isinstance(t, msgspec.inspect.DictType):
            assert t.max_length is not None and t.max_length <= 128, f"{where}: map without a limit"
            walk(t.key_type, f"{where} key")
            walk(t.value_type, f"{where} value")
        elif isinstance(t, msgspec.inspect.IntType):
            assert t.ge is not None, f"{where}: int without a lower bound"
        elif isinstance(t, msgspec.inspect.BytesType):
            assert t.max_length is not None and t.max_length <= spec.schema.MAX_PAYLOAD_BYTES, f"{where}: bytes"
        else:
            assert isinstance(t, msgspec.inspect.BoolType | msgspec.inspect.LiteralType), f"{where}: {t}"

    for spec in STREAMS:
        for f in msgspec.inspect.type_info(spec.schema).fields:
            walk(f.type, f"{spec.schema.SCHEMA}.{f.name}")


def test_camera_image_limits():
    """Images have their own payload limit (far above the 64 KiB of control messages), and bad bytes are dropped."""
    big = m.CameraImage(frame_index=0, device_ns=0, width=1280, height=720, encoding="png16",
                        data=b"\x89PNG\r\n\x1a\n" + bytes(2_000_000))
    assert decode(m.CameraImage, big.encode()).data == big.data
    too_big = big.to_dict()
    too_big["data"] = b"\x89PNG\r\n\x1a\n" + bytes(m.MAX_IMAGE_BYTES)
    with pytest.raises(MessageError) as err:
        decode(m.CameraImage, msgpack.packb(too_big, use_bin_type=True))
    assert err.value.reason in ("length", "too_large")
    wrong = big.to_dict()
    wrong["encoding"] = "jpeg"
    with pytest.raises(MessageError) as err:
        decode(m.CameraImage, msgpack.packb(wrong, use_bin_type=True))
    assert err.value.reason == "bad_image"
    as_str = big.to_dict()
    as_str["data"] = "not bytes"
    with pytest.raises(MessageError) as err:
        decode(m.CameraImage, msgpack.packb(as_str, use_bin_type=True))
    assert err.value.reason == "type"
