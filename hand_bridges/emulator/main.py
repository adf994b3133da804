"""`cdf emulate hand ry-h2|ry-h1 --link PATH`: the hand emulator process."""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import asdict, dataclass, field

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice, service_summary
from cdf_fabric.stop_signals import stop_on_signals

from .hand import EmulatedHand, HandEmulatorConfig, frame_length


@dataclass
class HandEmulatorProcessConfig:
    link: LinkConfig
    hand: HandEmulatorConfig
    report_s: float = 0.0     # print motor positions / currents as JSON every report_s (0 = never)
    trace_contact: bool = False   # print {"contact": motor, "touching": bool, "t_ns": wall} at onset / end
    sim_side: str | None = None   # --sim: join the world as this side's hand (motors measured by cdf sim)
    zenoh: object = field(default=None)     # ZenohConfig for --sim


def run_hand_emulator(cfg: HandEmulatorProcessConfig) -> int:
    if cfg.trace_contact:
        cfg.hand.on_contact = lambda motor, touching: print(
            json.dumps({"contact": motor, "touching": touching, "t_ns": time.time_ns()}), flush=True)
    if cfg.sim_side is not None:
        from .sim_front import run_sim_front
        return run_sim_front(cfg, serve)
    return serve(cfg, EmulatedHand(cfg.hand))


def serve(cfg: HandEmulatorProcessConfig, hand: EmulatedHand, stop: threading.Event | None = None) -> int:
    """Serve `hand` on the PTY until SIGINT/SIGTERM (or `stop`); prints ready, reports and the summary."""
    lock = threading.Lock()

    def respond(frame: bytes, now: float) -> bytes | None:
        with lock:
            return hand.handle(frame, now)

    device = PtyDevice(cfg.link, respond, frame_length)
    if stop is not None:
        device.stop = stop
    stop_on_signals(device.stop)
    tty = device.open()
    print(f"cdf emulate hand {cfg.hand.hand}: ready {cfg.link.link} -> {tty} at {cfg.link.baud} baud "
          f"({cfg.hand.motors} motors, {'world: cdf sim ' + cfg.sim_side if cfg.sim_side else 'objects ' + str(cfg.hand.objects or 'none')})",
          flush=True)
    reporter = None
    if cfg.report_s > 0:
        def report() -> None:
            while not device.stop.wait(cfg.report_s):
                with lock:
                    hand.advance(device.now())
                    snap = {m: [round(p, 1), round(c, 1), st, n] for m, (p, c, st, n) in hand.snapshot().items()}
                print(json.dumps({"t": round(time.monotonic(), 3), "motors": snap}), flush=True)
        reporter = threading.Thread(target=report, daemon=True)
        reporter.start()
    device.serve()
    summary = {**asdict(device.counters), **service_summary(device), "requests": hand.requests,
               "ignored": hand.ignored, "out_of_range": hand.out_of_range,
               **({"unpowered": hand.unpowered} if hasattr(hand, "unpowered") else {})}
    print(f"cdf emulate hand: stopped {json.dumps(summary)}", file=sys.stderr, flush=True)
    return 0
