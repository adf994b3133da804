"""The one convention for adding subcommands to `cdf`.

Every command module (cdf_cli/*_commands.py) exposes `register(cli: Commands)`
and is named once in main.COMMAND_MODULES; a new device adds one module and one
line there.  `cli.add_parser(NAME, ...)` adds `cdf NAME`; `cli.group("emulate")`
/ `cli.group("calibrate")` return the subparsers of `cdf emulate DEVICE` and
`cdf calibrate DEVICE`, so a device's emulator and calibration live in the
device's own module.  Every parser sets `func(args) -> int`.
"""

from __future__ import annotations

import argparse

# `cdf GROUP DEVICE` groups: name -> help
GROUPS = {
    "emulate": "run an emulated device on a pseudo-terminal",
    "calibrate": "guided calibration of a device",
}


def wxh(text: str) -> tuple[int, int]:
    """An image size argument "WxH" as (width, height); argparse's error for anything else (callers
    check their own bounds)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WxH (e.g. 640x480)") from None
    return width, height


class Commands:
    """The `cdf` subcommand table handed to each module's `register`."""

    def __init__(self, sub: argparse._SubParsersAction):
        self._sub = sub
        self._groups: dict[str, argparse._SubParsersAction] = {}

    def add_parser(self, name: str, **kwargs) -> argparse.ArgumentParser:
        """Add `cdf NAME` (the keyword arguments of argparse's add_parser)."""
        return self._sub.add_parser(name, **kwargs)

    def group(self, name: str) -> argparse._SubParsersAction:
        """The subparsers of `cdf NAME DEVICE` (a GROUPS entry), made on first use."""
        if name not in self._groups:
            parser = self._sub.add_parser(name, help=GROUPS[name])
            self._groups[name] = parser.add_subparsers(dest="device", metavar="DEVICE", required=True)
        return self._groups[name]
