"""The glove never pulls unasked: mixed finger modes and the haptic caps (issue 12 items 1 and 3).

Real processes: the board emulator on a PTY with --trace-writes (what the
board received), the glove bridge, and a haptics command publisher over Zenoh.
"""

from __future__ import annotations

import json
import time

import pytest

from cdf_fabric.caps import CAPS, FF_FOLLOW, FF_LOCK, FF_OFF, LRA_OFF_WORD
from cdf_fabric.streams import GLOVE_RAW, NODE_STATUS
from glove_bridge.emulator.firmware import FirmwareConfig
from glove_bridge.registers import SERVO_WORDS, WORD_OFFSET, Reg

from .helpers.fabric import Collector, LineLog
from .helpers.glove import Keepalive, command, start_bridge, start_glove_emulator
from .helpers.wait import wait_until

OFF_FINGERS = (0, 2, 4)




def test_mixed_modes_never_move_an_off_finger(procs, router, tmp_path, zsession):
    """Fist, modes [off, follow, off, lock, off]: off fingers' targets are where they are; 0x0002 only when needed."""
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0",
                                     "--trace-writes")
    trace = LineLog(emu)
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    raw = Collector(session, "glove/left/raw", GLOVE_RAW)
    raw.wait(5)
    keep = Keepalive(session, command([FF_OFF, FF_FOLLOW, FF_OFF, FF_LOCK, FF_OFF]))
    try:
        t_on = wait_until(lambda: next((t for t, _ in trace.writes(Reg.SERVO_TARGETS)), None), 10,
                          "a servo target write")
        n_raw = len(raw.items)
        wait_until(lambda: len(raw.items) >= n_raw + 250 or bridge.poll() is not None, 15,
                   "about a second of cycles with the modes applied")
        assert bridge.poll() is None, bridge.stderr.read()
    finally:
        keep.close()
    home = FirmwareConfig().servo_home              # the emulated board's servo zero (no zero error)
    words = raw.items[-1][1].words
    held = [home + words[w] - WORD_OFFSET for w in SERVO_WORDS]
    writes = [(t, line) for t, line in trace.lines if t >= t_on and line.startswith("{")]
    targets = trace.writes(Reg.SERVO_TARGETS, since=t_on)
    assert targets
    for _, values in targets:
        assert [values[i] for i in OFF_FINGERS] == [held[i] for i in OFF_FINGERS], (values, held)
    # every 0x0002 is followed at once by the torque words that switch the off fingers off again
    decoded = [json.loads(line) for _, line in writes]
    for k, d in enumerate(decoded):
        if d["write"] == Reg.SERVO_TARGETS:
            assert k + 1 < len(decoded) and decoded[k + 1]["write"] == Reg.TORQUE, decoded[k:k + 2]
            pwm = decoded[k + 1]["values"][0::2]
            assert [pwm[i] for i in OFF_FINGERS] == [0, 0, 0]
            assert pwm[1] == 150 and pwm[3] == CAPS.pwm, pwm   # follow uncalibrated: low torque
    # a still hand needs no new target: 0x0002 about once per refresh second (plus a resend when an
    # echo is lost), not every cycle
    cycles = sum(1 for t, _ in raw.items if t >= t_on)
    assert len(targets) < 0.1 * cycles, f"{len(targets)} target writes in {cycles} cycles"


def test_bridge_clamps_commands_to_the_caps(procs, router, tmp_path, zsession):
    """20 N of tension, an unknown LRA mode and a full gain byte reach the board capped."""
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--noise", "0", "--drift", "0",
                                     "--trace-writes")
    trace = LineLog(emu)
    start_bridge(procs, router, link)
    session = zsession(router)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    keep = Keepalive(session, command([FF_FOLLOW] * 5))
    try:
        wait_until(lambda: trace.writes(Reg.SERVO_TARGETS), 10, "follow targets")
        follow = trace.writes(Reg.SERVO_TARGETS)[-1][1]
        t_lock = time.monotonic()
        lra = ((0x37, 0x10), (0x01, 0xFF)) + ((0xFF, 0xFF),) * 4
        keep.cmd = command([FF_FOLLOW, FF_LOCK, FF_FOLLOW, FF_FOLLOW, FF_FOLLOW], tension=(0, 20.0, 0, 0, 0),
                           lra=lra)
        locked = wait_until(lambda: [v for _, v in trace.writes(Reg.SERVO_TARGETS, since=t_lock)
                                     if v[1] != follow[1]], 10, "the locked target")
        capped_index = (0x01 << 8) | CAPS.lra_gain
        lra_words = wait_until(lambda: [v for _, v in trace.writes(Reg.LRA, since=t_lock) if v[1] == capped_index],
                               10, "the capped index LRA word")
        wait_until(lambda: any(m.counters.get("capped_tension", 0) > 0 for _, m in status.items), 5,
                   "capped_tension in status")
    finally:
        keep.close()
    retraction = follow[1] - locked[-1][1]
    assert retraction == pytest.approx(40 * CAPS.tension_n, abs=2), (follow, locked[-1])
    assert lra_words[-1][0] == LRA_OFF_WORD, lra_words[-1]            # unknown mode 0x37: off
    assert not [v for _, v in trace.writes(Reg.LRA) if v[1] == 0x01FF or v[0] == 0x3710], "uncapped LRA word"
    assert not [v for _, v in trace.writes(Reg.SERVO_TARGETS) if follow[1] - v[1] > 40 * CAPS.tension_n + 2]
    final = status.items[-1][1].counters
    assert final.get("capped_lra", 0) > 0


def test_keyexprs_documents_the_cap_table():
    from pathlib import Path

    from cdf_fabric.caps import caps_table

    text = (Path(__file__).resolve().parent.parent / "keyexprs.md").read_text()
    block = text.split("<!-- CAPS:BEGIN", 1)[1].split("-->", 1)[1].split("<!-- CAPS:END -->", 1)[0]
    assert block.strip() == caps_table(), "keyexprs.md cap table is stale: python -m cdf_fabric.caps"


def test_cap_helpers_clamp_bad_values():
    assert CAPS.tension(float("nan")) == 0.0 and CAPS.tension(-1.0) == 0.0 and CAPS.tension(20.0) == CAPS.tension_n
    assert CAPS.pwm_word(1000) == CAPS.pwm and CAPS.pwm_word(-5) == 0
    assert CAPS.lra_word(0x01, 0xFF) == 0x0100 | CAPS.lra_gain
    assert CAPS.lra_word(0x37, 0x10) == LRA_OFF_WORD and CAPS.lra_word(0xFF, 0x00) == LRA_OFF_WORD


def test_policy_refuses_settings_past_the_caps():
    from haptics.policy import PolicyConfig

    with pytest.raises(ValueError, match="tension_cap_n"):
        PolicyConfig(tension_cap_n=CAPS.tension_n + 1)
    with pytest.raises(ValueError, match="waveform2"):
        PolicyConfig(waveform2=(0x01, 0xFF))
