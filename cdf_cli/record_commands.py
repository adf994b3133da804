"""`cdf record` and `cdf replay`."""

from __future__ import annotations

import argparse

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args


def _record(args: argparse.Namespace) -> int:
    from cdf_fabric.joints import HAND_JOINT_COUNTS
    from episode_recorder.node import RecorderConfig, run_recorder

    joints = 16 if (args.hands == "ry-h1" and args.sixteen) else HAND_JOINT_COUNTS[args.hands][0]
    cfg = RecorderConfig(out=args.out, fps=args.fps, task=args.task, duration_s=args.duration, hand=args.hands,
                         hand_joints=joints)
    return run_recorder(cfg, zenoh_config_from_args(args))


def _replay(args: argparse.Namespace) -> int:
    from episode_recorder.replay import run_replay

    return run_replay(args.dir, args.episode, zenoh_config_from_args(args), speed=args.speed)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record episodes of every stream to a LeRobot v3.0 dataset")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset directory (created, or appended to)")
    p.add_argument("--fps", type=int, default=30, help="sampling rate (default 30)")
    p.add_argument("--task", default="teleoperation", help="task description stored with each episode")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="record one episode of S s, then exit")
    p.add_argument("--hands", choices=("ry-h2", "ry-h1", "shadow-sim"), default="ry-h2",
                   help="robot hand type of the rig (fixes the action layout; default ry-h2)")
    p.add_argument("--sixteen", action="store_true", help="RY-H1 with the optional 16th motor")
    add_zenoh_args(p)
    p.set_defaults(func=_record)

    p = sub.add_parser("replay", help="publish a recorded episode back onto the fabric in real time")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--speed", type=float, default=1.0, help="time scale (default 1.0 = original timing)")
    add_zenoh_args(p)
    p.set_defaults(func=_replay)
