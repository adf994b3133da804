"""Test helper: a haptics service for the left side alone, with its outputs collected."""

from __future__ import annotations

from dataclasses import dataclass

from cdf_fabric.streams import HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS

from ..conftest import wait_for_line
from .fabric import Collector


@dataclass
class HapticsWatch:
    """The running `cdf haptics --side left` and what it publishes, as seen on the fabric."""

    proc: object
    session: object
    commands: Collector
    releases: Collector
    status: Collector


def start_left_haptics(procs, router, zsession) -> HapticsWatch:
    """Start haptics for the left side and collect its commands, release events and status."""
    haptics = procs.cdf("haptics", "--side", "left", "--connect", router)
    wait_for_line(haptics, "running")
    session = zsession(router)
    return HapticsWatch(haptics, session,
                        Collector(session, "haptics/left/command", HAPTICS_COMMAND),
                        Collector(session, "haptics/left/release", HAPTICS_RELEASE),
                        Collector(session, "haptics/left/status", NODE_STATUS))
