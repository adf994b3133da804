"""Cameras with the full rig: drops, CPU, image latency, and what cameras cost the control path.

    python bench/cameras.py [--seconds 60] [--repeats 3] [--size 640x480]

Runs `cdf demo` (the whole emulated bimanual rig, recording) in interleaved
blocks: cameras on (three emulated cameras at --size, 30 Hz, recorded to
video) and cameras off (the same rig and recorder, no camera), --repeats
times each, --seconds per block.  Per cameras-on block it reports, per
camera, frames lost before the recorder and frames skipped or repeated by it
(from the episode's QA, target 0), the camera bridge's CPU (psutil, % of one
core), the encoder thread's CPU, and capture -> recorder image latency
(median, p99 over every frame).  For every block it reads the demo's glove
sample -> hand command latency (median, p99, over every hand command of the
run, the worse side) and prints the p99 ratio on / off per repeat (target
<= 1.1) with its spread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
from rig import ChildCpu, start_demo  # noqa: E402

CAMERAS = ("head", "left_wrist", "right_wrist")


def run_block(seconds: float, cameras: bool, size: str, tmp: str) -> dict:
    """One `cdf demo` run; returns its summary, per-process CPU and (cameras on) the episode QA."""
    dataset = os.path.join(tmp, f"ds-{time.monotonic_ns()}")
    extra = ["--record", dataset] + (["--camera-size", size] if cameras else ["--cameras", "off"])
    demo, _, summary_file = start_demo(seconds, tmp, *extra)
    sampler = ChildCpu(demo.pid, lambda cmd: " ".join(cmd[3:6]))
    demo.wait(timeout=seconds + 180)
    cpu = sampler.stop()
    if not os.path.exists(summary_file):     # the demo did not come up (a starved machine): no figures
        return {"summary": None, "cpu": cpu, "qa": None, "failed": f"cdf demo exited {demo.returncode}"}
    out = {"summary": json.loads(open(summary_file).read()), "cpu": cpu, "qa": None}
    if cameras:
        sidecar = os.path.join(dataset, "meta", "cdf_episodes.json")
        if os.path.exists(sidecar):
            out["qa"] = json.loads(open(sidecar).read())[-1].get("cameras")
    return out


def glove_hand_ms(summary: dict) -> tuple[float, float]:
    """(median, p99) glove sample -> hand command, the worse side."""
    lat = summary.get("latency_ms", {})
    pairs = [lat[k] for k in lat if k.startswith("glove->hand")]
    return (max(p[0] for p in pairs), max(p[1] for p in pairs)) if pairs else (float("nan"), float("nan"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size", default="640x480")
    args = ap.parse_args()
    ratios, rows = [], []
    with tempfile.TemporaryDirectory(prefix="cdf-bench-cameras-") as tmp:
        for rep in range(args.repeats):
            on = run_block(args.seconds, True, args.size, tmp)
            off = run_block(args.seconds, False, args.size, tmp)
            if on["summary"] is None or off["summary"] is None:
                print(f"repeat {rep + 1}: a demo failed to start ({on.get('failed') or off.get('failed')}); "
                      "no figures for this repeat", flush=True)
                continue
            (m_on, p_on), (m_off, p_off) = glove_hand_ms(on["summary"]), glove_hand_ms(off["summary"])
            ratios.append(p_on / p_off)
            rows.append((rep, m_on, p_on, m_off, p_off))
            print(f"repeat {rep + 1}: glove -> hand median/p99 cameras on {m_on:.2f}/{p_on:.2f} ms, "
                  f"off {m_off:.2f}/{p_off:.2f} ms, p99 ratio {p_on / p_off:.3f}", flush=True)
            rates = on["summary"].get("rates", {})
            for name in CAMERAS:
                q = (on["qa"] or {}).get(name, {})
                cam_cpu = next((c / w for k, (c, w) in on["cpu"].items() if f"--name {name}" in k), float("nan"))
                print(f"  {name:<12} {rates.get(f'camera/{name}/color', 0):5.1f} Hz  rows {q.get('rows', 0)} "
                      f"received {q.get('received', 0)} lost {q.get('lost', '?')} skipped {q.get('skipped', '?')} "
                      f"repeated {q.get('repeated', '?')} missing {q.get('missing', '?')} late {q.get('late', '?')}  "
                      f"capture->recorder median {q.get('latency_ms', {}).get('median', float('nan'))} ms "
                      f"p99 {q.get('latency_ms', {}).get('p99', float('nan'))} ms  "
                      f"bridge CPU {100 * cam_cpu:.1f} %  encoder CPU "
                      f"{100 * q.get('encoder', {}).get('cpu_s', float('nan')) / max(args.seconds, 1):.1f} %",
                      flush=True)
            rec = next(((c / w) for k, (c, w) in on["cpu"].items() if k.startswith("record")), float("nan"))
            print(f"  recorder process CPU (sampling + 3 encoders + writing) {100 * rec:.1f} %", flush=True)
    r = np.asarray(ratios) if ratios else np.full(1, np.nan)
    print(f"\nglove -> hand p99 ratio cameras on / off over {len(r)} interleaved repeats: median {np.median(r):.3f}, "
          f"min {r.min():.3f}, max {r.max():.3f} (target <= 1.1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
