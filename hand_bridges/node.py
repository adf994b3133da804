"""`cdf hand ry-h2|ry-h1|shadow|shadow-sim --side left|right [--port PATH]`: the hand bridge node.

`shadow` drives the Shadow-class hand of a running `cdf sim` (world_link.py);
`shadow-sim` is no hand at all (its state is its own target, marked simulated).

The loop is driven by the glove: a new glove/{side}/joints sample starts the
next bus cycle at once when the bus is free, cycles run back to back while
samples come faster than a cycle, and without samples a cycle still runs
every 1/rate (a hold).  A sample that arrives mid-cycle updates the frames not
yet written in that cycle (the driver writes a cycle in groups), so each motor
gets the newest target.

Each cycle: take the newest glove/{side}/joints (if fresh), retarget, smooth
(bounded velocity and acceleration, which also bounds the step per cycle),
clamp to joint limits, command every motor, read every reply, publish
hand/{side}/command, hand/{side}/state and hand/{side}/current.

Safety: glove data older than `stale_s` (200 ms), or that waited longer than
300 ms in a queue on the way (cdf_fabric.lag; no clock sync needed) -> hold the current
position with `hold_current_limit`; invalid input never reaches here (the
subscription drops it); a motor reporting a fault stops being driven (it is
only read) and the fault is logged and counted until cleared.  Latched faults
are never cleared by the bridge on its own (a restart after a crash must not
clear an over-current again): only `cdf hand ... --clear-faults` clears them,
once at start, and says so in the log.  A motor that misses a reply keeps its
last current and pressure for `reply_hold_s` (readings.py), so one lost reply
is not reported as the end of a contact.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.errors import DeviceError
from cdf_fabric.hands import AMPS_PER_NEWTON, hand_spec
from cdf_fabric.lag import MAX_QUEUE_S
from cdf_fabric.messages import GloveJoints, HandCommand, HandCurrent, HandState
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.pubsub import Latest
from cdf_fabric.ratelog import RateLimitedLog
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import GLOVE_JOINTS, HAND_COMMAND, HAND_CURRENT, HAND_STATE

from .driver import DriverConfig, HandDriver, status_codes
from .models import HandModel, hand_model
from .readings import MotorReadings
from .retarget import load_retargeter
from .ruiyan import FAULT_STATUSES, PRESSURE_COUNTS_PER_N, STATUS_TEXT, Status
from .smoothing import SmoothingConfig, TargetSmoother
from .transport import HandTransport, SerialConfig, SerialTransport
from .world_link import WorldLink

log = logging.getLogger(__name__)
LATENCY_WINDOW = 10_000     # glove sample -> first frame written, the last N (bench/e2e.py wants >= 5000)


class GloveSamples(Latest):
    """The newest glove sample, and an event that wakes the loop when one arrives."""

    def __init__(self, max_queue_s: float | None = None) -> None:
        super().__init__(max_queue_s)
        self._new = threading.Event()

    def __call__(self, msg, key: str, recv_ns: int) -> None:
        super().__call__(msg, key, recv_ns)
        self._new.set()                  # never blocks: safe inside the Zenoh callback

    def wait_new(self, timeout_s: float) -> bool:
        """Block until a sample arrived since the last call (True) or timeout_s passed (False)."""
        got = self._new.wait(timeout_s)
        self._new.clear()                # before the loop reads the sample: a later one sets it again
        return got


@dataclass
class HandBridgeConfig:
    """Settings of one hand bridge.

    velocity: the 0xAA velocity word (0.001 stroke/s; the lab uses 3000).
    current_limit / hold_current_limit: current limit words while following / holding.
    current_unit_a: amperes per reply current count (sources say 0.001 or 0.01).
    newton_per_amp: force estimate; default 1 N = 65 mA (paper); per motor override in force_scale.
    velocity_unit: position counts/s per reply velocity count.
    reply_hold_s: a motor that missed its reply keeps its last current and pressure this long
      (then 0: unknown; its velocity is 0 at once); no longer than haptics' stale-hand window (100 ms), so a silent motor
      releases the cable as fast as a silent bridge does.
    """

    hand: str
    side: str
    port: str | None = None
    baud: int = 460_800
    rate_hz: float = 200.0              # hold / keepalive rate without glove samples; samples drive faster
    stale_s: float = 0.2
    velocity: int = 3000
    current_limit: int = 1000
    hold_current_limit: int = 300
    current_unit_a: float = 0.001
    newton_per_amp: float = 1.0 / AMPS_PER_NEWTON
    velocity_unit: float = 10.0
    reply_hold_s: float = 0.1
    sixteen_motors: bool = False
    retarget_file: str | None = None
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    force_scale: dict[int, float] = field(default_factory=dict)
    clear_faults: bool = False          # --clear-faults: clear latched motor faults once, at start


class HandBridge:
    """Glove joints in, hand commands out, hand state published; `step()` is one cycle."""

    def __init__(self, cfg: HandBridgeConfig, node: Node, driver: HandDriver | None):
        self.cfg = cfg
        self.node = node
        self.driver = driver
        self.model: HandModel = hand_model(cfg.hand, cfg.sixteen_motors)
        self.retarget = load_retargeter(self.model, cfg.side, cfg.retarget_file)
        self.smoother = TargetSmoother(len(self.model.joints), cfg.smoothing)
        self.glove = GloveSamples(max_queue_s=MAX_QUEUE_S)   # a sample that queued that long on the way is stale too
        node.subscribe(GLOVE_JOINTS.key(cfg.side), self.glove, spec=GLOVE_JOINTS, single_producer=True)
        self.pub_command = node.publisher(HAND_COMMAND)
        self.pub_state = node.publisher(HAND_STATE)
        self.pub_current = node.publisher(HAND_CURRENT)
        # a hand whose bus is the simulated world (the Shadow): targets to `cdf sim`, measured joints back
        self.world = WorldLink(node, cfg.side, self.model) if hand_spec(cfg.hand).bus == "sim" else None
        self._world_log = RateLimitedLog(log)
        self._created = time.monotonic()
        self._world_resets = 0
        n = len(self.model.joints)
        self.measured = np.zeros(n)          # joint space (rad)
        self.motor_position = np.zeros(n)
        self.readings = MotorReadings(n, cfg.reply_hold_s)   # a missed reply keeps the motor's last reading
        self.faulted: set[int] = set()
        self.holding = True
        self._last = time.perf_counter()
        self._src_ns = 0                     # src_ns of the glove sample the target derives from (0: none)
        self._used: object | None = None     # the glove sample used last cycle, to tell fresh from reused
        self._refreshed: np.ndarray | None = None   # joint target of a sample taken mid-cycle
        self._cycle_target: np.ndarray | None = None   # the joint target a bus cycle started with
        self.latency_us: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self._stats_lock = threading.Lock()  # the status thread reads what the loop appends
        self.started = driver is None and self.world is None   # a bus or a world is read before it is driven
        self._bus_log = RateLimitedLog(log)
        if driver is not None:
            driver_counters = driver.counters
            node.extra_counters = lambda: {**{f"bus_{k}": v for k, v in driver_counters.items()},
                                           **{f"bus_{k}": v for k, v in driver.transport.counters().items()},
                                           **({"held_readings": self.readings.held} if self.readings.held else {}),
                                           **({"late_glove_samples": self.glove.late} if self.glove.late else {})}

    def start(self) -> None:
        """Read every motor once so holding starts where the hand is; latched faults stay unless asked.

        A world hand (the simulated Shadow) starts from its first world reading; until one arrives
        nothing is commanded (a restarted bridge must not open a bent hand)."""
        if self.world is not None:
            reading = self.world.reading()
            if reading is None:
                if time.monotonic() - self._created > 1.0:   # a world takes a moment to answer a new bridge
                    self._no_world()
                return
            self.measured = reading.position
            self.smoother.reset(self.measured)
            self._world_resets = reading.resets
            self._last = time.perf_counter()     # the smoother's first step is one cycle, not the wait
            self.started = True
            return
        if self.driver is None:
            return
        statuses = self._read_all()
        latched = {m: code for m, code in zip(self.model.motor_ids, statuses, strict=True) if code in FAULT_STATUSES}
        if latched and self.cfg.clear_faults:
            text = ", ".join(f"motor {m} {STATUS_TEXT[c]}" for m, c in sorted(latched.items()))
            log.warning("%s %s: clearing latched faults at start (--clear-faults): %s", self.cfg.hand,
                        self.cfg.side, text)
            self.driver.clear_fault(sorted(latched))
            self.node.counters["faults_cleared_at_start"] += len(latched)
            statuses = self._read_all()
        self.started = True
        self._last = time.perf_counter()         # the smoother's first step is one cycle, not the start-up
        self._track_faults(statuses)
        if self.faulted:
            log.error("%s %s: motors %s keep their latched faults and are not driven; check the hand, then "
                      "restart with --clear-faults to clear them once", self.cfg.hand, self.cfg.side,
                      sorted(self.faulted))
        self.smoother.reset(self.measured)

    def _read_all(self, attempts: int = 25) -> list[int]:
        """Read (0xA0) until every motor has answered once, or `attempts` cycles: a lost reply at start
        must not leave a motor's position at 0 (that would command it open) or hide a latched fault."""
        n = len(self.model.joints)
        seen: dict[int, object] = {}
        for _ in range(attempts):
            replies = self.driver.cycle(np.zeros(n), self.cfg.velocity, np.zeros(n), np.zeros(n, dtype=bool))
            seen.update({i: r for i, r in enumerate(replies) if r is not None})
            if len(seen) == n:
                break
        return self._absorb([seen.get(i) for i in range(n)])

    def _absorb(self, replies) -> list[int]:
        for i, r in enumerate(replies):
            if r is not None:
                self.motor_position[i] = r.position
        self.measured = self.model.motors_to_joints(self.motor_position, self.cfg.side)
        return status_codes(replies)

    def _bus_failed(self, exc: DeviceError) -> None:
        """A failed cycle (serial port or CAN bus): count, degrade, retry next cycle; never fatal."""
        self.node.counters["bus_errors"] += 1
        self.node.set_health("degraded")
        self._bus_log("%s %s: %s (retrying every cycle)", self.cfg.hand, self.cfg.side, exc)

    def run_cycle(self) -> None:
        """One loop turn: wait for a new glove sample (at most 1/rate, then hold), then `step()`."""
        self.glove.wait_new(1.0 / self.cfg.rate_hz)
        self.step()

    def _refresh(self) -> np.ndarray | None:
        """Called between the driver's writes: motor words of a glove sample newer than this cycle's, or None."""
        stamped = self.glove.get(self.cfg.stale_s)
        if stamped is None or stamped is self._used or self.holding:
            return None
        msg: GloveJoints = stamped.msg  # type: ignore[assignment]
        now = time.perf_counter()
        dt, self._last = now - self._last, now
        target = self.model.clip(self.smoother.step(self.retarget(np.asarray(msg.angles)), dt))
        self._used, self._src_ns, self._refreshed = stamped, msg.src_ns, target
        with self._stats_lock:               # written with the frames that follow at once
            self.latency_us.append((time.time_ns() - msg.src_ns) / 1000.0)
        self.node.counters["mid_cycle_updates"] += 1
        return self.model.joints_to_motors(target, self.cfg.side)

    def step(self) -> None:
        if not self.started:
            try:
                self.start()
            except DeviceError as exc:
                self._bus_failed(exc)
                return
            if not self.started:             # a world hand without its first reading: nothing to drive yet
                return
        now = time.perf_counter()
        dt, self._last = now - self._last, now
        stamped = self.glove.get(self.cfg.stale_s)
        if stamped is None:
            if not self.holding:
                if self.glove.newest_late:
                    log.warning("%s %s: glove data late (queued %.0f ms on the way): holding", self.cfg.hand,
                                self.cfg.side, self.glove.queued_s * 1000)
                else:
                    log.warning("%s %s: glove data stale (> %.0f ms): holding", self.cfg.hand, self.cfg.side,
                                self.cfg.stale_s * 1000)
                self.node.counters["stale_holds"] += 1
            self.holding = True
            self._src_ns = 0                 # a hold derives from the hand's own state, not a glove sample
            fresh = False
            target = self.smoother.position if self.smoother.position is not None else self.measured
            self.smoother.reset(target)
        else:
            msg: GloveJoints = stamped.msg  # type: ignore[assignment]
            self.holding = False
            self._src_ns = msg.src_ns
            fresh, self._used = stamped is not self._used, stamped
            raw_target = self.retarget(np.asarray(msg.angles))
            target = self.smoother.step(raw_target, dt)
        target = self.model.clip(target)       # joint space, so a differential pair keeps its swing
        statuses = [0] * len(target)
        currents = np.zeros(len(target))
        if self.driver is not None:
            words = self.model.joints_to_motors(target, self.cfg.side)
            drive = np.array([m not in self.faulted for m in self.model.motor_ids])
            src_ns = self._src_ns
            limit = np.full(len(words), self.cfg.hold_current_limit if self.holding else self.cfg.current_limit)
            t_send = time.time_ns()
            self._refreshed = None
            self._cycle_target = target
            try:
                replies = self.driver.cycle(words, self.cfg.velocity, limit, drive, refresh=self._refresh,
                                            on_sent=self._publish_sent)
                t_reply = time.time_ns()
            except DeviceError as exc:
                self._bus_failed(exc)
                return
            if fresh:                        # a reused or held sample is not a latency measurement
                with self._stats_lock:
                    self.latency_us.append((t_send - src_ns) / 1000.0)
            statuses = self._absorb(replies)
            self._track_faults(statuses)
            currents, velocity, pressure = self.readings.absorb(replies, self.cfg.current_unit_a,
                                                                self.cfg.velocity_unit, time.monotonic())
            joint_velocity = self.model.motors_to_joints(velocity, self.cfg.side)   # the maps are linear
            self.node.set_health("degraded" if self.faulted or Status.NO_REPLY in statuses else "ok")
        elif self.world is not None:
            reading = self.world.reading()   # read before driving: a lost or restarted world is not commanded
            if reading is None or reading.resets != self._world_resets:
                if reading is None:          # nothing measured: no state, no current (haptics then releases)
                    self._no_world()
                self.started = False         # start() re-reads the hand and re-seeds the smoother from it
                return
            self.world.command(target)
            t_reply = time.time_ns()
            self._put_command(target, [])
            self.measured, joint_velocity, currents = reading.position, reading.velocity, reading.current
            pressure = [int(min(4095.0, PRESSURE_COUNTS_PER_N * f)) for f in reading.contact]
            self.node.set_health("ok")
        else:
            self.measured = target
            t_reply = time.time_ns()
            pressure = [0] * len(target)
            joint_velocity = np.zeros(len(target))
            self.node.set_health("ok")
        src = self._src_ns or time.time_ns()
        hand = self.cfg.hand
        if self.driver is None and self.world is None:   # a bus or the world published it already
            self._put_command(target, [], src)
        self.pub_state.put(HandState(hand=hand, position=np.clip(self.measured, -np.pi, np.pi).tolist(),
                                     velocity=np.clip(joint_velocity, -100, 100).tolist(), status=statuses,
                                     pressure=pressure, simulated=self.driver is None and self.world is None,
                                     src_ns=src))
        force = [c * self.cfg.newton_per_amp * self.cfg.force_scale.get(m, 1.0)
                 for c, m in zip(currents, self.model.motor_ids or range(len(currents)), strict=False)]
        self.pub_current.put(HandCurrent(hand=hand, current=np.clip(currents, -20, 20).tolist(),
                                         force=np.clip(force, -500, 500).tolist(), src_ns=t_reply))

    def _put_command(self, target: np.ndarray, motor: list[int], src_ns: int | None = None) -> None:
        """hand/{side}/command: the joint targets (and motor words) this cycle sent; src_ns: the glove
        sample's, else now (a hold)."""
        self.pub_command.put(HandCommand(hand=self.cfg.hand, target=target.tolist(), motor=motor,
                                         holding=self.holding, src_ns=src_ns or self._src_ns or time.time_ns()))

    def _publish_sent(self) -> None:
        """The driver's `on_sent`: every frame is written, replies still on the line.  After a mid-cycle
        sample only the later groups changed: publish the joints the written words encode."""
        words = self.driver.sent_positions
        target = self._cycle_target if self._refreshed is None else self.model.motors_to_joints(words, self.cfg.side)
        self._put_command(target, words.tolist())

    def _no_world(self) -> None:
        self.node.counters["no_world_state"] += 1
        self.node.set_health("degraded")
        self._world_log("%s %s: no state from the simulated world for 0.5 s: is `cdf sim` running with this "
                        "hand (`--hand %s`)?", self.cfg.hand, self.cfg.side, self.cfg.hand)

    def _track_faults(self, statuses: list[int]) -> None:
        for motor, code in zip(self.model.motor_ids, statuses, strict=True):
            if code in FAULT_STATUSES and motor not in self.faulted:
                self.faulted.add(motor)
                self.node.counters[f"fault_{STATUS_TEXT[code].replace(' ', '_').replace('-', '_')}"] += 1
                log.error("%s %s motor %d: %s; no longer driven", self.cfg.hand, self.cfg.side, motor,
                          STATUS_TEXT[code])
            elif code == Status.OK and motor in self.faulted:
                self.faulted.discard(motor)
                log.warning("%s %s motor %d: fault cleared", self.cfg.hand, self.cfg.side, motor)

    def stats(self) -> dict[str, float]:
        out = {"holding": float(self.holding)}
        with self._stats_lock:
            arr = np.asarray(self.latency_us)
        if not len(arr):
            return out
        return {**out, "glove_to_command_p50_us": float(np.percentile(arr, 50)),
                "glove_to_command_p99_us": float(np.percentile(arr, 99)), "glove_to_command_n": float(len(arr))}

    def shutdown(self) -> None:
        """Hold where the hand is with a low current limit (no motion on exit); a world hand is let go
        (its joints hold where they are, commanded by nobody)."""
        if self.world is not None and self.started:
            self.world.release(self.measured)
        if self.driver is None:
            return
        n = len(self.model.joints)
        try:
            self.driver.cycle(self.motor_position, self.cfg.velocity, np.full(n, self.cfg.hold_current_limit),
                              np.array([m not in self.faulted for m in self.model.motor_ids]))
        except DeviceError as exc:
            log.warning("final hold not sent: %s", exc)


def make_transport(cfg: HandBridgeConfig) -> HandTransport | None:
    if hand_spec(cfg.hand).bus in ("", "sim"):     # no hand, or the simulated world as its bus: no port
        return None
    if not cfg.port:
        raise DeviceError(f"--port is required for {cfg.hand}")
    if cfg.port.startswith("can:"):
        from .transport import CanPort, CanTransport

        can_port = CanPort.parse(cfg.port)
        return CanTransport(can_port.interface, can_port.channel)
    return SerialTransport(SerialConfig(cfg.port, cfg.baud))


def run_hand_bridge(cfg: HandBridgeConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the hand bridge until SIGINT/SIGTERM."""
    transport = make_transport(cfg)
    if transport is not None:
        transport.open()
    model = hand_model(cfg.hand, cfg.sixteen_motors)
    driver = HandDriver(model.motor_ids, transport, DriverConfig(baud=cfg.baud)) if transport else None
    digest = config_hash({k: v for k, v in cfg.__dict__.items() if k != "smoothing"})
    try:
        with Node(NodeIdentity("hand", cfg.side), zenoh_cfg, config_digest=digest) as node:
            bridge = HandBridge(cfg, node, driver)
            node.extra_stats = bridge.stats
            try:
                bridge.start()
            except DeviceError as exc:          # the loop keeps trying to read the hand before commanding it
                bridge._bus_failed(exc)
            where = cfg.port or ("the simulated world (cdf sim)" if bridge.world is not None else "no hand (targets only)")
            print(f"cdf hand {cfg.hand} {cfg.side}: running on {where} "
                  f"({len(model.joints)} joints)", flush=True)
            try:
                node.run_loop(cfg.rate_hz, bridge.run_cycle, paced=False)
            finally:
                bridge.shutdown()
    finally:
        if transport is not None:
            transport.close()
    return 0

