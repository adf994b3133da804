"""`cdf haptics [--side left|right|both]`: the haptics service.

Event driven for latency: each hand/{side}/current message is turned into a
force, a Table I level and a command right in the subscriber callback, and
the command is published at once when it changes.  A 50 Hz keepalive thread
re-publishes the newest command (the glove bridge releases when it stops
hearing one) and applies the staleness rule.  Manual release / resume come
through the `haptics/control` queryable (`cdf haptics release`).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from cdf_fabric.messages import HandCurrent, HapticsCommand, HapticsRelease, NodeStatus
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS, SIDES

from .force import ForceConfig, ForceEstimator
from .policy import LevelTracker, PolicyConfig, command_for, released_command
from .safety import SafetyConfig, SafetyMonitor

log = logging.getLogger(__name__)
CONTROL_KEY = "haptics/control"


@dataclass
class HapticsConfig:
    side: str = "both"
    keepalive_hz: float = 50.0
    force: ForceConfig = field(default_factory=ForceConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)


class SideChannel:
    """Force, level, safety and publishing of one side."""

    def __init__(self, side: str, cfg: HapticsConfig, node: Node):
        self.side = side
        self.cfg = cfg
        self.node = node
        self.estimator = ForceEstimator(cfg.force)
        self.levels = LevelTracker(cfg.policy)
        self.safety = SafetyMonitor(cfg.safety)
        self.pub = node.publisher(HAPTICS_COMMAND, side)
        self.pub_release = node.publisher(HAPTICS_RELEASE, side)
        self.lock = threading.Lock()
        self.current: HapticsCommand | None = None
        self.last_current_mono: float | None = None
        self.src_ns = 0
        # start released, silently: "no hand data yet" is the initial safe state, not a release event
        self.safety.force_release("stale_hand", "no hand current yet")

    # inputs ------------------------------------------------------------------
    def on_current(self, msg: HandCurrent, key: str, recv_ns: int) -> None:
        now = time.monotonic()
        with self.lock:
            self.last_current_mono = now
            self.src_ns = msg.src_ns
            force = self.estimator.update(msg.hand, msg.current, now)
            if force is None:
                self.node.counters[f"{self.side}_unsupported_hand"] += 1
                return
            if self.safety.on_force(force, now):
                self._announce()
            self._evaluate(force)

    def on_glove_status(self, msg: NodeStatus, key: str, recv_ns: int) -> None:
        with self.lock:
            if self.safety.on_glove_health(msg.health):
                self._announce()
                self._evaluate(self.estimator.force)

    def tick(self) -> None:
        """Keepalive: staleness check, then re-publish the newest command."""
        with self.lock:
            age = None if self.last_current_mono is None else time.monotonic() - self.last_current_mono
            if self.safety.on_stale(age):
                self._announce()
                self._evaluate(self.estimator.force)
            self._evaluate(self.estimator.force)     # also ends waveforms held past their minimum
            self._publish(self.current)

    def manual(self, release: bool, detail: str) -> str:
        with self.lock:
            if release:
                if self.safety.manual(detail):
                    self._announce()
            else:
                self.safety.resume()
                self.estimator.reset()
                self.levels.reset()
                log.warning("haptics %s: resumed (%s)", self.side, detail)
            self._evaluate(self.estimator.force)
            return self.safety.reason or "active"

    def shutdown(self) -> None:
        with self.lock:
            self.safety.force_release("shutdown", "haptics service stopping")
            self._announce()
            self._evaluate(self.estimator.force)

    # policy ------------------------------------------------------------------
    def _evaluate(self, force: np.ndarray) -> None:
        if self.safety.released:
            self.levels.reset()
            cmd = released_command(self.safety.reason, force)
        else:
            levels = self.levels.update(force)
            cmd = command_for(levels, force, self.cfg.policy, self.levels.lra_levels(time.monotonic()))
        if self.current is None or _content(cmd) != _content(self.current):
            self.current = cmd
            self._publish(cmd)
            self.node.counters[f"{self.side}_changes"] += 1

    def _publish(self, cmd: HapticsCommand | None) -> None:
        if cmd is None:
            return
        cmd.src_ns = self.src_ns or time.time_ns()
        self.pub.put(cmd)

    def _announce(self) -> None:
        reason, detail = self.safety.reason, self.safety.detail
        self.node.counters[f"{self.side}_release_{reason}"] += 1
        log.warning("haptics %s: RELEASE (%s) %s", self.side, reason, detail)
        self.pub_release.put(HapticsRelease(reason=reason, detail=detail[:256]))


def _content(cmd: HapticsCommand) -> tuple:
    return (tuple(cmd.level), tuple(cmd.lra_mode), tuple(cmd.lra_gain), tuple(cmd.ff_mode),
            tuple(round(t, 2) for t in cmd.ff_tension), cmd.released, cmd.reason)


def _parse_params(text: str) -> dict[str, str]:
    out = {}
    for part in text.replace("&", ";").split(";"):
        key, _, value = part.partition("=")
        if key:
            out[key] = value
    return out


def run_haptics(cfg: HapticsConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the haptics service until SIGINT/SIGTERM; the last word to the glove is a release."""
    sides = SIDES if cfg.side == "both" else (cfg.side,)
    digest = config_hash({"policy": cfg.policy.__dict__, "safety": cfg.safety.__dict__, "force": cfg.force.__dict__})
    with Node(NodeIdentity("haptics", cfg.side), zenoh_cfg, config_digest=digest) as node:
        channels = {side: SideChannel(side, cfg, node) for side in sides}
        for side, ch in channels.items():
            node.subscribe(HAND_CURRENT.key(side), ch.on_current, spec=HAND_CURRENT)
            node.subscribe(NODE_STATUS.key(side, "glove"), ch.on_glove_status, spec=NODE_STATUS)

        def on_query(query: zenoh.Query) -> None:
            params = _parse_params(str(query.parameters))
            action = params.get("action", "")
            targets = [s for s in sides if params.get("side", "both") in ("both", s)]
            if action not in ("release", "resume") or not targets:
                query.reply(CONTROL_KEY, f"error: action must be release|resume and side one of {sides}".encode())
                return
            states = {s: channels[s].manual(action == "release", params.get("detail", "cdf haptics")) for s in targets}
            query.reply(CONTROL_KEY, (", ".join(f"{s}: {st}" for s, st in states.items())).encode())

        queryable = node.queryable(CONTROL_KEY, on_query)
        print(f"cdf haptics: running for {', '.join(sides)}", flush=True)

        def keepalive() -> None:
            for ch in channels.values():
                ch.tick()

        try:
            node.run_loop(cfg.keepalive_hz, keepalive)
        finally:
            queryable.undeclare()
            for ch in channels.values():   # leave every glove released
                ch.shutdown()
    return 0


def send_control(zenoh_cfg: ZenohConfig, action: str, side: str, detail: str, timeout_s: float = 2.0) -> tuple[int, str]:
    """Ask the running haptics service(s) to release or resume; returns (exit code, text)."""
    from cdf_fabric.session import open_session

    session = open_session(zenoh_cfg)
    try:
        replies = session.get(f"{CONTROL_KEY}?action={action};side={side};detail={detail}", timeout=timeout_s)
        texts = []
        for reply in replies:
            if reply.ok is not None:
                texts.append(reply.ok.payload.to_bytes().decode(errors="replace"))
    finally:
        session.close()
    if not texts:
        return 1, "no haptics service answered on haptics/control (is `cdf haptics` running in this namespace?)"
    return (1 if any(t.startswith("error") for t in texts) else 0), "; ".join(texts)
