"""End-to-end report of the demo rig, with baselines, as markdown + PNG plots.

    python bench/e2e.py [--seconds 60] [--out docs/e2e-report]      (needs the `bench` extra: matplotlib)

1. `cdf demo` runs headless for --seconds (bimanual, RY-H2, every device
   emulated); this script samples every node's status (loop rates, drops,
   errors) and each process's CPU (psutil) and reads the demo's summary
   (stream rates, glove sample -> hand command latency at the fabric).
2. Contact -> haptics latency by hop (bench/haptic_latency.py, 10 trials).
3. Baselines in the same run: the lab host's approach for the glove (request,
   sleep 5 ms, poll; it runs at 30 Hz) against our bridge cycle
   (bench/glove_loop.py), and one raw UDP hop against one Zenoh hop
   (bench/fabric_latency.py).
Writes OUT.md and OUT-*.png.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time

import fabric_latency
import glove_loop
import haptic_latency
import numpy as np
from rig import REPO, ChildCpu, start_demo  # noqa: I001

from cdf_fabric.pubsub import Subscription
from cdf_fabric.session import ZenohConfig, open_session


def run_demo(seconds: float, tmp: str) -> tuple[dict, dict, dict]:
    demo, ep, summary_file = start_demo(seconds, tmp)
    time.sleep(8)   # processes up
    session = open_session(ZenohConfig(connect=[ep]))
    statuses: dict[str, object] = {}
    sub = Subscription(session, "*/*/status", lambda m, k, t: statuses.__setitem__(m.node, m))
    sampler = ChildCpu(demo.pid, lambda cmd: " ".join(
        [c for c in cmd[3:] if not c.startswith(("tcp/", "/tmp", "--connect"))][:5]))
    demo.wait(seconds + 120)
    usage = sampler.stop()
    sub.close()
    session.close()
    summary = json.loads(open(summary_file).read())
    return summary, dict(statuses), {k: 100 * c / w for k, (c, w) in usage.items() if w > 0}


def quiet(fn, *args):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        result = fn(*args)
    return result, buf.getvalue()


def plots(out: str, summary: dict, cpu: dict, hops: str) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    rates = {k: v for k, v in summary["rates"].items() if not k.endswith("release")}
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.barh(list(rates), list(rates.values()), color="#4c72b0")
    ax.set_xlabel("Hz")
    ax.set_title("stream rates, bimanual emulated rig")
    fig.tight_layout()
    files.append(f"{out}-rates.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 5))
    names = sorted(cpu, key=cpu.get)
    ax.barh(names, [cpu[n] for n in names], color="#dd8452")
    ax.set_xlabel("% of one core (mean)")
    ax.set_title("CPU per process")
    fig.tight_layout()
    files.append(f"{out}-cpu.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "e2e-report"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        summary, statuses, cpu = run_demo(args.seconds, tmp)
        link = os.path.join(tmp, "glove")
        emu = glove_loop.start_emulator(link)
        try:
            ours = glove_loop.bench_bridge(link, 8)
            lab = glove_loop.bench_lab_approach(link, 8)
        finally:
            emu.terminate()
            emu.wait(5)
    payload = fabric_latency.make_payload(200)
    z = fabric_latency.bench_zenoh(2000, 200, payload)
    u = fabric_latency.bench_udp(2000, 200, payload)
    sys.argv = ["haptic_latency", "--trials", "10"]
    _, hops = quiet(haptic_latency.main)
    files = plots(args.out, summary, cpu, hops)
    lines = [f"# End-to-end report: `cdf demo`, {args.seconds:.0f} s", "",
             f"Machine: {os.cpu_count()} cores; every device emulated (glove boards at 500000 baud, RY-H2 hands at "
             "460800 baud, line time modelled); all processes on this one machine.", "",
             "## Loop rates (node status)", "", "| node | loop Hz | drops | errors / timeouts |", "| --- | --- | --- | --- |"]
    for name, st in sorted(statuses.items()):
        c = st.counters
        errors = sum(v for k, v in c.items() if "timeout" in k or "error" in k or "failure" in k)
        lines.append(f"| {name} | {st.stats.get('loop_hz', float('nan')):.0f} | {c.get('drops', 0)} | {errors} |")
    lines += ["", "## Stream rates", "", "| key | Hz |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in summary["rates"].items()]
    lines += ["", f"![rates]({os.path.basename(files[0])})", "", "## Latency at the fabric (demo watcher)", "",
              "| path | median ms | p99 ms |", "| --- | --- | --- |"]
    lines += [f"| {k} | {v[0]:.2f} | {v[1]:.2f} |" for k, v in sorted(summary["latency_ms"].items())]
    lines += ["", "## Contact -> haptics by hop (bench/haptic_latency.py)", "", "```", hops.strip(), "```", "",
              "## CPU per process", "", "| process | % of one core |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in sorted(cpu.items(), key=lambda kv: -kv[1])]
    lines += ["", f"![cpu]({os.path.basename(files[1])})", "", "## Baselines", "",
              f"- Glove: our bridge cycle {ours['rate_hz']:.0f} Hz (software CPU median {ours['cpu_p50_us']:.0f} us) vs "
              f"the lab host approach (request, sleep 5 ms, poll) {lab['rate_hz']:.0f} Hz at most, which the lab runs "
              f"at 30 Hz: {ours['rate_hz'] / 30:.1f}x the lab's rate.",
              f"- One hop: Zenoh round trip median {np.median(z):.3f} ms, p99 {np.percentile(z, 99):.3f} ms; raw UDP "
              f"median {np.median(u):.3f} ms, p99 {np.percentile(u, 99):.3f} ms (ratio {np.median(z) / np.median(u):.1f}x "
              "median).",
              f"- Releases during the run: {summary['releases'] or 'none'}.", ""]
    with open(f"{args.out}.md", "w") as f:
        f.write("\n".join(lines))
    print(f"report: {args.out}.md ({', '.join(os.path.basename(p) for p in files)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
