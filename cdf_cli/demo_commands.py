"""`cdf demo`."""

from __future__ import annotations

import argparse
import os

from cdf_fabric.hands import DEFAULT_HAND, hand_types
from cdf_fabric.messages import SIM_SCENES
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands, wxh


def _demo(args: argparse.Namespace) -> int:
    from .launch.demo import DemoConfig, run_demo

    zcfg = zenoh_config_from_args(args)
    cfg = DemoConfig(duration_s=args.duration, hands=args.hands, web=args.web, web_port=args.port,
                     grpc_port=args.grpc_port, web_host=args.web_host, save=args.save,
                     record=args.record, summary_path=args.summary, zenoh=zcfg, cameras=args.cameras == "on",
                     camera_size=args.camera_size, arms=_arms(args.arms),
                     sim_scene=args.sim, sim_seed=args.seed)
    return run_demo(cfg)


def _arms(choice: str) -> bool:
    """on / off / auto (on when the `arm` extra is installed); `on` without it is a clear error."""
    import importlib.util

    missing = [m for m in ("mink", "mujoco", "daqp") if importlib.util.find_spec(m) is None]
    if choice == "on" and missing:
        raise SystemExit(f"cdf demo: --arms on needs the arm extra ({', '.join(missing)} missing): "
                         "pip install 'cdf-teleop[arm]'")
    if choice == "auto" and missing:
        print(f"cdf demo: no arms ({', '.join(missing)} not installed; pip install 'cdf-teleop[arm]' adds them)",
              flush=True)
    return choice == "on" or (choice == "auto" and not missing)


def _size(text: str) -> tuple[int, int]:
    w, h = wxh(text)
    if w < 64 or h < 48 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"{text}: width >= 64, height >= 48, both even")
    return w, h


def register(sub: Commands) -> None:
    p = sub.add_parser("demo", help="the whole bimanual rig on emulated devices, in one command")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--hands", choices=hand_types(bus="ruiyan"), default=DEFAULT_HAND,
                   help=f"robot hand type, on emulated Ruiyan hands (default {DEFAULT_HAND})")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--web", action="store_true", help="serve the rerun web viewer (see --port)")
    out.add_argument("--save", default=None, metavar="FILE.rrd", help="rerun recording (default: a temp file)")
    p.add_argument("--port", type=int, default=9090, help="web viewer port with --web (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="rerun data port with --web (default 9876)")
    p.add_argument("--web-host", default=os.environ.get("CDF_WEB_HOST"), metavar="HOST",
                   help="address the printed viewer URL uses (default: env CDF_WEB_HOST, else the host name)")
    p.add_argument("--record", default=None, metavar="DIR", help="also record a LeRobot v3.0 episode to DIR")
    p.add_argument("--summary", default=None, metavar="FILE.json", help="write the end summary as JSON")
    p.add_argument("--cameras", choices=("on", "off"), default="on",
                   help="three emulated cameras head, left_wrist, right_wrist (default on)")
    p.add_argument("--camera-size", type=_size, default=(320, 240), metavar="WxH",
                   help="emulated camera size (default 320x240)")
    p.add_argument("--arms", choices=("auto", "on", "off"), default="auto",
                   help="both arms following the emulated wrists with the clutch engaged: on the emulated "
                        "backend, or with --sim on the world's arms (cdf sim --arms, the hands ride them); "
                        "default auto: on when the `arm` extra is installed")
    p.add_argument("--sim", default=None, metavar="SCENE", choices=SIM_SCENES,
                   help="in front of a simulated workcell (`cdf sim --scene SCENE`, hand emulators --sim) with the "
                        "scripted operator; without --duration: one run of the script (docs/sim.md)")
    p.add_argument("--seed", type=int, default=0, help="with --sim: seed of the objects' start poses (default 0)")
    add_zenoh_args(p, default_mode="router")
    p.set_defaults(func=_demo)
