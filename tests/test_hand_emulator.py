"""Emulated Ruiyan motors: instantaneous velocity, out-of-range position words, the codec's refusal."""

from __future__ import annotations

import math

import pytest

from hand_bridges import ruiyan
from hand_bridges.emulator.hand import EmulatedHand, HandEmulatorConfig


def _send(hand: EmulatedHand, motor: int, payload: bytes, now: float) -> ruiyan.Reply:
    cid, data = ruiyan.parse_frame(hand.handle(ruiyan.frame(motor, payload), now))
    return ruiyan.decode_reply_data(cid - 0x100, data)


def _control(hand, motor, position, now, velocity=3000):
    return _send(hand, motor, ruiyan.control_payload(position, velocity, 1000), now)


def _read(hand, motor, now):
    return _send(hand, motor, ruiyan.simple_payload(ruiyan.Instr.READ), now)


SPEED_WORD = round(3000 * 1e-3 * ruiyan.POSITION_MAX / 10)   # 3 strokes/s in 10 counts/s units


def test_velocity_is_the_motors_velocity_now_not_an_average():
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6))
    _control(hand, 3, 4095, 0.0)
    moving = _read(hand, 3, 0.1)
    assert 0 < moving.position < 4095
    assert moving.velocity == pytest.approx(SPEED_WORD, abs=1), "travelling at the commanded speed"
    at_rest = _read(hand, 3, 2.0)          # arrived after 0.33 s, then idle: the average would be ~200
    assert at_rest.position == 4095 and at_rest.velocity == 0


def test_velocity_follows_a_40hz_sine_command():
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6))
    wrong_sign = moving = 0
    previous = None
    for k in range(200):
        t = k / 40.0
        target = round(2048 + 1500 * math.sin(2 * math.pi * 0.5 * t))
        reply = _control(hand, 3, target, t, velocity=20000)
        if previous is not None and reply.position != previous:
            moving += 1
            if reply.velocity != 0 and (reply.velocity > 0) != (reply.position > previous):
                wrong_sign += 1
        previous = reply.position
    assert moving > 150 and wrong_sign == 0


def test_velocity_is_zero_against_an_object():
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6, objects={"index": 0.5}))
    _control(hand, 3, 4095, 0.0)
    pushing = _read(hand, 3, 1.0)
    assert pushing.position == round(0.5 * 4095) and pushing.velocity == 0


@pytest.mark.parametrize("field, args", [("position", (4096, 3000, 1000)), ("position", (-1, 3000, 1000)),
                                         ("velocity", (100, 70000, 1000)), ("current limit", (100, 3000, -5))])
def test_codec_refuses_out_of_range_words(field, args):
    with pytest.raises(ValueError, match=field):
        ruiyan.control_payload(*args)


def test_emulator_saturates_and_counts_position_4096():
    """The lab's int(p * 4096) sends 4096 for fully closed; the emulator saturates it (docs/hands.md)."""
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6))
    raw = bytes([ruiyan.Instr.CONTROL]) + (4096).to_bytes(2, "little") + (3000).to_bytes(2, "little") \
        + (1000).to_bytes(2, "little") + b"\x00"
    _send(hand, 3, raw, 0.0)
    assert _read(hand, 3, 2.0).position == 4095
    assert hand.out_of_range == 1
