"""Hand bridge loop rate per hand type and glove sample -> hand command latency, vs the lab driver.

    python bench/hand_loop.py [--seconds 10]

Real processes on loopback: router, glove emulator (cycling motions) and glove
bridge, then for each hand type a hand emulator (460800 baud, line time
modelled) and `cdf hand`.  The bridge measures, per cycle, the time from the
glove sample (src_ns carried in glove/{side}/joints) to the moment it writes
the hand command; this script reads its status.  In the same run the lab
driver's approach (40 Hz loop: send six commands, sleep 5 ms, read the
replies once) runs in this process against a fresh RY-H2 emulator.

Ceilings, per hand: the line limit (requests + replies at 460800 baud, no
turnaround) and the exchange ceiling: our driver alone in this process, back
to back, the same two groups per cycle, no glove, no Zenoh, no retargeting,
against a fresh emulator.  It is what this machine's PTYs and the emulator's
modelled motor turnaround (50 us per frame) allow; the bridge's rate is
reported as a fraction of both.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np
from rig import Rig  # noqa: I001  (bench-local helper, puts the repo on sys.path)

from cdf_fabric.pubsub import Latest, Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import GLOVE_JOINTS, NODE_STATUS
from hand_bridges.models import RY_H2
from hand_bridges.retarget import load_retargeter
from hand_bridges.ruiyan import FRAME_LEN, FrameScanner, control_payload, frame

TARGET_HZ = {"ry-h2": 260.0, "ry-h1": 105.0}     # issue 15's loop-rate targets on the emulated line


def start_glove(rig: Rig, tmp: str) -> None:
    """The router, a glove emulator (cycling motions) and its bridge: the glove samples a hand bridge follows."""
    rig.router()
    glove_link = os.path.join(tmp, "glove")
    rig.start("emulate", "glove", "--link", glove_link, ready="ready")
    rig.start("glove", "--side", "left", "--port", glove_link, "--connect", rig.endpoint, ready="running")


def run_hands(rig: Rig, tmp: str, seconds: float) -> dict[str, tuple[dict[str, float], dict[str, float]]]:
    """Per hand type: its bridge following the glove, then our driver alone (the ceiling), `seconds` each."""
    start_glove(rig, tmp)
    return {hand: (run_bridge(rig, tmp, hand, seconds), run_exchange_ceiling(rig, tmp, hand, seconds))
            for hand in TARGET_HZ}


def run_bridge(rig: Rig, tmp: str, hand: str, seconds: float) -> dict[str, float]:
    link = os.path.join(tmp, f"hand-{hand}")
    emu = rig.start("emulate", "hand", hand, "--link", link, "--object", "index:0.6", ready="ready")
    bridge = rig.start("hand", hand, "--side", "left", "--port", link, "--connect", rig.endpoint, ready="running")
    session = open_session(ZenohConfig(connect=[rig.endpoint]))
    status = Latest()
    sub = Subscription(session, "hand/left/status", status, spec=NODE_STATUS)
    time.sleep(seconds)
    last = status.get()
    sub.close()
    session.close()
    rig.stop(bridge)
    rig.stop(emu)
    if last is None:
        raise RuntimeError(f"no status from the {hand} bridge")
    stats = last.msg.stats
    return {"rate": stats.get("loop_hz", 0.0), "p50": stats.get("glove_to_command_p50_us", 0.0) / 1000,
            "p99": stats.get("glove_to_command_p99_us", 0.0) / 1000,
            "timeouts": last.msg.counters.get("bus_reply_timeouts", 0), "cycles": last.msg.counters.get("bus_cycles", 0)}


def run_exchange_ceiling(rig: Rig, tmp: str, hand: str, seconds: float) -> dict[str, float]:
    """Our driver alone, back to back, two groups per cycle (as the bridge writes them): cycles per second."""
    from hand_bridges.driver import DriverConfig, HandDriver
    from hand_bridges.models import hand_model
    from hand_bridges.transport import SerialConfig, SerialTransport

    link = os.path.join(tmp, f"hand-ceiling-{hand}")
    emu = rig.start("emulate", "hand", hand, "--link", link, ready="ready")
    model = hand_model(hand)
    n = len(model.motor_ids)
    transport = SerialTransport(SerialConfig(link))
    transport.open()
    driver = HandDriver(model.motor_ids, transport, DriverConfig())
    words, limit, drive = np.full(n, 1000), np.full(n, 1000), np.ones(n, dtype=bool)
    cycles, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        driver.cycle(words, 3000, limit, drive, refresh=lambda: None)
        cycles += 1
    rate = cycles / (time.perf_counter() - t0)
    transport.close()
    rig.stop(emu)
    line = 1.0 / (2 * n * FRAME_LEN * 10.0 / DriverConfig().baud)   # requests + replies, 10 bits a byte
    return {"ceiling": rate, "line": line, "timeouts": driver.counters["reply_timeouts"], "cycles": cycles}


def run_lab_approach(rig: Rig, tmp: str, seconds: float) -> dict[str, float]:
    import serial

    link = os.path.join(tmp, "hand-lab")
    emu = rig.start("emulate", "hand", "ry-h2", "--link", link, ready="ready")
    port = serial.Serial(link, 460800, timeout=0)
    session = open_session(ZenohConfig(connect=[rig.endpoint]))
    glove = Latest()
    sub = Subscription(session, "glove/left/joints", glove, spec=GLOVE_JOINTS)
    retarget = load_retargeter(RY_H2, "left")
    scanner = FrameScanner()
    latencies, cycles = [], 0
    t_end = time.monotonic() + seconds
    next_t = time.monotonic()
    while time.monotonic() < t_end:
        value = glove.get()
        if value is not None:
            words = RY_H2.joints_to_motors(retarget(np.asarray(value.msg.angles)), "left")
            t_send = time.time_ns()
            for i, w in enumerate(words):                       # send six, about 1 ms apart
                port.write(frame(i + 1, control_payload(int(w), 3000, 1000)))
                time.sleep(0.001)
            latencies.append((t_send - value.msg.src_ns) / 1e6)
            time.sleep(0.005)
            scanner.feed(port.read(6 * 13))                     # read once
            cycles += 1
        next_t += 1 / 40
        time.sleep(max(0.0, next_t - time.monotonic()))
    sub.close()
    session.close()
    port.close()
    rig.stop(emu)
    arr = np.asarray(latencies)
    return {"rate": cycles / seconds, "p50": float(np.median(arr)), "p99": float(np.percentile(arr, 99))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    rig = Rig()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            hands = run_hands(rig, tmp, args.seconds)
            lab = run_lab_approach(rig, tmp, args.seconds)
        finally:
            rig.close()
    print(f"hand emulators at 460800 baud, glove bridge running back to back, {args.seconds:.0f} s each, "
          f"{os.cpu_count()}-core machine")
    for hand, (r, c) in hands.items():
        print(f"{hand}: loop {r['rate']:.0f} Hz (target {TARGET_HZ[hand]:.0f}); glove sample -> hand command written: "
              f"median {r['p50']:.2f} ms, p99 {r['p99']:.2f} ms; reply timeouts {r['timeouts']} in {r['cycles']} cycles")
        print(f"  line limit {c['line']:.0f} Hz; exchange ceiling (driver alone, this process) {c['ceiling']:.0f} Hz, "
              f"{c['timeouts']} timeouts in {c['cycles']} cycles; bridge / ceiling {r['rate'] / c['ceiling']:.2f}, "
              f"bridge / line {r['rate'] / c['line']:.2f}")
    print(f"lab driver approach (40 Hz, send six, sleep, read once), RY-H2: loop {lab['rate']:.0f} Hz; "
          f"glove sample -> command median {lab['p50']:.2f} ms, p99 {lab['p99']:.2f} ms")
    h2 = hands["ry-h2"][0]
    print(f"ratio (lab / ours), RY-H2: latency median {lab['p50'] / h2['p50']:.1f}x, p99 {lab['p99'] / h2['p99']:.1f}x; "
          f"rate {h2['rate'] / lab['rate']:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
