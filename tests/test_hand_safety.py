"""Hand bridge safety: latched faults stay latched unless asked, bus errors degrade instead of killing."""

from __future__ import annotations

import signal
import time

from cdf_fabric.streams import NODE_STATUS

from .conftest import wait_for_line
from .test_glove_bridge_e2e import Collector
from .test_hand_bridge_e2e import Reports, start_hand_emulator


def wait_until(condition, timeout: float = 10.0, what: str = "condition"):
    """Poll `condition` until it returns something truthy; fail after `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _latest_status(status):
    return status.items[-1][1] if status.items else None


def _start_faulted_bridge(procs, router, tmp_path, zsession, *bridge_args):
    hand_emu, link = start_hand_emulator(procs, tmp_path, "ry-h2", "--fault", "3:5@0")   # latched before start
    reports = Reports(hand_emu)
    status = Collector(zsession(router), "hand/left/status", NODE_STATUS)
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", link, "--connect", router, *bridge_args)
    wait_for_line(bridge, "running")
    return bridge, reports, status


def test_latched_fault_is_not_cleared_at_start(procs, router, tmp_path, zsession):
    bridge, reports, status = _start_faulted_bridge(procs, router, tmp_path, zsession)
    st = wait_until(lambda: (s := _latest_status(status)) and s.uptime_s > 0.5 and s, what="a status")
    assert st.counters.get("fault_over_current", 0) == 1 and st.health == "degraded"
    first = wait_until(lambda: reports.items and reports.items[-1], what="an emulator report")
    wait_until(lambda: reports.items[-1]["4"][3] - first["4"][3] > 20, what="healthy motors driven")
    last = reports.items[-1]
    assert last["3"][2] == 5, "the latched over-current must survive the bridge's start"
    assert last["3"][3] == first["3"][3] == 0, "a faulted motor gets no 0xAA command"
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0
    assert "clearing latched faults" not in bridge.stderr.read()


def test_clear_faults_flag_clears_once_and_logs(procs, router, tmp_path, zsession):
    bridge, reports, status = _start_faulted_bridge(procs, router, tmp_path, zsession, "--clear-faults")
    wait_until(lambda: reports.items and reports.items[-1]["3"][2] == 0 and reports.items[-1]["3"][3] > 20,
               what="motor 3 cleared and driven")
    st = wait_until(lambda: (s := _latest_status(status)) and s.uptime_s > 0.5 and s, what="a status")
    assert st.counters.get("faults_cleared_at_start", 0) == 1
    assert st.counters.get("fault_over_current", 0) == 0
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0
    err = bridge.stderr.read()
    assert err.count("clearing latched faults at start (--clear-faults): motor 3 over-current") == 1, err
