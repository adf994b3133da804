"""Heartbeat cost and supervisor hang detection.

    .venv/bin/python bench/heartbeat.py [--hangs N]

Prints the cost of `Heartbeat.beat()` on the loop's hot path (rate-limited
calls and real writes), of `read_age_s()`, and, with --hangs N, how long the
supervisor takes from a SIGSTOP of a real `cdf router` to killing it (N
samples: median and max, not a p99).
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cdf_cli.launch.supervisor import ChildSpec, Supervisor, SupervisorConfig, cdf_argv  # noqa: E402
from cdf_fabric.heartbeat import Heartbeat, heartbeat_path, read_age_s  # noqa: E402
from cdf_fabric.node import NodeIdentity  # noqa: E402


def _report(name: str, ns: np.ndarray, unit: str = "us", scale: float = 1e3) -> None:
    print(f"{name:<38} n={len(ns):<7} median {np.median(ns) / scale:8.3f} {unit}  "
          f"p99 {np.percentile(ns, 99) / scale:8.3f} {unit}")


def costs(tmp: Path) -> None:
    hb = Heartbeat(tmp / "bench.both.hb")
    batch = 1000
    per_call = []
    for _ in range(300):                      # rate-limited calls: what a 200 Hz+ loop mostly pays
        t = time.perf_counter_ns()
        for _ in range(batch):
            hb.beat()
        per_call.append((time.perf_counter_ns() - t) / batch)
    _report("beat() (rate-limited, per call)", np.asarray(per_call))
    writes = []
    for _ in range(2000):
        t = time.perf_counter_ns()
        hb.beat(force=True)
        writes.append(time.perf_counter_ns() - t)
    _report("beat(force=True) (mmap write)", np.asarray(writes, dtype=float))
    reads = []
    for _ in range(2000):
        t = time.perf_counter_ns()
        read_age_s(hb.path)
        reads.append(time.perf_counter_ns() - t)
    _report("read_age_s()", np.asarray(reads, dtype=float))
    hb.close()


def hangs(n: int, tmp: Path) -> None:
    os.environ["CDF_HEARTBEAT_DIR"] = str(tmp)
    cfg = SupervisorConfig(hang_timeout_s=0.5, initial_backoff_s=0.1, crash_limit=n + 5, crash_window_s=1.0)
    sup = Supervisor(out=io.StringIO(), config=cfg, quiet=True)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    hb = heartbeat_path(NodeIdentity("router", "both"), "")
    child = sup.start(ChildSpec("router", cdf_argv("router", "--listen", f"tcp/127.0.0.1:{port}"),
                                ready="listening", heartbeat=hb))
    beyond = []
    try:
        for _ in range(n):
            while not (child.proc is not None and child.ready.is_set() and (read_age_s(hb) or 9) < 0.1):
                time.sleep(0.01)
            proc = child.proc
            t = time.monotonic()
            os.kill(proc.pid, signal.SIGSTOP)
            proc.wait()
            beyond.append((time.monotonic() - t - cfg.hang_timeout_s) * 1e3)
    finally:
        sup.stop()
    arr = np.asarray(beyond)
    print(f"SIGSTOP -> kill beyond hang_timeout     n={n:<7} median {np.median(arr):8.1f} ms  max {arr.max():8.1f} ms"
          f"  (hang_timeout {cfg.hang_timeout_s} s, watchdog period {cfg.poll_s} s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hangs", type=int, default=0, metavar="N", help="also time N hang detections")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        costs(Path(tmp))
        if args.hangs:
            hangs(args.hangs, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
