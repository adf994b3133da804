"""End-to-end report of the demo rig, with baselines and the fast-path targets, as markdown + PNG plots.

    python bench/e2e.py [--seconds 60] [--repeats 3] [--out docs/e2e-report]   (needs the `bench` extra)

1. `cdf demo` runs headless for --seconds (bimanual, RY-H2, every device
   emulated, recorder on, cameras and arms off: the rig of issue 15); this
   script samples every node's status (loop rates, drops, errors, the glove
   bridges' software time, the hand bridges' glove sample -> first frame
   written, stamped by the bridge itself over its last 10000 cycles) and
   each process's CPU (psutil; emulators and the demo's own supervisor are
   listed apart from the real rig), subscribes hand/*/command to time glove
   sample -> command seen on the fabric, and, under the full rig, measures
   the Zenoh round trip against one raw UDP hop in interleaved blocks.
2. Contact -> haptics latency by hop (bench/haptic_latency.py, 10 trials).
3. Each hand type alone (bench/hand_loop.py: router, glove emulator and
   bridge, a hand emulator and `cdf hand`, --hand-seconds each; RY-H1 is not
   in the demo): loop rate, glove sample -> first frame written, reply
   timeouts, beside the line limit and our driver's exchange ceiling.
4. Baselines after the demo, interleaved (ours, lab, ours, lab, ...;
   --repeats each): the lab host's approach for the glove (request, sleep
   5 ms, poll; it runs at 30 Hz) against our bridge cycle (bench/glove_loop.py).
Every with/without figure is the median of the blocks with its spread
(min..max over the blocks).  Prints each issue target next to its measured
figure and writes OUT.md and OUT-*.png.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

import fabric_latency
import glove_loop
import hand_loop
import haptic_latency
import numpy as np
import psutil
from rig import REPO, Rig, free_port  # noqa: I001

from cdf_fabric.errors import FabricConnectError
from cdf_fabric.pubsub import Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import HAND_COMMAND

EMULATOR_WORDS = ("emulate",)          # processes that stand in for hardware: listed apart from the rig


def process_name(p: psutil.Process) -> str:
    cmd = [c for c in p.cmdline()[3:] if not c.startswith(("tcp/", "/tmp", "--connect", "--listen"))]
    return " ".join(cmd[:4]) or str(p.pid)


def spread(blocks: list[float]) -> str:
    """median of the blocks [min..max]"""
    return f"{np.median(blocks):.3g} [{min(blocks):.3g}..{max(blocks):.3g}]"


def rtt_blocks(repeats: int, n: int = 1000) -> dict[str, list[tuple[float, float]]]:
    """Zenoh and UDP round trips (median, p99 in ms) in interleaved blocks: zenoh, udp, zenoh, udp..."""
    payload = fabric_latency.make_payload(200)
    out: dict[str, list[tuple[float, float]]] = {"zenoh": [], "udp": []}
    for _ in range(repeats):
        for name, fn in (("zenoh", fabric_latency.bench_zenoh), ("udp", fabric_latency.bench_udp)):
            rtt = fn(n, 200, payload)
            out[name].append((float(np.median(rtt)), float(np.percentile(rtt, 99))))
    return out


def run_demo(seconds: float, tmp: str, repeats: int) -> dict:
    ep = f"tcp/127.0.0.1:{free_port()}"
    summary_file = os.path.join(tmp, "summary.json")
    demo_log = open(os.path.join(tmp, "demo.log"), "w")   # noqa: SIM115 (closed when the demo ends)
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--duration", str(seconds), "--listen", ep,
                             "--save", os.path.join(tmp, "demo.rrd"), "--summary", summary_file,
                             "--record", os.path.join(tmp, "episodes"), "--cameras", "off", "--arms", "off"],
                            stdout=demo_log, stderr=subprocess.STDOUT, cwd=REPO)
    session = None
    deadline = time.monotonic() + 90           # the demo's router is up (a loaded machine starts slowly)
    while session is None:
        try:
            session = open_session(ZenohConfig(connect=[ep]))
        except FabricConnectError:
            if time.monotonic() > deadline or demo.poll() is not None:
                raise
            time.sleep(1.0)
    started = time.monotonic()
    statuses: dict[str, object] = {}
    sub = Subscription(session, "*/*/status", lambda m, k, t: statuses.__setitem__(m.node, m))
    fabric_ms: list[float] = []

    def on_command(msg, key: str, recv_ns: int) -> None:
        if not msg.holding:                       # a hold carries its own time, not a glove sample's
            fabric_ms.append((recv_ns - msg.src_ns) / 1e6)

    cmd_sub = Subscription(session, "hand/*/command", on_command, spec=HAND_COMMAND)
    cpu: dict[str, list[float]] = {}
    rig_total: list[float] = []
    procs: dict[int, tuple[str, psutil.Process]] = {}
    stop = threading.Event()

    def sample() -> None:
        parent = psutil.Process(demo.pid)
        with contextlib.suppress(psutil.Error):
            procs[parent.pid] = ("demo supervisor + watcher", parent)
            parent.cpu_percent(None)
        while not stop.wait(1.0):
            try:
                for p in parent.children(recursive=True):
                    if p.pid not in procs:
                        procs[p.pid] = (process_name(p), p)
                        p.cpu_percent(None)          # first call starts the measurement
                total = 0.0
                by_name: dict[str, float] = {}       # same-named processes (both sides' emulators) add up
                for name, proc in list(procs.values()):
                    with contextlib.suppress(psutil.Error):
                        pct = proc.cpu_percent(None)
                        by_name[name] = by_name.get(name, 0.0) + pct
                        if not name.startswith(EMULATOR_WORDS) and not name.startswith("demo "):
                            total += pct
                for name, pct in by_name.items():
                    cpu.setdefault(name, []).append(pct)
                rig_total.append(total)
            except psutil.Error:
                pass

    threading.Thread(target=sample, daemon=True).start()
    time.sleep(max(0.0, seconds / 2 - (time.monotonic() - started)))
    load_mid = os.getloadavg()
    rtts = rtt_blocks(repeats)                 # under the full rig
    demo.wait(seconds + 120)
    stop.set()
    sub.close()
    cmd_sub.close()
    session.close()
    demo_log.close()
    if not os.path.exists(summary_file):
        raise RuntimeError("cdf demo wrote no summary; its last output:\n"
                           + "".join(open(demo_log.name).readlines()[-15:]))
    summary = json.loads(open(summary_file).read())
    return {"summary": summary, "statuses": dict(statuses), "cpu": {k: float(np.mean(v)) for k, v in cpu.items() if v},
            "rig_cores": float(np.mean(rig_total[3:] or rig_total)) / 100.0, "fabric_ms": fabric_ms, "rtt": rtts,
            "load_mid": load_mid}


def glove_blocks(repeats: int, seconds: float) -> dict[str, list[dict]]:
    """Our bridge cycle and the lab approach on one emulator, interleaved: ours, lab, ours, lab..."""
    out: dict[str, list[dict]] = {"ours": [], "lab": []}
    with tempfile.TemporaryDirectory() as tmp:
        link = os.path.join(tmp, "glove")
        emu = glove_loop.start_emulator(link)
        try:
            for _ in range(repeats):
                out["ours"].append(glove_loop.bench_bridge(link, seconds))
                out["lab"].append(glove_loop.bench_lab_approach(link, seconds))
        finally:
            out["emulator"] = [glove_loop.stop_emulator(emu)]
    return out


def hand_blocks(seconds: float) -> dict[str, dict]:
    """Each hand type's bridge on its own emulated line, then our driver alone on a fresh one (the ceiling)."""
    out: dict[str, dict] = {}
    rig = Rig()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for hand, (bridge, ceiling) in hand_loop.run_hands(rig, tmp, seconds).items():
                out[hand] = {**bridge, "line": ceiling["line"], "ceiling": ceiling["ceiling"],
                             "ceiling_timeouts": ceiling["timeouts"], "ceiling_cycles": ceiling["cycles"]}
        finally:
            rig.close()
    return out


def quiet(fn, *args):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        result = fn(*args)
    return result, buf.getvalue()


def plots(out: str, summary: dict, cpu: dict, hops: str) -> list[str]:
    """The rate and CPU plots as PNG files; none (and a note) without matplotlib, the report is still written."""
    try:
        import matplotlib
    except ImportError:
        print("note: matplotlib is not installed (pip install -e '.[bench]'): report without plots", file=sys.stderr)
        return []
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


def stat(statuses: dict, node: str, key: str) -> float:
    st = statuses.get(node)
    return float(st.stats.get(key, float("nan"))) if st is not None else float("nan")


def targets(r: dict, glove: dict, hands: dict) -> list[tuple[str, str, bool | None]]:
    """(target, measured, met) for every issue-15 target this run measures."""
    st, out = r["statuses"], []
    for side in ("left", "right"):
        g = f"glove/{side}"
        cpu_us, hz = stat(st, g, "software_cpu_p50_us"), stat(st, g, "loop_hz")
        out.append((f"{g} software CPU per cycle <= 100 us median (in situ)", f"{cpu_us:.0f} us", cpu_us <= 100))
        out.append((f"{g} loop >= 450 Hz (in situ)", f"{hz:.0f} Hz", hz >= 450))
    for side in ("left", "right"):
        h = f"hand/{side}"
        hz = stat(st, h, "loop_hz")
        p50, p99 = stat(st, h, "glove_to_command_p50_us") / 1000, stat(st, h, "glove_to_command_p99_us") / 1000
        n = stat(st, h, "glove_to_command_n")
        goal = hand_loop.TARGET_HZ["ry-h2"]        # the demo's hands are RY-H2
        out.append((f"{h} RY-H2 loop >= {goal:.0f} Hz", f"{hz:.0f} Hz", hz >= goal))
        out.append((f"{h} glove sample -> first frame written median <= 1.5 ms", f"{p50:.2f} ms (n={n:.0f})",
                    p50 <= 1.5))
        out.append((f"{h} glove sample -> first frame written p99 <= 3 ms", f"{p99:.2f} ms (n={n:.0f})", p99 <= 3))
        timeouts = st[h].counters.get("bus_reply_timeouts", 0) if h in st else -1
        out.append((f"{h} zero reply timeouts (fault-free line)", f"{timeouts}", timeouts == 0))
    fab = np.asarray(r["fabric_ms"])
    if len(fab):
        out.append(("glove sample -> hand/command on the fabric p99 <= 9 ms",
                    f"{np.percentile(fab, 99):.2f} ms (median {np.median(fab):.2f}, n={len(fab)})",
                    float(np.percentile(fab, 99)) <= 9))
    out.append(("whole real rig <= 0.8 cores (both sides, monitor, recorder)", f"{r['rig_cores']:.2f} cores",
                r["rig_cores"] <= 0.8))
    ratios = [p99 / med for med, p99 in r["rtt"]["zenoh"]]
    out.append(("Zenoh round trip p99 <= 2x median under the full rig", f"{spread(ratios)}x (blocks)",
                max(ratios) <= 2))
    for hand, h in hands.items():
        name = hand.upper()
        where = f"(bench block, {name} alone; line limit {h['line']:.0f} Hz, driver-alone ceiling {h['ceiling']:.0f} Hz)"
        out.append((f"{name} loop >= {hand_loop.TARGET_HZ[hand]:.0f} Hz {where}", f"{h['rate']:.0f} Hz",
                    h["rate"] >= hand_loop.TARGET_HZ[hand]))
        out.append((f"{name} glove sample -> first frame written median <= 1.5 ms, p99 <= 3 ms (bench block)",
                    f"{h['p50']:.2f} / {h['p99']:.2f} ms", h["p50"] <= 1.5 and h["p99"] <= 3))
        out.append((f"{name} zero reply timeouts on a fault-free line (bench block: bridge, then driver alone)",
                    f"{h['timeouts']} in {h['cycles']} bridge cycles, {h['ceiling_timeouts']} in "
                    f"{h['ceiling_cycles']} driver cycles", h["timeouts"] == 0 and h["ceiling_timeouts"] == 0))
    ours = [b["cpu_p50_us"] for b in glove["ours"]]
    out.append(("glove software CPU per cycle <= 100 us median (bench/glove_loop.py blocks)", f"{spread(ours)} us",
                float(np.median(ours)) <= 100))
    rates = [b["rate_hz"] for b in glove["ours"]]
    out.append(("glove loop >= 450 Hz with the emulated line (bench blocks)", f"{spread(rates)} Hz",
                float(np.median(rates)) >= 450))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved blocks per with/without comparison")
    parser.add_argument("--hand-seconds", type=float, default=8.0, help="each hand type's bench block")
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "e2e-report"))
    args = parser.parse_args()
    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        r = run_demo(args.seconds, tmp, args.repeats)
    glove = glove_blocks(args.repeats, 4.0)
    hands = hand_blocks(args.hand_seconds)
    sys.argv = ["haptic_latency", "--trials", "10"]
    _, hops = quiet(haptic_latency.main)
    summary, statuses, cpu = r["summary"], r["statuses"], r["cpu"]
    files = plots(args.out, summary, cpu, hops)
    goals = targets(r, glove, hands)
    rig_cpu = {k: v for k, v in cpu.items() if not k.startswith(EMULATOR_WORDS) and not k.startswith("demo ")}
    apart = {k: v for k, v in cpu.items() if k not in rig_cpu}
    lines = [f"# End-to-end report: `cdf demo`, {args.seconds:.0f} s", "",
             f"Machine: {os.cpu_count()} cores, load average {load_start[0]:.1f} at the start, "
             f"{r['load_mid'][0]:.1f} mid-run; every device emulated (glove boards at 500000 baud, RY-H2 hands at "
             "460800 baud, line time modelled); recorder on, cameras and arms off; all processes on this one "
             "machine.", "",
             "## Targets (issue 15)", "", "| target | measured | met |", "| --- | --- | --- |"]
    lines += [f"| {t} | {m} | {'yes' if ok else 'NO'} |" for t, m, ok in goals]
    lines += ["", "## Loop rates (node status)", "", "| node | loop Hz | drops | errors / timeouts |",
              "| --- | --- | --- | --- |"]
    for name, st in sorted(statuses.items()):
        c = st.counters
        errors = sum(v for k, v in c.items() if "timeout" in k or "error" in k or "failure" in k)
        lines.append(f"| {name} | {st.stats.get('loop_hz', float('nan')):.0f} | {c.get('drops', 0)} | {errors} |")
    lines += ["", "## Stream rates", "", "| key | Hz |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in summary["rates"].items()]
    lines += ["", *([f"![rates]({os.path.basename(files[0])})"] if files else []), "", "## Latency at the fabric (demo watcher)", "",
              "| path | median ms | p99 ms |", "| --- | --- | --- |"]
    lines += [f"| {k} | {v[0]:.2f} | {v[1]:.2f} |" for k, v in sorted(summary["latency_ms"].items())]
    lines += ["", "## Contact -> haptics by hop (bench/haptic_latency.py)", "", "```", hops.strip(), "```", "",
              f"## CPU per process (whole real rig: {r['rig_cores']:.2f} cores)", "",
              "| process | % of one core | CPU per loop cycle |", "| --- | --- | --- |"]
    for k, v in sorted(rig_cpu.items(), key=lambda kv: -kv[1]):
        node = next((n for n in statuses if k.startswith(n.split("/")[0]) and n.split("/")[1] in k), None)
        hz = stat(statuses, node, "loop_hz") if node else float("nan")
        per = f"{v / 100 / hz * 1e6:.0f} us" if hz == hz and hz > 0 else ""
        lines.append(f"| {k} | {v:.1f} | {per} |")
    lines += ["", "Listed apart (not the rig): emulators and the demo's own supervisor/watcher.", "",
              "| process | % of one core |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in sorted(apart.items(), key=lambda kv: -kv[1])]
    z, u = r["rtt"]["zenoh"], r["rtt"]["udp"]
    ours, lab = glove["ours"], glove["lab"]
    emu = glove["emulator"][0]
    lines += ["", *([f"![cpu]({os.path.basename(files[1])})"] if files else []), "",
              f"## Baselines (interleaved blocks, {args.repeats} each: median [min..max])", "",
              f"- Glove: our bridge cycle {spread([b['rate_hz'] for b in ours])} Hz (software CPU median "
              f"{spread([b['cpu_p50_us'] for b in ours])} us) vs the lab host approach (request, sleep 5 ms, poll) "
              f"{spread([b['rate_hz'] for b in lab])} Hz at most, which the lab runs at 30 Hz. Emulator service time "
              f"per request median {emu.get('service_p50_us', 0):.0f} us, p99 {emu.get('service_p99_us', 0):.0f} us, "
              f"late replies {emu.get('late', 0)}.",
              f"- One hop under the full rig: Zenoh round trip median {spread([m for m, _ in z])} ms, p99 "
              f"{spread([p for _, p in z])} ms; raw UDP median {spread([m for m, _ in u])} ms, p99 "
              f"{spread([p for _, p in u])} ms.",
              f"- Releases during the run: {summary['releases'] or 'none'}.", ""]
    with open(f"{args.out}.md", "w") as f:
        f.write("\n".join(lines))
    for t, m, ok in goals:
        print(f"{'ok ' if ok else 'MISS'} {t}: {m}")
    print(f"report: {args.out}.md ({', '.join(os.path.basename(p) for p in files)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
