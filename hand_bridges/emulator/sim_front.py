"""`cdf emulate hand ... --sim --side SIDE`: the emulator process joined to `cdf sim` over Zenoh.

A node `hand_emu/<side>` subscribes to sim/{side}/hand/state and publishes
sim/{side}/hand/command: at once (within one 5 ms tick) when a bus command
changed a motor, and every 50 ms as keepalive, so the world always holds the
bus's latest commands.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.pubsub import Latest
from cdf_fabric.streams import SIM_HAND_COMMAND, SIM_HAND_STATE

from .sim_link import SimLinkedHand

TICK_S = 0.005
KEEPALIVE_S = 0.05


def run_sim_front(cfg, serve: Callable[..., int]) -> int:
    """Serve a SimLinkedHand on the PTY, linked to the world, until SIGINT/SIGTERM."""
    side = cfg.sim_side
    with Node(NodeIdentity("hand_emu", side), cfg.zenoh, handle_signals=False) as node:
        state = Latest()
        node.subscribe(SIM_HAND_STATE.key(side), state, spec=SIM_HAND_STATE)
        pub = node.publisher(SIM_HAND_COMMAND, side)
        hand = SimLinkedHand(cfg.hand, state)
        stop = threading.Event()
        node.extra_counters = lambda: {"unpowered": hand.unpowered, "requests": hand.requests}
        node.set_health("ok")

        def link() -> None:
            last = 0.0
            while not stop.wait(TICK_S):
                now = time.monotonic()
                if hand.changed or now - last >= KEEPALIVE_S:
                    pub.put(hand.command())
                    last = now
                node.beat()

        linker = threading.Thread(target=link, name="sim-link", daemon=True)
        linker.start()
        try:
            return serve(cfg, hand, stop)
        finally:
            stop.set()
            linker.join(1.0)
