"""What the glove bridge last wrote to the board, and when a new servo target write is due.

The loop runs at the line's pace, so a target that moves every cycle
(follow mode) must not put 0x0002 on the line every cycle: moving targets go
out at most once per follow period, a mode change at once.
"""

from __future__ import annotations

from dataclasses import dataclass

from cdf_fabric.caps import FF_OFF


@dataclass
class Outputs:
    """What the bridge last wrote to the board (so it writes only on change)."""

    lra: list[int] | None = None
    torque: list[int] | None = None
    targets: list[int | None] | None = None   # driven fingers' raw targets of the last 0x0002
    modes: list[int] | None = None            # the modes those targets were written for
    targets_at: float = 0.0
    written_at: float = 0.0


def targets_due(targets: list[int | None], modes: list[int], out: Outputs, now: float, follow_period: float) -> bool:
    """Whether a new 0x0002 is due: a driven finger's mode changed (at once), or a driven target moved
    and the last targets are `follow_period` old (follow mode moves them every cycle)."""
    last = out.targets or [None] * 5
    last_modes = out.modes or [FF_OFF] * 5
    for t, w, m, lm in zip(targets, last, modes, last_modes, strict=True):
        if t is not None and (w is None or m != lm):
            return True
    return now - out.targets_at >= follow_period and any(
        t is not None and t != w for t, w in zip(targets, last, strict=True))
