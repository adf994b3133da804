"""Network bench: the rig across impaired links (profile x transport), and many rigs on one router.

    sudo python bench/network.py [--profiles lan,wifi,wan,bad] [--transports tcp,udp,tls,quic] [--seconds 20]
                                 [--scale 0,4,8,16] [--scale-seconds 15]

Part 1 (needs root: network namespaces, see docs/deploy.md "Rehearse your link"):
for each link profile and Zenoh transport, the glove side (glove emulator +
bridge, haptics) runs in the operator namespace, the router and the hand side
(hand emulator + bridge) in the robot namespace. Measured over --seconds:
glove sample -> hand command seen on the robot PC (median, p99; held commands
counted apart), glove sample -> haptics command seen on the operator side (the
hand current carries the glove sample's time, so this is the round trip over
the link), the hand bridge's stale holds, haptic safety releases, the
slowest recovery after a latency excursion (a stall or loss burst: from the
peak back to the run's level), the episode a recorder on the robot side
wrote across the link (frames read back / expected), and any process that
died. `tls` and `quic` run the rig as docs/deploy.md deploys it
across a lab network: `cdf certs` makes a CA and one certificate per machine
(robot: hand + observer; operator: glove + haptics + observer), the router
enforces mutual TLS and access control, every process takes its machine's
`--config`.

Part 2 (loopback, no root): one real rig (emulated glove + RY-H2 bridge) in
namespace `real`, plus N synthetic rigs (bench/synthetic_rig.py: the traffic
of a full bimanual rig each) in namespaces rig1..rigN, all on one router.
Prints the real rig's glove -> hand command p99 against N = 0 (ratio), the
router's CPU, and cross-talk (messages of another namespace seen by a rig:
must be 0).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import psutil
from rig import REPO, free_port

from netlab.profiles import PROFILES
from netlab.topology import ROBOT_IP, LinkLab, lab_unavailable

PY = sys.executable
WARMUP_S = 3.0


class Proc:
    def __init__(self, argv: list[str], ready: str = "", timeout: float = 40.0):
        self.stderr = tempfile.TemporaryFile(mode="w+")     # kept: a process that dies says why
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=self.stderr, text=True, cwd=REPO)
        self.lines: list[str] = []
        if ready:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                line = self.proc.stdout.readline()
                self.lines.append(line)
                if ready in line:
                    break
                if not line and self.proc.poll() is not None:
                    raise RuntimeError(f"{argv[:8]} exited {self.proc.returncode}")
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def last_words(self, lines: int = 12) -> str:
        """The exit code and the tail of stderr (for a process that died)."""
        self.stderr.seek(0)
        tail = self.stderr.read().splitlines()[-lines:]
        return f"exit {self.proc.returncode}: " + " | ".join(tail)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        time.sleep(0.2)   # let the drain thread take the last line (summary printed at exit)
        return self.lines[-1] if self.lines else ""


P99_MIN_SAMPLES = 200      # below this a "p99" is the maximum of a few samples: printed as max


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def med_tail(values) -> str:
    """`median / p99`, or `median / max x` when there are fewer than P99_MIN_SAMPLES values."""
    if not len(values):
        return "- / -"
    if len(values) < P99_MIN_SAMPLES:
        return f"{pct(values, 50):.1f} / max {max(values):.1f}"
    return f"{pct(values, 50):.1f} / {pct(values, 99):.1f}"


EXCURSION_MS = 100.0  # a glove->hand latency peak above this (a stall, a loss burst) is an excursion
SETTLED_N = 5         # latency counts as back once this many samples in a row are at the level


def recovery_ms(arrivals_ns: list[int], latency_ms: list[float]) -> list[float]:
    """Per latency excursion (peak above EXCURSION_MS and the level): time from its peak back to the level.

    During a stall the hand repeats the last glove sample, so its latency climbs until the link
    returns (the peak) and then falls as the backlog drains. The level is the median over the
    whole run plus half of it (at least 5 ms); "back" means SETTLED_N samples in a row at or
    below it. An excursion that never settles counts as the time to the end of the data.
    """
    t = np.asarray(arrivals_ns, dtype=np.int64)
    lat = np.asarray(latency_ms)
    if len(lat) < 50:
        return []
    median = float(np.median(lat))
    level = median + max(5.0, 0.5 * median)
    out, i = [], 0
    threshold = max(EXCURSION_MS, level)
    while i < len(lat):
        if lat[i] <= threshold:
            i += 1
            continue
        end = i
        while end < len(lat) and lat[end] > level:
            end += 1
        peak = i + int(np.argmax(lat[i:end]))
        ok = lat[end:] <= level
        runs = np.convolve(ok, np.ones(SETTLED_N, dtype=int), "valid") >= SETTLED_N if len(ok) >= SETTLED_N else []
        back = end + (int(np.argmax(runs)) if len(runs) and runs.any() else len(ok) - 1)
        out.append((t[min(back, len(t) - 1)] - t[peak]) / 1e6)
        i = max(back, end) + 1
    return out


def engage_clutch(lab, zenoh_args: list[str], timeout_s: float = 30.0) -> bool:
    """`cdf clutch left on` on the robot side until the arm node engages (it needs fresh wrist poses)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out = subprocess.run(lab.exec_argv("robot", [PY, "-m", "cdf_cli", "clutch", "left", "on", *zenoh_args]),
                             capture_output=True, text=True, cwd=REPO, timeout=60)
        if out.returncode == 0:
            return True
        time.sleep(0.5)            # the tracker's first poses are on their way: ask again
    return False


def episode_summary(dataset: str, seconds: float, recorder: Proc) -> str:
    """`frames / expected` of the episode the recorder wrote, read back from the dataset (or why not)."""
    if recorder.proc.poll() is None:
        return "not written in 60 s"
    try:
        with open(os.path.join(dataset, "meta", "info.json"), encoding="utf-8") as f:
            info = json.load(f)
        import pyarrow.parquet as pq

        rows = sum(pq.read_metadata(os.path.join(root, name)).num_rows
                   for root, _, names in os.walk(os.path.join(dataset, "data")) for name in names
                   if name.endswith(".parquet"))
    except (OSError, ValueError) as exc:
        return f"unreadable: {exc}"
    frames = info.get("total_frames", 0)
    ok = info.get("total_episodes") == 1 and rows == frames
    return f"{frames} / {int(seconds * info.get('fps', 30))}{'' if ok else ' (parquet rows ' + str(rows) + ')'}"


def probe_summary(line: str) -> dict:
    try:
        return json.loads(line)
    except json.JSONDecodeError:
        return {"latency_ms": {}, "foreign": -1}


def counters_from_status(echo: Proc, key: str) -> int:
    values = []
    for line in echo.lines:
        if line.startswith("{") and '"node.status"' in line:
            values.append(json.loads(line)["msg"]["counters"].get(key, 0))
    return values[-1] if values else 0


SECURE = ("tls", "quic", "quic-mixed")      # transports with TLS and certificate access control
# quic-mixed: QUIC with mixed reliability, best-effort streams (StreamSpec.reliable) as datagrams
ENDPOINT = {"quic-mixed": "quic/{ip}:7447?mixed_rel=1"}


def endpoint_for(transport: str) -> str:
    return ENDPOINT.get(transport, transport + "/{ip}:7447").format(ip=ROBOT_IP)


def make_certs(transport: str, tmp: str) -> str:
    """A lab CA and the two machines' certificates + Zenoh configs (cdf certs); returns the directory."""
    out = os.path.join(tmp, f"certs-{transport}")
    ep = endpoint_for(transport)
    subprocess.run([PY, "-m", "cdf_cli", "certs", "--out", out, "--node", f"router:router:robot:{ROBOT_IP}",
                    "--node", "robot:hand+arm_teleop+arm+recorder+operator+observer",
                    "--node", "operator:glove+haptics+tracker+observer",
                    "--listen", ep, "--connect", ep], check=True, cwd=REPO, capture_output=True, text=True)
    return out


def run_profile(profile_name: str, transport: str, seconds: float, tmp: str) -> dict:
    certs = make_certs(transport, tmp) if transport in SECURE else ""
    lab = LinkLab(PROFILES[profile_name]).up()
    procs: list[Proc] = []
    try:
        ep = endpoint_for(transport)

        def zenoh_args(host: str) -> list[str]:
            return ["--config", os.path.join(certs, f"{host}.json5")] if certs else ["--connect", ep]

        def cdf(host, *args, ready=""):
            if args[0] not in ("emulate", "router"):
                args = (*args, *zenoh_args(host))
            p = Proc(lab.exec_argv(host, [PY, "-u", "-m", "cdf_cli", *args]), ready=ready)
            procs.append(p)
            return p

        router_args = ["--config", os.path.join(certs, "router.json5")] if certs else ["--listen", ep]
        cdf("robot", "router", *router_args, ready="listening")
        cdf("robot", "emulate", "hand", "ry-h2", "--link", f"{tmp}/hand", ready="ready")
        cdf("operator", "emulate", "glove", "--link", f"{tmp}/glove", "--pose", "fist", ready="ready")
        hand = cdf("robot", "hand", "ry-h2", "--side", "left", "--port", f"{tmp}/hand", ready="running")
        cdf("operator", "glove", "--side", "left", "--port", f"{tmp}/glove", ready="running")
        cdf("operator", "haptics", "--side", "left", ready="running")
        # the wrist: the tracker on the operator side, the arm teleop node (emulated arm) on the robot PC
        cdf("operator", "tracker", "--source", "emulated", ready="running")
        cdf("robot", "arm", "--side", "left", "--backend", "emulated", "--allow-uncalibrated", ready="running")
        status = cdf("robot", "echo", "hand/left/status")
        releases = cdf("operator", "echo", "haptics/left/release")
        clutch = cdf("robot", "echo", "teleop/left/clutch/state")
        engaged = engage_clutch(lab, zenoh_args("robot"))
        time.sleep(WARMUP_S)           # start-up transients are not the link's behaviour
        robot_probe = Proc(lab.exec_argv("robot", [PY, "-u", "bench/net_probe.py", "hand/left/command",
                                                   "arm/left/command", *zenoh_args("robot")]), ready="probe ready")
        op_probe = Proc(lab.exec_argv("operator", [PY, "-u", "bench/net_probe.py", "haptics/left/command",
                                                   *zenoh_args("operator")]), ready="probe ready")
        procs += [robot_probe, op_probe]
        # the recorder on the robot PC records the window: the glove's streams cross the link to it
        dataset = os.path.join(tmp, f"episodes-{profile_name}-{transport}")
        recorder = cdf("robot", "record", "--out", dataset, "--duration", str(seconds), "--hands", "ry-h2",
                       "--task", f"network bench {profile_name}/{transport}", ready="cdf record: ready")
        time.sleep(seconds)            # the measurement window
        def dead(p: Proc) -> bool:        # the recorder ends by itself after its episode: only a failure counts
            code = p.proc.poll()
            return code is not None and (p is not recorder or code != 0)

        died = [" ".join(p.proc.args[7:9]) for p in procs if dead(p)]
        for p in procs:
            if dead(p):
                print(f"  died during {profile_name}/{transport}: {' '.join(p.proc.args[7:12])}: {p.last_words()}",
                      flush=True)
        holds = counters_from_status(status, "stale_holds")
        n_releases = sum(1 for line in releases.lines if '"haptics.release"' in line)
        robot_summary = probe_summary(robot_probe.stop())
        hand_cmd = robot_summary["latency_ms"].get("hand/left/command", [])
        arm_cmd = robot_summary["latency_ms"].get("arm/left/command", [])
        arm_held = robot_summary.get("held", {}).get("arm/left/command", 0)
        # the state is republished: a release is one changed_ns; start and operator releases are not the link's
        clutch_states = [json.loads(line)["msg"] for line in clutch.lines if line.startswith('{"key"')]
        clutch_releases = len({m["changed_ns"] for m in clutch_states
                               if not m["engaged"] and m["reason"] not in ("start", "operator")})
        recoveries = recovery_ms(robot_summary.get("arrivals_ns", {}).get("hand/left/command", []), hand_cmd)
        held = robot_summary.get("held", {}).get("hand/left/command", 0)
        haptic = probe_summary(op_probe.stop())["latency_ms"].get("haptics/left/command", [])
        del hand
        try:
            recorder.proc.wait(60)     # a scripted episode ends by itself, then it is written
        except subprocess.TimeoutExpired:
            pass
        episode = episode_summary(dataset, seconds, recorder)
        result = {"profile": profile_name, "transport": transport, "hand_n": len(hand_cmd),
                  "hand": med_tail(hand_cmd), "haptic": med_tail(haptic),
                "hand_med": pct(hand_cmd, 50), "hand_p99": pct(hand_cmd, 99),
                "haptic_med": pct(haptic, 50), "haptic_p99": pct(haptic, 99), "holds": holds,
                  "releases": n_releases, "died": died, "held": held,
                  "recovery": (f"{len(recoveries)}: {max(recoveries):.0f}" if recoveries else "-"),
                  "episode": episode,
                  "arm": (f"{med_tail(arm_cmd)} | {arm_held} | {clutch_releases}" if engaged
                          else "clutch never engaged | - | -")}
    finally:
        for p in reversed(procs):
            p.stop()
        lab.down()
    result["stalls"] = json.loads(lab.relay_counters or "{}").get("stalls", "?")
    return result


def scale_point(n_synthetic: int, seconds: float, tmp: str) -> dict:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    procs: list[Proc] = []
    try:
        router = Proc([PY, "-u", "-m", "cdf_cli", "router", "--listen", ep], ready="listening")
        procs.append(router)
        real = ["--connect", ep, "--namespace", "real"]
        procs.append(Proc([PY, "-u", "-m", "cdf_cli", "emulate", "hand", "ry-h2", "--link", f"{tmp}/h{n_synthetic}"],
                          ready="ready"))
        procs.append(Proc([PY, "-u", "-m", "cdf_cli", "emulate", "glove", "--link", f"{tmp}/g{n_synthetic}",
                           "--pose", "fist"], ready="ready"))
        procs.append(Proc([PY, "-u", "-m", "cdf_cli", "hand", "ry-h2", "--side", "left", "--port",
                           f"{tmp}/h{n_synthetic}", *real], ready="running"))
        procs.append(Proc([PY, "-u", "-m", "cdf_cli", "glove", "--side", "left", "--port", f"{tmp}/g{n_synthetic}",
                           *real], ready="running"))
        for i in range(1, n_synthetic + 1):
            procs.append(Proc([PY, "-u", "bench/synthetic_rig.py", "--connect", ep, "--namespace", f"rig{i}"],
                              ready="synthetic rig ready"))
        time.sleep(WARMUP_S)
        probes = [Proc([PY, "-u", "bench/net_probe.py", "hand/left/command", *real], ready="probe ready")]
        for i in range(1, min(n_synthetic, 4) + 1):      # cross-talk checked on up to four synthetic rigs
            probes.append(Proc([PY, "-u", "bench/net_probe.py", "glove/left/joints", "--check-tag", f"rig{i}",
                                "--connect", ep, "--namespace", f"rig{i}"], ready="probe ready"))
        procs += probes
        rproc = psutil.Process(router.proc.pid)
        rproc.cpu_percent()
        time.sleep(seconds)
        router_cpu = rproc.cpu_percent() / 100.0
        summaries = [probe_summary(p.stop()) for p in probes]
        lat = summaries[0]["latency_ms"].get("hand/left/command", [])
        foreign = sum(s.get("foreign", 0) for s in summaries[1:])
        return {"rigs": n_synthetic, "real_n": len(lat), "real_med": pct(lat, 50), "real_p99": pct(lat, 99),
                "router_cpu": router_cpu, "foreign": foreign}
    finally:
        for p in reversed(procs):
            p.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profiles", default="lan,wifi,wan,bad")
    ap.add_argument("--transports", default="tcp,udp")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--scale", default="0,4,8,16")
    ap.add_argument("--scale-seconds", type=float, default=15.0)
    args = ap.parse_args()
    os.environ.setdefault("CDF_HEARTBEAT_DIR", tempfile.mkdtemp(prefix="cdf-hb-"))
    with tempfile.TemporaryDirectory() as tmp:
        if args.profiles:
            reason = lab_unavailable()
            if reason:
                print(f"part 1 skipped: {reason}")
            else:
                print("| profile | transport | glove->hand cmd median / p99 (ms) | glove sample->haptics cmd (round trip) "
                      "median / p99 (ms) | fresh samples | held commands | stale holds | releases | relay stalls | "
                      "excursions: slowest recovery (ms) | episode frames / expected | "
                      "wrist->arm cmd median / p99 (ms) | arm holds | clutch releases | died |")
                print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
                for prof in args.profiles.split(","):
                    for tr in args.transports.split(","):
                        r = run_profile(prof, tr, args.seconds, tmp)
                        print(f"| {prof} | {tr} | {r['hand']} | {r['haptic']} | {r['hand_n']} | {r['held']} | {r['holds']} | "
                              f"{r['releases']} | {r['stalls']} | {r['recovery']} | {r['episode']} | {r['arm']} | "
                              f"{','.join(r['died']) or '-'} |",
                              flush=True)
        if args.scale:
            print("\n| synthetic rigs | real rig glove->hand cmd median / p99 (ms) | p99 / p99 with 0 rigs | "
                  "router CPU (cores) | cross-talk messages |")
            print("| --- | --- | --- | --- | --- |")
            base = None
            for n in (int(x) for x in args.scale.split(",")):
                r = scale_point(n, args.scale_seconds, tmp)
                base = base or r["real_p99"]
                print(f"| {n} | {r['real_med']:.1f} / {r['real_p99']:.1f} (n={r['real_n']}) | "
                      f"{r['real_p99'] / base:.2f} | {r['router_cpu']:.2f} | {r['foreign']} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
