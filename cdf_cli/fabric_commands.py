"""Subcommands of the shared core: router, echo, doctor."""

from __future__ import annotations

import argparse

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args


def _router(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.router import run_router

    return run_router(zenoh_config_from_args(args), duration_s=args.duration)


def _echo(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.echo import run_echo

    return run_echo(zenoh_config_from_args(args), args.key_expr, count=args.count, duration_s=args.duration)


def _doctor(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.doctor import run_doctor

    return run_doctor(zenoh_config_from_args(args), duration_s=args.duration, expect=args.expect)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("router", help="run a Zenoh router (Python session in router mode)")
    add_zenoh_args(p, default_mode="router")
    p.add_argument("--duration", type=float, default=None, help="exit after S seconds (default: run until Ctrl-C)")
    p.set_defaults(func=_router)

    p = sub.add_parser("echo", help="print every decoded payload under KEY_EXPR as one JSON line")
    p.add_argument("key_expr", metavar="KEY_EXPR", help="key expression, wildcards allowed (e.g. 'glove/*/joints')")
    p.add_argument("--count", type=int, default=None, help="exit after N valid messages")
    p.add_argument("--duration", type=float, default=None, help="exit after S seconds")
    add_zenoh_args(p)
    p.set_defaults(func=_echo)

    p = sub.add_parser("doctor", help="list live nodes and measured stream rates")
    p.add_argument("--duration", type=float, default=3.0, help="seconds to watch (default 3)")
    p.add_argument("--expect", action="append", default=[], metavar="NAME",
                   help="node that must be live, e.g. glove/left (repeatable); exit 1 if missing")
    add_zenoh_args(p)
    p.set_defaults(func=_doctor)
