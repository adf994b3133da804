"""`cdf emulate glove --link PATH`: the board emulator process."""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
from dataclasses import asdict, dataclass, field

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice, service_summary
from cdf_fabric.emulation.script import OperatorScript
from cdf_fabric.stop_signals import stop_on_signals

from ..rtu import request_length
from .firmware import BoardFirmware, FirmwareConfig
from .operator_hand import OperatorHand, OperatorHandConfig

log = logging.getLogger(__name__)


@dataclass
class GloveEmulatorConfig:
    """Everything the glove emulator process needs."""

    link: LinkConfig
    hand: OperatorHandConfig = field(default_factory=OperatorHandConfig)
    firmware: FirmwareConfig = field(default_factory=FirmwareConfig)
    pose_sequence: tuple[str, ...] = ()   # SIGUSR1 steps through these poses (held static), wrapping
    trace_writes: bool = False            # print every FC 0x10 write as a JSON line on stdout
    script: tuple[str, str] | None = None  # (file, side): play this side's glove poses of an operator script


def run_glove_emulator(cfg: GloveEmulatorConfig) -> int:
    """Serve the emulated board until SIGINT/SIGTERM; returns the exit code."""
    hand = OperatorHand(cfg.hand)
    if cfg.script is not None:
        path, side = cfg.script
        hand.script = (OperatorScript(path), side)
        hand.script[0].sample(side)            # fail now on a script without this side
    firmware = BoardFirmware(hand, cfg.firmware)
    respond = firmware.handle
    if cfg.trace_writes:
        def respond(frame: bytes, now: float) -> bytes | None:
            before = len(firmware.write_log)
            reply = firmware.handle(frame, now)
            if reply is not None and len(firmware.write_log) != before:
                t, address, values = firmware.write_log[-1]
                print(json.dumps({"t": round(t, 4), "t_ns": time.time_ns(), "write": address, "values": values}),
                      flush=True)
            return reply
    device = PtyDevice(cfg.link, respond, request_length)
    stop_on_signals(device.stop)
    sequence = list(cfg.pose_sequence)
    if sequence:
        hand.override = sequence[0]

        def next_pose(*_: object) -> None:
            current = sequence.index(hand.override) if hand.override in sequence else -1
            hand.override = sequence[(current + 1) % len(sequence)]   # wraps: flat,fist repeats
            print(f"pose {hand.override}", flush=True)

        signal.signal(signal.SIGUSR1, next_pose)
    signal.signal(signal.SIGUSR2, lambda *_: device.unplug())
    tty_name = device.open()
    print(f"cdf emulate glove: ready {cfg.link.link} -> {tty_name} at {cfg.link.baud} baud", flush=True)
    device.serve()
    summary = {**asdict(device.counters), **service_summary(device), "silent": firmware.counters.silent,
               "zero_calibrations": firmware.zero_calibrations}
    print(f"cdf emulate glove: stopped {json.dumps(summary)}", file=sys.stderr, flush=True)
    return 0
