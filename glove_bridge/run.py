"""Running one glove bridge process: start-up safety, guardian, node, shutdown."""

from __future__ import annotations

import logging

from cdf_fabric.heartbeat import heartbeat_path
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.priority import GLOVE_NICE, raise_priority
from cdf_fabric.session import ZenohConfig

from .board import open_board
from .guardian import start_guardian
from .node import GloveBridge, GloveBridgeConfig

log = logging.getLogger(__name__)
UNCAPPED_NOMINAL_HZ = 1000.0


def run_glove_bridge(cfg: GloveBridgeConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the glove bridge until SIGINT/SIGTERM; the glove is left safe on exit.

    The first writes are torque off + LRAs off; then the guardian starts
    (guardian.py), armed while the loop runs, so a dead or hung bridge still
    leaves the glove safe.
    """
    priority = raise_priority(GLOVE_NICE)      # first: every thread started later inherits it
    identity = NodeIdentity("glove", cfg.side)
    board = open_board(cfg.board, cfg.open_wait_s)
    safe = board.safe_state()     # first writes at every start: whatever a previous run left on
    if not safe:
        log.warning("glove %s: torque off / LRAs off at start not acknowledged; the loop retries", cfg.side)
    digest = config_hash({"side": cfg.side, "board": cfg.board.__dict__, "rate": cfg.rate_hz,
                            "follow": cfg.follow_hz, "aux": cfg.aux_hz})
    guardian = None
    try:
        guardian = start_guardian(cfg.board, heartbeat_path(identity, zenoh_cfg.namespace), cfg.guardian_timeout_s)
        with Node(identity, zenoh_cfg, config_digest=digest) as node:   # the guardian starts meanwhile
            guardian.wait_ready()
            bridge = GloveBridge(cfg, node, board)
            if bridge.calib_hash:
                node.config_digest = bridge.calib_hash
            cable = ("cable calibrated" if bridge.cable_calibrated else
                     f"cable NOT calibrated: follow at low torque, PWM {cfg.uncalibrated_follow_pwm} of "
                     f"{cfg.torque_pwm}; run `cdf calibrate cable`")
            print(f"cdf glove {cfg.side}: running on {cfg.board.port} "
                  f"(calibration {bridge.calib_hash or 'none'}; {cable}; guardian pid {guardian.pid}; {priority})", flush=True)
            if not bridge.cable_calibrated:
                log.warning("glove %s: %s", cfg.side, cable)
            bridge.guardian = guardian
            board.progress = node.beat
            try:
                # no cap: back to back, each cycle paced by the board's replies (the nominal rate is for stats)
                node.run_loop(cfg.rate_hz or UNCAPPED_NOMINAL_HZ, bridge.step, paced=cfg.rate_hz > 0)
            finally:
                bridge.shutdown()
                guardian.disarm()        # stopping on purpose: no more heartbeats from here
                safe = bridge.safe
    finally:
        board.close()
        if guardian is not None:
            guardian.release(safe)
    return 0
