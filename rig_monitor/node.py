"""`cdf monitor [--spawn | --web [--port P] | --save FILE.rrd]`.

The subscriber callback only appends to a bounded queue, so the monitor can
never slow the rig down: when rerun logging falls behind, the oldest queued
samples are dropped and counted (the monitor's own drops, published in its
status and logged as stats/monitor_dropped); nothing upstream waits.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from dataclasses import dataclass

import rerun as rr

from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig

from .rerun_log import RigLogger, blueprint

log = logging.getLogger(__name__)


@dataclass
class MonitorConfig:
    mode: str = "save"              # save | web | spawn
    save_path: str = "rig.rrd"
    web_port: int = 9090
    grpc_port: int = 9876
    duration_s: float | None = None
    queue_size: int = 5000
    max_hz: float = 30.0
    nice: int = 10                  # lower the monitor's CPU priority so it yields to the rig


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


def _open_sink(cfg: MonitorConfig) -> str:
    rr.init("cdf_rig", spawn=False)
    bp = blueprint()
    if cfg.mode == "save":
        rr.save(cfg.save_path, default_blueprint=bp)
        return f"saving to {cfg.save_path}"
    if cfg.mode == "spawn":
        rr.spawn(default_blueprint=bp)
        return "spawned a rerun viewer"
    uri = rr.serve_grpc(grpc_port=cfg.grpc_port, default_blueprint=bp)
    rr.serve_web_viewer(web_port=cfg.web_port, open_browser=False, connect_to=uri)
    return f"web viewer on http://<this-host>:{cfg.web_port} (data {uri})"


def run_monitor(cfg: MonitorConfig, zenoh_cfg: ZenohConfig) -> int:
    if cfg.nice:
        os.nice(cfg.nice)   # the rig's processes win every contended CPU slice; the monitor drops instead
    where = _open_sink(cfg)
    queue = BoundedQueue(cfg.queue_size)
    rig_logger = RigLogger(cfg.max_hz)
    with Node(NodeIdentity("monitor", "both"), zenoh_cfg) as node:
        node.subscribe("**", lambda msg, key, recv_ns: queue.put((key, msg, recv_ns)))
        node.extra_counters = lambda: {"monitor_dropped": queue.dropped, "logged": rig_logger.logged,
                                       "decimated": rig_logger.decimated}
        node.set_health("ok")
        print(f"cdf monitor: {where}", flush=True)
        end = None if cfg.duration_s is None else time.monotonic() + cfg.duration_s
        next_stats = time.monotonic() + 1.0
        while not node.stop.is_set() and (end is None or time.monotonic() < end):
            queue.ready.wait(0.05)
            for key, msg, recv_ns in queue.drain():
                try:
                    rig_logger.handle(key, msg, recv_ns)
                except Exception as exc:  # a logging bug must not stop monitoring of everything else
                    node.counters["log_errors"] += 1
                    log.debug("could not log %s: %s", key, exc)
            if time.monotonic() >= next_stats:
                rig_logger.log_stats(queue.dropped)
                next_stats += 1.0
    rr.disconnect()
    print(f"cdf monitor: stopped; logged {rig_logger.logged}, decimated {rig_logger.decimated}, "
          f"dropped by the monitor {queue.dropped}", flush=True)
    return 0
