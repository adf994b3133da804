"""Node runtime: session, liveliness, 1 Hz status, signals, clean shutdown.

Every `cdf` process that joins the fabric is a `Node`:

    with Node(NodeIdentity("glove", "left"), zenoh_cfg) as node:
        pub = node.publisher(GLOVE_JOINTS, "left")
        node.run_loop(200.0, step)       # or node.wait() for event-driven nodes

The session is closed in the node's own shutdown path (not atexit), because a
Zenoh session with a callback subscriber still open hangs the interpreter at
exit.  SIGINT and SIGTERM set the stop event; the loop returns and the
context manager publishes a final `stopping` status and closes everything.
A node that has not exited `stop_grace_s` after the signal (a hung close, a
native thread at interpreter exit) prints every thread's stack to stderr and
exits with code 1, so a hang is diagnosed instead of waiting for a SIGKILL.

Liveness: the node's own loop writes a heartbeat file (see `heartbeat`):
`run_loop` beats every cycle and `wait` beats from the waiting thread every
`WAIT_BEAT_S`; a node with a loop of its own calls `beat()` in it.  The
beat therefore proves that the loop doing the node's work is alive, not just
that some thread of the process is.
"""

from __future__ import annotations

import faulthandler
import hashlib
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from .counters import Counters
from .errors import ConfigError
from .heartbeat import Heartbeat, heartbeat_path
from .messages import HEALTH_STATES, NodeStatus
from .pubsub import DropCounter, Handler, Publisher, Subscription
from .rate import RateLoop
from .session import ZenohConfig, open_session
from .stop_signals import StopSignals
from .streams import LIVELINESS_PREFIX, NAMED_DEVICES, NODE_SIDES, NODE_STATUS, StreamSpec, side_allowed

log = logging.getLogger(__name__)

WAIT_BEAT_S = 0.05      # beat period of an event-driven node blocked in Node.wait()


@dataclass(frozen=True)
class NodeIdentity:
    """Who a node is on the fabric: `<device>/<side>` (side left, right or both; a camera's name)."""

    device: str
    side: str = "both"

    def __post_init__(self) -> None:
        if not self.device or "/" in self.device or any(c in self.device for c in "*$?#@"):
            raise ValueError(f"device name {self.device!r} must be one plain key chunk")
        if not side_allowed(self.device, self.side):
            raise ValueError(f"side must be one of {NODE_SIDES} ({'/'.join(NAMED_DEVICES)}: a name), got {self.side!r}")

    @property
    def name(self) -> str:
        return f"{self.device}/{self.side}"


def config_hash(obj: object) -> str:
    """Short, stable content hash of a JSON-serialisable configuration."""
    blob = json.dumps(obj, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


STOP_GRACE_S = 10.0    # a signalled node exits within this, or dumps its stacks and exits 1


class Node:
    """A fabric process: one Zenoh session, a liveliness token and a status stream."""

    def __init__(self, identity: NodeIdentity, zenoh_cfg: ZenohConfig, config_digest: str = "",
                 status_period_s: float = 1.0, handle_signals: bool = True,
                 stop_grace_s: float | None = STOP_GRACE_S):
        self.identity = identity
        self.stop_grace_s = stop_grace_s     # None: a node whose stop may legitimately take long (a write)
        self.zenoh_cfg = zenoh_cfg
        self.config_digest = config_digest
        self.status_period_s = status_period_s
        self.handle_signals = handle_signals
        self.stop = threading.Event()
        self.counters = Counters()          # bumped by loop and callbacks, read by the status thread
        self.drops = DropCounter()
        self.health = "starting"
        self.loop: RateLoop | None = None
        self.extra_stats: Callable[[], dict[str, float]] | None = None
        self.extra_counters: Callable[[], dict[str, int]] | None = None
        self.session: zenoh.Session | None = None
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._token = None
        self._declared: list[object] = []      # queryables / raw subscribers, undeclared at close
        self.heartbeat: Heartbeat | None = None
        self._status_pub: Publisher | None = None
        self._status_thread: threading.Thread | None = None
        self._started = time.monotonic()
        self._signals: StopSignals | None = None
        self.on_stop_signal: Callable[[int], None] | None = None    # told first, in the signal watcher thread

    # lifecycle -----------------------------------------------------------
    def open(self) -> Node:
        """Open the session (raises FabricConnectError), declare liveliness, start status."""
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            self._signals = StopSignals(self.stop, on_signal=self._on_signal).install()
        self.session = open_session(self.zenoh_cfg)
        path = heartbeat_path(self.identity, self.zenoh_cfg.namespace)
        try:
            self.heartbeat = Heartbeat(path)     # first beat once connected, so connecting is not "hung"
        except OSError as exc:
            self.close()
            raise ConfigError(f"cannot write the heartbeat file {path}: {exc} "
                              "(set CDF_HEARTBEAT_DIR to a writable directory)") from exc
        self._token = self.session.liveliness().declare_token(
            f"{LIVELINESS_PREFIX}/{self.identity.device}/{self.identity.side}")
        self._status_pub = Publisher(self.session, NODE_STATUS,
                                     NODE_STATUS.key(self.identity.side, self.identity.device))
        self._status_thread = threading.Thread(target=self._status_loop, name="status", daemon=True)
        self._status_thread.start()
        return self

    def _on_signal(self, signum: int) -> None:
        """Runs in the signal watcher thread (stop_signals.py), just before the stop is set."""
        log.info("%s: signal %d, stopping", self.identity.name, signum)
        if self.on_stop_signal is not None:
            self.on_stop_signal(signum)
        if not self.stop.is_set() and self.stop_grace_s is not None:
            try:
                faulthandler.dump_traceback_later(self.stop_grace_s, exit=True)
            except (RuntimeError, ValueError, OSError) as exc:      # no usable stderr: no watchdog
                log.warning("%s: no stop watchdog: %s", self.identity.name, exc)

    def close(self) -> None:
        """Publish a final status, undeclare everything and close the session. Idempotent."""
        self.stop.set()
        if self._status_thread is not None:
            self._status_thread.join(timeout=2.0)
            self._status_thread = None
        if self.session is None:
            return
        self.health = "stopping"
        try:
            self.publish_status()
        except Exception as exc:  # the router may be gone; shutting down regardless
            log.debug("final status not sent: %s", exc)
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # already undeclared by its owner
                pass
        self._declared.clear()
        for sub in self._subscriptions:
            sub.close()
        for pub in self._publishers:
            pub.close()
        if self._status_pub is not None:
            self._status_pub.close()
        if self._token is not None:
            try:
                self._token.undeclare()
            except Exception:  # session may already be closing
                pass
        self.session.close()
        self.session = None
        if self.heartbeat is not None:
            self.heartbeat.close()
            self.heartbeat = None
        if self._signals is not None:
            self._signals.restore()
            self._signals = None

    def __enter__(self) -> Node:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # fabric helpers ------------------------------------------------------
    def zenoh_session(self) -> zenoh.Session:
        """The node's open Zenoh session, for what the helpers below do not cover.

        Valid from `open()` until `close()`, which closes it: do not close it
        yourself and do not keep it past the node's lifetime.  Entities you
        declare on it directly must be undeclared before `close()`; prefer
        `queryable()` / `raw_subscriber()`, which the node undeclares itself.
        Raises RuntimeError when the node is not open.
        """
        if self.session is None:
            raise RuntimeError(f"node {self.identity.name} is not open")
        return self.session

    def queryable(self, key_expr: str, handler: Callable[[zenoh.Query], None],
                  complete: bool = False) -> zenoh.Queryable:
        """Declare a queryable (undeclared at close). The handler runs on a Zenoh thread: never block in it."""
        q = self.zenoh_session().declare_queryable(key_expr, handler, complete=complete)
        self._declared.append(q)
        return q

    def raw_subscriber(self, key_expr: str, callback: Callable[[zenoh.Sample], None]) -> zenoh.Subscriber:
        """A subscriber handing raw samples to `callback` (no validation; undeclared at close)."""
        s = self.zenoh_session().declare_subscriber(key_expr, callback)
        self._declared.append(s)
        return s

    def publisher(self, spec: StreamSpec, side: str | None = None, takeover: bool = False) -> Publisher:
        """A publisher for one stream on this node's side (or the given side).

        `takeover=True` (only `cdf replay --force`): single-producer consumers bind to it in place of
        the live producer while it lives (cdf_fabric.producers).
        """
        pub = Publisher(self.zenoh_session(), spec, spec.key(side or self.identity.side), takeover=takeover)
        self._publishers.append(pub)
        return pub

    def subscribe(self, key_expr: str, handler: Handler, spec: StreamSpec | None = None,
                  single_producer: bool = False) -> Subscription:
        """Subscribe with validation; drops are counted in this node's status.

        `single_producer=True` (command streams): only the bound live producer is delivered.
        """
        sub = Subscription(self.zenoh_session(), key_expr, handler, spec=spec, drops=self.drops,
                           single_producer=single_producer)
        self._subscriptions.append(sub)
        return sub

    def beat(self) -> None:
        """Write this node's heartbeat (rate-limited); call it from the loop that does the node's work."""
        if self.heartbeat is not None:
            self.heartbeat.beat()

    def set_health(self, health: str) -> None:
        if health not in HEALTH_STATES:
            raise ValueError(f"health must be one of {HEALTH_STATES}")
        self.health = health

    # status --------------------------------------------------------------
    def status_message(self) -> NodeStatus:
        counters = self.counters.snapshot()
        counters.update(self.drops.snapshot())
        if self.extra_counters is not None:
            counters.update(self.extra_counters())
        stats: dict[str, float] = {}
        if self.loop is not None:
            stats.update(self.loop.stats())
            counters["loop_overruns"] = self.loop.overruns
            counters["loop_cycles"] = self.loop.cycles
        if self.extra_stats is not None:
            stats.update(self.extra_stats())
        return NodeStatus(node=self.identity.name, health=self.health, counters=counters, stats=stats,
                          config_hash=self.config_digest, uptime_s=time.monotonic() - self._started)

    def publish_status(self) -> None:
        if self._status_pub is not None:
            self._status_pub.put(self.status_message())

    def _status_loop(self) -> None:
        while not self.stop.wait(self.status_period_s):
            try:
                self.publish_status()
            except Exception as exc:  # status must never take the node down
                log.warning("%s: status not published: %s", self.identity.name, exc)

    # running -------------------------------------------------------------
    def run_loop(self, hz: float, step: Callable[[], None], paced: bool = True) -> None:
        """Call `step` at `hz` until stopped. Exceptions from step propagate (after close).

        paced=False: call `step` back to back; it paces itself (e.g. waits for new input, at most 1/hz).
        """
        if self.health == "starting":
            self.health = "ok"
        self.loop = RateLoop(hz, self.stop, paced=paced)
        while not self.stop.is_set():
            step()
            self.beat()
            if not self.loop.wait():
                break

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until stopped (or timeout) for event-driven nodes."""
        if self.health == "starting":
            self.health = "ok"
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            self.beat()
            left = WAIT_BEAT_S if end is None else min(WAIT_BEAT_S, end - time.monotonic())
            if left <= 0 or self.stop.wait(left):
                return
