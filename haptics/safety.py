"""Release rules (documented in docs/haptics.md).

Any of these releases the glove (LRAs off, torque off) within one cycle:
  force_cap       a finger's force above `force_cap_n` (10 N)
  force_rate      a force rising faster than `max_rate_n_per_s` (1500 N/s): not physical, a sensor fault
  stale_hand      no hand/{side}/current for `stale_s` (100 ms)
  glove_degraded  the glove bridge reports health "degraded" / "error"
  manual          `cdf haptics release`
Releases for force_cap / force_rate latch until every force has been below
the first threshold for `rearm_s`; stale_hand and glove_degraded clear as
soon as the condition does; manual latches until `cdf haptics resume`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SafetyConfig:
    force_cap_n: float = 10.0
    max_rate_n_per_s: float = 1500.0
    stale_s: float = 0.1
    rearm_s: float = 0.5
    rearm_below_n: float = 0.1


class SafetyMonitor:
    """Decides whether one side is released, and why."""

    def __init__(self, cfg: SafetyConfig = SafetyConfig()):
        self.cfg = cfg
        self.reason = ""            # "" = not released
        self.detail = ""
        self._last_force: np.ndarray | None = None
        self._last_t = 0.0
        self._quiet_since: float | None = None

    @property
    def released(self) -> bool:
        return bool(self.reason)

    def _release(self, reason: str, detail: str) -> bool:
        """Set a release; True if this is a new release (to publish an event)."""
        if self.reason == reason:
            return False
        if self.reason == "manual":          # manual dominates until resumed
            return False
        self.reason, self.detail = reason, detail
        return True

    def on_force(self, force: np.ndarray, t: float) -> bool:
        """Check a new force sample; returns True when it causes a new release."""
        new = False
        if np.any(force > self.cfg.force_cap_n):
            i = int(np.argmax(force))
            new = self._release("force_cap", f"finger {i} at {force[i]:.2f} N > cap {self.cfg.force_cap_n} N")
        elif self._last_force is not None and t > self._last_t:
            rate = (force - self._last_force) / (t - self._last_t)
            if np.any(rate > self.cfg.max_rate_n_per_s):
                i = int(np.argmax(rate))
                new = self._release("force_rate", f"finger {i} rising {rate[i]:.0f} N/s > "
                                                  f"{self.cfg.max_rate_n_per_s:.0f} N/s")
        self._last_force, self._last_t = force.copy(), t
        if self.reason in ("force_cap", "force_rate"):
            if np.all(force < self.cfg.rearm_below_n):
                self._quiet_since = t if self._quiet_since is None else self._quiet_since
                if t - self._quiet_since >= self.cfg.rearm_s:
                    self.reason, self.detail, self._quiet_since = "", "", None
            else:
                self._quiet_since = None
        elif self.reason == "stale_hand":
            self.reason = self.detail = ""
        return new

    def on_stale(self, age_s: float | None) -> bool:
        if age_s is None or age_s > self.cfg.stale_s:
            what = "no hand current yet" if age_s is None else f"hand current {age_s * 1000:.0f} ms old"
            return self._release("stale_hand", what)
        return False

    def on_glove_health(self, health: str) -> bool:
        if health in ("degraded", "error"):
            return self._release("glove_degraded", f"glove bridge health {health}")
        if self.reason == "glove_degraded":
            self.reason = self.detail = ""
        return False

    def manual(self, detail: str = "operator") -> bool:
        new = self.reason != "manual"
        self.reason, self.detail = "manual", detail
        return new

    def force_release(self, reason: str, detail: str) -> None:
        """Release for `reason` whatever the current state (shutdown)."""
        self.reason, self.detail = reason, detail

    def resume(self) -> None:
        self.reason = self.detail = ""
        self._last_force = None
        self._quiet_since = None
