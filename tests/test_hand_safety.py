"""Hand bridge safety: latched faults stay latched unless asked, bus errors degrade instead of killing."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from cdf_fabric.streams import NODE_STATUS

from .conftest import wait_for_line
from .helpers.fabric import Collector
from .helpers.hand import Reports, rig, start_hand_emulator
from .helpers.wait import STOP_WAIT_S, wait_until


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
    st = wait_until(lambda: (s := _latest_status(status)) and s.counters.get("fault_over_current") and s,
                    timeout=20, what="the latched fault reported")
    assert st.counters["fault_over_current"] == 1 and st.health == "degraded"
    first = wait_until(lambda: reports.items and reports.items[-1], what="an emulator report")
    wait_until(lambda: reports.items[-1]["4"][3] - first["4"][3] > 20, timeout=20, what="healthy motors driven")
    last = reports.items[-1]
    assert last["3"][2] == 5, "the latched over-current must survive the bridge's start"
    assert last["3"][3] == first["3"][3] == 0, "a faulted motor gets no 0xAA command"
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0
    assert "clearing latched faults" not in bridge.stderr.read()


def test_clear_faults_flag_clears_once_and_logs(procs, router, tmp_path, zsession):
    bridge, reports, status = _start_faulted_bridge(procs, router, tmp_path, zsession, "--clear-faults")
    wait_until(lambda: reports.items and reports.items[-1]["3"][2] == 0 and reports.items[-1]["3"][3] > 20,
               timeout=20, what="motor 3 cleared and driven")
    st = wait_until(lambda: (s := _latest_status(status)) and s.counters.get("faults_cleared_at_start") and s,
                    timeout=20, what="the clear counted")
    assert st.counters.get("faults_cleared_at_start", 0) == 1
    assert st.counters.get("fault_over_current", 0) == 0
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0
    err = bridge.stderr.read()
    assert err.count("clearing latched faults at start (--clear-faults): motor 3 over-current") == 1, err


# CAN bus errors: the same clean degradation as a failed RS485 port ---------------------------------
class VirtualHand:
    """Emulated RY-H2 motors answering on a python-can virtual channel (a thread of the test)."""

    def __init__(self, can, channel: str):
        from hand_bridges.emulator.hand import EmulatedHand, HandEmulatorConfig

        self.can = can
        self.hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6))
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.stop = threading.Event()
        self.t0 = time.monotonic()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        from hand_bridges.ruiyan import frame, parse_frame

        while not self.stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            reply = self.hand.handle(frame(msg.arbitration_id, bytes(msg.data)), time.monotonic() - self.t0)
            if reply is not None:
                cid, data = parse_frame(reply)
                try:
                    self.bus.send(self.can.Message(arbitration_id=cid, data=data, is_extended_id=False), timeout=0.005)
                except self.can.CanError:
                    pass                      # the same bus fault hits the motors' replies

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.bus.shutdown()


def _steps(bridge, n: int) -> None:
    """n bridge cycles in a worker, so a cycle that blocks on the bus fails the test instead of hanging it."""
    errors: list[BaseException] = []

    def run() -> None:
        try:
            for _ in range(n):
                bridge.step()
                time.sleep(0.002)             # pacing like the node's rate loop, not synchronisation
        except BaseException as exc:  # noqa: BLE001 - reported to the test below
            errors.append(exc)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(10)
    assert not worker.is_alive(), "a bridge cycle blocked on the failing bus"
    assert not errors, f"a bus error escaped the bridge cycle: {errors[0]!r}"


def test_can_bus_error_degrades_and_recovers(router):
    can = pytest.importorskip("can")
    from cdf_fabric.node import Node, NodeIdentity
    from cdf_fabric.session import ZenohConfig
    from hand_bridges.driver import DriverConfig, HandDriver
    from hand_bridges.node import HandBridge, HandBridgeConfig, make_transport

    channel = f"cdf-fault-{time.monotonic_ns()}"
    motors = VirtualHand(can, channel)
    cfg = HandBridgeConfig(hand="ry-h2", side="left", port=f"can:virtual:{channel}")
    transport = make_transport(cfg)
    transport.open()
    node = Node(NodeIdentity("hand", "left"), ZenohConfig(connect=[router]), handle_signals=False).open()
    try:
        # the virtual motors answer from a thread of this process: a 6 ms scheduling gap is not a lost reply
        bridge = HandBridge(cfg, node, HandDriver(bridge_ids := (1, 2, 3, 4, 5, 6), transport,
                                                  DriverConfig(reply_timeout_s=0.1)))
        bridge.start()
        _steps(bridge, 20)
        assert node.health == "ok" and node.counters["bus_errors"] == 0
        # 1) a node on the bus that stops acknowledging: every send fails (CanOperationError)
        stuck = can.Bus(interface="virtual", channel=channel, rx_queue_size=1)
        _steps(bridge, 30)
        assert node.health == "degraded" and node.counters["bus_errors"] >= 20
        stuck.shutdown()
        _steps(bridge, 30)
        assert node.health == "ok", "the bridge reopens the bus and carries on"
        assert all(bridge.driver.last[m].status == 0 for m in bridge_ids)
        # 2) the interface itself goes away under the bridge (bus-off / link down)
        transport._bus.shutdown()
        errors_before = node.counters["bus_errors"]
        _steps(bridge, 30)
        assert node.counters["bus_errors"] == errors_before + 1 and node.health == "ok"
        assert node.status_message().counters["bus_can_errors"] == errors_before + 1
    finally:
        node.close()
        transport.close()
        motors.close()


def test_rs485_port_loss_degrades_and_recovers(procs, router, tmp_path, zsession):
    """The RS485 twin of the CAN test: the adapter vanishes under a running bridge (its emulator is
    killed, the PTY closes), the bridge degrades and counts, and carries on once the port is back."""
    emu, link = start_hand_emulator(procs, tmp_path, "ry-h2")
    status = Collector(zsession(router), "hand/left/status", NODE_STATUS)
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", link, "--connect", router)
    wait_for_line(bridge, "running")
    wait_until(lambda: (st := _latest_status(status)) and st.health == "ok", 15, "a healthy hand bridge",
               detail=lambda: _latest_status(status))
    emu.send_signal(signal.SIGKILL)
    emu.wait(5)
    lost = time.monotonic()
    wait_until(lambda: any(m.health == "degraded" and m.counters.get("bus_errors", 0) > 0
                           for m in status.since(lost)), 15, "a degraded status counting bus errors",
               detail=lambda: _latest_status(status))
    assert bridge.poll() is None, "a lost RS485 port must not kill the hand bridge"
    start_hand_emulator(procs, tmp_path, "ry-h2")          # the adapter is plugged back in (same path)
    back = time.monotonic()
    wait_until(lambda: any(m.health == "ok" for m in status.since(back)), 20, "the bridge healthy again",
               detail=lambda: _latest_status(status))
    assert bridge.poll() is None


def test_rate_limited_log_says_how_many_it_suppressed(caplog):
    import logging

    from cdf_fabric.ratelog import RateLimitedLog

    logger = logging.getLogger("cdf-test-ratelog")
    rl = RateLimitedLog(logger, period_s=3600.0)
    with caplog.at_level(logging.WARNING, logger="cdf-test-ratelog"):
        assert rl("bus failed %d", 1)
        assert not any(rl("bus failed %d", k) for k in range(2, 100))
        rl._last -= 3600.0                       # as if the period had passed
        assert rl("bus failed %d", 100)
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["bus failed 1", "bus failed 100 (98 more in the last 3600 s)"] and rl.total == 100


# holding is not latency -------------------------------------------------------------------------------
def test_holding_commands_do_not_reuse_the_last_glove_time(procs, router, tmp_path, zsession):
    from cdf_fabric.streams import GLOVE_JOINTS, HAND_COMMAND

    glove, bridge, _ = rig(procs, router, tmp_path, pose="fist")
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    command = Collector(session, "hand/left/command", HAND_COMMAND)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    wait_until(lambda: (s := _latest_status(status)) and s.stats.get("holding") == 0.0
               and "glove_to_command_p99_us" in s.stats, what="the bridge following the glove")
    glove.send_signal(signal.SIGSTOP)                    # a hung glove bridge: the hand holds
    try:
        t_hold = wait_until(lambda: (s := _latest_status(status)) and s.stats.get("holding") == 1.0
                            and status.items[-1][0], what="holding reported in the status")
        last_glove = max(m.src_ns for _, m in joints.items)
        n = len(command.items)
        wait_until(lambda: len(command.items) > n + 20, what="commands while holding")
        held = [m for t, m in command.items if t > t_hold]
        assert held and all(m.src_ns > last_glove for m in held), \
            "a held command must not carry the last glove sample's time (latency would grow without bound)"
        assert all(m.holding for m in held), "and says it is a hold"
    finally:
        glove.send_signal(signal.SIGCONT)
    wait_until(lambda: (s := _latest_status(status)) and s.stats.get("holding") == 0.0 and status.items[-1][0]
               > t_hold, what="following again")
    n = len(command.items)
    wait_until(lambda: len(command.items) > n + 20, what="commands after the hold")
    glove_src = {m.src_ns for _, m in joints.items}
    fresh = [m for _, m in command.items[n:] if m.src_ns in glove_src]
    assert fresh and not any(m.holding for m in fresh), "fresh commands carry the glove's time, not holding"


def test_demo_latency_uses_fresh_samples_only_and_counts_holds(router):
    from cdf_cli.launch.demo import Watcher
    from cdf_fabric.messages import HandCommand

    watcher = Watcher(router, "")
    try:
        now = time.time_ns()

        def cmd(src_ns: int, holding: bool) -> HandCommand:
            return HandCommand(hand="ry-h2", target=[0.0] * 6, motor=[0] * 6, holding=holding, src_ns=src_ns)

        watcher._on(cmd(now - 2_000_000, False), "hand/left/command", now)        # fresh: 2 ms
        watcher._on(cmd(now - 2_000_000, False), "hand/left/command", now + 5_000_000)   # same sample reused
        for k in range(50):                                                       # a 7.6 s hold
            watcher._on(cmd(now - 7_600_000_000, True), "hand/left/command", now + k)
        lat = watcher.latency_ms["glove->hand left"]
        assert lat.count == 1 and max(lat.reservoir) == 2.0
        assert watcher.holding["left"] == 50
    finally:
        watcher.close()
