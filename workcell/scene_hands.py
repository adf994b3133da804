"""Which hand a scene runs with (no MuJoCo import: the demo's supervisor reads it to pick the bridges)."""

from __future__ import annotations

SIM_HAND_MODELS = ("ry-h2", "ry-h1", "shadow")               # hand types with a model file in workcell/models
SCENE_HANDS = {"shadow-gestures": "shadow"}         # a scene's hand unless `cdf sim --hand` says otherwise


def scene_hand(scene: str, hand: str | None = None) -> str:
    """The hand type a scene runs with: `hand` if given, else the scene's own (RY-H2 by default)."""
    chosen = hand or SCENE_HANDS.get(scene, "ry-h2")
    if chosen not in SIM_HAND_MODELS:
        raise ValueError(f"no simulated model of hand {chosen!r}; known: {', '.join(SIM_HAND_MODELS)}")
    return chosen
