"""`cdf arm`, `cdf clutch`, `cdf emulate arm`: wrist poses -> clutch -> IK -> robot arm joints."""

from __future__ import annotations

import argparse
import sys

from cdf_fabric.errors import ConfigError
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _need_arm_extra() -> None:
    try:
        import mink  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"the arm teleop node needs the 'arm' extra (pip install 'cdf-teleop[arm]'): {exc}") from exc


def _robot_file(args: argparse.Namespace) -> str:
    if args.robot:
        return args.robot
    from cdf_fabric.robots import DEFAULT_ROBOT

    return str(DEFAULT_ROBOT)


def _arm(args: argparse.Namespace) -> int:
    _need_arm_extra()
    from arm_teleop.clutch import MappingConfig
    from arm_teleop.node import ArmTeleopConfig, run_arm_teleop

    if args.position_scale <= 0 or not 0 <= args.rotation_scale <= 1 or args.pose_timeout_ms <= 0:
        raise ConfigError("--position-scale must be > 0, --rotation-scale in [0, 1], --pose-timeout-ms > 0")
    cfg = ArmTeleopConfig(side=args.side, robot_file=_robot_file(args), backend=args.backend,
                          mapping=MappingConfig(args.position_scale, args.rotation_scale),
                          pose_timeout_s=args.pose_timeout_ms / 1000.0,
                          allow_uncalibrated=args.allow_uncalibrated)
    return run_arm_teleop(cfg, zenoh_config_from_args(args))


def _emulated_arm(args: argparse.Namespace) -> int:
    _need_arm_extra()
    from arm_teleop.emulator.driver import run_emulated_arm
    from cdf_fabric.robots import load_robot

    robot = load_robot(_robot_file(args))
    robot.arm(args.side)
    drive_lift = robot.lift is not None and robot.lift.commanded_by == args.side and not args.no_lift
    return run_emulated_arm(robot, args.side, zenoh_config_from_args(args), drive_lift)


def _clutch(args: argparse.Namespace) -> int:
    from cdf_fabric.control import ask
    from cdf_fabric.streams import CLUTCH_QUERY

    cfg = zenoh_config_from_args(args)
    if args.action == "pedal":
        from .clutch_pedal import run_pedal

        return run_pedal(cfg, args.side)
    params = {"on": {"action": "engage"}, "off": {"action": "release"}, "status": {"action": "status"}}[args.action]
    texts = ask(cfg, CLUTCH_QUERY.key(args.side), params)
    if not texts:
        print(f"cdf clutch: no arm teleop node answered on {CLUTCH_QUERY.key(args.side)} "
              f"(is `cdf arm --side {args.side}` running in this namespace?)", file=sys.stderr)
        return 1
    print(f"cdf clutch {args.side}: " + "; ".join(texts))
    return 1 if any(t.startswith("error") for t in texts) else 0


def register(sub: Commands) -> None:
    p = sub.add_parser("arm", help="arm teleop: tracker/{side}/pose -> clutch -> IK -> arm/{side}/command")
    p.add_argument("--side", choices=("left", "right"), required=True)
    p.add_argument("--robot", default=None, metavar="ROBOT_FILE",
                   help="robot file (TOML beside its MJCF; default: the shipped agibot-like robot)")
    p.add_argument("--backend", choices=("emulated", "zenoh"), default="emulated",
                   help="emulated: run a kinematic arm driver in this process; zenoh: the lab's driver "
                        "consumes arm/{side}/command and publishes arm/{side}/state")
    p.add_argument("--position-scale", type=float, default=1.0, help="end-effector metres per wrist metre")
    p.add_argument("--rotation-scale", type=float, default=1.0, help="fraction of the wrist rotation applied")
    p.add_argument("--pose-timeout-ms", type=float, default=100.0, help="older wrist poses release the clutch")
    p.add_argument("--allow-uncalibrated", action="store_true",
                   help="accept poses not in robot_base (emulated rigs only: the arm moves in the tracker frame)")
    add_zenoh_args(p)
    p.set_defaults(func=_arm)

    p = sub.add_parser("clutch", help="engage / release / query an arm's clutch, or a keyboard pedal")
    p.add_argument("side", choices=("left", "right"))
    p.add_argument("action", choices=("on", "off", "status", "pedal"),
                   help="on = engage, off = release; pedal = hold SPACE in this terminal to engage")
    add_zenoh_args(p)
    p.set_defaults(func=_clutch)
    _register_emulator(sub.group("emulate"))


def _register_emulator(emulate_sub: argparse._SubParsersAction) -> None:
    p = emulate_sub.add_parser("arm", help="emulated arm driver: arm/{side}/command -> kinematic arm -> state")
    p.add_argument("--side", choices=("left", "right"), required=True)
    p.add_argument("--robot", default=None, metavar="ROBOT_FILE")
    p.add_argument("--no-lift", action="store_true", help="do not drive the lift even on its commanding side")
    add_zenoh_args(p)
    p.set_defaults(func=_emulated_arm)
