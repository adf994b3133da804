"""A client at the wrong baud rate gets garbage or silence, never a clean reply, and the bridges say so."""

from __future__ import annotations

import json
import os
import signal

import serial

from cdf_fabric.emulation.uart import reframe
from glove_bridge import rtu

from .conftest import wait_for_line
from .helpers.glove import start_glove_emulator
from .helpers.wait import Lines, wait_until


def test_same_rate_and_small_mismatch_decode_cleanly():
    data = bytes(range(256)) + os.urandom(64)
    assert reframe(data, 500_000, 500_000) == data
    assert reframe(data, 500_000, 490_000) == data      # 2 %: inside a UART's tolerance
    assert reframe(data, 500_000, 510_000) == data


def test_wrong_rate_decodes_garbage():
    request = rtu.read_request(1, 21)
    for tx, rx in ((500_000, 115_200), (115_200, 500_000), (460_800, 500_000), (500_000, 460_800)):
        assert reframe(request, tx, rx) != request, (tx, rx)


def _clean_replies(link: str, baud: int, n: int = 5) -> int:
    good = 0
    # a reply read at the wrong rate is garbage however long we wait; a right one must not be cut by a stall
    with serial.Serial(link, baud, timeout=0.5) as port:
        for _ in range(n):
            port.reset_input_buffer()
            port.write(rtu.read_request(1, 21))
            reply = port.read(47)
            try:
                rtu.parse_read_reply(reply, 21)
                good += 1
            except ValueError:
                pass
    return good


def test_client_at_wrong_baud_gets_no_valid_reply(procs, tmp_path):
    _, link = start_glove_emulator(procs, tmp_path, "--pose", "flat")
    assert _clean_replies(link, 500_000) == 5
    assert _clean_replies(link, 115_200) == 0
    assert _clean_replies(link, 500_000) == 5     # the rate is read per request, not once


def test_glove_bridge_at_wrong_baud_says_check_baud_and_writes_nothing(procs, router, tmp_path):
    emulator, link = start_glove_emulator(procs, tmp_path, "--pose", "flat", "--trace-writes")
    writes = Lines(emulator.stdout)
    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--baud", "115200", "--connect", router)
    errors = Lines(bridge.stderr)
    line = errors.wait_for("check --baud", timeout=20)
    assert "115200 baud" in line and "500000" in line
    bridge.send_signal(signal.SIGTERM)
    bridge.wait(timeout=10)
    emulator.send_signal(signal.SIGTERM)
    emulator.wait(timeout=10)
    summary = json.loads(emulator.stderr.read().split("stopped", 1)[1])
    assert summary["frames"] > 0 and summary["replies"] == 0, summary
    assert summary["baud_mismatch_chunks"] > 0
    assert not [w for w in writes.snapshot() if '"write"' in w], "no write may reach the board"


def test_hand_bridge_at_wrong_baud_says_check_baud_and_applies_no_command(procs, router, tmp_path):
    link = str(tmp_path / "hand")
    emulator = procs.cdf("emulate", "hand", "ry-h2", "--link", link, "--report-s", "0.1")
    wait_for_line(emulator, "ready")
    reports = Lines(emulator.stdout)
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", link, "--baud", "115200",
                       "--connect", router)
    errors = Lines(bridge.stderr)
    line = errors.wait_for("check --baud", timeout=20)
    assert "115200 baud" in line
    wait_for_line(bridge, "running")
    first = len(reports.snapshot())
    wait_until(lambda: len(reports.snapshot()) > first + 3, 10, "emulator reports after the bridge runs")
    motors = json.loads(reports.snapshot()[-1])["motors"]
    assert all(controls == 0 for _, _, _, controls in motors.values()), motors
