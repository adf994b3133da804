"""`cdf haptics [--side left|right|both]`: the haptics service.

Zenoh callbacks only queue: each hand/{side}/current message, glove status
and `haptics/control` query goes into an inbox and wakes the service's
worker (the main thread), which turns it into a force, a Table I level and
a command and publishes the command at once when it changes.  The worker
also runs the 50 Hz keepalive (re-publish the newest command: the glove
bridge releases when it stops hearing one) and the staleness rule.  Release
events go out on `haptics/{side}/release` (blocking congestion, so they are
not lost) from a thread of their own, so a slow subscriber on that key can
delay the events but never the commands.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import zenoh

from cdf_fabric.control import ControlError, ask, parse_params
from cdf_fabric.lag import MAX_QUEUE_S, QueueingDelay
from cdf_fabric.messages import HandCurrent, HapticsRelease, NodeStatus
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.ratelog import RateLimitedLog
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS, SIDES

from .channel import SideChannel
from .force import ForceConfig
from .policy import PolicyConfig
from .safety import SafetyConfig

log = logging.getLogger(__name__)
CONTROL_KEY = "haptics/control"


@dataclass
class HapticsConfig:
    side: str = "both"
    keepalive_hz: float = 50.0
    force: ForceConfig = field(default_factory=ForceConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)


INBOX_MAX = 1024           # queued inputs; past this the oldest is dropped and counted
RELEASES_MAX = 256         # queued release events waiting for a slow link


class ReleaseSender:
    """Publishes release events from its own thread: a blocking put there never stalls the worker."""

    def __init__(self, node: Node, sides: tuple[str, ...]):
        self.node = node
        self.pubs = {side: node.publisher(HAPTICS_RELEASE, side) for side in sides}
        self.queue: deque[tuple[str, HapticsRelease]] = deque()
        self.wake = threading.Event()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, name="haptics-release", daemon=True)
        self.thread.start()

    def send(self, side: str, event: HapticsRelease) -> None:
        if len(self.queue) >= RELEASES_MAX:
            self.queue.popleft()
            self.node.counters["release_events_dropped"] += 1
        self.queue.append((side, event))
        self.wake.set()

    def _run(self) -> None:
        while True:
            self.wake.wait(0.1)
            self.wake.clear()
            while self.queue:
                side, event = self.queue.popleft()
                try:
                    self.pubs[side].put(event)
                except Exception as exc:  # the session may be closing; the command stream carries the release
                    log.warning("haptics %s: release event not published: %s", side, exc)
            if self.done.is_set():
                return

    def close(self, timeout_s: float = 0.5) -> None:
        """Flush what is queued (waiting at most timeout_s for a slow link), then stop."""
        self.done.set()
        self.wake.set()
        self.thread.join(timeout_s)
        if self.thread.is_alive():
            log.warning("haptics: %d release events still waiting for a slow link at exit", len(self.queue))


class HapticsService:
    """Inbox fed by Zenoh callbacks, drained by `serve()`, which owns every side's state."""

    def __init__(self, cfg: HapticsConfig, node: Node):
        self.cfg = cfg
        self.node = node
        self.sides = SIDES if cfg.side == "both" else (cfg.side,)
        self.inbox: deque[tuple] = deque()
        self.wake = threading.Event()
        self.releases = ReleaseSender(node, self.sides)
        self.channels: dict[str, SideChannel] = {}
        for side in self.sides:
            pub = node.publisher(HAPTICS_COMMAND, side)
            self.channels[side] = SideChannel(side, cfg, pub.put, lambda e, s=side: self.releases.send(s, e),
                                              node.counters)
            node.subscribe(HAND_CURRENT.key(side), self._queued("current", side), spec=HAND_CURRENT)
            node.subscribe(NODE_STATUS.key(side, "glove"), self._queued("glove", side), spec=NODE_STATUS)
        self.queue_delay_us: deque[float] = deque(maxlen=2000)
        self._stats_lock = threading.Lock()      # the status thread reads what the worker appends
        self.errors = RateLimitedLog(log, logging.ERROR, period_s=10.0)

    # Zenoh callbacks: queue and return ----------------------------------------
    def _post(self, item: tuple) -> None:
        if len(self.inbox) >= INBOX_MAX:
            self.inbox.popleft()
            self.node.counters["inbox_overflow"] += 1
        self.inbox.append(item)
        self.wake.set()

    def _queued(self, kind: str, side: str):
        queueing = QueueingDelay()

        def handler(msg, key: str, recv_ns: int) -> None:
            arrived = time.monotonic()
            # a current that waited on the way (cdf_fabric.lag) is not fresh data: it is dropped and counted,
            # so the side goes stale (one release) and clears only on a current that came in time
            if kind == "current" and queueing.observe(msg.pid, msg.seq, msg.pub_ns, recv_ns, arrived) > MAX_QUEUE_S:
                self.node.counters[f"{side}_late_currents"] += 1
                return
            self._post((kind, side, msg, arrived))
        return handler

    def on_query(self, query: zenoh.Query) -> None:
        self._post(("control", "", query, time.monotonic()))

    # worker ---------------------------------------------------------------
    def _handle(self, kind: str, side: str, payload, arrived: float) -> None:
        if kind == "current":
            msg: HandCurrent = payload
            self.channels[side].on_current(msg, arrived)
        elif kind == "glove":
            status: NodeStatus = payload
            self.channels[side].on_glove_health(status.health)
        elif kind == "control":
            self._control(payload)

    def _control(self, query: zenoh.Query) -> None:
        try:
            query.reply(CONTROL_KEY, self.answer_control(str(query.parameters)).encode())
        finally:
            query.drop()

    def answer_control(self, parameters: str) -> str:
        """The reply to one `haptics/control` query (`action=release|resume;side=...;detail=...`)."""
        try:
            params = parse_params(parameters)
        except ControlError as exc:
            return f"error: {exc}"
        action = params.get("action", "")
        targets = [s for s in self.sides if params.get("side", "both") in ("both", s)]
        if action not in ("release", "resume") or not targets:
            return f"error: action must be release|resume and side one of {self.sides}"
        detail = params.get("detail", "cdf haptics")
        states = {s: self.channels[s].manual(action == "release", detail) for s in targets}
        return ", ".join(f"{s}: {st}" for s, st in states.items())

    def drain(self) -> None:
        while self.inbox:
            kind, side, payload, arrived = self.inbox.popleft()
            with self._stats_lock:
                self.queue_delay_us.append((time.monotonic() - arrived) * 1e6)
            try:
                self._handle(kind, side, payload, arrived)
            except Exception as exc:  # the channels catch their own; this is the control path
                self.node.counters["handler_errors"] += 1
                self.errors("haptics: %s input failed (%s: %s)", kind, type(exc).__name__, exc,
                            exc_info=self.errors.total == 0)

    def serve(self) -> None:
        """Drain the inbox as inputs arrive and run the keepalive, until the node stops."""
        period = 1.0 / self.cfg.keepalive_hz
        next_tick = time.monotonic()
        self.node.set_health("ok")
        while not self.node.stop.is_set():
            self.wake.wait(max(0.0, next_tick - time.monotonic()))
            self.wake.clear()
            self.drain()
            now = time.monotonic()
            if now >= next_tick:
                for ch in self.channels.values():
                    ch.tick(now)
                next_tick += period
                if next_tick <= now:            # behind by a whole period (a stall): no burst to catch up
                    next_tick = now + period
                self.node.counters["keepalive_ticks"] += 1
            self.node.beat()                    # the worker is the loop that does this node's work

    def stats(self) -> dict[str, float]:
        with self._stats_lock:
            arr = np.asarray(self.queue_delay_us)
        if not len(arr):
            return {}
        return {"inbox_delay_p50_us": float(np.percentile(arr, 50)),
                "inbox_delay_p99_us": float(np.percentile(arr, 99))}

    def shutdown(self) -> None:
        for ch in self.channels.values():   # leave every glove released
            ch.shutdown()
        self.releases.close()


def run_haptics(cfg: HapticsConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the haptics service until SIGINT/SIGTERM; the last word to the glove is a release."""
    digest = config_hash({"policy": cfg.policy.__dict__, "safety": cfg.safety.__dict__, "force": cfg.force.__dict__})
    with Node(NodeIdentity("haptics", cfg.side), zenoh_cfg, config_digest=digest) as node:
        service = HapticsService(cfg, node)
        node.extra_stats = service.stats
        queryable = node.queryable(CONTROL_KEY, service.on_query)
        print(f"cdf haptics: running for {', '.join(service.sides)}", flush=True)
        try:
            service.serve()
        finally:
            queryable.undeclare()
            service.drain()
            service.shutdown()
    return 0


def send_control(zenoh_cfg: ZenohConfig, action: str, side: str, detail: str, timeout_s: float = 2.0) -> tuple[int, str]:
    """Ask the running haptics service(s) to release or resume; returns (exit code, text)."""
    texts = ask(zenoh_cfg, CONTROL_KEY, {"action": action, "side": side, "detail": detail}, timeout_s)
    if not texts:
        return 1, "no haptics service answered on haptics/control (is `cdf haptics` running in this namespace?)"
    return (1 if any(t.startswith("error") for t in texts) else 0), "; ".join(texts)
