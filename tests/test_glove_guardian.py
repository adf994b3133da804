"""The glove guardian (issue 12 item 4): a dead or hung bridge still leaves torque and LRAs off.

Real processes: board emulator on a PTY (--trace-writes is what the board
received), glove bridge (which starts its guardian), a haptics keepalive
that keeps every servo torqued in follow mode.
"""

from __future__ import annotations

import json
import re
import signal
import time

import pytest

from cdf_fabric.caps import FF_FOLLOW, LRA_OFF_WORD
from cdf_fabric.streams import GLOVE_RAW
from glove_bridge.registers import Reg

from .conftest import wait_for_line
from .helpers.fabric import Collector, LineLog
from .helpers.glove import Keepalive, command, start_glove_emulator
from .helpers.wait import wait_until


def process_gone(pid: int) -> bool:
    """True once pid no longer runs (exited, even if not yet reaped by its new parent)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def torqued_bridge(procs, router, tmp_path, zsession):
    """Emulator + bridge with all five servos torqued by a follow keepalive; returns what the tests need."""
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--noise", "0", "--drift", "0",
                                     "--trace-writes")
    trace = LineLog(emu)
    env = {"CDF_HEARTBEAT_DIR": str(tmp_path / "hb")}
    t_start = time.monotonic()
    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, env=env)
    line = wait_for_line(bridge, "running", timeout=15)
    guardian_pid = int(re.search(r"guardian pid (\d+)", line).group(1))
    session = zsession(router)
    keep = Keepalive(session, command([FF_FOLLOW] * 5, lra=((0x01, 0x36),) + ((0xFF, 0xFF),) * 5))
    wait_until(lambda: any(all(v[0::2]) for _, v in trace.writes(Reg.TORQUE)), 10, "torque on")
    wait_until(lambda: any(v[0] != LRA_OFF_WORD for _, v in trace.writes(Reg.LRA)), 10, "thumb LRA on")
    return emu, trace, bridge, guardian_pid, keep, session, t_start


def safe_writes_after(trace: LineLog, t_ns: int) -> tuple[int | None, int | None]:
    """Board time (ns) of the first torque-off and the first all-LRAs-off write after t_ns."""
    torque_off = lra_off = None
    for _, line in list(trace.lines):
        if not line.startswith("{"):
            continue
        d = json.loads(line)
        if d["t_ns"] < t_ns:
            continue
        if d["write"] == Reg.TORQUE and d["values"][0::2] == [0] * 5 and torque_off is None:
            torque_off = d["t_ns"]
        if d["write"] == Reg.LRA and d["values"] == [LRA_OFF_WORD] * 6 and lra_off is None:
            lra_off = d["t_ns"]
    return torque_off, lra_off


def both(pair):
    return pair if all(pair) else None


def test_first_writes_of_a_start_are_torque_off_and_lras_off(procs, router, tmp_path, zsession):
    emu, trace, bridge, _, keep, _, t_start = torqued_bridge(procs, router, tmp_path, zsession)
    keep.close()
    writes = [json.loads(line) for t, line in trace.lines if t >= t_start and line.startswith("{")]
    k = next(i for i, d in enumerate(writes) if d["write"] == Reg.LRA)
    # torque off (resent if an echo was lost), then LRAs off: before anything else
    assert k >= 1 and all(d["write"] == Reg.TORQUE and d["values"][0::2] == [0] * 5 for d in writes[:k]), writes[:k + 1]
    assert writes[k]["values"] == [LRA_OFF_WORD] * 6


@pytest.mark.parametrize("sig, word", [(signal.SIGKILL, "dead"), (signal.SIGSTOP, "hung")], ids=["sigkill", "sigstop"])
def test_dead_or_hung_bridge_guardian_writes_torque_off_and_lras_off(sig, word, procs, router, tmp_path, zsession):
    """SIGKILL: the bridge is dead; SIGSTOP: it is hung and the guardian kills it. Either way the
    guardian writes torque off and LRAs off to the board, then exits."""
    _, trace, bridge, guardian_pid, keep, _, _ = torqued_bridge(procs, router, tmp_path, zsession)
    try:
        t_signal = time.time_ns()
        bridge.send_signal(sig)
        wait_until(lambda: bridge.poll() is not None, 5, "the bridge to be gone (a hung one killed by the guardian)")
        torque_off, lra_off = wait_until(lambda: both(safe_writes_after(trace, t_signal)), 5, "torque off + LRAs off")
    finally:
        keep.close()
    assert bridge.returncode == -signal.SIGKILL
    latency_ms = (max(torque_off, lra_off) - t_signal) / 1e6
    print(f"{sig.name} -> bridge gone, torque off + LRAs off on the board: {latency_ms:.0f} ms")
    assert latency_ms < 1000, latency_ms
    wait_until(lambda: process_gone(guardian_pid), 5, "the guardian to exit")
    assert word in bridge.stderr.read()


def test_live_bridge_guardian_writes_nothing(procs, router, tmp_path, zsession):
    _, trace, bridge, guardian_pid, keep, session, _ = torqued_bridge(procs, router, tmp_path, zsession)
    raw = Collector(session, "glove/left/raw", GLOVE_RAW)
    try:
        wait_until(lambda: len(raw.items) >= 400 or bridge.poll() is not None, 20, "400 cycles")
        assert bridge.poll() is None, bridge.stderr.read()
        assert not process_gone(guardian_pid), "the guardian acted (it exits once it has) on a live bridge"
        assert bridge.poll() is None
    finally:
        keep.close()
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(10) == 0
    wait_until(lambda: process_gone(guardian_pid), 5, "the guardian to exit with its bridge")
    assert "guardian" not in bridge.stderr.read()
