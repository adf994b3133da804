"""Recorder I/O: episode commit time, and control answers while a slow disk writes.

    python bench/recorder_io.py [--episodes 200] [--frames 90] [--queries 200] [--write-delay 5]

1. In process: append --episodes episodes of --frames frames (the rig layout,
   RY-H2) to a fresh dataset; each append is one all-or-nothing commit (data
   file rewritten, metadata, journal, fsyncs). Prints median and p99.
2. Real processes: a router and `cdf record --inject-write-delay S` (every
   episode write takes S s longer). Episode 0 is stopped; while it is written
   --queries `status` queries are sent one after the other, and episode 1
   records meanwhile. Prints the stop's answer time, the queries' median /
   p99 / max round trip and how many were answered, and episode 1's late
   slots (sampling must not suffer from the write).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np
from rig import Rig  # noqa: I001

from cdf_fabric.session import ZenohConfig, open_session
from episode_recorder.layout import features_of, layout
from episode_recorder.lerobot_writer import LeRobotWriter


def commits(n: int, frames: int) -> np.ndarray:
    feats = features_of(layout("ry-h2", 6))
    rng = np.random.default_rng(0)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        w = LeRobotWriter(tmp, 30, feats)
        for _ in range(n):
            cols = {f.name: rng.random((frames, len(f.names))) for f in feats}
            t = time.perf_counter()
            w.add_episode(cols, "bench")
            times.append(time.perf_counter() - t)
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(tmp) for f in fs)
    print(f"1. commit of one {frames}-frame episode, {n} appends (dataset ends at {size / 1e6:.1f} MB): "
          f"median {1e3 * np.median(times):.1f} ms, p99 {1e3 * np.percentile(times, 99):.1f} ms")
    return np.asarray(times)


def control_during_write(queries: int, delay_s: float) -> None:
    rig = Rig()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            rig.router()
            rig.start("tracker", "--connect", rig.endpoint, ready="running")
            rig.start("record", "--out", os.path.join(tmp, "ds"), "--inject-write-delay", str(delay_s),
                      "--connect", rig.endpoint, ready="ready")
            s = open_session(ZenohConfig(connect=[rig.endpoint]))

            def ask(action: str, timeout: float = 10.0) -> tuple[float, str]:
                t = time.perf_counter()
                replies = [r.ok.payload.to_bytes().decode() for r in
                           s.get(f"recorder/control?action={action}", timeout=timeout) if r.ok is not None]
                return time.perf_counter() - t, replies[0] if replies else ""

            ask("start")
            time.sleep(1.0)
            stop_s, stop_text = ask("stop")
            ask("start")
            rtt, answered, during = [], 0, 0
            for _ in range(queries):
                dt, text = ask("status", timeout=2.0)
                rtt.append(dt)
                answered += bool(text)
                during += "writing 1" in text
            _, status = ask("status")
            while "last: saved episode 0" not in status:
                time.sleep(0.2)
                _, status = ask("status")
            _, last = ask("stop")
            s.close()
        finally:
            rig.close()
    rtt_ms = 1e3 * np.asarray(rtt)
    print(f"2. write delayed {delay_s:g} s: stop answered in {1e3 * stop_s:.1f} ms ({stop_text[:40]!r}); "
          f"{answered}/{queries} status queries answered ({during} while episode 0 was being written): "
          f"median {np.median(rtt_ms):.2f} ms, p99 {np.percentile(rtt_ms, 99):.2f} ms, max {rtt_ms.max():.2f} ms")
    print(f"   episode 1, recorded during the write: {last}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--queries", type=int, default=200)
    parser.add_argument("--write-delay", type=float, default=5.0)
    args = parser.parse_args()
    commits(args.episodes, args.frames)
    control_during_write(args.queries, args.write_delay)
    return 0


if __name__ == "__main__":
    sys.exit(main())
