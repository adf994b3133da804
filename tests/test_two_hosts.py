"""Two hosts in network namespaces joined by a veth pair: laptop (glove side) and robot PC (router, hand).

The addresses (10.231.0.0/24) exist only inside the two namespaces this test creates and deletes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
import uuid

import pytest

from glove_bridge.registers import LRA_OFF, Reg

from .helpers.wait import wait_until

LAPTOP_IP, ROBOT_IP = "10.231.0.1", "10.231.0.2"


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to create network namespaces")
    tag = uuid.uuid4().hex[:6]
    a, b = f"cdf-laptop-{tag}", f"cdf-robot-{tag}"
    va, vb = f"cdfa{tag}", f"cdfb{tag}"
    setup = [("netns", "add", a), ("netns", "add", b), ("link", "add", va, "type", "veth", "peer", "name", vb),
             ("link", "set", va, "netns", a), ("link", "set", vb, "netns", b),
             ("-n", a, "addr", "add", f"{LAPTOP_IP}/24", "dev", va), ("-n", b, "addr", "add", f"{ROBOT_IP}/24", "dev", vb),
             ("-n", a, "link", "set", va, "up"), ("-n", b, "link", "set", vb, "up"),
             ("-n", a, "link", "set", "lo", "up"), ("-n", b, "link", "set", "lo", "up")]
    try:
        for cmd in setup:
            result = _ip(*cmd)
            if result.returncode != 0:
                pytest.skip(f"cannot create network namespaces here: ip {' '.join(cmd)}: {result.stderr.strip()}")
        yield a, b, va
    finally:
        _ip("netns", "del", a)
        _ip("netns", "del", b)


class Lines:
    def __init__(self, proc):
        self.items: list[tuple[float, str]] = []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc):
        for line in proc.stdout:
            self.items.append((time.monotonic(), line))

    def wait(self, needle: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(needle in line for _, line in self.items):
                return
            time.sleep(0.05)
        raise AssertionError(f"no {needle!r}: {[line for _, line in self.items[-5:]]}")


def test_streams_cross_hosts_survive_a_link_cut_and_resume(two_hosts, tmp_path):
    laptop, robot, laptop_dev = two_hosts
    router_ep = f"tcp/{ROBOT_IP}:7447"
    procs = []

    def run(ns: str, *args: str) -> tuple[subprocess.Popen, Lines]:
        proc = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, "-m", "cdf_cli", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(proc)
        return proc, Lines(proc)

    try:
        _, router = run(robot, "router", "--listen", router_ep)
        router.wait("listening")
        _, hand_emu = run(robot, "emulate", "hand", "ry-h2", "--link", str(tmp_path / "hand"))
        _, glove_emu = run(laptop, "emulate", "glove", "--link", str(tmp_path / "glove"), "--pose", "fist",
                           "--trace-writes")
        hand_emu.wait("ready")
        glove_emu.wait("ready")
        _, hand = run(robot, "hand", "ry-h2", "--side", "left", "--port", str(tmp_path / "hand"), "--connect", router_ep)
        _, glove = run(laptop, "glove", "--side", "left", "--port", str(tmp_path / "glove"), "--connect", router_ep)
        _, haptics = run(laptop, "haptics", "--side", "left", "--connect", router_ep)
        for lines in (hand, glove, haptics):
            lines.wait("running")
        _, echo = run(robot, "echo", "glove/left/joints", "--connect", router_ep)
        _, status = run(robot, "echo", "hand/left/status", "--connect", router_ep)
        wait_until(lambda: len([1 for _, line in list(echo.items) if '"glove.joints"' in line]) > 300, 30,
                   "glove joints from the laptop reaching the robot PC")

        # each `ip` stamped before it runs and after it returns: the link changes somewhere in between, and a
        # loaded machine's slow exec must count neither as the outage nor as the reaction to it
        before_down_ns = time.time_ns()
        assert _ip("-n", laptop, "link", "set", laptop_dev, "down").returncode == 0
        t_down_ns = time.time_ns()
        time.sleep(2.0)                                # the outage lasts 2 s (a scripted fault, not a wait)
        before_up_ns = time.time_ns()
        assert _ip("-n", laptop, "link", "set", laptop_dev, "up").returncode == 0
        t_up, t_up_ns = time.monotonic(), time.time_ns()

        def joints_received() -> list[int]:          # when echo (on the robot PC) received each sample
            return [json.loads(line)["recv_ns"] for _, line in list(echo.items) if '"glove.joints"' in line]

        after = wait_until(lambda: [t for t in joints_received() if t > t_up_ns], 10,
                           "glove joints after the link came back", interval=0.1)
        resume_s = (after[0] - t_up_ns) / 1e9
        assert resume_s < 3.0, f"streams must resume within 3 s, no restart (took {resume_s:.1f} s)"
        wait_until(lambda: [1 for t, line in list(status.items) if t > t_up and line.startswith("{")], 10,
                   "a hand status after the link came back")
        assert all(p.poll() is None for p in procs), "a process died during the link cut"
        during = [t for t in joints_received() if t_down_ns + 0.5e9 < t < before_up_ns]
        assert not during, f"nothing can cross while the link is down: {len(during)} samples did"
        holds = [json.loads(line)["msg"]["counters"].get("stale_holds", 0) for t, line in status.items
                 if line.startswith("{")]
        assert holds and holds[-1] >= 1, "the hand bridge must have held on stale glove data"
        writes = [json.loads(line) for _, line in glove_emu.items if line.startswith('{"t"')]
        in_cut = [d for d in writes if before_down_ns < d["t_ns"] < t_up_ns + 0.5e9]   # the emulator's stamps
        torque_off = [d["t_ns"] for d in in_cut if d["write"] == Reg.TORQUE and d["values"][0::2] == [0] * 5]
        lra_off = [d["t_ns"] for d in in_cut if d["write"] == Reg.LRA and d["values"] == [LRA_OFF] * 6]
        assert torque_off and lra_off, "the glove must be made safe while haptics cannot reach it"
        release_s = (min(torque_off) - t_down_ns) / 1e9
        assert release_s < 1.0, f"torque off {release_s:.2f} s after the cut"
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
