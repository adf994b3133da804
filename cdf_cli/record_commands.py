"""`cdf record` (run a recorder, or `start|stop|status` a running one) and `cdf replay`."""

from __future__ import annotations

import argparse

from cdf_fabric.hands import DEFAULT_HAND, hand_spec, hand_types
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _record(args: argparse.Namespace) -> int:
    if args.action is not None:
        from episode_recorder.control import run_control

        return run_control(zenoh_config_from_args(args), args.action, args.task, args.timeout,
                           wait_s=0.0 if args.no_wait else args.timeout)
    if not args.out:
        args.parser.error("--out DIR is required to run a recorder (or give start, stop or status)")
    from episode_recorder.node import RecorderConfig, run_recorder

    joints = hand_spec(args.hands).count(args.sixteen)
    cfg = RecorderConfig(out=args.out, fps=args.fps, task=args.task or "teleoperation", duration_s=args.duration,
                         hand=args.hands, hand_joints=joints, arm_joints=args.arm_joints,
                         write_delay_s=args.inject_write_delay,
                         cameras=tuple(n for n in (args.cameras or "").split(",") if n), video_codec=args.video_codec,
                         camera_depth=args.camera_depth)
    return run_recorder(cfg, zenoh_config_from_args(args))


def _replay(args: argparse.Namespace) -> int:
    from episode_recorder.replay import run_replay

    return run_replay(args.dir, args.episode, zenoh_config_from_args(args), speed=args.speed, force=args.force)


def register(sub: Commands) -> None:
    p = sub.add_parser(
        "record", help="record episodes of every stream to a LeRobot v3.0 dataset; start|stop|status a running one",
        description="Without ACTION: run a recorder (--out DIR). With ACTION: control the recorder already "
                    "running in this namespace (start [--task T], stop, status) through recorder/control.")
    p.add_argument("action", nargs="?", choices=("start", "stop", "status"),
                   help="control a running recorder instead of running one")
    p.add_argument("--out", metavar="DIR", help="dataset directory (created, or appended to)")
    p.add_argument("--fps", type=int, default=30, help="sampling rate (default 30)")
    p.add_argument("--task", default=None, help="task description stored with each episode (also for `start`)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="record one episode of S seconds of wall time, then exit")
    p.add_argument("--hands", choices=hand_types(), default=DEFAULT_HAND,
                   help=f"robot hand type of the rig (fixes the action layout; default {DEFAULT_HAND})")
    p.add_argument("--sixteen", action="store_true", help="RY-H1 with the optional 16th motor")
    p.add_argument("--arm-joints", type=int, default=0, choices=range(0, 17), metavar="N",
                   help="also record both arms' N joints (arm/{side}/state, arm/{side}/command) and the lift "
                        "(lift/both/*): 7 for the shipped agibot-like robot (default 0: no arms)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                   help="start|stop|status: how long to wait for the recorder's answer, and for a stop's write")
    p.add_argument("--no-wait", action="store_true", help="stop: do not wait for the episode's write to finish")
    p.add_argument("--cameras", default=None, metavar="NAME[,NAME...]",
                   help="record these cameras (camera/NAME/color) as video features observation.images.NAME")
    p.add_argument("--video-codec", choices=("h264", "av1"), default="h264",
                   help="episode video codec: h264 (libx264, fast; default) or av1 (SVT-AV1, smaller, slower)")
    p.add_argument("--camera-depth", action="store_true",
                   help="also keep camera/NAME/depth losslessly beside the episode (cdf_depth/, see docs/cameras.md)")
    p.add_argument("--inject-write-delay", type=float, default=0.0, metavar="S",
                   help="fault injection: every episode write takes S s longer (a slow disk)")
    add_zenoh_args(p)
    p.set_defaults(func=_record, parser=p)

    p = sub.add_parser("replay", help="publish a recorded episode back onto the fabric in real time")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--speed", type=float, default=1.0, help="time scale (default 1.0 = original timing)")
    p.add_argument("--force", action="store_true",
                   help="publish even though a live producer of the same key exists")
    add_zenoh_args(p)
    p.set_defaults(func=_replay)
