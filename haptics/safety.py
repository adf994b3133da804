"""Release rules (documented in docs/haptics.md).

Any of these releases the glove (LRAs off, torque off) within one cycle:
  force_cap       a finger's force above `force_cap_n` (10 N)
  force_rate      a force rising faster than `max_rate_n_per_s` (1500 N/s): not physical, a sensor fault
  stale_hand      no usable hand/{side}/current for `stale_s` (100 ms)
  glove_degraded  the glove bridge reports health "degraded" / "error"
  manual          `cdf haptics release`
  shutdown        the service is stopping
Each condition is tracked on its own, so one can never replace another:
force_cap / force_rate latch until every force of fresh hand data has been
below `rearm_below_n` for `rearm_s` (a gap in the data restarts that quiet
period); stale_hand and glove_degraded clear as soon as their condition
does; manual latches until `resume()`, which lifts only the manual release.
The side is released while any condition is active; the reason shown is
the most serious one (order of PRIORITY).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PRIORITY = ("shutdown", "manual", "force_cap", "force_rate", "glove_degraded", "stale_hand")
FORCE_LATCHES = ("force_cap", "force_rate")


@dataclass(frozen=True)
class SafetyConfig:
    force_cap_n: float = 10.0
    max_rate_n_per_s: float = 1500.0
    stale_s: float = 0.1
    rearm_s: float = 0.5
    rearm_below_n: float = 0.1


class SafetyMonitor:
    """Decides whether one side is released, and why.

    Methods that can raise a condition return its reason when it is newly
    raised (to publish a release event), else "".
    """

    def __init__(self, cfg: SafetyConfig = SafetyConfig()):
        self.cfg = cfg
        self.active: dict[str, str] = {}          # reason -> detail
        self._last_force: np.ndarray | None = None
        self._last_t = 0.0
        self._quiet_since: float | None = None

    @property
    def reason(self) -> str:
        """The most serious active condition; "" when not released."""
        return next((r for r in PRIORITY if r in self.active), "")

    @property
    def detail(self) -> str:
        return self.active.get(self.reason, "")

    @property
    def released(self) -> bool:
        return bool(self.active)

    def _raise(self, reason: str, detail: str) -> str:
        new = reason not in self.active
        self.active[reason] = detail
        return reason if new else ""

    def on_force(self, force: np.ndarray, t: float) -> str:
        """Check a fresh force sample (the hand data is not stale any more)."""
        self.active.pop("stale_hand", None)
        new = ""
        if np.any(force > self.cfg.force_cap_n):
            i = int(np.argmax(force))
            new = self._raise("force_cap", f"finger {i} at {force[i]:.2f} N > cap {self.cfg.force_cap_n} N")
        elif self._last_force is not None and t > self._last_t:
            rate = (force - self._last_force) / (t - self._last_t)
            if np.any(rate > self.cfg.max_rate_n_per_s):
                i = int(np.argmax(rate))
                new = self._raise("force_rate", f"finger {i} rising {rate[i]:.0f} N/s > "
                                                f"{self.cfg.max_rate_n_per_s:.0f} N/s")
        self._last_force, self._last_t = force.copy(), t
        if any(r in self.active for r in FORCE_LATCHES):
            if np.all(force < self.cfg.rearm_below_n):
                self._quiet_since = t if self._quiet_since is None else self._quiet_since
                if t - self._quiet_since >= self.cfg.rearm_s:
                    for r in FORCE_LATCHES:
                        self.active.pop(r, None)
                    self._quiet_since = None
            else:
                self._quiet_since = None
        return new

    def on_stale(self, age_s: float | None) -> str:
        if age_s is None or age_s > self.cfg.stale_s:
            self._quiet_since = None                # quiet must be seen on continuous fresh data
            self._last_force = None
            what = "no hand current yet" if age_s is None else f"hand current {age_s * 1000:.0f} ms old"
            return self._raise("stale_hand", what)
        return ""

    def on_glove_health(self, health: str) -> str:
        if health in ("degraded", "error"):
            return self._raise("glove_degraded", f"glove bridge health {health}")
        self.active.pop("glove_degraded", None)
        return ""

    def manual(self, detail: str = "operator") -> str:
        return self._raise("manual", detail)

    def force_release(self, reason: str, detail: str) -> str:
        """Raise `reason` directly (start-up, shutdown)."""
        return self._raise(reason, detail)

    def resume(self) -> None:
        """Lift a manual release; every other condition stays until it clears by its own rule."""
        self.active.pop("manual", None)
