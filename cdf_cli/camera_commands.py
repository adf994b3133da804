"""`cdf camera`: one camera bridge node."""

from __future__ import annotations

import argparse

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _camera(args: argparse.Namespace) -> int:
    from camera_bridge.node import CameraConfig, run_camera

    options = {}
    if args.source == "emulated" and args.unplug_at is not None:
        options = {"unplug_at_s": args.unplug_at, "unplug_for_s": args.unplug_for, "unplug_every_s": args.unplug_every}
    if args.source == "sim":
        options = {"camera": args.sim_camera or args.name, "zenoh_cfg": zenoh_config_from_args(args)}
    cfg = CameraConfig(name=args.name, source=args.source, serial=args.serial or "", device=args.device or "",
                       width=args.width, height=args.height, fps=args.fps, depth=args.depth,
                       jpeg_quality=args.jpeg_quality, nice=args.nice, source_options=options)
    return run_camera(cfg, zenoh_config_from_args(args))


def register(sub: Commands) -> None:
    p = sub.add_parser("camera", help="a RealSense / UVC / emulated camera -> camera/{name}/color, depth, info")
    p.add_argument("--name", required=True, help="camera name in the keys, e.g. head, left_wrist, right_wrist")
    p.add_argument("--source", required=True, choices=("realsense", "uvc", "emulated", "sim"),
                   help="sim: render a camera of a running `cdf sim` world (docs/sim.md)")
    p.add_argument("--sim-camera", default=None, metavar="NAME",
                   help="sim: the world's camera (head, left_wrist, right_wrist; default: --name)")
    p.add_argument("--serial", default=None, help="realsense: serial number of the camera (default: the only one)")
    p.add_argument("--device", default=None, metavar="/dev/videoN", help="uvc: the V4L2 device (default /dev/video0)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--depth", action="store_true", help="also publish depth aligned to color (realsense, emulated)")
    p.add_argument("--jpeg-quality", type=int, default=85, choices=range(1, 101), metavar="1..100",
                   help="JPEG quality of camera/{name}/color (default 85)")
    p.add_argument("--nice", type=int, default=10, choices=range(0, 20), metavar="0..19",
                   help="lower CPU priority of the bridge (default 10: images yield to the control path)")
    p.add_argument("--unplug-at", type=float, default=None, metavar="S",
                   help="emulated: unplug the camera S seconds after start (fault injection)")
    p.add_argument("--unplug-for", type=float, default=1.0, metavar="S", help="emulated: stay unplugged S seconds")
    p.add_argument("--unplug-every", type=float, default=0.0, metavar="S", help="emulated: repeat the unplug every S s")
    add_zenoh_args(p)
    p.set_defaults(func=_camera)
