"""`cdf tracker` and `cdf calibrate tracker`."""

from __future__ import annotations

import argparse

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _tracker(args: argparse.Namespace) -> int:
    from arm_tracker.node import TrackerConfig, run_tracker
    from arm_tracker.sources.emulated import DEFAULT_SERIALS

    serials = {"left": args.left_serial or (DEFAULT_SERIALS[0] if args.source == "emulated" else ""),
               "right": args.right_serial or (DEFAULT_SERIALS[1] if args.source == "emulated" else "")}
    serials = {side: s for side, s in serials.items() if s}
    if not serials:
        raise SystemExit("cdf tracker: give --left-serial and/or --right-serial (the serial numbers of the trackers)")
    calibration = {side: path for side, path in (("left", args.left_calibration), ("right", args.right_calibration))
                   if path}
    options = {"replay": args.replay, "dropout_every_s": args.dropout_every, "invalid_pct": args.invalid_pct,
               "script": args.script}
    cfg = TrackerConfig(source=args.source, rate_hz=args.rate, stale_s=args.stale_ms / 1000.0, serials=serials,
                        calibration_files=calibration, source_options=options)
    return run_tracker(cfg, zenoh_config_from_args(args))


def _register_node(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tracker", help="VIVE wrist trackers -> tracker/{side}/pose")
    p.add_argument("--source", choices=("openvr", "survive", "emulated"), default="emulated")
    p.add_argument("--left-serial", default=None, help="serial (OpenVR) or name (libsurvive) of the left tracker")
    p.add_argument("--right-serial", default=None, help="serial or name of the right tracker")
    p.add_argument("--left-calibration", default=None, metavar="FILE", help="from `cdf calibrate tracker`")
    p.add_argument("--right-calibration", default=None, metavar="FILE")
    p.add_argument("--rate", type=float, default=100.0, help="publish rate in Hz (default 100, >= 90)")
    p.add_argument("--stale-ms", type=float, default=100.0,
                   help="a source sample older than this is published as valid=false (default 100)")
    p.add_argument("--replay", default=None, metavar="FILE.jsonl", help="emulated: replay a recording")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help="emulated: play the wrist poses of a keyframed operator script (docs/sim.md)")
    p.add_argument("--dropout-every", type=float, default=0.0, metavar="S", help="emulated: lose tracking every S s")
    p.add_argument("--invalid-pct", type=float, default=0.0, help="emulated: %% of garbage samples (NaN, zero quat)")
    add_zenoh_args(p)
    p.set_defaults(func=_tracker)


def _capture_pairs(args: argparse.Namespace) -> list[dict]:
    import sys

    from arm_tracker.capture import mean_tracker_pose, parse_pose
    from cdf_fabric.errors import ConfigError
    from cdf_fabric.session import open_session

    session = open_session(zenoh_config_from_args(args))
    pairs = []
    try:
        while len(pairs) < args.capture:
            k = len(pairs) + 1
            print(f"POSE {k}/{args.capture}: move the wrist to a new orientation, hold it still, then type the "
                  "robot's wrist pose 'x y z qx qy qz qw' and Enter", flush=True)
            line = sys.stdin.readline()
            if not line:
                raise SystemExit("cdf calibrate tracker: input ended before all poses were captured")
            try:
                robot_position, robot_quat = parse_pose(line)
                position, quat = mean_tracker_pose(session, args.side)
            except ConfigError as exc:
                print(f"  not captured: {exc}; try this pose again", flush=True)
                continue
            pairs.append({"tracker": {"position": position, "quat": quat},
                          "robot": {"position": robot_position, "quat": robot_quat}})
            print(f"  captured pose {k}", flush=True)
    finally:
        session.close()
    return pairs


def _calibrate_tracker(args: argparse.Namespace) -> int:
    import json

    from arm_tracker.calibration import TrackerCalibration, residuals, solve_ax_yb
    from cdf_fabric.transforms import pose_matrix

    if args.pairs:
        pairs = json.loads(open(args.pairs).read())
    elif args.capture:
        pairs = _capture_pairs(args)
        if args.save_pairs:
            with open(args.save_pairs, "w") as f:
                json.dump(pairs, f, indent=1)
    else:
        raise SystemExit("cdf calibrate tracker: give --pairs FILE or --capture N")
    base_wrist = [pose_matrix(p["robot"]["position"], p["robot"]["quat"]) for p in pairs]
    world_tracker = [pose_matrix(p["tracker"]["position"], p["tracker"]["quat"]) for p in pairs]
    x, y = solve_ax_yb(base_wrist, world_tracker)
    rot, trans = residuals(x, y, base_wrist, world_tracker)
    cal = TrackerCalibration(side=args.side, base_from_world=x, tracker_to_wrist=y, frame=args.frame)
    out = args.out or f"tracker-{args.side}.calib.json"
    digest = cal.save(out)
    print(f"{len(pairs)} pairs; worst residual {rot:.3f} deg, {trans * 1000:.2f} mm")
    print(f"calibration saved to {out} (hash {digest})")
    return 0


def _register_calibration(calibrate_sub: argparse._SubParsersAction) -> None:
    p = calibrate_sub.add_parser("tracker", help="solve tracker world -> robot base and tracker -> wrist")
    p.add_argument("--side", required=True, choices=("left", "right"))
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--pairs", metavar="FILE.json",
                        help='list of {"tracker": {"position", "quat"}, "robot": {"position", "quat"}} (m, x y z w)')
    source.add_argument("--capture", type=int, metavar="N",
                        help="capture N poses: tracker from the fabric, robot wrist pose typed at the prompt")
    p.add_argument("--save-pairs", default=None, metavar="FILE.json", help="with --capture: keep the pairs")
    p.add_argument("--frame", default="robot_base", help="name of the output frame (default robot_base)")
    p.add_argument("--out", default=None, metavar="FILE")
    add_zenoh_args(p)
    p.set_defaults(func=_calibrate_tracker)


def register(cli: Commands) -> None:
    """`cdf tracker`, `cdf calibrate tracker`."""
    _register_node(cli)
    _register_calibration(cli.group("calibrate"))
