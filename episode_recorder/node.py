"""`cdf record --out DIR --fps 30 --task "..." [--duration S]`: episodes of the whole rig.

Every stream of the layout is sampled onto one clock: slot k of an episode is
due at t0 + k / fps and no slot is ever skipped. A slot sampled more than one
period late (an overrun, a stalled machine) is still recorded, with the newest
values, flagged in `observation.timing` (`late`); the real sample time goes into
`observation.timing` (`sample_time_s`), so `timestamp` stays on the fps grid and says the
truth. Each stream's last valid value is recorded with its age
(`observation.age`, seconds; -1 = never seen).

Episodes start and stop through the `recorder/control` queryable
(`?action=start|stop|status[;task=...]`, or `cdf record start|stop|status`),
from the terminal (Enter toggles, q quits) or, with --duration, one episode of
S seconds of wall time, then exit 0. Before an episode starts the dataset
directory must be writable with room for it; while it runs, a disk that fills
up ends it as partial while it can still be written. Episodes are written by
a worker (`saver.py`), never in a Zenoh callback; the outcome is an event on
`recorder/event`. SIGINT / SIGTERM finalise the current episode as partial.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cdf_fabric.control import ControlError, parse_params
from cdf_fabric.errors import ConfigError
from cdf_fabric.hands import DEFAULT_HAND, hand_spec
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.pubsub import Latest
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import RECORDER_EVENT, stream_for_key

from .cameras import CAMERA_FEATURE, EpisodeCameras, camera_features
from .control import CONTROL_KEY, EVENT_KEY, ControlWorker, event_message
from .layout import AGE_STREAMS, extract, features_of, layout
from .lerobot_writer import LeRobotWriter
from .saver import Job, Saver, free_bytes
from .sim_world import SimEpisode

log = logging.getLogger(__name__)
IDLE_POLL_S = 0.1
BEAT_S = 0.1                 # the loop beats the heartbeat at least this often, even between slots
SPACE_CHECK_S = 1.0          # how often a running episode checks the free space
SPACE_MARGIN_S = 10.0        # an episode ends (partial) when less than this much more would fit


@dataclass
class RecorderConfig:
    out: str
    fps: int = 30
    task: str = "teleoperation"
    duration_s: float | None = None
    hand: str = DEFAULT_HAND
    hand_joints: int = hand_spec(DEFAULT_HAND).count()
    arm_joints: int = 0                   # joints per arm recorded with the lift (0 = no arms in the layout)
    interactive: bool = True
    cameras: tuple[str, ...] = ()         # camera names recorded as video features (episode_recorder/cameras.py)
    video_codec: str = "h264"
    camera_depth: bool = False
    expected_episode_s: float = 60.0      # free space checked before an open-ended episode starts
    write_delay_s: float = 0.0            # fault injection: every episode write takes this long


def check_writable(root: Path) -> None:
    """Raise ConfigError unless a file can be created in the dataset directory."""
    probe = root / "meta" / f".cdf-probe-{os.getpid()}"
    try:
        probe.parent.mkdir(parents=True, exist_ok=True)
        with open(probe, "wb") as f:
            f.write(b"probe")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write episodes to {root}: {exc.strerror or exc}") from exc


@dataclass
class Episode:
    """The frames of the running episode, kept until the writer has them safely on disk."""

    task: str
    t0: float                             # monotonic time of slot 0
    start_ns: int
    frames: dict[str, list[np.ndarray]]
    end: float | None = None              # monotonic end (scripted episodes)
    late: int = 0
    max_lateness_s: float = 0.0
    max_age_s: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k in AGE_STREAMS})
    next_space_check: float = 0.0
    simulated: set[str] = field(default_factory=set)   # streams that said `simulated` (not measurements)

    @property
    def n(self) -> int:
        return len(self.frames["observation.timing"])


class Recorder:
    def __init__(self, cfg: RecorderConfig, node: Node):
        self.cfg = cfg
        self.node = node
        self.period = 1.0 / cfg.fps
        self.slices = layout(cfg.hand, cfg.hand_joints, cfg.arm_joints)
        self.features = features_of(self.slices)
        self.cameras = EpisodeCameras(node, list(cfg.cameras), cfg.fps, cfg.out, cfg.video_codec,
                                      cfg.camera_depth) if cfg.cameras else None
        if self.cameras is not None:
            self.cameras.query_sizes(node)
            self.features += camera_features(self.cameras)
        self.writer = LeRobotWriter(cfg.out, cfg.fps, self.features, robot_type=f"cdf-glove+{cfg.hand}")
        if self.cameras is not None:
            self.cameras.resume(self.writer.episodes)
        self.check_writable()
        self.latest = {key: Latest() for key in {s.key for s in self.slices} | set(AGE_STREAMS)}
        for key, cell in self.latest.items():
            node.subscribe(key, cell, spec=stream_for_key(key))
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.episode: Episode | None = None
        self.last_event = "none"
        self.publish_event: Callable[[dict], None] | None = None
        self.saver = Saver(self.writer, self._on_event, cfg.write_delay_s)
        self.sim = SimEpisode(node, self.writer.root)

    # checks --------------------------------------------------------------
    def check_writable(self) -> None:
        check_writable(self.writer.root)

    def _space_short(self, frames: int) -> str:
        """'' when the disk has room for `frames` more frames (plus everything pending), else why not."""
        need = self.writer.bytes_needed(frames + self.saver.pending_frames())
        have = free_bytes(self.writer.root)
        if have >= need:
            return ""
        return f"not enough free space in {self.writer.root}: {have / 1e6:.1f} MB free, {need / 1e6:.1f} MB needed"

    # episodes ------------------------------------------------------------
    @property
    def recording(self) -> bool:
        return self.episode is not None

    def start(self, task: str | None = None, duration_s: float | None = None) -> str:
        with self.lock:
            if self.episode is not None:
                return "error: already recording"
        try:
            short = self._space_short(round((duration_s or self.cfg.expected_episode_s) * self.cfg.fps))
            if not short:
                self.check_writable()
        except (ConfigError, OSError) as exc:
            short = str(exc)
        if short:
            return f"error: cannot record: {short}"
        with self.lock:
            if self.episode is not None:
                return "error: already recording"
            now = time.monotonic()
            self.episode = Episode(task or self.cfg.task, now, time.time_ns(),
                                   {f.name: [] for f in self.writer.columns()},
                                   end=now + duration_s if duration_s is not None else None,
                                   next_space_check=now + SPACE_CHECK_S)
            if self.cameras is not None:
                self.cameras.begin(self.episode.start_ns)
            self.sim.begin()
        self.wake.set()
        return f"recording ({self.episode.task!r})"

    def stop(self, partial: bool = False, reason: str = "") -> str:
        with self.lock:
            ep, self.episode = self.episode, None
        if ep is not None and ep.n == 0 and self.cameras is not None:
            self.cameras.abort()
        if ep is None or ep.n == 0:
            return "error: not recording"
        columns = {name: np.asarray(rows) for name, rows in ep.frames.items() if name != CAMERA_FEATURE}
        videos = None
        if self.cameras is not None:     # the camera columns are filled as the (lagging) video is
            columns[CAMERA_FEATURE], videos = self.cameras.end(ep.n)
        qa = {"slots": ep.n, "late_slots": ep.late, "max_lateness_s": round(ep.max_lateness_s, 4),
              "max_age_s": {k: round(v, 4) for k, v in ep.max_age_s.items()}}
        sim = self.sim.end(ep.start_ns)
        if sim is not None:
            qa["sim_success"] = sim["success"]
        extra = {"qa": qa, "start_ns": ep.start_ns, "simulated_streams": sorted(ep.simulated),
                 **({"sim": sim} if sim is not None else {}),
                 **({"end_reason": reason} if reason else {})}
        index = self.saver.submit(Job(columns, ep.task, partial, extra, videos=videos))
        return (f"stopped episode {index}: {ep.n} frames, {ep.late} late slots{f' ({reason})' if reason else ''}; "
                f"writing, completion on {EVENT_KEY}")

    def status(self) -> str:
        ep = self.episode
        now = f"recording ({ep.n} frames, {ep.late} late slots)" if ep is not None else "idle"
        return (f"{now}; {len(self.writer.episodes)} episodes in {self.cfg.out}; {self.saver.summary()}; "
                f"last: {self.last_event}")

    def _on_event(self, event: dict) -> None:
        kind = event["event"]
        if kind == "saved":
            self.last_event = (f"saved episode {event['episode']} ({event['frames']} frames"
                               f"{', partial' if event['partial'] else ''}, {event['late_slots']} late slots)")
            self.node.counters["episodes"] += 1
        else:
            self.last_event = f"{kind}: {event.get('frames', 0)} frames: {event.get('reason') or event.get('path')}"
            self.node.counters[f"episodes_{kind}"] += 1
        print(f"cdf record: {self.last_event}", flush=True)
        if self.publish_event is not None:
            try:
                self.publish_event(event)
            except Exception as exc:  # noqa: BLE001 - the event is also in status and on stdout
                log.warning("event not published: %s", exc)

    # sampling ------------------------------------------------------------
    def tick(self) -> float:
        """Record every slot that is due; returns the monotonic time of the next one."""
        finished = ""
        with self.lock:
            ep = self.episode
            if ep is None:
                return time.monotonic() + IDLE_POLL_S
            now = time.monotonic()
            while True:
                slot = ep.t0 + ep.n * self.period
                if slot > now or (ep.end is not None and slot >= ep.end - 1e-9):
                    break
                self._sample(ep, now, now - slot)
            if ep.end is not None and now >= ep.end - 1e-9:
                finished = "duration"
            elif now >= ep.next_space_check:
                ep.next_space_check = now + SPACE_CHECK_S
                try:
                    if self._space_short(ep.n + round(SPACE_MARGIN_S * self.cfg.fps)):
                        finished = "disk nearly full"
                except OSError as exc:
                    finished = f"disk unusable: {exc}"
            next_slot = ep.t0 + ep.n * self.period
        if finished == "duration":
            print(self.stop(), flush=True)
        elif finished:
            print(self.stop(partial=True, reason=finished), flush=True)
        return next_slot

    def _sample(self, ep: Episode, now: float, lateness: float) -> None:
        parts: dict[str, list[np.ndarray]] = {f.name: [] for f in self.writer.columns()}
        for s in self.slices:
            value = self.latest[s.key].get()
            width = len(s.names)
            if value is not None and getattr(value.msg, "simulated", False):
                ep.simulated.add(s.key)       # not a measurement: marked in the episode's metadata
            parts[s.feature].append(extract(s.extract, value.msg, width) if value is not None else np.zeros(width))
        ages = []
        for key in AGE_STREAMS:
            age = self.latest[key].age_s()
            ages.append(-1.0 if age is None else age)
            if age is not None:
                ep.max_age_s[key] = max(ep.max_age_s[key], age)
        late = lateness > self.period
        ep.late += late
        ep.max_lateness_s = max(ep.max_lateness_s, lateness)
        parts["observation.age"] = [np.asarray(ages)]
        parts["observation.timing"] = [np.asarray([now - ep.t0, 1.0 if late else 0.0])]
        if self.cameras is not None:
            parts.pop(CAMERA_FEATURE)
            self.cameras.sample(ep.n, time.time_ns())
        self.sim.sample(ep.n)
        for name, chunks in parts.items():
            ep.frames[name].append(np.concatenate(chunks))

    def wait_for_streams(self, stop: threading.Event, timeout_s: float = 5.0, settle_s: float = 0.5) -> None:
        """Before a scripted episode: wait for the first stream, then let the others arrive."""
        deadline = time.monotonic() + timeout_s
        while not stop.is_set() and time.monotonic() < deadline:
            if any(cell.get() is not None for cell in self.latest.values()):
                stop.wait(settle_s)
                return
            stop.wait(0.05)
        print("cdf record: no stream seen yet; recording anyway", flush=True)

    # control -------------------------------------------------------------
    def answer(self, parameters: str) -> str:
        """The reply to one control query (never raises)."""
        try:
            params = parse_params(parameters)
        except ControlError as exc:
            return f"error: {exc}"
        try:
            action = params.get("action", "status")
            if action == "start":
                return self.start(params.get("task") or None)
            if action == "stop":
                return self.stop()
            if action == "status":
                return self.status()
            return f"error: unknown action {action!r}: action must be start, stop or status"
        except Exception as exc:  # noqa: BLE001 - every query gets an answer
            log.exception("control query failed")
            return f"error: internal: {type(exc).__name__}: {exc}"


def run_recorder(cfg: RecorderConfig, zenoh_cfg: ZenohConfig) -> int:
    check_writable(Path(cfg.out))          # before joining the fabric: a clear error, nothing recorded in vain
    with Node(NodeIdentity("recorder", "both"), zenoh_cfg, stop_grace_s=None) as node:   # a stop writes the episode
        rec = Recorder(cfg, node)
        control = ControlWorker(rec.answer)
        queryable = node.queryable(CONTROL_KEY, control.submit)
        events = node.publisher(RECORDER_EVENT)
        rec.publish_event = lambda event: events.put(event_message(event))
        node.extra_counters = lambda: {"late_slots": rec.episode.late if rec.episode else 0}
        print(f"cdf record: ready ({cfg.fps} fps -> {cfg.out}; control on {CONTROL_KEY}, events on {EVENT_KEY})",
              flush=True)
        if cfg.interactive and cfg.duration_s is None and sys.stdin.isatty():
            threading.Thread(target=_terminal, args=(rec, node), daemon=True).start()
            print("Enter: start / stop an episode; q + Enter: quit", flush=True)
        scripted = cfg.duration_s is not None
        if scripted:
            rec.wait_for_streams(node.stop)
            text = rec.start(duration_s=cfg.duration_s)
            if text.startswith("error:"):
                raise ConfigError(text.removeprefix("error: "))
            print(f"cdf record: {text}", flush=True)
        node.set_health("ok")
        code = 0
        try:
            while not node.stop.is_set():
                next_slot = rec.tick()
                node.beat()
                if scripted and not rec.recording:
                    break
                rec.wake.wait(max(0.0, min(next_slot - time.monotonic(), BEAT_S)))
                rec.wake.clear()
        finally:
            queryable.undeclare()
            control.close()
            if rec.recording:
                print(rec.stop(partial=True, reason="recorder stopped"), flush=True)
            spilled = rec.saver.close()
            rec.publish_event = None
            for path in spilled:
                print(f"cdf record: episode NOT in the dataset; its frames are in {path}", file=sys.stderr)
                code = 1
    return code


def _terminal(rec: Recorder, node: Node) -> None:
    for line in sys.stdin:
        if line.strip().lower() == "q":
            node.stop.set()
            return
        print(rec.stop() if rec.recording else rec.start(), flush=True)
