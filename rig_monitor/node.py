"""`cdf monitor [--spawn | --web [--port P] [--web-host HOST] | --save FILE.rrd]`.

The subscriber callback only counts the sample and, at most `max_hz` times a
second per key, appends its raw bytes to a bounded queue; decoding,
validation and rerun logging happen on the monitor's own thread.  So the
monitor can never slow the rig down and spends CPU only on what it draws:
when logging falls behind, the oldest queued samples are dropped and counted
(the monitor's own drops, in its status and as stats/monitor_dropped).
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass

import rerun as rr
import zenoh

from cdf_fabric.errors import MessageError
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.pubsub import strip_namespace
from cdf_fabric.schema import decode
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import stream_for_key

from . import images
from .layout import blueprint
from .rerun_log import RigLogger
from .web import WEB_FLUSH_TICK_S, viewer_url

log = logging.getLogger(__name__)


NOT_DRAWN = ("/raw", "/servo")


@dataclass
class MonitorConfig:
    mode: str = "save"              # save | web | spawn
    save_path: str = "rig.rrd"
    web_port: int = 9090
    grpc_port: int = 9876
    web_host: str | None = None     # address printed in the viewer URL (default: this machine's name)
    server_memory_limit: str = "128MiB"   # history the data server keeps for viewers that join late
    stop_timeout_s: float = 2.0     # a slow viewer may delay the stop this long, then its backlog is dropped
    # rerun batches rows into one chunk per entity per tick: a browser viewer ingests a bounded number of
    # chunks per drawn frame, so on a software-rendered page fewer, larger chunks are what keeps it live.
    # None: rerun's default (0.2 s) for a file or a local viewer; web mode uses WEB_FLUSH_TICK_S.
    flush_tick_s: float | None = None
    duration_s: float | None = None
    queue_size: int = 5000
    max_hz: float = 10.0
    nice: int = 10                  # lower the monitor's CPU priority so it yields to the rig
    robot_files: tuple[str, ...] = ()   # robot files of drawn arms beyond the shipped ones


class BoundedQueue:
    """Append never blocks; when full the oldest item goes and is counted."""

    def __init__(self, size: int):
        self.items: deque = deque(maxlen=size)
        self.dropped = 0
        self.lock = threading.Lock()
        self.ready = threading.Event()

    def put(self, item) -> None:
        with self.lock:
            if len(self.items) == self.items.maxlen:
                self.dropped += 1
            self.items.append(item)
        self.ready.set()

    def drain(self) -> list:
        with self.lock:
            out = list(self.items)
            self.items.clear()
            self.ready.clear()
        return out


FLUSH_TICK_ENV = "RERUN_FLUSH_TICK_SECS"     # rerun's own variable, read by the recording stream rr.init makes


def set_flush_tick(cfg: MonitorConfig, environ=os.environ) -> str | None:
    """Set rerun's batching tick for this process: an explicit --flush-s wins over the environment, the
    environment over the web default (None for a file or a local viewer: rerun's own 0.2 s). Returns it."""
    if cfg.flush_tick_s is not None:
        environ[FLUSH_TICK_ENV] = str(cfg.flush_tick_s)
    elif cfg.mode == "web":
        environ.setdefault(FLUSH_TICK_ENV, str(WEB_FLUSH_TICK_S))
    return environ.get(FLUSH_TICK_ENV)


def _open_sink(cfg: MonitorConfig) -> str:
    set_flush_tick(cfg)
    rr.init("cdf_rig", spawn=False)
    bp = blueprint()
    if cfg.mode == "save":
        rr.save(cfg.save_path, default_blueprint=bp)
        return f"saving to {cfg.save_path}"
    if cfg.mode == "spawn":
        rr.spawn(default_blueprint=bp)
        return "spawned a rerun viewer"
    # the viewer page may be opened under any name of this machine: allow its origin on the web port
    origins = [f"http://*:{cfg.web_port}", f"https://*:{cfg.web_port}"]
    rr.serve_grpc(grpc_port=cfg.grpc_port, default_blueprint=bp, server_memory_limit=cfg.server_memory_limit,
                  cors_allow_origin=origins)
    rr.serve_web_viewer(web_port=cfg.web_port, open_browser=False)
    return f"viewer at {viewer_url(cfg.web_host, cfg.web_port, cfg.grpc_port)}"


def _disconnect(cfg: MonitorConfig) -> bool:
    """Close the rerun sink; in web mode give a slow viewer at most stop_timeout_s. False if it timed out."""
    if cfg.mode != "web":
        recording = rr.get_global_data_recording()
        if recording is not None:
            recording.flush()        # a file or a local viewer: every row is written, however long it takes
        rr.disconnect()
        return True
    done = threading.Thread(target=rr.disconnect, name="rerun-disconnect", daemon=True)
    done.start()
    done.join(cfg.stop_timeout_s)
    return not done.is_alive()


class StopTimeline:
    """Where a stop's time went: from the signal (or the end of --duration) to each phase's end."""

    def __init__(self):
        self.start: float | None = None
        self.phases: list[tuple[str, float]] = []

    def begin(self) -> None:
        """Start the clock unless it runs: at the first stop signal (Ctrl-C and a supervisor's SIGTERM may
        both come), else when the loop ends (the end of --duration)."""
        if self.start is None:
            self.start = time.monotonic()

    def mark(self, phase: str) -> None:
        self.begin()
        self.phases.append((phase, time.monotonic()))

    def __str__(self) -> str:
        if self.start is None or not self.phases:
            return "stop took 0.0 s"
        parts, previous = [], self.start
        for phase, at in self.phases:
            parts.append(f"{phase} {at - previous:.2f} s")
            previous = at
        return f"stop took {previous - self.start:.2f} s ({', '.join(parts)})"


def log_batch(batch: list, rig_logger: RigLogger, node: Node, namespace: str,
              stop_early: threading.Event | None = None) -> int:
    """Decode and log queued samples, beating the heartbeat for each one.

    The monitor runs niced: on a saturated machine one batch may take many
    seconds of wall time, and it is starved, not hung (a beat per batch let
    the supervisor kill a working monitor mid-episode).  Once `stop_early` is
    set the rest of the batch is left unlogged (a stopping web monitor drops
    its viewer's backlog anyway); returns how many samples were left.
    """
    for index, (key, payload, recv_ns) in enumerate(batch):
        if stop_early is not None and stop_early.is_set():
            return len(batch) - index
        node.beat()
        plain = strip_namespace(key, namespace)
        spec = stream_for_key(plain)
        try:
            if spec is None:
                raise MessageError("unknown_key", key)
            msg = decode(spec.schema, payload)
            rig_logger.handle(plain, msg, recv_ns)
        except MessageError as err:
            node.drops.drop(key, err.reason, str(err))
        except Exception as exc:  # a logging bug must not stop monitoring of everything else
            node.counters["log_errors"] += 1
            log.debug("could not log %s: %s", key, exc)
    return 0


def run_monitor(cfg: MonitorConfig, zenoh_cfg: ZenohConfig) -> int:
    if cfg.nice:
        os.nice(cfg.nice)   # the rig's processes win every contended CPU slice; the monitor drops instead
    where = _open_sink(cfg)
    queue = BoundedQueue(cfg.queue_size)
    rig_logger = RigLogger(robot_files=cfg.robot_files)
    rig_logger.on_first_sim_world = lambda: rr.send_blueprint(blueprint(sim=True), make_active=True)
    period_ns = int(1e9 / cfg.max_hz)
    last_taken: dict[str, int] = {}
    seen: Counter[str] = Counter()

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        seen[key] += 1
        now = time.time_ns()
        if key.endswith(NOT_DRAWN):
            return                 # counted for the rate; nothing of it is drawn
        if key.endswith(("/status", "/release")) or now - last_taken.get(key, 0) >= images.period_ns(key, period_ns):
            last_taken[key] = now
            queue.put((key, sample.payload.to_bytes(), now))

    unlogged = 0
    timeline = StopTimeline()
    node = Node(NodeIdentity("monitor", "both"), zenoh_cfg, stop_grace_s=None)   # a stop flushes the recording
    node.on_stop_signal = lambda signum: timeline.begin()    # before open: a signal while connecting is timed
    with node:
        # a file or a local viewer gets every queued row; a stopping web monitor leaves at once
        stop_early = node.stop if cfg.mode == "web" else None
        subscriber = node.raw_subscriber("**", on_sample)
        node.extra_counters = lambda: {"monitor_dropped": queue.dropped, "logged": rig_logger.logged}
        node.set_health("ok")
        print(f"cdf monitor: {where}", flush=True)
        end = None if cfg.duration_s is None else time.monotonic() + cfg.duration_s
        next_stats = time.monotonic() + 1.0
        try:
            while not node.stop.is_set() and (end is None or time.monotonic() < end):
                queue.ready.wait(0.05)
                node.beat()
                unlogged += log_batch(queue.drain(), rig_logger, node, zenoh_cfg.namespace, stop_early)
                if time.monotonic() >= next_stats:
                    rig_logger.log_stats(queue.dropped, dict(seen))
                    seen.clear()
                    next_stats += 1.0
        finally:
            timeline.begin()
            subscriber.undeclare()
        if stop_early is None:
            log_batch(queue.drain(), rig_logger, node, zenoh_cfg.namespace)     # a file gets what was queued
        timeline.mark("logging")
    timeline.mark("fabric")
    flushed = _disconnect(cfg)
    timeline.mark("viewer")
    print(f"cdf monitor: stopped; logged {rig_logger.logged}, dropped by the monitor {queue.dropped}, "
          f"left unlogged at the stop {unlogged + len(queue.drain())}; {timeline}", flush=True)
    if not flushed:
        print(f"cdf monitor: a viewer was still reading after {cfg.stop_timeout_s:g} s; its backlog is dropped",
              flush=True)
    # The Zenoh session is closed and the rerun sink disconnected (a file is complete). Interpreter
    # teardown would run rerun's at-exit shutdown (which waits on a viewer again) and tear down the
    # native threads of rerun and Zenoh, which took over 15 s of a niced process on a loaded machine
    # (the supervisor then kills it): nothing is pending, so leave now.
    sys.stderr.flush()
    os._exit(0)
