"""Subcommands of the shared core: router, echo, doctor."""

from __future__ import annotations

import argparse
import sys

from cdf_fabric.roles import ROLES
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _router(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.router import run_router

    return run_router(zenoh_config_from_args(args), duration_s=args.duration)


def _echo(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.echo import run_echo

    return run_echo(zenoh_config_from_args(args), args.key_expr, count=args.count, duration_s=args.duration)


def _doctor(args: argparse.Namespace) -> int:
    from cdf_fabric.tools.doctor import run_doctor

    return run_doctor(zenoh_config_from_args(args), duration_s=args.duration, expect=args.expect)


def register(sub: Commands) -> None:
    _register_certs(sub)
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


def _certs(args: argparse.Namespace) -> int:
    from cdf_fabric.security import ROLES, NodeCert, build_lab

    nodes = []
    for spec in args.node:
        parts = spec.split(":")
        if len(parts) < 2 or not parts[0] or not all(r in ROLES for r in parts[1].split("+")):
            print(f"cdf certs: --node {spec!r}: use NAME:ROLE[+ROLE..][:DNS,..][:IP,..], ROLE one of "
                  f"{', '.join(ROLES)}", file=sys.stderr)
            return 2
        dns = tuple(d for d in (parts[2].split(",") if len(parts) > 2 else ["localhost"]) if d)
        ips = tuple(i for i in (parts[3].split(",") if len(parts) > 3 else ["127.0.0.1"]) if i)
        nodes.append(NodeCert(parts[0], parts[1], dns, ips))
    files = build_lab(args.out, nodes, args.listen or ["tls/0.0.0.0:7447"], args.connect or ["tls/localhost:7447"],
                      args.namespace)
    for name, path in files.items():
        print(f"{name}: --config {path}")
    print(f"CA: {args.out}/ca.pem (keep {args.out}/ca.key offline)")
    return 0


def _register_certs(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("certs", help="make a lab CA, per-node certificates and TLS + access-control Zenoh configs")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--node", action="append", required=True, metavar="NAME:ROLE[:DNS,..][:IP,..]",
                   help=f"a node and its role(s), ROLE+ROLE for several nodes on one machine ({', '.join(ROLES)}); "
                        "repeatable")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                   help="router TLS endpoints (default tls/0.0.0.0:7447)")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help="where clients reach the router, e.g. tls/robot-pc.lab:7447 (default tls/localhost:7447)")
    p.add_argument("--namespace", default="", help="rig namespace the access rules apply under")
    p.set_defaults(func=_certs)
