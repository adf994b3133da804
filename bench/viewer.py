"""The web viewer with the full rig: time to first data and how far behind it is after a minute.

    python bench/viewer.py [--seconds 60] [--repeats 1] [--cameras on|off] [--arms auto|on|off] [--flush-s 0.2,0.5]
                           [--viewport 640x400,1024x640] [--remote]

Starts `cdf demo --web` (the whole emulated rig, cameras on) and opens the
printed URL in headless Chromium (Debian's, through Playwright:
tests/helpers/viewer_probe.py).  Reports, per run: how long from opening the
page until the viewer's first data (`first_data_s`; the wasm viewer loads and
compiles first), the bytes per second the viewer read, and its lag every 5 s:
now minus the newest wall-clock time the viewer itself holds (its
`viewer_state()`), so it is what the operator sees, not what the socket got.
The figure that counts is the lag after --seconds of data (target <= 2 s);
printed with the median and max of the last half of the checkpoints.
`--flush-s A,B,...` runs each rerun batching tick (RERUN_FLUSH_TICK_SECS for
the monitor) in interleaved blocks, --repeats times: A, B, A, B, ...
`--viewport WxH,...` likewise compares browser window sizes (default the
probe's 640x400): without a GPU, Chromium rasterises every frame on the CPU.
`--remote` (root) opens the page from a browser in another network namespace,
through the host's address (tests/helpers/netns.py), as a remote operator's.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))
from rig import free_port  # noqa: E402

from tests.helpers.netns import HOST_IP, NamespaceUnavailable, veth_namespace  # noqa: E402


def run_once(seconds: float, cameras: str, tmp: Path, n: int, flush_s: str | None = None, arms: str = "auto",
             viewport: str | None = None, netns: str | None = None) -> dict:
    ep = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, **({"RERUN_FLUSH_TICK_SECS": flush_s} if flush_s else {}))
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--web", "--listen", ep, "--port", str(free_port()),
                             "--grpc-port", str(free_port()), "--web-host", HOST_IP if netns else "127.0.0.1", "--cameras", cameras,
                             "--arms", arms],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO, env=env)
    try:
        url, t_demo = None, time.monotonic()
        for line in demo.stdout:
            if "viewer at " in line:
                url = line.split("viewer at ", 1)[1].strip()
                break
        if url is None:
            raise RuntimeError("cdf demo --web printed no viewer URL")
        ready_s = time.monotonic() - t_demo
        threading_drain(demo)
        try:
            probe = subprocess.run([*(["ip", "netns", "exec", netns] if netns else []),
                                    sys.executable, "-m", "tests.helpers.viewer_probe", url, "--seconds",
                                    str(seconds), "--screenshot", str(tmp / f"viewer-{n}.png"), "--user-data-dir",
                                    str(tmp / f"chromium-{n}"), *(["--viewport", viewport] if viewport else [])],
                                   capture_output=True, text=True, cwd=REPO,
                                   timeout=seconds + 600)
        except subprocess.TimeoutExpired as exc:      # a starved browser: say how far it got
            progress = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
            return {"timeout_s": exc.timeout, "progress": progress.strip().splitlines()[-12:],
                    "demo_ready_s": round(ready_s, 1)}
        if probe.returncode != 0:
            raise RuntimeError(probe.stderr[-3000:])
        report = json.loads(probe.stdout.strip().splitlines()[-1])
        report["demo_ready_s"] = round(ready_s, 1)
        return report
    finally:
        demo.send_signal(signal.SIGINT)
        try:
            demo.wait(90)
        except subprocess.TimeoutExpired:
            demo.kill()
            demo.wait()


def threading_drain(proc: subprocess.Popen) -> None:
    """Keep reading the demo's output so it never blocks on a full pipe."""
    import threading

    threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--cameras", choices=("on", "off"), default="on")
    ap.add_argument("--arms", choices=("auto", "on", "off"), default="auto", help="the demo's arms (default auto)")
    ap.add_argument("--flush-s", default=None, help="comma-separated batching ticks to compare (default: the monitor's)")
    ap.add_argument("--viewport", default=None, help="comma-separated browser sizes WxH to compare (default 640x400)")
    ap.add_argument("--remote", action="store_true", help="the browser in another network namespace (needs root)")
    args = ap.parse_args()
    try:
        return run(args)
    except NamespaceUnavailable as exc:
        print(f"bench/viewer.py --remote: {exc}", file=sys.stderr)
        return 2


def run(args: argparse.Namespace) -> int:
    """Every variant --repeats times, interleaved; prints each run's figures."""
    ticks = args.flush_s.split(",") if args.flush_s else [None]
    viewports = args.viewport.split(",") if args.viewport else [None]
    variants = [(t, v) for t in ticks for v in viewports]
    with tempfile.TemporaryDirectory(prefix="cdf-bench-viewer-") as tmpdir, \
            (veth_namespace() if args.remote else contextlib.nullcontext()) as netns:
        for n, (tick, viewport) in enumerate([x for _ in range(args.repeats) for x in variants]):
            print(f"--- run {n + 1}: flush tick {tick or 'monitor default'} s, viewport {viewport or 'probe default'}, "
                  f"browser {'remote (' + HOST_IP + ' from ' + netns + ')' if netns else 'local'}",
                  flush=True)
            r = run_once(args.seconds, args.cameras, Path(tmpdir), n, tick, args.arms, viewport, netns)
            if "timeout_s" in r:
                print(f"run {n + 1}: the probe did not finish within {r['timeout_s']:.0f} s; its last progress:\n  "
                      + "\n  ".join(r["progress"]), flush=True)
                continue
            cps = r["checkpoints"]
            lags = [c["lag_s"] for c in cps if c.get("lag_s") is not None]
            tail = lags[len(lags) // 2:] or [float("nan")]
            first = next((c for c in cps if c["bytes"]), None)
            rate = ((cps[-1]["bytes"] - first["bytes"]) / max(cps[-1]["t_s"] - first["t_s"], 1e-9) / 1024
                    if first else float("nan"))
            print(f"run {n + 1}: demo ready {r['demo_ready_s']} s; page -> first data {r.get('first_data_s')} s; "
                  f"viewer read {rate:.0f} KiB/s; lag after {cps[-1]['t_s']:.0f} s on the page: {lags[-1] if lags else None} s "
                  f"(last half of {len(lags)} checkpoints: median {np.median(tail):.2f} s, max {max(tail):.2f} s; "
                  f"target <= 2 s)", flush=True)
            print("  lag per checkpoint (page s: lag s): " +
                  ", ".join(f"{c['t_s']:.0f}: {c.get('lag_s')}" for c in cps), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
