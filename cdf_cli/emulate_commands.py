"""`cdf emulate <device>`: emulated hardware on pseudo-terminals."""

from __future__ import annotations

import argparse

from . import arm_commands, glove_commands, hand_commands


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("emulate", help="run an emulated device on a pseudo-terminal")
    emulate_sub = p.add_subparsers(dest="device", metavar="DEVICE", required=True)
    glove_commands.register_emulators(emulate_sub)
    hand_commands.register_emulators(emulate_sub)
    arm_commands.register_emulators(emulate_sub)
