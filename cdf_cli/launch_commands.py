"""`cdf launch RIG.toml --host NAME`."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from .commands import Commands


def _launch(args: argparse.Namespace) -> int:
    from .launch.rig import host_children, load_rig
    from .launch.supervisor import StartupError, Supervisor, SupervisorConfig

    rig = load_rig(args.rig)
    children = host_children(rig, args.host, connect=args.connect, listen=args.listen, namespace=args.namespace)
    if args.dry_run:
        for spec in children:
            print(f"{spec.name}: {' '.join(spec.argv[2:])}")
        return 0
    supervisor = Supervisor(config=SupervisorConfig(max_backoff_s=args.max_backoff, crash_limit=args.crash_limit,
                                                    crash_window_s=args.crash_window,
                                                    hang_timeout_s=args.hang_timeout))
    stop = {"flag": False}

    def on_signal(*_):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    failed = ""
    try:
        for spec in children:
            if stop["flag"]:
                break
            supervisor.start(spec)
        else:
            print(f"cdf launch: {rig.name} on {args.host}: {len(children)} nodes running", flush=True)
        while not stop["flag"]:
            time.sleep(0.2)
    except StartupError as exc:
        failed = str(exc)
    finally:
        codes = supervisor.stop()
    if failed:
        print(f"cdf launch: {failed}; stopped the others", file=sys.stderr, flush=True)
        return 1
    given_up = supervisor.given_up()
    print(f"cdf launch: stopped; exit codes {codes}" + (f"; given up: {given_up}" if given_up else ""),
          file=sys.stderr, flush=True)
    return 1 if given_up else 0


def register(sub: Commands) -> None:
    p = sub.add_parser("launch", help="start this host's share of a rig file and supervise it")
    p.add_argument("rig", metavar="RIG.toml")
    p.add_argument("--host", required=True, metavar="NAME", help="which host of the rig this machine is")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", help="override the hosts' connect")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", help="override the router's listen")
    p.add_argument("--namespace", default=None, help="override the rig namespace")
    p.add_argument("--max-backoff", type=float, default=10.0, help="restart backoff cap in s (default 10)")
    p.add_argument("--crash-limit", type=int, default=5, metavar="N",
                   help="stop restarting a node that ended N times within --crash-window (default 5)")
    p.add_argument("--crash-window", type=float, default=60.0, metavar="S", help="see --crash-limit (default 60)")
    p.add_argument("--hang-timeout", type=float, default=3.0, metavar="S",
                   help="restart a node whose heartbeat is older than S seconds (default 3)")
    p.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    p.set_defaults(func=_launch)
