"""What a simulated world did during an episode: task success and the world state to render it again.

The recorder samples sim/both/world on every slot (when a `cdf sim` runs).
At the end of the episode: `sim` in the episode's metadata (meta/cdf_episodes.json)
says the scene, each success detector's outcome (achieved at any slot, and at
the last one) and the world resets during the episode; the world states
(one per world message, with the slot it arrived in) go to
sim/episode_<start_ns>.jsonl in the dataset, so camera frames at any
resolution and rate can be rendered afterwards from the recorded physics.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from cdf_fabric.pubsub import Latest
from cdf_fabric.streams import SIM_WORLD

log = logging.getLogger(__name__)
MAX_AGE_S = 1.0


class SimEpisode:
    """Per-episode record of sim/both/world."""

    def __init__(self, node, root: Path):
        self.root = root
        self.latest = Latest()
        node.subscribe(SIM_WORLD.key("both"), self.latest, spec=SIM_WORLD)
        self.begin()

    def begin(self) -> None:
        self.rows: list[dict] = []
        self.ever: dict[str, bool] = {}
        self.final: dict[str, bool] = {}
        self.scene = ""
        self.first_resets: int | None = None
        self.resets = 0
        self._seq: int | None = None

    def sample(self, slot: int) -> None:
        got = self.latest.get(MAX_AGE_S)
        if got is None:
            return
        msg = got.msg
        self.scene = msg.scene
        self.final = dict(msg.success)
        for name, ok in msg.success.items():
            self.ever[name] = self.ever.get(name, False) or ok
        if self.first_resets is None:
            self.first_resets = msg.resets
        self.resets = msg.resets - self.first_resets
        if msg.seq != self._seq:
            self._seq = msg.seq
            self.rows.append({"slot": slot, "sim_time": msg.sim_time, "bodies": msg.bodies, "poses": msg.poses,
                              "joints": msg.joints, "robot": msg.robot})

    def end(self, start_ns: int) -> dict | None:
        """The episode's `sim` metadata (None without a world); writes the world states file."""
        if not self.scene:
            return None
        meta = {"scene": self.scene, "success": dict(self.ever), "success_final": dict(self.final),
                "resets": self.resets, "world_states": len(self.rows)}
        rel = f"sim/episode_{start_ns}.jsonl"
        try:
            path = self.root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w") as f:
                for row in self.rows:
                    f.write(json.dumps(row) + "\n")
            meta["world_file"] = rel
        except OSError as exc:      # the episode itself is still saved; the metadata says what is missing
            log.warning("sim world states not written: %s", exc)
            meta["world_file"] = ""
            meta["world_error"] = str(exc)
        return meta
