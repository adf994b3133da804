"""Fingertip force per finger from hand/{side}/current.

force = max(0, I_filtered - baseline) / amps_per_newton, with the paper's
calibration 1 N = 65 mA by default, overridable per hand and motor.  The
current is low-pass filtered (first order, time constant `tau_s`, 8 ms by
default: a step reaches 63 % in 8 ms, so a 1.5 N contact crosses 1 N about
9 ms after the current does).  The motor used per finger is the one the
paper reads (the DIP / distal motor; RY-H2 has one motor per finger), the
hand registry's `force_motors` (cdf_fabric.hands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.hands import AMPS_PER_NEWTON, hand_spec


def finger_motor_index(hand: str) -> tuple[int, ...] | None:
    """0-based index into hand/{side}/current of the motor read per finger (the registry's
    `force_motors`); None for a hand without force motors or an unknown hand."""
    try:
        return hand_spec(hand).force_motors or None
    except KeyError:
        return None


@dataclass(frozen=True)
class ForceConfig:
    amps_per_newton: float = AMPS_PER_NEWTON
    per_motor_amps_per_newton: dict[str, dict[int, float]] = field(default_factory=dict)  # hand -> index -> A/N
    baseline_a: float = 0.0
    tau_s: float = 0.008


class ForceEstimator:
    """Filtered per-finger force of one side."""

    def __init__(self, cfg: ForceConfig = ForceConfig()):
        self.cfg = cfg
        self.force = np.zeros(5)
        self._filtered = np.zeros(5)
        self._last_t: float | None = None

    def update(self, hand: str, current: list[float], t: float) -> np.ndarray | None:
        """Feed one current message (time t in s); returns the filtered forces (N), None for unknown hands."""
        index = finger_motor_index(hand)
        if index is None or max(index) >= len(current):
            return None
        raw = np.array([abs(current[i]) for i in index])
        if self._last_t is None:
            self._filtered = raw
        else:
            dt = max(0.0, t - self._last_t)
            alpha = 1.0 - math.exp(-dt / self.cfg.tau_s) if self.cfg.tau_s > 0 else 1.0
            self._filtered = self._filtered + alpha * (raw - self._filtered)
        self._last_t = t
        overrides = self.cfg.per_motor_amps_per_newton.get(hand, {})
        scale = np.array([overrides.get(i, self.cfg.amps_per_newton) for i in index])
        self.force = np.maximum(0.0, self._filtered - self.cfg.baseline_a) / scale
        return self.force.copy()

    def reset(self) -> None:
        self._last_t = None
        self.force[:] = 0.0
