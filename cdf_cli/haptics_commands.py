"""`cdf haptics [run|release|resume] [--side left|right|both]`."""

from __future__ import annotations

import argparse

from cdf_fabric.hands import AMPS_PER_NEWTON
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _haptics(args: argparse.Namespace) -> int:
    if args.action in ("release", "resume"):
        from haptics.node import send_control

        code, text = send_control(zenoh_config_from_args(args), args.action, args.side, args.detail)
        print(f"cdf haptics {args.action}: {text}")
        return code
    from haptics.force import ForceConfig
    from haptics.node import HapticsConfig, run_haptics
    from haptics.policy import PolicyConfig
    from haptics.safety import SafetyConfig

    cfg = HapticsConfig(
        side=args.side,
        force=ForceConfig(amps_per_newton=args.amps_per_newton, tau_s=args.filter_ms / 1000.0),
        policy=PolicyConfig(thresholds_n=tuple(args.thresholds), hysteresis=args.hysteresis),
        safety=SafetyConfig(force_cap_n=args.force_cap, stale_s=args.stale_ms / 1000.0),
    )
    return run_haptics(cfg, zenoh_config_from_args(args))


def register(sub: Commands) -> None:
    p = sub.add_parser("haptics", help="haptics service (Table I policy, safety release); or release / resume it")
    p.add_argument("action", nargs="?", choices=("run", "release", "resume"), default="run",
                   help="run the service (default), or release / resume a running one")
    p.add_argument("--side", choices=("left", "right", "both"), default="both")
    p.add_argument("--detail", default="cdf haptics", help="with release/resume: note logged with the event")
    p.add_argument("--thresholds", type=float, nargs=3, default=[0.1, 0.5, 1.0], metavar=("W1", "W2", "FF"),
                   help="force thresholds in N: waveform 1, waveform 2, cable force (default 0.1 0.5 1.0)")
    p.add_argument("--hysteresis", type=float, default=0.15, help="fraction below a threshold to leave it (0.15)")
    p.add_argument("--amps-per-newton", type=float, default=AMPS_PER_NEWTON,
                   help=f"current per newton (default {AMPS_PER_NEWTON}, the paper's 65 mA per N)")
    p.add_argument("--filter-ms", type=float, default=8.0, help="force low-pass time constant (default 8 ms)")
    p.add_argument("--force-cap", type=float, default=10.0, help="release above this force, N (default 10)")
    p.add_argument("--stale-ms", type=float, default=100.0, help="release when hand data is older (default 100)")
    add_zenoh_args(p)
    p.set_defaults(func=_haptics)
