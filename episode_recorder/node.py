"""`cdf record --out DIR --fps 30 --task "..." [--duration S]`: episodes of the whole rig.

Every stream of the layout is sampled at a fixed rate onto one clock: the
last valid value with its age (observation.age, seconds; -1 = never seen).
Episodes start and stop through the `recorder/control` queryable
(`?action=start|stop|status[;task=...]`), from the terminal (Enter toggles,
q quits) or, with --duration, one episode of S seconds, then exit 0.
SIGINT / SIGTERM during an episode finalise it as partial; finished episodes
are on disk the moment they end.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.pubsub import Latest
from cdf_fabric.rate import RateLoop
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import stream_for_key

from .layout import AGE_STREAMS, extract, features_of, layout
from .lerobot_writer import LeRobotWriter

log = logging.getLogger(__name__)
CONTROL_KEY = "recorder/control"


@dataclass
class RecorderConfig:
    out: str
    fps: int = 30
    task: str = "teleoperation"
    duration_s: float | None = None
    hand: str = "ry-h2"
    hand_joints: int = 6
    interactive: bool = True


class Recorder:
    def __init__(self, cfg: RecorderConfig, node: Node):
        self.cfg = cfg
        self.node = node
        self.slices = layout(cfg.hand, cfg.hand_joints)
        self.features = features_of(self.slices)
        self.writer = LeRobotWriter(cfg.out, cfg.fps, self.features, robot_type=f"cdf-glove+{cfg.hand}")
        self.latest = {key: Latest() for key in {s.key for s in self.slices} | set(AGE_STREAMS)}
        for key, cell in self.latest.items():
            node.subscribe(key, cell, spec=stream_for_key(key))
        self.lock = threading.Lock()
        self.frames: dict[str, list[np.ndarray]] | None = None
        self.task = cfg.task
        self.started_mono = 0.0
        self.max_age_s = {k: 0.0 for k in AGE_STREAMS}
        self.simulated: set[str] = set()    # streams that said `simulated` during the episode

    # episodes ----------------------------------------------------------------
    @property
    def recording(self) -> bool:
        return self.frames is not None

    def start(self, task: str | None = None) -> str:
        with self.lock:
            if self.recording:
                return "already recording"
            self.task = task or self.cfg.task
            self.frames = {f.name: [] for f in self.features}
            self.simulated = set()
            self.started_mono = time.monotonic()
        print(f"recording episode {len(self.writer.episodes)} ({self.task!r})", flush=True)
        return "recording"

    def stop(self, partial: bool = False) -> str:
        with self.lock:
            frames, self.frames = self.frames, None
        if not frames or not frames[self.features[0].name]:
            return "not recording"
        columns = {name: np.asarray(rows) for name, rows in frames.items()}
        index = self.writer.add_episode(columns, self.task, partial=partial,
                                        extra={"max_age_s": {k: round(v, 4) for k, v in self.max_age_s.items()},
                                               "simulated_streams": sorted(self.simulated)})
        n = len(columns[self.features[0].name])
        print(f"episode {index} saved: {n} frames{' (partial)' if partial else ''} -> {self.cfg.out}", flush=True)
        self.node.counters["episodes"] += 1
        return f"saved episode {index} ({n} frames)"

    # sampling ----------------------------------------------------------------
    def sample(self) -> None:
        """One frame: last value of every stream, with ages."""
        with self.lock:
            if self.frames is None:
                return
            parts: dict[str, list[np.ndarray]] = {f.name: [] for f in self.features}
            for s in self.slices:
                value = self.latest[s.key].get()
                width = len(s.names)
                if value is not None and getattr(value.msg, "simulated", False):
                    self.simulated.add(s.key)       # not a measurement: marked in the episode's metadata
                parts[s.feature].append(extract(s.extract, value.msg, width) if value is not None else np.zeros(width))
            ages = []
            for key in AGE_STREAMS:
                age = self.latest[key].age_s()
                ages.append(-1.0 if age is None else age)
                if age is not None:
                    self.max_age_s[key] = max(self.max_age_s[key], age)
            parts["observation.age"] = [np.asarray(ages)]
            for name, chunks in parts.items():
                self.frames[name].append(np.concatenate(chunks))

    def wait_for_streams(self, stop: threading.Event, timeout_s: float = 5.0, settle_s: float = 0.5) -> None:
        """Before a scripted episode: wait for the first stream, then let the others arrive."""
        deadline = time.monotonic() + timeout_s
        while not stop.is_set() and time.monotonic() < deadline:
            if any(cell.get() is not None for cell in self.latest.values()):
                stop.wait(settle_s)
                return
            stop.wait(0.05)
        print("cdf record: no stream seen yet; recording anyway", flush=True)

    def on_query(self, query: zenoh.Query) -> None:
        params = dict(p.partition("=")[::2] for p in str(query.parameters).replace("&", ";").split(";") if p)
        action = params.get("action", "status")
        if action == "start":
            text = self.start(params.get("task"))
        elif action == "stop":
            text = self.stop()
        elif action == "status":
            text = f"{'recording' if self.recording else 'idle'}; {len(self.writer.episodes)} episodes in {self.cfg.out}"
        else:
            text = "error: action must be start, stop or status"
        query.reply(CONTROL_KEY, text.encode())


def run_recorder(cfg: RecorderConfig, zenoh_cfg: ZenohConfig) -> int:
    with Node(NodeIdentity("recorder", "both"), zenoh_cfg) as node:
        rec = Recorder(cfg, node)
        queryable = node.queryable(CONTROL_KEY, rec.on_query)
        print(f"cdf record: ready ({cfg.fps} fps -> {cfg.out}; control on {CONTROL_KEY})", flush=True)
        if cfg.interactive and cfg.duration_s is None and sys.stdin.isatty():
            threading.Thread(target=_terminal, args=(rec, node), daemon=True).start()
            print("Enter: start / stop an episode; q + Enter: quit", flush=True)
        if cfg.duration_s is not None:
            rec.wait_for_streams(node.stop)
            rec.start()
        loop = RateLoop(cfg.fps, node.stop)
        node.loop = loop
        node.set_health("ok")
        try:
            while not node.stop.is_set():
                rec.sample()
                node.beat()
                if cfg.duration_s is not None and rec.recording and \
                        len(rec.frames[rec.features[0].name]) >= round(cfg.duration_s * cfg.fps):
                    rec.stop()
                    break
                if not loop.wait():
                    break
        finally:
            queryable.undeclare()
            if rec.recording:
                rec.stop(partial=True)
    return 0


def _terminal(rec: Recorder, node: Node) -> None:
    for line in sys.stdin:
        if line.strip().lower() == "q":
            node.stop.set()
            return
        print(rec.stop() if rec.recording else rec.start(), flush=True)
