"""Force, Table I level, safety and outputs of one side, run by the service's worker thread only.

Nothing here is called from a Zenoh callback: the service queues inputs and
its worker calls `on_current`, `on_glove_health`, `tick`, `manual` and
`shutdown` one at a time, so there is no lock to hold while publishing.
A hand message only counts as fresh (refreshes the staleness clock) once
every step that uses it has succeeded; a step that raises is counted and
logged (the first at once, then at most one line per 10 s) and the message
is treated as if it had not arrived.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from cdf_fabric.messages import HandCurrent, HapticsCommand, HapticsRelease
from cdf_fabric.ratelog import RateLimitedLog

from .force import ForceEstimator
from .policy import LevelTracker, command_for, released_command
from .safety import SafetyMonitor

log = logging.getLogger(__name__)


class SideChannel:
    """One side of the haptics service; outputs go through `publish_command` and `publish_release`."""

    def __init__(self, side: str, cfg, publish_command: Callable[[HapticsCommand], object],
                 publish_release: Callable[[HapticsRelease], object], counters: Counter[str]):
        self.side = side
        self.cfg = cfg
        self.publish_command = publish_command
        self.publish_release = publish_release
        self.counters = counters
        self.estimator = ForceEstimator(cfg.force)
        self.levels = LevelTracker(cfg.policy)
        self.safety = SafetyMonitor(cfg.safety)
        self.current: HapticsCommand | None = None
        self.last_current_mono: float | None = None
        self.src_ns = 0
        self.errors = RateLimitedLog(log, logging.ERROR, period_s=10.0)
        # start released, silently: "no hand data yet" is the initial safe state, not a release event
        self.safety.force_release("stale_hand", "no hand current yet")
        self._announced = self.safety.reason

    # inputs (worker thread) -------------------------------------------------
    def on_current(self, msg: HandCurrent, recv_mono: float) -> None:
        """A hand/{side}/current message that arrived at recv_mono (monotonic s)."""
        try:
            force = self.estimator.update(msg.hand, msg.current, recv_mono)
            if force is None:
                self.counters[f"{self.side}_unsupported_hand"] += 1
                return
            self.safety.on_force(force, recv_mono)
            self.src_ns = msg.src_ns
            self._after_input(force)
            self.last_current_mono = recv_mono      # fresh only once every step using it succeeded
        except Exception as exc:  # a bug or an input we did not foresee: counted, logged, not fresh
            self._handler_error("hand current", exc)

    def on_glove_health(self, health: str) -> None:
        try:
            self.safety.on_glove_health(health)
            self._after_input(self.estimator.force)
        except Exception as exc:  # see on_current
            self._handler_error("glove status", exc)

    def tick(self, now: float) -> None:
        """Keepalive: staleness check, then re-publish the newest command."""
        try:
            age = None if self.last_current_mono is None else now - self.last_current_mono
            if self.safety.on_stale(age):
                self.src_ns = 0                     # a stale release derives from no measurement
            self._after_input(self.estimator.force)   # also ends waveforms held past their minimum
            self._publish(self.current)
        except Exception as exc:  # see on_current
            self._handler_error("keepalive", exc)

    def manual(self, release: bool, detail: str) -> str:
        """Manual release, or resume (which lifts a manual release only); returns the state."""
        if release:
            self.safety.manual(detail)
        else:
            self.safety.resume()
            self.estimator.reset()
            self.levels.reset()
            log.warning("haptics %s: resumed (%s)", self.side, detail)
        self._after_input(self.estimator.force)
        return self.safety.reason or "active"

    def shutdown(self) -> None:
        self.safety.force_release("shutdown", "haptics service stopping")
        self._after_input(self.estimator.force)

    # policy ------------------------------------------------------------------
    def _after_input(self, force: np.ndarray) -> None:
        reason = self.safety.reason
        if reason and reason != self._announced:
            self._announce(reason, self.safety.detail)
        elif not reason and self._announced:
            log.warning("haptics %s: active again (after %s)", self.side, self._announced)
        self._announced = reason
        self._evaluate(force)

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
            self.counters[f"{self.side}_changes"] += 1

    def _publish(self, cmd: HapticsCommand | None) -> None:
        if cmd is None:
            return
        cmd.src_ns = self.src_ns or time.time_ns()
        self.publish_command(cmd)

    def _announce(self, reason: str, detail: str) -> None:
        self.counters[f"{self.side}_release_{reason}"] += 1
        log.warning("haptics %s: RELEASE (%s) %s", self.side, reason, detail)
        self.publish_release(HapticsRelease(reason=reason, detail=detail[:256]))

    def _handler_error(self, what: str, exc: Exception) -> None:
        self.counters[f"{self.side}_handler_errors"] += 1
        self.errors("haptics %s: %s failed (%s: %s); treated as not received", self.side, what,
                    type(exc).__name__, exc, exc_info=self.errors.total == 0)


def _content(cmd: HapticsCommand) -> tuple:
    return (tuple(cmd.level), tuple(cmd.lra_mode), tuple(cmd.lra_gain), tuple(cmd.ff_mode),
            tuple(round(t, 2) for t in cmd.ff_tension), cmd.released, cmd.reason)
