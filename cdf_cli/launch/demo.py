"""`cdf demo`: the whole bimanual rig on one machine, on emulated devices, in one command.

Separate processes: a router, two glove emulators and bridges, two hand
emulators (with virtual objects under the index and middle fingers) and
bridges, the tracker on its emulated source, haptics for both sides, the
monitor (.rrd file or web viewer) and optionally the recorder.  The scripted
operators open, make a fist, pinch and grasp, so contact, both LRA waveforms
and cable force feedback happen on both hands.  A live view prints rates,
latencies, per-finger haptic state and drops; at the end a summary.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict, deque
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.control import ask
from cdf_fabric.hands import DEFAULT_HAND, hand_spec
from cdf_fabric.heartbeat import heartbeat_path
from cdf_fabric.messages import CLUTCH_ASKED
from cdf_fabric.node import NodeIdentity
from cdf_fabric.pubsub import Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import CLUTCH_QUERY, SIDES

from . import demo_sim
from .rig import STOP_TIMEOUT_S, allowances
from .supervisor import ChildSpec, StartupError, Supervisor, cdf_argv

LEVEL_CHARS = ".12F"     # none, waveform 1, waveform 2, force feedback


@dataclass
class DemoConfig:
    duration_s: float | None = None
    hands: str = DEFAULT_HAND
    web: bool = False
    web_port: int = 9090
    grpc_port: int = 9876
    web_host: str | None = None
    save: str | None = None
    record: str | None = None
    summary_path: str | None = None
    zenoh: ZenohConfig = field(default_factory=lambda: ZenohConfig(mode="router"))
    live_period_s: float = 2.0
    cameras: bool = True
    camera_size: tuple[int, int] = (320, 240)
    arms: bool = True
    sim_scene: str | None = None         # --sim SCENE: the rig in front of `cdf sim` (demo_sim.py)
    sim_seed: int = 0


# The whole rig on one machine: uncapped, the glove loops run back to back at the line rate and two
# gloves with their emulators take most of a 2-core machine, starving the rest of the rig.
DEMO_GLOVE_HZ = 250
SIM_POSE_TIMEOUT_MS = 500  # the sim demo's arm nodes: a stale pose releases the clutch after this (`cdf arm` default: 100)
DEMO_ARM_JOINTS = 7      # the shipped robot file (cdf_fabric/robot_models/agibot-like.toml): 7 per arm + the lift
# the paper's cameras: a RealSense D455 on the head, a D405 on each wrist (emulated here)
DEMO_CAMERAS = ("head", "left_wrist", "right_wrist")
# what the demo's watcher decodes (everything else is only counted)
WATCHED_KEYS = ("haptics/*/command", "haptics/*/release", "hand/*/command", "teleop/*/clutch/state", "*/*/status")


def _client_endpoint(listen: str) -> str:
    proto, _, rest = listen.partition("/")
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]", ""):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


class LatencySamples:
    """Bounded latency record: the recent window for the live view, a uniform reservoir for the summary.

    Memory stays fixed however long the demo runs; the summary's median and
    p99 are over a uniform sample of the whole run (`count` says how many
    values were seen).
    """

    def __init__(self, recent: int = 200, reservoir: int = 5000, seed: int = 0):
        self.recent: deque[float] = deque(maxlen=recent)
        self.reservoir: list[float] = []
        self.size = reservoir
        self.count = 0
        self._rng = random.Random(seed)

    def add(self, value: float) -> None:
        self.count += 1
        self.recent.append(value)
        if len(self.reservoir) < self.size:
            self.reservoir.append(value)
        else:
            j = self._rng.randrange(self.count)      # Algorithm R: each value kept with p = size / count
            if j < self.size:
                self.reservoir[j] = value


class Watcher:
    """The demo's own view of the fabric: message counts, haptic levels, latencies, releases."""

    def __init__(self, endpoint: str, namespace: str):
        self.session = open_session(ZenohConfig(connect=[endpoint], namespace=namespace))
        self.counts: Counter[str] = Counter()
        self.window: Counter[str] = Counter()
        self.levels: dict[str, list[int]] = {s: [0] * 5 for s in SIDES}
        self.max_level: dict[str, list[int]] = {s: [0] * 5 for s in SIDES}
        self.level_seen: dict[str, set[int]] = {s: set() for s in SIDES}
        self.status: dict[str, object] = {}
        self.releases: deque[str] = deque(maxlen=100)      # the newest; release_count counts all
        self.release_count = 0
        self.latency_ms: dict[str, LatencySamples] = defaultdict(LatencySamples)
        self.last_src: dict[str, int] = {}
        self.holding: Counter[str] = Counter()     # hand commands sent while holding, per side
        self.clutch_releases: list[str] = []       # arm clutches let go by the arm itself (stale pose, fault, ...)
        self.lock = threading.Lock()
        self.started = time.monotonic()
        # every key is counted raw; only what the live view and the summary read is decoded (decoding
        # all of a sim rig's traffic cost the demo process about 10 % of a core)
        self.counter = self.session.declare_subscriber("**", self._count)
        self.subs = [Subscription(self.session, key, self._on) for key in WATCHED_KEYS]

    def _count(self, sample) -> None:
        key = str(sample.key_expr)
        with self.lock:
            self.counts[key] += 1
            self.window[key] += 1

    def _on(self, msg, key: str, recv_ns: int) -> None:
        with self.lock:
            schema = msg.SCHEMA
            side = key.split("/")[1]
            # latency only from fresh samples: not a hold / release, not a repeat of the last sample's time
            fresh = msg.src_ns != self.last_src.get(key)
            self.last_src[key] = msg.src_ns
            if schema == "haptics.command" and side in self.levels:
                self.levels[side] = list(msg.level)
                self.max_level[side] = [max(a, b) for a, b in zip(self.max_level[side], msg.level, strict=True)]
                self.level_seen[side].update(msg.level)
                if fresh and not msg.released:
                    self.latency_ms[f"hand->haptics {side}"].add((recv_ns - msg.src_ns) / 1e6)
            elif schema == "node.status":
                self.status[msg.node] = msg
            elif schema == "haptics.release":
                self.releases.append(f"{side}: {msg.reason} ({msg.detail})")
                self.release_count += 1
            elif schema == "teleop.clutch":
                if not msg.engaged and msg.reason not in CLUTCH_ASKED:
                    self.clutch_releases.append(f"{side}: {msg.reason}")
            elif schema == "hand.command":
                if msg.holding:
                    self.holding[side] += 1
                elif fresh:
                    self.latency_ms[f"glove->hand {side}"].add((recv_ns - msg.src_ns) / 1e6)

    def live(self, period_s: float, out) -> None:
        with self.lock:
            rates = {k: v / period_s for k, v in self.window.items()}
            self.window.clear()
            levels = {s: "".join(LEVEL_CHARS[v] for v in self.levels[s]) for s in SIDES}
            drops = sum(getattr(st, "counters", {}).get("drops", 0) for st in self.status.values())
            lat = {k: (np.median(v.recent) if v.recent else float("nan")) for k, v in self.latency_ms.items()}
            releases = self.release_count
            holding = {s: self.holding[s] for s in SIDES}
        def r(key: str) -> str:
            return f"{rates.get(key, 0.0):5.0f}"
        out.write(f"rates Hz  glove L/R {r('glove/left/joints')}/{r('glove/right/joints')}  "
                  f"hand L/R {r('hand/left/command')}/{r('hand/right/command')}  "
                  f"tracker L/R {r('tracker/left/pose')}/{r('tracker/right/pose')}  "
                  f"haptics L/R {r('haptics/left/command')}/{r('haptics/right/command')}\n")
        lat_text = "  ".join(f"{k} {v:.1f} ms" for k, v in sorted(lat.items()))
        out.write(f"haptics (thumb..pinky: . none, 1/2 waveform, F force)  left [{levels['left']}]  "
                  f"right [{levels['right']}]  releases {releases}  drops {drops}\n")
        out.write(f"latency median (fresh samples)  {lat_text}  "
                  f"hand commands while holding L/R {holding['left']}/{holding['right']}\n\n")
        out.flush()

    def close(self) -> None:
        for sub in self.subs:
            sub.close()
        self.counter.undeclare()
        self.session.close()


def _bridge_hands(cfg: DemoConfig) -> str:
    """The hand type of the demo's bridges: --hands, or the sim scene's own hand (the Shadow in shadow-gestures)."""
    return demo_sim.scene_hands(cfg.sim_scene, cfg.hands) if cfg.sim_scene else cfg.hands


def build_children(cfg: DemoConfig, tmp: str, listen: list[str], connect: str, rrd: str | None) -> list[ChildSpec]:
    ns = ["--namespace", cfg.zenoh.namespace] if cfg.zenoh.namespace else []
    zc = ["--connect", connect, *ns]
    namespace = cfg.zenoh.namespace

    def hb(device: str, side: str = "both"):
        return heartbeat_path(NodeIdentity(device, side), namespace)

    specs = [ChildSpec("router", cdf_argv("router", *[a for ep in listen for a in ("--listen", ep)], *ns),
                       ready="listening", heartbeat=hb("router"))] if listen else []
    # The monitor starts right after the router, so it stops after every other node (stops run in
    # reverse): it is niced, and its last flush of the recording must not compete with a running rig.
    if cfg.web:
        sink = ["--web", "--port", str(cfg.web_port), "--grpc-port", str(cfg.grpc_port),
                *(["--web-host", cfg.web_host] if cfg.web_host else [])]
    else:
        sink = ["--save", rrd] if rrd else []
    if sink:
        specs.append(ChildSpec("monitor", cdf_argv("monitor", *sink, *zc), ready="cdf monitor",
                               heartbeat=hb("monitor"), **allowances("monitor")))
    sim = cfg.sim_scene
    hands = _bridge_hands(cfg)
    on_bus = hand_spec(hands).bus == "ruiyan"   # the simulated Shadow has no bus to emulate: the world is its bus
    if sim:
        specs.append(ChildSpec("sim", cdf_argv(*demo_sim.sim_argv(sim, cfg.sim_seed, zc, hands, cfg.arms)), ready="running scene",
                               heartbeat=hb("sim"), **allowances("sim")))
    for side in SIDES:
        glove_link, hand_link = os.path.join(tmp, f"glove-{side}"), os.path.join(tmp, f"hand-{side}")
        glove_extra = demo_sim.glove_emulator_args(tmp, side) if sim else []
        hand_extra = demo_sim.hand_emulator_args(side, zc) if sim else ["--object", "index:0.4", "--object",
                                                                         "middle:0.45"]
        specs.append(ChildSpec(f"glove-emu-{side}", cdf_argv("emulate", "glove", "--link", glove_link, "--seed",
                                                             "1" if side == "left" else "2", *glove_extra),
                               ready="ready"))
        if on_bus:
            specs.append(ChildSpec(f"hand-emu-{side}", cdf_argv("emulate", "hand", hands, "--link", hand_link,
                                                                *hand_extra), ready="ready"))
        port = ["--port", hand_link] if on_bus else []
        specs.append(ChildSpec(f"glove-{side}", cdf_argv("glove", "--side", side, "--port", glove_link,
                                                         "--rate", str(DEMO_GLOVE_HZ), *zc),
                               ready="running", heartbeat=hb("glove", side)))
        specs.append(ChildSpec(f"hand-{side}", cdf_argv("hand", hands, "--side", side, *port, *zc),
                               ready="running", heartbeat=hb("hand", side)))
    tracker_extra = demo_sim.tracker_args(tmp) if sim else []
    specs.append(ChildSpec("tracker", cdf_argv("tracker", "--source", "emulated", *tracker_extra, *zc),
                           ready="running", heartbeat=hb("tracker")))
    specs.append(ChildSpec("haptics", cdf_argv("haptics", "--side", "both", *zc), ready="running",
                           heartbeat=hb("haptics")))
    if cfg.arms:
        # the emulated tracker's poses are in its own frame: no tracker calibration exists on a demo rig
        # in front of a world, the world drives the arms (cdf sim --arms), and a simulated arm can hurt no one:
        # the whole sim rig on one machine stalls a pose for over 100 ms now and then, so it may wait longer
        arm_extra = ["--backend", "zenoh", "--pose-timeout-ms", str(SIM_POSE_TIMEOUT_MS)] if sim else \
            ["--backend", "emulated"]
        for side in SIDES:
            specs.append(ChildSpec(f"arm-{side}", cdf_argv("arm", "--side", side, *arm_extra,
                                                           "--allow-uncalibrated", *zc),
                                   ready="running", heartbeat=hb("arm_teleop", side)))
    if cfg.cameras:
        w, h = cfg.camera_size
        source = demo_sim.camera_args() if sim else ["--source", "emulated", "--width", str(w), "--height", str(h)]
        for name in DEMO_CAMERAS:
            specs.append(ChildSpec(f"camera-{name}", cdf_argv("camera", "--name", name, *source, *zc),
                                   ready=f"-> camera/{name}/color", heartbeat=hb("camera", name),
                                   **allowances("camera", "sim" if sim else "emulated")))
    if cfg.record:
        # sim: the live renders are too slow for the dataset's 30 fps; the recorder keeps the world states instead
        cams = ["--cameras", ",".join(DEMO_CAMERAS)] if cfg.cameras and not sim else []
        if cfg.arms:
            cams += ["--arm-joints", str(DEMO_ARM_JOINTS)]
        task = f"sim {sim}: scripted operator (seed {cfg.sim_seed})" if sim else "demo: reach, grasp, release"
        specs.append(ChildSpec("recorder", cdf_argv("record", "--out", cfg.record, "--hands", hands,
                                                    "--task", task, *cams, *zc),
                               ready="ready", heartbeat=hb("recorder"), **allowances("record")))
    return specs


def _stop_on_signals() -> None:
    """SIGINT and SIGTERM both end the demo cleanly (SIGINT may arrive ignored from a background shell)."""
    def raise_interrupt(*_: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, raise_interrupt)
    signal.signal(signal.SIGTERM, raise_interrupt)


def run_demo(cfg: DemoConfig, out=sys.stdout) -> int:
    _stop_on_signals()
    if cfg.zenoh.connect and cfg.zenoh.mode != "router":
        listen, connect = [], cfg.zenoh.connect[0]          # join that fabric: no router of the demo's own
    else:
        listen = cfg.zenoh.listen or ["tcp/127.0.0.1:7447"]
        connect = _client_endpoint(listen[0])
    rrd = None if cfg.web else (cfg.save or os.path.join(tempfile.gettempdir(), "cdf-demo.rrd"))
    supervisor = Supervisor(out=out, quiet=True)
    watcher: Watcher | None = None
    sim_watch: demo_sim.SimWatch | None = None
    started = time.monotonic()
    interrupted = False
    failed_start = ""
    with tempfile.TemporaryDirectory(prefix="cdf-demo-") as tmp:
        try:
            if cfg.sim_scene:
                length = demo_sim.prepare_script(cfg.sim_scene, cfg.sim_seed, tmp)
                if cfg.duration_s is None:        # one run of the operator script, then a settled world
                    cfg.duration_s = length + demo_sim.START_DELAY_S + 1.5
            for spec in build_children(cfg, tmp, listen, connect, rrd):
                supervisor.start(spec)
            out.write(f"cdf demo: {len(supervisor.children)} processes up; fabric at {connect}"
                      f"{' namespace ' + cfg.zenoh.namespace if cfg.zenoh.namespace else ''}. "
                      "Join with `cdf echo '**' --connect " + connect + "`. Ctrl-C stops.\n")
            if cfg.web:
                from rig_monitor.web import viewer_url
                out.write(f"cdf demo: viewer at {viewer_url(cfg.web_host, cfg.web_port, cfg.grpc_port)}\n")
            out.write("\n")
            out.flush()
            watcher = Watcher(connect, cfg.zenoh.namespace)
            if cfg.arms:
                _engage_clutches(connect, cfg.zenoh.namespace, out)
            recording = False
            if cfg.sim_scene:
                sim_watch = demo_sim.SimWatch(watcher.session)
            if cfg.record:
                recording = _recorder(connect, cfg.zenoh.namespace, "start")
            if cfg.sim_scene:
                demo_sim.start_script(cfg.sim_scene, cfg.sim_seed, tmp)
            end = None if cfg.duration_s is None else time.monotonic() + cfg.duration_s
            while end is None or time.monotonic() < end:
                time.sleep(min(cfg.live_period_s, max(0.05, (end or 1e18) - time.monotonic())))
                watcher.live(cfg.live_period_s, out)
            if recording:
                _recorder(connect, cfg.zenoh.namespace, "stop", wait_s=STOP_TIMEOUT_S["record"])
        except StartupError as exc:
            failed_start = str(exc)
        except KeyboardInterrupt:
            interrupted = True
            out.write("\ncdf demo: Ctrl-C, stopping every process\n")
        finally:
            if sim_watch is not None:
                sim_watch.close()
            if watcher is not None:
                watcher.close()
            codes = supervisor.stop()
    if failed_start:
        out.write(f"cdf demo: {failed_start}; stopped the others\n")
        out.flush()
        return 1
    ran = time.monotonic() - started
    return _summary(cfg, supervisor, watcher, codes, ran, rrd, interrupted, out,
                    sim_watch.summary() if sim_watch is not None else None)


def _engage_clutches(connect: str, namespace: str, out, timeout_s: float = 15.0) -> None:
    """Engage both arms' clutches (the scripted operator's foot on the pedal); retried while a pose is not fresh."""
    cfg = ZenohConfig(connect=[connect], namespace=namespace)
    for side in SIDES:
        deadline, texts = time.monotonic() + timeout_s, []
        while time.monotonic() < deadline:
            texts = ask(cfg, CLUTCH_QUERY.key(side), {"action": "engage"})
            if texts and not any(t.startswith("error") for t in texts):
                break
            time.sleep(0.2)       # a retry period: the arm refuses to engage until its inputs are fresh
        out.write(f"cdf demo: {side} arm clutch: {'; '.join(texts) or 'no reply'}\n")


def _recorder(connect: str, namespace: str, action: str, wait_s: float = 0.0) -> bool:
    """Start or stop the episode; a stop waits up to wait_s for the recorder's write to finish."""
    from episode_recorder.control import request

    replies, _ = request(ZenohConfig(connect=[connect], namespace=namespace), action, timeout_s=10, wait_s=wait_s)
    return any(not r.startswith("error:") for r in replies)


def _summary(cfg, supervisor, watcher, codes, ran, rrd, interrupted, out, sim=None) -> int:
    restarts = {c.spec.name: c.restarts for c in supervisor.children if c.restarts}
    given_up = supervisor.given_up()
    failed = {name: code for name, code in codes.items() if code not in (0, None)}
    hands = _bridge_hands(cfg)
    out.write(f"\n=== cdf demo summary ({ran:.0f} s, {hands}) ===\n")
    out.write(f"processes: {len(codes)}; exit codes {'all 0' if not failed else failed}; "
              f"restarts {restarts or 'none'}\n")
    for name, reason in given_up.items():
        out.write(f"  given up: {name}: {reason}\n")
    for event in supervisor.events:
        out.write(f"  supervisor: {event}\n")
    for name in failed:     # what a failed child said last: the reason is usually there
        tail = [ln.rstrip() for ln in list(supervisor.lines.get(name, ()))[-8:] if ln.strip()]
        out.write(f"  last output of {name}:\n" + "".join(f"    {ln}\n" for ln in tail))
    summary: dict = {"duration_s": ran, "hands": hands, "exit_codes": codes, "restarts": restarts,
                     "given_up": given_up, "events": list(supervisor.events), "rrd": rrd, "dataset": cfg.record}
    if watcher is not None:
        secs = max(time.monotonic() - watcher.started, 1e-3)
        rates = {k: round(v / secs, 1) for k, v in sorted(watcher.counts.items()) if not k.endswith("/status")}
        for key, rate in rates.items():
            out.write(f"  {key:<26} {rate:8.1f} Hz\n")
        for name, samples in sorted(watcher.latency_ms.items()):
            arr = np.asarray(samples.reservoir)
            out.write(f"  latency {name:<20} median {np.median(arr):6.2f} ms  p99 {np.percentile(arr, 99):6.2f} ms"
                      f"  ({samples.count} samples)\n")
        for side in SIDES:
            out.write(f"  haptics {side}: levels reached {sorted(watcher.level_seen[side])} "
                      f"(max per finger {watcher.max_level[side]})\n")
        out.write(f"  release events: {watcher.release_count or 'none'}"
                  f"{' (newest: ' + '; '.join(watcher.releases) + ')' if watcher.releases else ''}\n")
        out.write(f"  hand commands while holding (not in the latency): {dict(watcher.holding) or 'none'}\n")
        if watcher.clutch_releases:
            out.write(f"  arm clutch let go by the arm: {'; '.join(watcher.clutch_releases)}\n")
        summary.update(rates=rates, levels_seen={s: sorted(v) for s, v in watcher.level_seen.items()},
                       releases=list(watcher.releases), release_count=watcher.release_count,
                       arm_clutch_releases=list(watcher.clutch_releases),
                       holding_commands=dict(watcher.holding),
                       latency_ms={k: [float(np.median(v.reservoir)), float(np.percentile(v.reservoir, 99))]
                                   for k, v in watcher.latency_ms.items()})
    if sim is not None:
        out.write(f"  sim {cfg.sim_scene} (seed {cfg.sim_seed}): success {sim['success_ever']} "
                  f"(at the end {sim['success_final']}); resets {sim['resets']}; "
                  f"real-time factor median {sim['rtf_median']:.3f} min {sim['rtf_min']:.3f}\n")
        summary["sim"] = sim
    if rrd:
        out.write(f"rerun recording: {rrd} (open with `rerun {rrd}`)\n")
    if cfg.record:
        out.write(f"dataset: {cfg.record} (LeRobot v3.0)\n")
    if cfg.summary_path:
        with open(cfg.summary_path, "w") as f:
            json.dump(summary, f, indent=1, default=str)
    out.flush()
    if interrupted:
        return 0 if not failed else 1
    return 1 if failed else 0
