"""Glove joints (20, rad) -> hand joint targets, from a per-hand config file.

Each hand joint is  clamp(offset + scale * sum_k(weight_k * glove[source_k]), lo, hi)
with lo / hi the tighter of the config's and the hand model's range.  The
shipped configs (hand_bridges/configs/*.json) hold the paper's mappings:
- RY-H2: index..pinky from their DIP; thumb bend from IP; thumb rotation from
  TM split.
- RY-H1: per finger swing from MCP split, proximal from MCP bend, distal from
  PIP and DIP (mean); thumb swing from TM split, proximal from TM bend, distal
  from IP (16th motor from MCP); motors then through the differential pair.
- Shadow (shadow and shadow-sim, one file): every joint, with DIP (J1) and
  PIP (J2) driven separately, which exposes the glove's PIP-from-DIP coupling
  (the simulated hand's coupled pair then actuates their sum).
A config may override any joint; `--retarget FILE` loads another one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdf_fabric.errors import ConfigError
from cdf_fabric.hands import hand_spec
from cdf_fabric.joints import GLOVE_JOINT_INDEX

from .models import HandModel


@dataclass(frozen=True)
class JointMap:
    joint: str
    sources: tuple[tuple[int, float], ...]   # (glove joint index, weight)
    scale: float
    offset: float
    lo: float
    hi: float


class Retargeter:
    """Vectorised glove -> hand joint map for one hand model."""

    def __init__(self, model: HandModel, maps: list[JointMap], side: str):
        self.model = model
        self.side = side
        names = [m.joint for m in maps]
        if names != list(model.joints):
            raise ConfigError(f"retarget config must list the {model.name} joints in order {model.joints}, got {names}")
        self.weights = np.zeros((len(maps), len(GLOVE_JOINT_INDEX)))
        for i, m in enumerate(maps):
            for j, w in m.sources:
                self.weights[i, j] = w
        self.scale = np.array([m.scale for m in maps])
        self.offset = np.array([m.offset for m in maps])
        self.lo = np.array([m.lo for m in maps])
        self.hi = np.array([m.hi for m in maps])

    def __call__(self, glove: np.ndarray) -> np.ndarray:
        """Hand joint targets (rad) for 20 glove angles (rad)."""
        return np.clip(self.offset + self.scale * (self.weights @ glove), self.lo, self.hi)


def default_config_path(hand: str) -> Path:
    """The hand's default retarget file (its registry spec's `retarget`; a bare name is in configs/)."""
    return Path(__file__).resolve().parent / "configs" / hand_spec(hand).retarget


def load_retargeter(model: HandModel, side: str, path: str | Path | None = None) -> Retargeter:
    """Build the retargeter of a hand from its config file (the shipped one by default)."""
    path = Path(path) if path else default_config_path(model.name)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read retarget config {path}: {exc}") from exc
    hands = data.get("hands", [data.get("hand")])      # one file may serve several types of the same hand
    if model.name not in hands:
        raise ConfigError(f"{path} is for hand {' / '.join(map(str, hands))}, not {model.name}")
    rows = {row["joint"]: row for row in data.get("joints", [])}
    maps = []
    for i, joint in enumerate(model.joints):
        row = rows.get(joint, {"joint": joint, "sources": {}})
        try:
            sources = tuple((GLOVE_JOINT_INDEX[name], float(w)) for name, w in row.get("sources", {}).items())
        except KeyError as exc:
            raise ConfigError(f"{path}: {joint} names unknown glove joint {exc}") from exc
        side_sign = float(row.get("left_sign", 1.0)) if side == "left" else 1.0
        lo = max(model.lo[i], math.radians(row["min_deg"]) if "min_deg" in row else model.lo[i])
        hi = min(model.hi[i], math.radians(row["max_deg"]) if "max_deg" in row else model.hi[i])
        maps.append(JointMap(joint, sources, float(row.get("scale", 1.0)) * side_sign,
                             math.radians(float(row.get("offset_deg", 0.0))), lo, hi))
    return Retargeter(model, maps, side)
