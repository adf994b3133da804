"""`cdf glove`: the glove bridge node.

Each cycle, back to back at the pace of the line and the board: read the 21
position words, turn them into 20 joint angles (kinematics + calibration,
compiled: cycle_model.py), publish glove/{side}/joints, apply the newest
haptics command (LRAs, servo follow / lock / off).  Servo targets are written
when a mode changes at once, when they change at most at `follow_hz`, and on
refresh; LRA words only on change.  glove/{side}/raw and glove/{side}/servo
(no consumer needs them at the board rate) are published at `aux_hz`, and
servo also right after every write to the board.

Safety: a haptics command older than `haptics_timeout_s` (200 ms) or queued
over 300 ms on the way (cdf_fabric.lag), a command that says released, a board that failed `degraded_after`
consecutive cycles, and shutdown all put the glove in the safe state: LRAs
off, torque off (cables relaxed).  Without any haptics service the glove is
a pure measuring device with its servos limp.
"""

from __future__ import annotations

import logging
import time
from typing import Protocol

import numpy as np

from cdf_fabric.caps import CAPS, FF_FOLLOW, FF_LOCK, FF_OFF, LRA_OFF_WORD
from cdf_fabric.errors import ConfigError, DeviceError
from cdf_fabric.lag import MAX_QUEUE_S
from cdf_fabric.messages import GloveJoints, GloveRaw, GloveServo, HapticsCommand
from cdf_fabric.node import Node
from cdf_fabric.pubsub import Latest
from cdf_fabric.streams import GLOVE_JOINTS, GLOVE_RAW, GLOVE_SERVO, HAPTICS_COMMAND

from .board import GloveBoard
from .cable import CableFollower
from .calibration import GloveCalibration, load_calibration
from .config import GloveBridgeConfig
from .cycle_model import CycleModel
from .kinematics import counts_from_words
from .outputs import Outputs, targets_due
from .registers import SERVO_TICKS_PER_TURN, SERVO_WORDS, WORD_OFFSET

log = logging.getLogger(__name__)


class Guard(Protocol):
    """What the bridge tells its guardian (guardian.GuardianHandle)."""

    def arm(self) -> None: ...
    def disarm(self) -> None: ...

TICK_RAD = 2 * np.pi / SERVO_TICKS_PER_TURN


class GloveBridge:
    """Board + models + fabric for one glove; `step()` is one cycle."""

    def __init__(self, cfg: GloveBridgeConfig, node: Node, board: GloveBoard):
        self.cfg = cfg
        self.node = node
        self.board = board
        self.calibration = (load_calibration(cfg.calibration_file) if cfg.calibration_file
                            else GloveCalibration(side=cfg.side))
        if cfg.calibration_file and self.calibration.side not in ("", cfg.side):
            raise ConfigError(f"{cfg.calibration_file} calibrates the {self.calibration.side} glove, "
                              f"not the {cfg.side} one")
        self.calib_hash = self.calibration.hash if cfg.calibration_file else ""
        self.cable_calibrated = self.calibration.cable is not None
        self.model = CycleModel(cfg.kinematics, self.calibration)
        self.follower = CableFollower(cfg.cable, self.calibration.cable)
        self.haptics = Latest(max_queue_s=MAX_QUEUE_S)   # a command that queued that long on the way is stale too
        self.pub_raw = node.publisher(GLOVE_RAW)
        self.pub_joints = node.publisher(GLOVE_JOINTS)
        self.pub_servo = node.publisher(GLOVE_SERVO)
        node.subscribe(HAPTICS_COMMAND.key(cfg.side), self.haptics, spec=HAPTICS_COMMAND, single_producer=True)
        self.servo_zero_raw: list[int] | None = None
        self.lock_ticks = [0] * 5
        self.modes = [FF_OFF] * 5
        self.out = Outputs()
        self.safe = True
        self.guardian: Guard | None = None     # armed while anything is torqued or playing
        self._armed = False
        self._follow_period = 1.0 / cfg.follow_hz
        self._aux_period = 1.0 / cfg.aux_hz
        self._aux_due = 0.0
        self._follow: list[int] = [0] * 5
        self._follow_at = -1.0
        self._cached: tuple = (None, None, None)
        self._sw_us: list[float] = []
        self._sw_cpu_us: list[float] = []
        node.extra_counters = lambda: {**{f"board_{k}": v for k, v in board.counters.items()},
                                       **({"late_commands": self.haptics.late} if self.haptics.late else {})}
        node.extra_stats = self._stats

    def _stats(self) -> dict[str, float]:
        if not self._sw_us:
            return {}
        wall, cpu = np.asarray(self._sw_us[-2000:]), np.asarray(self._sw_cpu_us[-2000:])
        return {"software_p50_us": float(np.percentile(wall, 50)), "software_p99_us": float(np.percentile(wall, 99)),
                "software_cpu_p50_us": float(np.percentile(cpu, 50)),
                "software_cpu_p99_us": float(np.percentile(cpu, 99))}

    # servo zero ------------------------------------------------------------
    def learn_servo_zero(self) -> None:
        """Servo targets are raw ticks but reads are relative: learn each servo's zero (0x0080 + 0x0001)."""
        raw, _, _ = self.board.read_servo_raw()
        words = self.board.read_positions()
        self.servo_zero_raw = [int(r) - (words[w] - WORD_OFFSET) for r, w in zip(raw, SERVO_WORDS, strict=True)]

    # one cycle -------------------------------------------------------------
    def step(self) -> None:
        try:
            if self.servo_zero_raw is None:
                self.learn_servo_zero()
            words = self.board.read_positions()
        except DeviceError as exc:
            self._cycle_failed(exc)
            return
        t_ns = time.time_ns()
        t0, c0 = time.perf_counter(), time.thread_time()
        counts = counts_from_words(words)
        angles = self.model.angles(counts)
        self.pub_joints.put(GloveJoints(angles=angles, calib_hash=self.calib_hash, src_ns=t_ns))
        targets, torque, lra = self._outputs(angles)
        zero = self.servo_zero_raw
        assert zero is not None
        servo_counts = [counts[w] for w in SERVO_WORDS]
        software_s, software_cpu_s = time.perf_counter() - t0, time.thread_time() - c0
        try:
            wrote = self._write(targets, torque, lra, [z + c for z, c in zip(zero, servo_counts, strict=True)])
        except DeviceError as exc:
            self._cycle_failed(exc)
            return
        t1, c1 = time.perf_counter(), time.thread_time()
        if self.node.health == "degraded":
            log.warning("glove %s: board answering again", self.cfg.side)
        self.node.set_health("ok")
        now = time.monotonic()
        aux = now >= self._aux_due
        if aux:
            due = self._aux_due + self._aux_period
            self._aux_due = due if due > now else now + self._aux_period
            self.pub_raw.put(GloveRaw(words=words, src_ns=t_ns))
        if aux or wrote:
            measured = [c * TICK_RAD for c in servo_counts]
            target_rel = [(t - z) * TICK_RAD if t is not None else m
                          for t, z, m in zip(targets, zero, measured, strict=True)]
            self.pub_servo.put(GloveServo(position=measured, target=target_rel, mode=list(self.modes),
                                          torque=torque, src_ns=t_ns))
        # software time of the cycle, wall and CPU: everything but the bus transactions
        self._sw_us.append((software_s + time.perf_counter() - t1) * 1e6)
        self._sw_cpu_us.append((software_cpu_s + time.thread_time() - c1) * 1e6)
        if len(self._sw_us) > 4000:
            del self._sw_us[:2000]
            del self._sw_cpu_us[:2000]

    def _cycle_failed(self, exc: DeviceError) -> None:
        self.node.counters["cycle_failures"] += 1
        if self.board.consecutive_failures >= self.cfg.degraded_after and self.node.health != "degraded":
            log.error("glove %s degraded after %d failed cycles: %s", self.cfg.side,
                      self.board.consecutive_failures, exc)
            self.node.set_health("degraded")
            self.node.publish_status()
        if self.node.health == "degraded" and not self.safe:
            self.safe = self.board.safe_state() or self.safe
            self._arm(not self.safe)
            self.modes = [FF_OFF] * 5
            self.out = Outputs()
            self._cached = (None, None, None)
        self.node.stop.wait(self.cfg.failure_pause_s)    # a missing port fails at once: no busy loop

    def _outputs(self, angles: list[float]):
        """Servo targets (raw, None = not driven), torque words and LRA words for this cycle.

        Whatever the command asks, tension, PWM and LRA bytes are clamped to
        the core caps (cdf_fabric.caps) here; each clamp is counted.
        """
        stamped = self.haptics.get(self.cfg.haptics_timeout_s)
        cmd: HapticsCommand | None = stamped.msg if stamped is not None else None  # type: ignore[assignment]
        if cmd is None or cmd.released or self.node.health == "degraded":
            if cmd is None and any(m != FF_OFF for m in self.modes):
                self.node.counters["stale_command_releases"] += 1
            self.modes = [FF_OFF] * 5
            self._cached = (None, None, None)
            return [None] * 5, [0] * 5, [LRA_OFF_WORD] * 6
        assert self.servo_zero_raw is not None
        follow_ticks = self._follow_ticks(cmd, angles)
        if cmd is self._cached[0] and follow_ticks is self._cached[1]:
            return self._cached[2]        # same command, same cable targets: same outputs (clamps counted once)
        targets: list[int | None] = []
        torque: list[int] = []
        for i in range(5):
            mode = cmd.ff_mode[i]
            if mode == FF_LOCK and self.modes[i] != FF_LOCK:
                self.lock_ticks[i] = follow_ticks[i]       # cable length at contact
            self.modes[i] = mode
            if mode == FF_OFF:
                targets.append(None)
                torque.append(0)
                continue
            if mode == FF_FOLLOW:
                rel = follow_ticks[i]
                pwm = self.cfg.torque_pwm if self.cable_calibrated else self.cfg.uncalibrated_follow_pwm
            else:
                tension = CAPS.tension(cmd.ff_tension[i])
                if tension != cmd.ff_tension[i]:
                    self.node.counters["capped_tension"] += 1
                rel = self.lock_ticks[i] - self.cfg.tension_ticks_per_n * tension
                pwm = self.cfg.torque_pwm
            targets.append(int(self.servo_zero_raw[i] + rel))
            torque.append(CAPS.pwm_word(pwm))
        lra = [CAPS.lra_word(m, g) for m, g in zip(cmd.lra_mode, cmd.lra_gain, strict=True)]
        asked = [((m & 0xFF) << 8) | (g & 0xFF) for m, g in zip(cmd.lra_mode, cmd.lra_gain, strict=True)]
        if lra != asked:
            self.node.counters["capped_lra"] += 1
        self._cached = (cmd, follow_ticks, (targets, torque, lra))
        return targets, torque, lra

    def _follow_ticks(self, cmd: HapticsCommand, angles: list[float]) -> list[int]:
        """Cable-following servo ticks, computed at `follow_hz` (targets are written no faster) and at once
        when a mode changes (a lock takes the cable length at contact)."""
        now = time.monotonic()
        if not any(cmd.ff_mode):
            return self._follow
        if now - self._follow_at >= self._follow_period or cmd.ff_mode != self.modes:
            self._follow = self.follower.servo_ticks(angles)
            self._follow_at = now
        return self._follow

    def _write(self, targets: list[int | None], torque: list[int], lra: list[int], held: list[int]) -> bool:
        """Write what changed; True if anything was written.  `held`: raw ticks where each servo is now.

        0x0002 turns every servo on, so it is written only when a driven
        finger needs a new target: at once when a finger's mode changed, at
        most at `follow_hz` when a target moved, and on refresh.  Undriven
        fingers get their own position as target, and the torque words
        follow at once.
        """
        now = time.monotonic()
        refresh = now - self.out.written_at > self.cfg.refresh_s
        driven = [t is not None for t in targets]
        any_driven = any(driven)
        hot = any_driven or any(w != LRA_OFF_WORD for w in lra)
        if hot:
            self._arm(True)              # before anything is switched on
        mixed = any_driven and not all(driven)
        wrote = False
        if any_driven and (refresh or targets_due(targets, self.modes, self.out, now, self._follow_period)):
            self.out.targets = None
            wrote = True
            try:
                # a lost echo is not retried: the torque words must follow without delay
                self.board.write_servo_targets([t if t is not None else h for t, h in zip(targets, held, strict=True)],
                                               retries=0 if mixed else None)
                self.out.targets, self.out.modes, self.out.targets_at = list(targets), list(self.modes), now
            finally:
                if mixed or torque != self.out.torque or refresh:
                    self.out.torque = None
                    self.board.write_torque(torque)
                    self.out.torque = list(torque)
        elif refresh or torque != self.out.torque:
            self.out.torque = None
            wrote = True
            self.board.write_torque(torque)
            self.out.torque = list(torque)
        if self.out.targets is not None:
            self.out.targets = [w if d else None for w, d in zip(self.out.targets, driven, strict=True)]
        if refresh or lra != self.out.lra:
            wrote = True
            self.board.write_lra_words(lra)
            self.out.lra = list(lra)
        if refresh:
            self.out.written_at = now
        self.safe = not hot
        if self.safe:
            self._arm(False)             # after the safe state was acknowledged
        return wrote

    def _arm(self, on: bool) -> None:
        if self.guardian is None or on == self._armed:
            return
        if on and self.node.heartbeat is not None:
            self.node.heartbeat.beat(force=True)   # the guardian must not judge an old beat
        (self.guardian.arm if on else self.guardian.disarm)()
        self._armed = on

    def shutdown(self) -> None:
        """Leave the glove safe: LRAs off, torque off."""
        if self.board.connected:
            self.safe = self.board.safe_state()
        if self.safe:
            self._arm(False)
