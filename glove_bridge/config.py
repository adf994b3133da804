"""Typed settings of one glove bridge (`cdf glove`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from cdf_fabric.caps import CAPS
from cdf_fabric.errors import ConfigError

from .board import BoardConfig
from .cable import CableConfig
from .kinematics import KinematicsConfig


@dataclass
class GloveBridgeConfig:
    """Settings of one glove bridge.

    rate_hz: cycle rate cap; 0 = none, the loop runs back to back at the line's pace (~600 cycles/s
      at 500 kbaud with the servo targets written at follow_hz).
    follow_hz: servo targets that changed (follow mode, a new lock tension) are written at most this
      often; a mode change is written at once.
    aux_hz: publish rate of glove/{side}/raw and glove/{side}/servo (servo also after every board write).
    failure_pause_s: pause after a failed cycle (a missing port fails at once: no busy loop).
    haptics_timeout_s: a haptics command older than this releases (safe state).
    degraded_after: consecutive failed cycles before health = degraded.
    torque_pwm: PWM torque limit written for servos that are driven (at most the core cap).
    uncalibrated_follow_pwm: PWM in follow mode while the calibration has no cable fit.
    tension_ticks_per_n: extra cable retraction per newton of requested tension in lock mode.
    refresh_s: re-send LRA and torque words at least this often (a board reset loses them).
    open_wait_s: how long to wait for the port at start-up.
    guardian_timeout_s: the guardian makes the glove safe when the loop's heartbeat is older than this.
    """

    side: str
    board: BoardConfig
    calibration_file: str | None = None
    rate_hz: float = 0.0
    follow_hz: float = 100.0
    aux_hz: float = 100.0
    failure_pause_s: float = 0.002
    haptics_timeout_s: float = 0.2
    degraded_after: int = 5
    torque_pwm: int = CAPS.pwm
    uncalibrated_follow_pwm: int = 150
    tension_ticks_per_n: float = 40.0
    refresh_s: float = 1.0
    open_wait_s: float = 5.0
    guardian_timeout_s: float = 0.1
    kinematics: KinematicsConfig = field(default_factory=KinematicsConfig)
    cable: CableConfig = field(default_factory=CableConfig)


    def __post_init__(self) -> None:
        for name in ("torque_pwm", "uncalibrated_follow_pwm"):
            if not 0 < getattr(self, name) <= CAPS.pwm:
                raise ConfigError(f"{name} must be in 1..{CAPS.pwm} (cdf_fabric.caps), got {getattr(self, name)}")
        for name in ("follow_hz", "aux_hz"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        if not self.rate_hz >= 0:
            raise ConfigError(f"rate_hz must be >= 0 (0 = no cap), got {self.rate_hz}")
