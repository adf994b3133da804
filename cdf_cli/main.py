"""`cdf` entry point: builds the parser from each subcommand module and dispatches."""

from __future__ import annotations

import argparse
import logging
import sys

from cdf_fabric.errors import FabricError

from . import (
    arm_commands,
    camera_commands,
    demo_commands,
    emulate_commands,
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

# Each module exposes register(subparsers); its parsers set `func(args) -> int`.
COMMAND_MODULES = [fabric_commands, emulate_commands]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cdf", description="CDF-Glove teleoperation fabric: every process of the rig is one subcommand.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMAND_MODULES:
        module.register(sub)
    glove_commands.register_nodes(sub)
    hand_commands.register_nodes(sub)
    haptics_commands.register(sub)
    tracker_commands.register_nodes(sub)
    camera_commands.register(sub)
    record_commands.register(sub)
    monitor_commands.register(sub)
    demo_commands.register(sub)
    launch_commands.register(sub)
    arm_commands.register(sub)
    netlab_commands.register(sub)
    sim_commands.register(sub)
    calibrate = sub.add_parser("calibrate", help="guided calibration of a device")
    calibrate_sub = calibrate.add_subparsers(dest="device", metavar="DEVICE", required=True)
    glove_commands.register_calibration(calibrate_sub)
    tracker_commands.register_calibration(calibrate_sub)
    return parser


def main(argv: list[str] | None = None) -> int:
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
