"""`cdf router`: a Zenoh router run from a Python session."""

from __future__ import annotations

import logging

from ..node import Node, NodeIdentity
from ..session import ZenohConfig

log = logging.getLogger(__name__)


def run_router(zenoh_cfg: ZenohConfig, duration_s: float | None = None) -> int:
    """Run a router until SIGINT/SIGTERM (or `duration_s`); returns the exit code."""
    with Node(NodeIdentity("router", "both"), zenoh_cfg) as node:
        log.info("router up: %s", zenoh_cfg.describe())
        print(f"cdf router: listening ({zenoh_cfg.describe()})", flush=True)
        node.wait(duration_s)
    return 0
