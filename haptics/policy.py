"""Table I of the paper as a policy with hysteresis.

  force < 0.1 N          nothing
  0.1 N <= force < 0.5   LRA waveform 1
  0.5 N <= force < 1.0   LRA waveform 2
  force >= 1.0 N         cable force feedback (servo locks the cable at its
                         length at contact and adds tension, capped)
A level is entered at its threshold and left only below
threshold x (1 - hysteresis), so a force hovering at a threshold does not
chatter.  Thresholds, waveforms (mode, gain) and tension are per rig /
operator configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdf_fabric.caps import CAPS, FF_FOLLOW, FF_LOCK, FF_OFF, LRA_OFF, LRA_OFF_BYTE
from cdf_fabric.messages import HapticsCommand

__all__ = ["FF_FOLLOW", "FF_LOCK", "FF_OFF", "LRA_OFF", "LevelTracker", "PolicyConfig", "command_for",
           "released_command"]


@dataclass(frozen=True)
class PolicyConfig:
    thresholds_n: tuple[float, float, float] = (0.1, 0.5, 1.0)
    hysteresis: float = 0.15
    waveform1: tuple[int, int] = (0x01, 0x36)    # (mode, gain): the lab's "vibrate"
    waveform2: tuple[int, int] = (0x01, 0x7F)
    force_lra: tuple[int, int] = LRA_OFF         # LRA during cable force feedback (Table I: none)
    tension_gain: float = 1.0                    # N of cable tension per N above the force threshold
    tension_cap_n: float = CAPS.tension_n        # may be lowered, never raised past the core cap
    min_waveform_s: float = 0.06                 # a waveform, once started, plays at least this long

    def __post_init__(self) -> None:
        t = self.thresholds_n
        if not (0 < t[0] < t[1] < t[2]) or not 0 <= self.hysteresis < 1:
            raise ValueError(f"thresholds must increase and hysteresis be in [0, 1): {t}, {self.hysteresis}")
        if not 0.0 <= self.tension_cap_n <= CAPS.tension_n:
            raise ValueError(f"tension_cap_n must be in [0, {CAPS.tension_n}] N (cdf_fabric.caps), "
                             f"got {self.tension_cap_n}")
        for name in ("waveform1", "waveform2", "force_lra"):
            pair = getattr(self, name)
            if pair != LRA_OFF and CAPS.lra_pair(*pair) != tuple(pair):
                raise ValueError(f"{name} {pair} is outside the LRA caps (modes {sorted(CAPS.lra_modes)}, "
                                 f"gain <= 0x{CAPS.lra_gain:02X})")


class LevelTracker:
    """Table I level per finger, with hysteresis.

    A fast press crosses 0.1-1 N in a few milliseconds; so that the operator
    still feels the contact (and a glove polled at its own pace still sees
    it), a waveform that started keeps playing for `min_waveform_s` even when
    the level has already moved on to cable force feedback.
    """

    def __init__(self, cfg: PolicyConfig = PolicyConfig()):
        self.cfg = cfg
        self.level = np.zeros(5, dtype=int)
        self._up = np.asarray(cfg.thresholds_n)
        self._down = self._up * (1.0 - cfg.hysteresis)
        self.held_wave = np.zeros(5, dtype=int)       # 1 or 2 while a waveform is being held
        self.hold_until = np.zeros(5)

    def lra_levels(self, now: float) -> np.ndarray:
        """The waveform to play per finger (0 none, 1, 2), holding started waveforms for min_waveform_s."""
        out = np.where((self.level == 1) | (self.level == 2), self.level, 0)
        for i in range(5):
            if out[i]:
                if self.held_wave[i] != out[i]:
                    self.held_wave[i] = out[i]
                    self.hold_until[i] = now + self.cfg.min_waveform_s
            elif self.held_wave[i] and now < self.hold_until[i] and self.level[i] == 3:
                out[i] = self.held_wave[i]
            else:
                self.held_wave[i] = 0
        return out

    def update(self, force: np.ndarray) -> np.ndarray:
        up = (force[:, None] >= self._up[None, :]).sum(axis=1)
        down = (force[:, None] >= self._down[None, :]).sum(axis=1)
        self.level = np.where(up > self.level, up, np.where(down < self.level, down, self.level))
        return self.level.copy()

    def reset(self) -> None:
        self.level[:] = 0
        self.held_wave[:] = 0


def command_for(levels: np.ndarray, force: np.ndarray, cfg: PolicyConfig,
                waves: np.ndarray | None = None) -> HapticsCommand:
    """The haptics command for per-finger levels (not released); `waves` overrides the LRA per finger."""
    lra = [LRA_OFF] * 6
    ff_mode, tension = [], []
    for i, level in enumerate(levels):
        lra[i] = {0: LRA_OFF, 1: cfg.waveform1, 2: cfg.waveform2, 3: cfg.force_lra}[int(level)]
        if waves is not None and waves[i]:
            lra[i] = cfg.waveform1 if waves[i] == 1 else cfg.waveform2
        if level == 3:
            ff_mode.append(FF_LOCK)
            tension.append(float(min(cfg.tension_cap_n, max(0.0, cfg.tension_gain * (force[i] - cfg.thresholds_n[2])))))
        else:
            ff_mode.append(FF_FOLLOW)
            tension.append(0.0)
    return HapticsCommand(level=[int(x) for x in levels], lra_mode=[m for m, _ in lra], lra_gain=[g for _, g in lra],
                          ff_mode=ff_mode, ff_tension=tension, force=[float(min(100.0, f)) for f in force],
                          released=False, reason="")


def released_command(reason: str, force: np.ndarray) -> HapticsCommand:
    """Safe state: every LRA off, every servo off (torque off, cables relaxed)."""
    return HapticsCommand(level=[0] * 5, lra_mode=[LRA_OFF_BYTE] * 6, lra_gain=[LRA_OFF_BYTE] * 6, ff_mode=[FF_OFF] * 5,
                          ff_tension=[0.0] * 5, force=[float(min(100.0, max(0.0, f))) for f in force],
                          released=True, reason=reason)
