"""`cdf` entry point: builds the parser from each subcommand module and dispatches."""

from __future__ import annotations

import argparse
import faulthandler
import logging
import sys

from cdf_fabric.errors import FabricError

from . import (
    arm_commands,
    camera_commands,
    demo_commands,
    fabric_commands,
    glove_commands,
    hand_commands,
    haptics_commands,
    launch_commands,
    monitor_commands,
    netlab_commands,
    record_commands,
    sim_commands,
    tracker_commands,
)
from .commands import Commands

# Every command module exposes register(cli: Commands) (see commands.py), in `cdf --help` order.
COMMAND_MODULES = (
    fabric_commands,
    glove_commands,
    hand_commands,
    haptics_commands,
    tracker_commands,
    camera_commands,
    record_commands,
    monitor_commands,
    demo_commands,
    launch_commands,
    arm_commands,
    netlab_commands,
    sim_commands,
)


def build_parser() -> argparse.ArgumentParser:
    """The `cdf` parser: every module of COMMAND_MODULES registers its subcommands."""
    parser = argparse.ArgumentParser(
        prog="cdf", description="CDF-Glove teleoperation fabric: every process of the rig is one subcommand.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    cli = Commands(parser.add_subparsers(dest="command", metavar="COMMAND", required=True))
    for module in COMMAND_MODULES:
        module.register(cli)
    return parser


def main(argv: list[str] | None = None) -> int:
    # a crash or a SIGABRT (what a test harness sends a process that ignores SIGTERM) prints every
    # thread's Python stack to stderr, even while a native call holds the interpreter
    faulthandler.enable()
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except FabricError as exc:
        print(f"cdf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
