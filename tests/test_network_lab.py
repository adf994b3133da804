"""Impaired links between network namespaces: the harness itself, the rig over `wifi`, a router mesh.

Everything runs inside namespaces these tests create (addresses 10.77.0.0/24
exist only there) and deletes; skipped where namespaces cannot be made.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import threading
import time

import pytest

from netlab.profiles import PROFILES
from netlab.topology import OPERATOR_IP, ROBOT_IP, LinkLab, lab_unavailable

from .helpers.wait import wait_until as wait_for_condition

pytestmark = pytest.mark.skipif(lab_unavailable() is not None, reason=f"network lab: {lab_unavailable()}")


class Proc:
    """A process inside a lab namespace, its output lines stamped with wall-clock arrival time."""

    def __init__(self, lab: LinkLab, host: str, argv: list[str]):
        self.proc = subprocess.Popen(lab.exec_argv(host, argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines: list[tuple[int, str]] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append((time.time_ns(), line))

    def wait_for(self, needle: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(needle in line for _, line in list(self.lines)):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"no {needle!r} from {self.proc.args[3:6]}: {[line for _, line in self.lines[-8:]]}")

    def messages(self, schema: str) -> list[tuple[int, dict]]:
        out = []
        for t, line in list(self.lines):
            if line.startswith("{") and f'"{schema}"' in line:
                out.append((t, json.loads(line)["msg"]))
        return out

    def stop(self) -> None:
        stop_all([self])


def wait_until(predicate, timeout: float, what: str):
    """helpers.wait.wait_until, polling every 50 ms: the predicates here parse every echo line so far."""
    return wait_for_condition(predicate, timeout, what, interval=0.05)


def stop_all(started: list[Proc]) -> None:
    """SIGTERM every process at once, then wait for each (SIGKILL after 10 s)."""
    for p in started:
        if p.proc.poll() is None:
            p.proc.terminate()
    for p in started:
        try:
            p.proc.wait(10)
        except subprocess.TimeoutExpired:
            p.proc.kill()
            p.proc.wait()


@contextlib.contextmanager
def stopping(started: list[Proc]):
    """Stop the lab's processes before the lab goes: a node whose link is deleted under it takes
    seconds to close its session (that was 20 s of each test's teardown)."""
    try:
        yield
    finally:
        stop_all(started)


@pytest.fixture
def procs():
    started: list[Proc] = []
    yield started
    stop_all(started)


def cdf(procs, lab, host, *args) -> Proc:
    p = Proc(lab, host, [sys.executable, "-u", "-m", "cdf_cli", *args])
    procs.append(p)
    return p


ECHO_PROBE = """
import socket, sys, time, json
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.setblocking(False)
sent = {}
for i in range(400):
    sent[i] = time.perf_counter(); s.sendto(i.to_bytes(4, 'big'), (sys.argv[1], 5002)); time.sleep(0.004)
    try:
        while True:
            d, _ = s.recvfrom(64); sent[int.from_bytes(d, 'big')] = (sent[int.from_bytes(d, 'big')], time.perf_counter())
    except BlockingIOError:
        pass
s.setblocking(True); s.settimeout(1.0)
try:
    while True:
        d, _ = s.recvfrom(64); sent[int.from_bytes(d, 'big')] = (sent[int.from_bytes(d, 'big')], time.perf_counter())
except socket.timeout:
    pass
rtts = [(v[1] - v[0]) * 1e3 for v in sent.values() if isinstance(v, tuple)]
print(json.dumps({"sent": len(sent), "back": len(rtts), "min_ms": min(rtts)}))
"""
ECHO_SERVER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind((sys.argv[1], 5002))
print("echo ready", flush=True)
while True:
    d, a = s.recvfrom(64); s.sendto(d, a)
"""


def test_lab_adds_delay_and_drops_at_random(procs):
    bad = PROFILES["bad"]                       # 80 +- 40 ms each way, 3 % loss each way
    with LinkLab(bad) as lab, stopping(procs):
        server = Proc(lab, "robot", [sys.executable, "-u", "-c", ECHO_SERVER, ROBOT_IP])
        procs.append(server)
        server.wait_for("echo ready")
        out = subprocess.run(lab.exec_argv("operator", [sys.executable, "-c", ECHO_PROBE, ROBOT_IP]),
                             capture_output=True, text=True, timeout=60)
        result = json.loads(out.stdout.strip().splitlines()[-1])
    lost = result["sent"] - result["back"]
    # each direction adds at least delay - jitter; a round trip crosses twice
    assert result["min_ms"] >= 2 * (bad.delay_ms - bad.jitter_ms) - 1.0
    # ~5.9 % of round trips are lost; 400 probes: P(fewer than 4 lost) is below 1e-6
    assert 4 <= lost <= 80, result
    counters = json.loads(lab.relay_counters)
    assert counters["frames"] >= result["back"] * 2 and counters["send_errors"] == 0


def rig(procs, lab, robot_connect: list[str], operator_connect: list[str], router_hosts: dict[str, str], tmp_path):
    """Routers, hand side on the robot host, glove side on the operator host."""
    for host, listen in router_hosts.items():
        extra = []
        if host == "operator" and "robot" in router_hosts:
            extra = ["--connect", router_hosts["robot"]]
        cdf(procs, lab, host, "router", "--listen", listen, *extra).wait_for("listening")
    rc = [a for ep in robot_connect for a in ("--connect", ep)]
    oc = [a for ep in operator_connect for a in ("--connect", ep)]
    hand_emu = cdf(procs, lab, "robot", "emulate", "hand", "ry-h2", "--link", str(tmp_path / "hand"))
    glove_emu = cdf(procs, lab, "operator", "emulate", "glove", "--link", str(tmp_path / "glove"), "--pose", "fist")
    hand_emu.wait_for("ready")
    glove_emu.wait_for("ready")
    hand = cdf(procs, lab, "robot", "hand", "ry-h2", "--side", "left", "--port", str(tmp_path / "hand"), *rc)
    glove = cdf(procs, lab, "operator", "glove", "--side", "left", "--port", str(tmp_path / "glove"), *oc)
    haptics = cdf(procs, lab, "operator", "haptics", "--side", "left", *oc)
    for p in (hand, glove, haptics):
        p.wait_for("running", timeout=40)
    commands = cdf(procs, lab, "robot", "echo", "hand/left/command", *rc)
    status = cdf(procs, lab, "robot", "echo", "hand/left/status", *rc)
    releases = cdf(procs, lab, "operator", "echo", "haptics/left/release", *oc)
    return commands, status, releases


def fresh_commands_after(commands: Proc, t_ns: int) -> list[tuple[int, dict]]:
    """Hand commands that carry a glove sample taken after t_ns."""
    return [(t, m) for t, m in commands.messages("hand.command") if m["src_ns"] > t_ns]


def stale_holds(status: Proc) -> int:
    counts = [m["counters"].get("stale_holds", 0) for _, m in status.messages("node.status")]
    return counts[-1] if counts else 0


def test_rig_over_wifi_holds_on_stalls_releases_once_and_recovers(procs, tmp_path):
    router = f"tcp/{ROBOT_IP}:7447"
    # the wifi profile (5 +- 5 ms, 1 % loss, 50 Mbit, 150 ms stalls every ~10 s), plus
    # stalls of 600 ms started by the test: longer than the hand's 200 ms stale timeout
    with LinkLab(PROFILES["wifi"], kick_ms=600.0) as lab, stopping(procs):
        commands, status, releases = rig(procs, lab, [router], [router], {"robot": router}, tmp_path)
        haptics = next(p for p in procs if "haptics" in p.proc.args)
        start = time.time_ns()
        wait_until(lambda: len(fresh_commands_after(commands, start)) > 100, 30, "glove -> hand across the link")
        for _ in range(2):
            holds_before = stale_holds(status)
            t_stall = time.time_ns()
            lab.stall()
            t_end = t_stall + 600_000_000
            kick = wait_until(lambda t0=t_stall: next((s for s in lab.stalls if s["cause"] == "kick"
                                                       and s["stall_ns"] >= t0), None), 5,
                              "the relay to report the stall it was asked for")
            wait_until(lambda t_end=t_end: len(fresh_commands_after(commands, t_end)) > 20, 10,
                       "hand commands from fresh glove samples after the stall")
            wait_until(lambda before=holds_before: stale_holds(status) > before, 5, "a stale hold counted for the stall")
            window_end = t_end + 500_000_000
            during = [(t, m) for t, m in releases.messages("haptics.release") if t_stall <= t <= window_end]
            # the profile's own 150 ms stalls (every ~10 s) are stalls too: one that begins while the link
            # flows, in the window or in the second before it (its release may arrive in the window), is
            # allowed its own release. At most one release per stall, each after its stall began: the
            # i-th release comes after the i-th stall's start
            profile = lab.profile_stalls_between(t_stall - 1_000_000_000, window_end)
            starts = sorted([kick["stall_ns"]] + [st["stall_ns"] for st in profile])
            release_times = sorted(t for t, _ in during)
            matched = len(release_times) <= len(starts) and all(
                r > s for r, s in zip(release_times, starts, strict=False))
            haptics_log = [(round((t - t_stall) / 1e6), line.strip()) for t, line in haptics.lines
                           if t >= t_stall and ("RELEASE" in line or "active again" in line)]
            assert matched, (
                f"haptics chattered: {len(during)} releases for {len(starts)} stall(s) (ms after the first "
                f"began): {[((t - t_stall) / 1e6, m['reason'], m['detail']) for t, m in during]}; "
                f"haptics said: {haptics_log}; relay stalls: "
                f"{[((st['stall_ns'] - t_stall) / 1e6, st) for st in lab.stalls if st['stall_ns'] >= t_stall]}")
        assert all(p.proc.poll() is None for p in procs), "a process died on the impaired link"


def test_router_mesh_survives_a_router_kill(procs, tmp_path):
    router_op, router_rb = f"tcp/{OPERATOR_IP}:7447", f"tcp/{ROBOT_IP}:7447"
    with LinkLab(PROFILES["lan"]) as lab, stopping(procs):
        # each host's clients use their own router first and the other as the fallback
        commands, status, releases = rig(procs, lab, [router_rb, router_op], [router_op, router_rb],
                                         {"robot": router_rb, "operator": router_op}, tmp_path)
        start = time.time_ns()
        wait_until(lambda: len(fresh_commands_after(commands, start)) > 100, 30, "glove -> hand through the mesh")
        operator_router = procs[1]
        assert "router" in operator_router.proc.args
        t_kill = time.time_ns()
        operator_router.proc.kill()
        wait_until(lambda: len(fresh_commands_after(commands, time.time_ns() - 50_000_000)) > 0 and
                   len(fresh_commands_after(commands, t_kill)) > 50, 20,
                   "glove -> hand resumed through the remaining router")
        recovered = fresh_commands_after(commands, t_kill)[0][0]
        print(f"mesh recovery after killing the operator's router: {(recovered - t_kill) / 1e6:.0f} ms")
        # then the link between the hosts: cut 1.5 s (longer than every stale timeout), restored
        holds_before = stale_holds(status)
        lab.cut(True)
        t_cut = time.time_ns()
        wait_until(lambda: stale_holds(status) > holds_before, 10, "the hand held while the link was cut")
        wait_until(lambda: time.time_ns() - t_cut > 1_500_000_000, 5, "the cut to last 1.5 s")
        lab.cut(False)
        t_restore = time.time_ns()
        wait_until(lambda: len(fresh_commands_after(commands, t_restore)) > 50, 30,
                   "glove -> hand resumed after the link came back, without restarts")
        print(f"mesh recovery after a 1.5 s link cut: "
              f"{(fresh_commands_after(commands, t_restore)[0][0] - t_restore) / 1e6:.0f} ms")
        assert all(p.proc.poll() is None for p in procs if p is not operator_router)
