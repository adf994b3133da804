"""Subcommands of the hand side: `cdf hand`, `cdf emulate hand`."""

from __future__ import annotations

import argparse

from cdf_fabric.hands import hand_spec, hand_types
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _pairs(items: list[str], what: str, cast) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition(":")
        if not sep:
            raise argparse.ArgumentTypeError(f"{what} must look like KEY:VALUE, got {item!r}")
        out[key if what == "--object" else int(key)] = cast(value)
    return out


def _fault(value: str) -> tuple[int, float]:
    code, _, after = value.partition("@")
    return int(code), float(after or 0.0)


def _emulate_hand(args: argparse.Namespace) -> int:
    from cdf_fabric.emulation.pty import LinkConfig
    from hand_bridges.emulator.hand import HandEmulatorConfig
    from hand_bridges.emulator.main import HandEmulatorProcessConfig, run_hand_emulator

    motors = hand_spec(args.hand).count(args.sixteen)
    if args.sim and args.side is None:
        raise SystemExit("cdf emulate hand --sim: give --side left|right (the world's hand this emulator fronts)")
    if args.sim and args.sixteen:
        raise SystemExit("cdf emulate hand --sim: the world's RY-H1 has 15 motors (no 16th)")
    cfg = HandEmulatorProcessConfig(
        link=LinkConfig(link=args.link, baud=args.baud, drop_pct=args.drop_pct, corrupt_pct=args.corrupt_pct,
                        delay_ms=args.delay_ms, seed=args.seed, gap_s=0.0005),
        hand=HandEmulatorConfig(hand=args.hand, motors=motors, objects=_pairs(args.object, "--object", float),
                                faults=_pairs(args.fault, "--fault", _fault), silent_motors=tuple(args.silent_motor)),
        report_s=args.report_s, trace_contact=args.trace_contact,
        sim_side=args.side if args.sim else None, zenoh=zenoh_config_from_args(args) if args.sim else None)
    return run_hand_emulator(cfg)


def _register_emulator(emulate_sub: argparse._SubParsersAction) -> None:
    p = emulate_sub.add_parser("hand", help="emulate a Ruiyan RY-H2 / RY-H1 hand on a pseudo-terminal")
    p.add_argument("hand", choices=hand_types(bus="ruiyan"))
    p.add_argument("--link", required=True, metavar="PATH", help="symlink to create for the emulated port")
    p.add_argument("--baud", type=int, default=460_800, help="modelled line rate (default 460800)")
    p.add_argument("--sixteen", action="store_true", help="RY-H1 with the optional 16th motor")
    p.add_argument("--object", action="append", default=[], metavar="FINGER:CLOSURE",
                   help="virtual object reached at CLOSURE (0..1 of the stroke), e.g. index:0.5 (repeatable)")
    p.add_argument("--fault", action="append", default=[], metavar="MOTOR:STATUS[@S]",
                   help="motor reports STATUS (e.g. 5 over-current, 8 stall) from S seconds on, until cleared "
                        "(repeatable)")
    p.add_argument("--silent-motor", action="append", type=int, default=[], metavar="MOTOR",
                   help="motor that never replies (repeatable)")
    p.add_argument("--drop-pct", type=float, default=0.0, help="%% of frames left unanswered")
    p.add_argument("--corrupt-pct", type=float, default=0.0, help="%% of replies with one bit flipped")
    p.add_argument("--delay-ms", type=float, default=0.0, help="extra delay before every reply")
    p.add_argument("--report-s", type=float, default=0.0, help="print motor state as JSON every S seconds")
    p.add_argument("--trace-contact", action="store_true",
                   help="print a JSON line with the wall time at every contact onset and end")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sim", action="store_true",
                   help="front end of a running `cdf sim`: motors measured in the world (needs --side)")
    p.add_argument("--side", choices=("left", "right"), default=None, help="with --sim: which hand of the world")
    add_zenoh_args(p)
    p.set_defaults(func=_emulate_hand)


def _hand(args: argparse.Namespace) -> int:
    from hand_bridges.node import HandBridgeConfig, run_hand_bridge

    cfg = HandBridgeConfig(hand=args.hand, side=args.side, port=args.port, baud=args.baud, rate_hz=args.rate,
                           stale_s=args.stale_ms / 1000.0, sixteen_motors=args.sixteen,
                           retarget_file=args.retarget, current_unit_a=args.current_unit,
                           clear_faults=args.clear_faults)
    return run_hand_bridge(cfg, zenoh_config_from_args(args))


def _register_node(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hand", help="hand bridge: glove/{side}/joints -> retarget -> RY-H2 / RY-H1 / the simulated "
                                    "Shadow (`shadow`, in `cdf sim`) / no hand (`shadow-sim`)")
    p.add_argument("hand", choices=hand_types())
    p.add_argument("--side", required=True, choices=("left", "right"))
    p.add_argument("--port", default=None, metavar="PATH",
                   help="RS485 port (or can:INTERFACE:CHANNEL); not used by shadow (the world is its bus) "
                        "or shadow-sim")
    p.add_argument("--baud", type=int, default=460_800, help="RS485 line rate (default 460800)")
    p.add_argument("--rate", type=float, default=200.0, help="cycle rate without new glove samples (hold, keepalive) in Hz (default 200); "
                        "each new glove sample starts a cycle at once")
    p.add_argument("--stale-ms", type=float, default=200.0, help="glove data older than this: hold (default 200)")
    p.add_argument("--sixteen", action="store_true", help="RY-H1 with the optional 16th motor")
    p.add_argument("--retarget", default=None, metavar="FILE", help="retarget config (default: shipped per hand)")
    p.add_argument("--current-unit", type=float, default=0.001, metavar="A",
                   help="amperes per reply current count (default 0.001)")
    p.add_argument("--clear-faults", action="store_true",
                   help="clear latched motor faults (over-current, stall, ...) once at start, logged; "
                        "without it a faulted motor stays undriven")
    add_zenoh_args(p)
    p.set_defaults(func=_hand)


def register(cli: Commands) -> None:
    """`cdf hand`, `cdf emulate hand`."""
    _register_node(cli)
    _register_emulator(cli.group("emulate"))
