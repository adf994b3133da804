"""`cdf sim`: the simulated workcell (MuJoCo) behind the emulators."""

from __future__ import annotations

import argparse

from cdf_fabric.messages import SIM_SCENES
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args
from workcell.scene_hands import SIM_HAND_MODELS

from .commands import Commands


def _sim(args: argparse.Namespace) -> int:
    from cdf_fabric.robots import DEFAULT_ROBOT, ConfigError, load_robot
    from workcell.node import SimConfig, run_sim

    robot = args.robot or (str(DEFAULT_ROBOT) if args.arms else None)
    if robot:
        try:
            load_robot(robot)
        except ConfigError as exc:
            raise SystemExit(f"cdf sim: {exc}") from None
    return run_sim(SimConfig(scene=args.scene, seed=args.seed, hand=args.hand, robot=robot),
                   zenoh_config_from_args(args))


def register(sub: Commands) -> None:
    p = sub.add_parser("sim", help="simulated workcell: a MuJoCo world the emulators in --sim mode join")
    p.add_argument("--scene", choices=SIM_SCENES, default="cups", help="scene (default cups)")
    p.add_argument("--seed", type=int, default=0, help="seed of the objects' start poses (default 0)")
    p.add_argument("--hand", choices=SIM_HAND_MODELS, default=None,
                   help="the hand on both wrists (default: the scene's: shadow for shadow-gestures, else ry-h2)")
    p.add_argument("--arms", action="store_true",
                   help="the hands ride the shipped robot's arms and this world is their driver: it follows "
                        "arm/{side}/command and lift/both/command (`cdf arm --backend zenoh`) and publishes "
                        "arm/{side}/state; the tracker poses then move the hands only through the arm teleop")
    p.add_argument("--robot", default=None, metavar="ROBOT_FILE", help="like --arms, on this robot file's arms")
    add_zenoh_args(p)
    p.set_defaults(func=_sim)
