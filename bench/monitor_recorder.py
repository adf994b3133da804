"""Teleop latency with and without the monitor, and recorder CPU at 30 Hz on the bimanual rig.

    python bench/monitor_recorder.py [--seconds 10]

Full emulated bimanual rig (router, 2 glove emulators + bridges, 2 RY-H2
emulators + bridges, tracker, haptics).  Phase 1: no monitor; phase 2: with
`cdf monitor --save`, and the monitor's CPU share over that phase; the glove
sample -> hand command latency comes from the hand bridges' own measurement
(status stats).  Phase 3: `cdf record` at 30 fps
for --seconds; its CPU share from /proc.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

from rig import Rig  # noqa: I001

from cdf_fabric.pubsub import Latest, Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import NODE_STATUS, SIDES


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def latency(rig: Rig, seconds: float) -> dict[str, float]:
    session = open_session(ZenohConfig(connect=[rig.endpoint]))
    cells = {s: Latest() for s in SIDES}
    subs = [Subscription(session, f"hand/{s}/status", cells[s], spec=NODE_STATUS) for s in SIDES]
    time.sleep(seconds)
    out = {}
    for s in SIDES:
        v = cells[s].get()
        out[s] = (v.msg.stats.get("glove_to_command_p50_us", 0) / 1000, v.msg.stats.get("glove_to_command_p99_us", 0) / 1000)
    for sub in subs:
        sub.close()
    session.close()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    rig = Rig()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            rig.router()
            for side in SIDES:
                g, h = os.path.join(tmp, f"glove-{side}"), os.path.join(tmp, f"hand-{side}")
                rig.start("emulate", "glove", "--link", g, ready="ready")
                rig.start("emulate", "hand", "ry-h2", "--link", h, "--object", "index:0.4", ready="ready")
                rig.start("glove", "--side", side, "--port", g, "--connect", rig.endpoint, ready="running")
                rig.start("hand", "ry-h2", "--side", side, "--port", h, "--connect", rig.endpoint, ready="running")
            rig.start("tracker", "--connect", rig.endpoint, ready="running")
            rig.start("haptics", "--connect", rig.endpoint, ready="running")
            time.sleep(2)
            base = latency(rig, args.seconds)
            monitor = rig.start("monitor", "--save", os.path.join(tmp, "m.rrd"), "--connect", rig.endpoint,
                                ready="cdf monitor")
            time.sleep(2)
            m0, tm0 = cpu_seconds(monitor.pid), time.monotonic()
            with_monitor = latency(rig, args.seconds)
            m1, tm1 = cpu_seconds(monitor.pid), time.monotonic()
            rig.stop(monitor)
            rec = rig.start("record", "--out", os.path.join(tmp, "ds"), "--connect", rig.endpoint, ready="ready")
            from cdf_fabric.session import ZenohConfig as Z
            from cdf_fabric.session import open_session as o
            s = o(Z(connect=[rig.endpoint]))
            list(s.get("recorder/control?action=start", timeout=3))
            c0, t0 = cpu_seconds(rec.pid), time.monotonic()
            time.sleep(args.seconds)
            c1, t1 = cpu_seconds(rec.pid), time.monotonic()
            list(s.get("recorder/control?action=stop", timeout=10))
            s.close()
        finally:
            rig.close()
    print(f"bimanual emulated rig (RY-H2), {args.seconds:.0f} s per phase, 2-core machine; glove sample -> hand command:")
    for side in SIDES:
        b, w = base[side], with_monitor[side]
        print(f"  {side}: without monitor median {b[0]:.2f} ms p99 {b[1]:.2f} ms | with monitor median {w[0]:.2f} ms "
              f"p99 {w[1]:.2f} ms | ratio median {w[0] / b[0]:.2f}, p99 {w[1] / b[1]:.2f}")
    print(f"monitor (--save, niced) while the rig runs: {100 * (m1 - m0) / (tm1 - tm0):.1f} % of one core")
    print(f"recorder at 30 fps: {100 * (c1 - c0) / (t1 - t0):.1f} % of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
