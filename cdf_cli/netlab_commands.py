"""`cdf netlab --profile lan|wifi|wan|bad`: rehearse an impaired operator <-> robot link on this machine."""

from __future__ import annotations

import argparse
import threading

from cdf_fabric.stop_signals import stop_on_signals

from .commands import Commands


def _netlab(args: argparse.Namespace) -> int:
    from netlab.profiles import PROFILES, profile
    from netlab.topology import OPERATOR_IP, ROBOT_IP, LinkLab

    if args.list:
        for p in PROFILES.values():
            print(f"{p.name:5s} delay {p.delay_ms:g} +- {p.jitter_ms:g} ms, loss {p.loss_pct:g} %, "
                  f"rate {p.rate_mbit or 'uncapped'} Mbit, stalls {p.stall_ms:g} ms every {p.stall_every_s:g} s")
        return 0
    stop = threading.Event()
    stop_on_signals(stop)
    with LinkLab(profile(args.profile), name=args.name) as lab:
        print(f"netlab {args.profile}: up. operator host: namespace {lab.operator} ({OPERATOR_IP}); "
              f"robot host: namespace {lab.robot} ({ROBOT_IP})", flush=True)
        print(f"  run a node on a host:  ip netns exec {lab.robot} cdf router --listen tcp/{ROBOT_IP}:7447", flush=True)
        print(f"                         ip netns exec {lab.operator} cdf glove ... --connect tcp/{ROBOT_IP}:7447",
              flush=True)
        print("  Ctrl-C tears the lab down (namespaces, rules and queues are removed)", flush=True)
        stop.wait()
    print(f"netlab: down; relay counters {lab.relay_counters}", flush=True)
    return 0


def register(sub: Commands) -> None:
    p = sub.add_parser("netlab", help="rehearse an impaired link: operator and robot namespaces joined by a "
                                      "delay/jitter/loss/bandwidth-capped link (root)")
    p.add_argument("--profile", default="wifi", help="lan | wifi | wan | bad (default wifi)")
    p.add_argument("--name", default="cdflab", help="namespace prefix: NAME-op, NAME-rb, NAME-lk (default cdflab)")
    p.add_argument("--list", action="store_true", help="print the profiles and exit")
    p.set_defaults(func=_netlab)
