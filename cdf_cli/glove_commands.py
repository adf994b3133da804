"""Subcommands of the glove side: `cdf emulate glove`, `cdf glove`, `cdf calibrate glove`."""

from __future__ import annotations

import argparse
import sys
import time

from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args

from .commands import Commands


def _pose_held(args: argparse.Namespace, settle_s: float = 0.0) -> bool:
    """Wait until the operator holds the pose (Enter, or --yes after --step-delay); False if input ended."""
    if args.yes:
        time.sleep(args.step_delay)
        return True
    print("Press Enter when the pose is held.", flush=True)
    if sys.stdin.readline() == "":
        print("calibration aborted (no input)", file=sys.stderr)
        return False
    time.sleep(settle_s)
    return True


def _emulate_glove(args: argparse.Namespace) -> int:
    from cdf_fabric.emulation.pty import LinkConfig
    from glove_bridge.emulator.firmware import FirmwareConfig
    from glove_bridge.emulator.main import GloveEmulatorConfig, run_glove_emulator
    from glove_bridge.emulator.operator_hand import OperatorHandConfig

    cfg = GloveEmulatorConfig(
        link=LinkConfig(link=args.link, baud=args.baud, drop_pct=args.drop_pct, corrupt_pct=args.corrupt_pct,
                        delay_ms=args.delay_ms, disconnect_after_s=args.disconnect_after,
                        reconnect_after_s=args.reconnect_after, seed=args.seed),
        hand=OperatorHandConfig(static_pose=args.pose, noise_counts=args.noise, seed=args.seed,
                                drift_counts_per_min=args.drift, pip_gain=args.pip_gain),
        firmware=FirmwareConfig(zero_error_counts=args.zero_error, seed=args.seed,
                                cable_r_s_mm=args.cable_radius_mm),
        pose_sequence=tuple(p for p in (args.pose_sequence or "").split(",") if p),
        trace_writes=args.trace_writes,
        script=(args.script, args.script_side) if args.script else None,
    )
    return run_glove_emulator(cfg)


def _register_emulator(emulate_sub: argparse._SubParsersAction) -> None:
    p = emulate_sub.add_parser("glove", help="emulate a CDF glove control board on a pseudo-terminal")
    p.add_argument("--link", required=True, metavar="PATH", help="symlink to create for the emulated port")
    p.add_argument("--baud", type=int, default=500_000, help="modelled line rate (default 500000)")
    p.add_argument("--pose", default=None, help="hold one static pose (flat, fist, pinch, grasp, spread; hook and "
                                                "press break the PIP-DIP coupling) instead of cycling motions")
    p.add_argument("--pose-sequence", default=None, metavar="P1,P2,..",
                   help="hold P1; each SIGUSR1 moves to the next pose (scripted calibration)")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help="play the glove poses of a keyframed operator script (docs/sim.md); see --script-side")
    p.add_argument("--script-side", choices=("left", "right"), default="left",
                   help="which hand of the script this glove is (default left)")
    p.add_argument("--noise", type=float, default=0.6, help="per-channel noise, counts std (default 0.6)")
    p.add_argument("--drift", type=float, default=3.0, help="slow drift amplitude, counts (default 3)")
    p.add_argument("--pip-gain", type=float, default=1.0, metavar="G",
                   help="operator's PIP = G x the PIP-DIP coupling's PIP in every pose (default 1: follows it)")
    p.add_argument("--zero-error", type=float, default=0.0, metavar="COUNTS",
                   help="error of the zeros stored in flash at boot (std, counts; default 0)")
    p.add_argument("--drop-pct", type=float, default=0.0, help="%% of requests left unanswered")
    p.add_argument("--corrupt-pct", type=float, default=0.0, help="%% of replies with one bit flipped")
    p.add_argument("--delay-ms", type=float, default=0.0, help="extra delay before every reply")
    p.add_argument("--disconnect-after", type=float, default=None, metavar="S",
                   help="unplug after S seconds (or at SIGUSR2; one unplug per run); without --reconnect-after "
                        "the emulator then exits")
    p.add_argument("--reconnect-after", type=float, default=None, metavar="S",
                   help="after an unplug (--disconnect-after or SIGUSR2): plug back in S seconds later")
    p.add_argument("--seed", type=int, default=1, help="random seed of noise and faults")
    p.add_argument("--cable-radius-mm", type=float, default=10.0, metavar="MM",
                   help="true servo flange radius of the emulated glove (the bridge's model assumes 10)")
    p.add_argument("--trace-writes", action="store_true", help="print every write the board receives as JSON")
    p.set_defaults(func=_emulate_glove)


def _board_config(args: argparse.Namespace):
    from glove_bridge.board import BoardConfig

    return BoardConfig(port=args.port, baud=args.baud, reply_timeout_s=args.reply_timeout_ms / 1000.0,
                       retries=args.retries)


def _add_board_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--side", required=True, choices=("left", "right"))
    p.add_argument("--port", required=True, metavar="PATH", help="serial port of the glove board (or pyserial URL)")
    p.add_argument("--baud", type=int, default=500_000, help="line rate (default 500000)")
    p.add_argument("--reply-timeout-ms", type=float, default=15.0, help="reply timeout per request (default 15)")
    p.add_argument("--retries", type=int, default=2, help="retries per transaction (default 2)")


def _glove(args: argparse.Namespace) -> int:
    from glove_bridge.node import GloveBridgeConfig
    from glove_bridge.run import run_glove_bridge

    cfg = GloveBridgeConfig(side=args.side, board=_board_config(args), calibration_file=args.calibration,
                            rate_hz=args.rate, follow_hz=args.follow_rate, aux_hz=args.aux_rate,
                            haptics_timeout_s=args.haptics_timeout_ms / 1000.0,
                            degraded_after=args.degraded_after, open_wait_s=args.open_wait,
                            guardian_timeout_s=args.guardian_timeout_ms / 1000.0)
    return run_glove_bridge(cfg, zenoh_config_from_args(args))


def _register_node(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("glove", help="glove bridge: board -> glove/{side}/joints; haptics -> servos and LRAs")
    _add_board_args(p)
    p.add_argument("--calibration", default=None, metavar="FILE", help="calibration file from `cdf calibrate glove`")
    p.add_argument("--rate", type=float, default=0.0,
                   help="cycle rate cap in Hz (default 0: no cap, back to back at the line's pace)")
    p.add_argument("--follow-rate", type=float, default=100.0, metavar="HZ",
                   help="moving servo targets are written at most this often (default 100; a mode change at once)")
    p.add_argument("--aux-rate", type=float, default=100.0, metavar="HZ",
                   help="publish rate of glove/{side}/raw and glove/{side}/servo (default 100)")
    p.add_argument("--haptics-timeout-ms", type=float, default=200.0,
                   help="older haptics commands release (LRAs off, torque off); default 200")
    p.add_argument("--degraded-after", type=int, default=5, help="failed cycles before health=degraded (default 5)")
    p.add_argument("--open-wait", type=float, default=5.0, metavar="S", help="wait S seconds for the port at start")
    p.add_argument("--guardian-timeout-ms", type=float, default=100.0, metavar="MS",
                   help="the guardian releases the glove when the loop's heartbeat is older (default 100)")
    add_zenoh_args(p)
    p.set_defaults(func=_glove)


CALIBRATION_STEPS = (
    ("flat", "Lay the hand flat, fingers together and straight, thumb beside the index."),
    ("fist", "Close the hand into a tight fist, thumb over the fingers."),
    ("spread", "Open the hand flat and spread the fingers and thumb as wide as is comfortable."),
)


def _calibrate_glove(args: argparse.Namespace) -> int:

    from glove_bridge.board import open_board
    from glove_bridge.calibrate_session import mean_pose, zero_board
    from glove_bridge.calibration import fit_calibration
    from glove_bridge.kinematics import KinematicsConfig

    kin = KinematicsConfig()
    board = open_board(_board_config(args), wait_s=2.0)
    poses = {}
    try:
        for name, instruction in CALIBRATION_STEPS:
            print(f"STEP {name}: {instruction}", flush=True)
            if not _pose_held(args):
                return 1
            if name == "flat":
                zero_board(board)
            poses[name] = mean_pose(board, args.samples, kin)
            print(f"  captured {name}", flush=True)
    finally:
        board.close()
    cal = fit_calibration(args.side, poses["flat"], poses["fist"], poses["spread"])
    out = args.out or f"glove-{args.side}.calib.json"
    digest = cal.save(out)
    print(f"calibration saved to {out} (hash {digest})", flush=True)
    return 0


def _calibrate_cable(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from glove_bridge.board import open_board
    from glove_bridge.cable import CableConfig
    from glove_bridge.cable_calibration import CableRecorder, fit_cable
    from glove_bridge.calibration import GloveCalibration, load_calibration
    from glove_bridge.kinematics import KinematicsConfig

    cal = load_calibration(args.calibration) if args.calibration else GloveCalibration(side=args.side)
    if cal.side not in ("", args.side):
        print(f"{args.calibration} calibrates the {cal.side} glove, not the {args.side} one", file=sys.stderr)
        return 2
    board = open_board(_board_config(args), wait_s=2.0)
    try:
        if not any(board.safe_state() for _ in range(5)):
            print("the board did not acknowledge torque off: check the link, then retry", file=sys.stderr)
            return 1
        print("Torque is off: the cables follow your fingers freely.", flush=True)
        recorder = CableRecorder(board, cal, KinematicsConfig(), CableConfig())
        recorder.start()
        try:
            for name, instruction in CALIBRATION_STEPS:
                print(f"STEP {name}: {instruction} Move there slowly and hold still.", flush=True)
                if not _pose_held(args, settle_s=args.hold):
                    return 1
                print(f"  captured {name} ({len(recorder.measured)} steady samples so far)", flush=True)
        finally:
            recorder.stop()
    finally:
        board.close()
    cal.cable = fit_cable(np.asarray(recorder.model_ticks), np.asarray(recorder.measured))
    for finger, fit in cal.cable.items():
        print(f"  {finger:6s} scale {fit.scale:.3f}  offset {fit.offset_ticks:+.0f} ticks  "
              f"residual {fit.residual_ticks:.1f} ticks RMS  ({fit.samples} samples)", flush=True)
    out = args.out or args.calibration or f"glove-{args.side}.calib.json"
    digest = cal.save(out)
    print(f"cable calibration saved to {out} (hash {digest})", flush=True)
    return 0


def _register_calibration(calibrate_sub: argparse._SubParsersAction) -> None:
    p = calibrate_sub.add_parser("glove", help="guided glove calibration: flat (board zero), fist, spread")
    _add_board_args(p)
    p.add_argument("--out", default=None, metavar="FILE", help="output file (default glove-SIDE.calib.json)")
    p.add_argument("--samples", type=int, default=50, help="position reads averaged per pose (default 50)")
    p.add_argument("--yes", action="store_true", help="no prompts: wait --step-delay seconds per step")
    p.add_argument("--step-delay", type=float, default=3.0, metavar="S", help="seconds per step with --yes")
    p.set_defaults(func=_calibrate_glove)

    p = calibrate_sub.add_parser("cable", help="cable calibration: torque off, flat -> fist -> spread, fit the "
                                               "cable model per finger (after `cdf calibrate glove`)")
    _add_board_args(p)
    p.add_argument("--calibration", default=None, metavar="FILE",
                   help="glove calibration to extend (default: uncalibrated joints)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="output file (default: the --calibration file, else glove-SIDE.calib.json)")
    p.add_argument("--hold", type=float, default=0.5, metavar="S", help="seconds recorded after each Enter")
    p.add_argument("--yes", action="store_true", help="no prompts: wait --step-delay seconds per step")
    p.add_argument("--step-delay", type=float, default=3.0, metavar="S", help="seconds per step with --yes")
    p.set_defaults(func=_calibrate_cable)


def register(cli: Commands) -> None:
    """`cdf glove`, `cdf emulate glove`, `cdf calibrate glove|cable`."""
    _register_node(cli)
    _register_emulator(cli.group("emulate"))
    _register_calibration(cli.group("calibrate"))
