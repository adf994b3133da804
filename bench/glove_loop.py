"""Glove bridge loop rate and software time per cycle, against the lab host driver's approach.

    python bench/glove_loop.py [--seconds 10]

Starts the board emulator (a separate process on a pseudo-terminal at
500000 baud, line time modelled) and runs, in this process:
 1. our bridge cycle (read 21 words, kinematics, calibration, cable
    following, publish raw/joints/servo over Zenoh, servo target write),
    unthrottled, for --seconds;
 2. the lab host driver's approach on the same emulator: write the request,
    sleep 5 ms, then poll for the reply, one read per cycle, unthrottled.
Prints achieved rates, software time per cycle (median, p99), the emulator's
own service time per request (its Python work, which must fit in the
modelled line time; late = did not), the ratio, and the issue's targets
(glove loop >= 450 Hz, software CPU <= 100 us median) next to the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from cdf_fabric.messages import HapticsCommand  # noqa: E402
from cdf_fabric.node import Node, NodeIdentity  # noqa: E402
from cdf_fabric.session import ZenohConfig  # noqa: E402
from glove_bridge.board import BoardConfig, GloveBoard  # noqa: E402
from glove_bridge.kinematics import words_to_joints  # noqa: E402
from glove_bridge.node import GloveBridge, GloveBridgeConfig  # noqa: E402
from glove_bridge.rtu import parse_read_reply, read_request  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_emulator(link: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "cdf_cli", "emulate", "glove", "--link", link],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while "ready" not in proc.stdout.readline():
        pass
    return proc


def stop_emulator(proc: subprocess.Popen) -> dict:
    """Stop the emulator; its summary (counters, service time), or {} if it printed none."""
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:        # a starved machine: no summary rather than no report
        proc.kill()
        proc.communicate()
        return {}
    line = next((x for x in err.splitlines() if "stopped " in x), "")
    return json.loads(line.split("stopped ", 1)[1]) if line else {}


def bench_bridge(link: str, seconds: float) -> dict[str, float]:
    zcfg = ZenohConfig(mode="peer", listen=[f"tcp/127.0.0.1:{free_port()}"])
    cfg = GloveBridgeConfig(side="left", board=BoardConfig(port=link))
    board = GloveBoard(cfg.board)
    board.open()
    with Node(NodeIdentity("glove", "left"), zcfg, handle_signals=False) as node:
        bridge = GloveBridge(cfg, node, board)
        # follow mode on every finger, so each cycle also computes and writes servo targets
        follow = HapticsCommand(level=[0] * 5, lra_mode=[0xFF] * 6, lra_gain=[0xFF] * 6, ff_mode=[1] * 5,
                                ff_tension=[0.0] * 5, force=[0.0] * 5, released=False, reason="")
        cycles, t0 = 0, time.perf_counter()
        cpu0 = time.process_time()
        while time.perf_counter() - t0 < seconds:
            bridge.haptics(follow, "haptics/left/command", time.time_ns())
            bridge.step()
            cycles += 1
        elapsed = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        sw = np.asarray(bridge._sw_us)
        sw_cpu = np.asarray(bridge._sw_cpu_us)
    board.close()
    return {"rate_hz": cycles / elapsed, "sw_p50_us": float(np.median(sw)), "sw_p99_us": float(np.percentile(sw, 99)),
            "cpu_p50_us": float(np.median(sw_cpu)), "cpu_p99_us": float(np.percentile(sw_cpu, 99)),
            "cpu_per_cycle_us": cpu / cycles * 1e6, "failures": board.counters["failures"]}


def bench_lab_approach(link: str, seconds: float) -> dict[str, float]:
    import serial

    port = serial.Serial(link, 500000, timeout=0)
    request = read_request(1, 21)
    cycles, failures, t0 = 0, 0, time.perf_counter()
    sw = []
    while time.perf_counter() - t0 < seconds:
        port.reset_input_buffer()
        port.write(request)
        time.sleep(0.005)                         # the lab driver: wait 5 ms, then poll
        buf = b""
        deadline = time.perf_counter() + 0.05
        while len(buf) < 47 and time.perf_counter() < deadline:
            buf += port.read(47 - len(buf))
        ts = time.perf_counter()
        try:
            words_to_joints(parse_read_reply(buf, 21))
        except ValueError:          # no or partial reply within 50 ms: a lost cycle, as on the lab's host
            failures += 1
            continue
        sw.append((time.perf_counter() - ts) * 1e6)
        cycles += 1
    port.close()
    elapsed = time.perf_counter() - t0
    return {"rate_hz": cycles / elapsed, "sw_p50_us": float(np.median(sw)), "failures": failures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        link = os.path.join(tmp, "glove")
        emu = start_emulator(link)
        try:
            ours = bench_bridge(link, args.seconds)
            lab = bench_lab_approach(link, args.seconds)
        finally:
            emu_summary = stop_emulator(emu)
    print(f"emulated board at 500000 baud, {args.seconds:.0f} s per approach, unthrottled; load {os.getloadavg()}")
    print(f"bridge cycle (read + models + 3 publishes + servo write): {ours['rate_hz']:.0f} Hz, "
          f"failed transactions {ours['failures']}")
    print("  software share per cycle (decode + kinematics + calibration + cable following + 3 publishes):")
    print(f"    CPU time  median {ours['cpu_p50_us']:.0f} us, p99 {ours['cpu_p99_us']:.0f} us")
    print(f"    wall time median {ours['sw_p50_us']:.0f} us, p99 {ours['sw_p99_us']:.0f} us "
          f"(includes preemption by the emulator and Zenoh threads on this 2-core machine)")
    print(f"  whole process CPU incl. serial I/O and Zenoh threads: {ours['cpu_per_cycle_us']:.0f} us/cycle")
    print(f"lab host approach (request, sleep 5 ms, poll; read only): {lab['rate_hz']:.0f} Hz "
          f"(the lab runs it at 30 Hz)")
    print(f"ratio bridge/lab approach: {ours['rate_hz'] / lab['rate_hz']:.2f}x rate; "
          f"bridge vs the lab's 30 Hz: {ours['rate_hz'] / 30:.1f}x")
    print(f"emulator service time per request (both runs): median {emu_summary.get('service_p50_us', 0):.0f} us, "
          f"p99 {emu_summary.get('service_p99_us', 0):.0f} us; late replies {emu_summary.get('late', 0)} of "
          f"{emu_summary.get('replies', 0)}")
    print(f"target glove loop >= 450 Hz: {ours['rate_hz']:.0f} Hz; "
          f"target software CPU <= 100 us median: {ours['cpu_p50_us']:.0f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
