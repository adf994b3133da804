"""`cdf emulate glove --link PATH`: the board emulator process."""

from __future__ import annotations

import logging
import signal
import sys
from dataclasses import dataclass, field

from ..rtu import request_length
from .firmware import BoardFirmware, FirmwareConfig, corrupt
from .operator_hand import OperatorHand, OperatorHandConfig
from .pty_link import LinkConfig, PtyDevice, install_stop_signals

log = logging.getLogger(__name__)


@dataclass
class GloveEmulatorConfig:
    """Everything the glove emulator process needs."""

    link: LinkConfig
    hand: OperatorHandConfig = field(default_factory=OperatorHandConfig)
    firmware: FirmwareConfig = field(default_factory=FirmwareConfig)
    pose_sequence: tuple[str, ...] = ()   # SIGUSR1 steps through these poses (held static)


def run_glove_emulator(cfg: GloveEmulatorConfig) -> int:
    """Serve the emulated board until SIGINT/SIGTERM; returns the exit code."""
    hand = OperatorHand(cfg.hand)
    firmware = BoardFirmware(hand, cfg.firmware)
    device = PtyDevice(cfg.link, firmware.handle, request_length, corrupt)
    install_stop_signals(device.stop)
    sequence = list(cfg.pose_sequence)
    if sequence:
        hand.override = sequence[0]

        def next_pose(*_: object) -> None:
            current = sequence.index(hand.override) if hand.override in sequence else -1
            hand.override = sequence[min(current + 1, len(sequence) - 1)]
            print(f"pose {hand.override}", flush=True)

        signal.signal(signal.SIGUSR1, next_pose)
    tty_name = device.open()
    print(f"cdf emulate glove: ready {cfg.link.link} -> {tty_name} at {cfg.link.baud} baud", flush=True)
    device.serve()
    c = device.counters
    print(f"cdf emulate glove: stopped; frames {c.frames}, replies {c.replies}, dropped {c.dropped}, "
          f"corrupted {c.corrupted}, silent {firmware.counters.silent}", file=sys.stderr, flush=True)
    return 0
