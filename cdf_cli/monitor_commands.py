"""`cdf monitor`."""

from __future__ import annotations

import argparse
import os

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args
from rig_monitor.web import WEB_FLUSH_TICK_S

from .commands import Commands


def _monitor(args: argparse.Namespace) -> int:
    from rig_monitor.node import MonitorConfig, run_monitor

    if args.flush_s is not None and not args.flush_s > 0:
        raise SystemExit("cdf monitor: --flush-s must be > 0 (seconds between rerun's batches)")

    mode = "spawn" if args.spawn else "web" if args.web else "save"
    cfg = MonitorConfig(mode=mode, save_path=args.save or "rig.rrd", web_port=args.port, grpc_port=args.grpc_port,
                        web_host=args.web_host,
                        duration_s=args.duration, max_hz=args.max_hz, nice=args.nice, flush_tick_s=args.flush_s,
                        robot_files=tuple(args.robot))
    return run_monitor(cfg, zenoh_config_from_args(args))


def register(sub: Commands) -> None:
    p = sub.add_parser("monitor", help="live rerun view of every stream (viewer, web viewer or .rrd file)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--spawn", action="store_true", help="start a local rerun viewer (needs a display)")
    out.add_argument("--web", action="store_true", help="serve a web viewer other machines can open")
    out.add_argument("--save", default=None, metavar="FILE.rrd", help="write to an .rrd file (default rig.rrd)")
    p.add_argument("--port", type=int, default=9090, help="web viewer port with --web (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="rerun data port with --web (default 9876)")
    p.add_argument("--web-host", default=os.environ.get("CDF_WEB_HOST"), metavar="HOST",
                   help="address the printed viewer URL uses, for a machine with several "
                        "(default: env CDF_WEB_HOST, else this machine's host name)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--max-hz", type=float, default=10.0,
                   help="log each stream at most this often (default 10: the viewer's data budget)")
    p.add_argument("--flush-s", type=float, default=None, metavar="S",
                   help="rerun batching tick: rows reach the viewer in one chunk per entity every S s "
                        f"(default {WEB_FLUSH_TICK_S:g} with --web, where fewer larger chunks keep a browser viewer live; "
                        "else rerun's 0.2)")
    p.add_argument("--robot", action="append", default=[], metavar="ROBOT_FILE",
                   help="robot file (TOML beside its MJCF) of an arm to draw that is not shipped; repeatable "
                        "(the shipped robots are always known)")
    p.add_argument("--nice", type=int, default=10, help="CPU niceness added to the monitor (default 10)")
    add_zenoh_args(p)
    p.set_defaults(func=_monitor)
