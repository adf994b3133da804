"""The hand bridge's link to the simulated world, for a hand whose bus is the world (spec `bus = "sim"`).

The Shadow-class hand has no serial bus to emulate (the real one speaks
EtherCAT); in `cdf sim` its joints are servos of the world.  The bridge
sends each cycle's joint targets as `sim/{side}/hand/command` (one row per
joint, a fraction of the joint's range) and reads the joints the physics
measured from `sim/{side}/hand/state`; what it publishes on hand/{side}/*
is then a measurement, like a real hand's.  Without a fresh world state
(no `cdf sim`, or one running another hand) it has nothing to report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdf_fabric.messages import SimHandCommand
from cdf_fabric.node import Node
from cdf_fabric.pubsub import Latest
from cdf_fabric.streams import SIM_HAND_COMMAND, SIM_HAND_STATE

from .models import HandModel

STALE_S = 0.5          # an older world state is no measurement (the world stopped or starved)
SPEED = 10.0           # full ranges per second: the bridge's smoother bounds the motion, not the world
CURRENT_LIMIT_A = 1.0  # not used by the world's joint servos (docs/sim.md); sent for the schema


@dataclass
class WorldReading:
    """One world state in the hand's joint space."""

    position: np.ndarray       # rad
    velocity: np.ndarray       # rad/s
    current: list[float]       # A, per joint's driving actuator
    contact: list[float]       # N on each joint's link
    resets: int                # the world's resets so far (a reset puts the hand back at the start)


class WorldLink:
    """Joint targets to the world, measured joints back."""

    def __init__(self, node: Node, side: str, model: HandModel):
        self.model = model
        self.lo = np.asarray(model.lo)
        self.span = np.asarray(model.hi) - self.lo
        self.pub = node.publisher(SIM_HAND_COMMAND, side)
        self.state = Latest()
        node.subscribe(SIM_HAND_STATE.key(side), self.state, spec=SIM_HAND_STATE, single_producer=True)
        n = len(model.joints)
        self._fixed = {"speed": [SPEED] * n, "current_limit": [CURRENT_LIMIT_A] * n}
        self._all = {True: [True] * n, False: [False] * n}

    def command(self, target: np.ndarray) -> None:
        """Send one cycle's joint targets (rad, already clipped to the joint ranges)."""
        self._send(target, enabled=True)

    def release(self, position: np.ndarray) -> None:
        """The bridge stops: every joint told nothing (`enabled` false), so the world holds it where it is."""
        self._send(position, enabled=False)

    def _send(self, joints: np.ndarray, enabled: bool) -> None:
        fraction = np.minimum(np.maximum((joints - self.lo) / self.span, 0.0), 1.0)
        self.pub.put(SimHandCommand(hand=self.model.name, target=fraction.tolist(), enabled=self._all[enabled],
                                    **self._fixed))

    def reading(self) -> WorldReading | None:
        """The newest world state of this hand, or None (none within STALE_S, or another hand's)."""
        got = self.state.get(STALE_S)
        if got is None or got.msg.hand != self.model.name or len(got.msg.position) != len(self.lo):
            return None
        msg = got.msg
        return WorldReading(position=self.lo + np.asarray(msg.position) * self.span,
                            velocity=np.asarray(msg.velocity) * self.span,
                            current=list(msg.current), contact=list(msg.contact), resets=msg.resets)
