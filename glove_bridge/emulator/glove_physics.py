"""The emulated glove's physics: joint angles -> cable travel -> encoder counts, from the geometry.

This is the oracle the bridge's closed-form model (paper eq. 1-3, in
`glove_bridge.kinematics`) is measured against, so it shares no code or
formula with it and never imports `glove_bridge.kinematics` or
`glove_bridge.cable`.  What it models, per finger, in the sagittal plane:

- Each cable runs in PTFE sleeves fixed to the phalangeal sleeves, on the back
  of the finger.  Along a phalanx its length is constant; only where it
  crosses a joint does it change.  At a joint the cable leaves the proximal
  sleeve at P, `exit_mm` before the joint axis and `h` above it, and enters
  the distal sleeve at Q, `exit_mm` after it.  Between them it is taut
  (spring 2 pretensions it): a straight chord P-Q while that clears the back
  of the finger, otherwise it lies on the skin over the joint, a circle of
  radius h - `clearance_mm` about the axis (tangent, arc, tangent).  So the
  moment arm falls from h at a straight joint towards the skin radius at
  full flexion: the cable length is NOT linear in the angle.
- The paper gives effective radii (r1, r1', r2', r3').  We read an effective
  radius as the slope of the best straight line through the origin over the
  joint's working range, and solve numerically (bisection) for the routing
  height h that gives that slope with our exit and clearance values.
- The cable's far end pulls a rack on a 12-tooth gear of radius
  `gear_radius_mm` on the encoder shaft: encoder angle = travel / r_g; the
  ADC reads 4096 counts per turn.  MCP split and thumb TM encoders sit on
  their joint axes: counts follow the angle directly.
- The force-feedback cable crosses MCP, PIP and DIP the same way (its own
  routing); a limp servo is back-driven to keep it taut, so its flange turns
  by the change of that path over `flange_radius_mm`.

The operator's PIP is an input like every other joint: nothing here assumes
the PIP-DIP coupling, so a finger that breaks it is measured as it is.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.joints import FINGERS, GLOVE_JOINT_INDEX

from ..registers import FINGER_WORDS

DEG = math.pi / 180.0
TURN_COUNTS = 4096            # 12-bit ADC over one encoder turn; servo ticks per turn


@dataclass(frozen=True)
class Crossing:
    """A cable crossing one hinge: routing height h, sleeve exits `exit_mm` either side, skin radius."""

    h: float
    exit_mm: float
    skin: float

    def __post_init__(self) -> None:
        # per-crossing constants, computed once: this runs for every channel of every board request
        reach = math.hypot(self.h, self.exit_mm)                       # |OP| = |OQ|
        object.__setattr__(self, "_reach", reach)
        object.__setattr__(self, "_spread0", math.pi - 2.0 * math.atan2(self.h, self.exit_mm))  # angle POQ, straight
        object.__setattr__(self, "_tangent", math.sqrt(max(0.0, reach * reach - self.skin * self.skin)))
        object.__setattr__(self, "_wrap_from", 2.0 * math.acos(min(1.0, self.skin / reach)))
        object.__setattr__(self, "_straight", 2.0 * reach * math.sin(self._spread0 / 2.0))

    def length(self, theta: float) -> float:
        """Cable length (mm) from P to Q at flexion theta (rad)."""
        spread = self._spread0 + theta                                   # angle POQ
        if self._reach * math.cos(spread / 2.0) >= self.skin:          # the chord clears the skin
            return 2.0 * self._reach * math.sin(spread / 2.0)
        return 2.0 * self._tangent + self.skin * (spread - self._wrap_from)

    def travel(self, theta: float) -> float:
        """Extra cable (mm) the crossing takes at flexion theta, relative to the straight joint."""
        return self.length(theta) - self._straight


def effective_radius(c: Crossing, range_rad: float, samples: int = 61) -> float:
    """Slope (mm/rad) of the least-squares line through the origin of travel(theta) over [0, range]."""
    th = np.linspace(0.0, range_rad, samples)
    y = np.array([c.travel(t) for t in th])
    return float(th @ y / (th @ th))


def solve_crossing(radius: float, range_rad: float, exit_mm: float, clearance_mm: float) -> Crossing:
    """The crossing whose effective radius over the range is `radius` (bisection on the height h)."""
    lo, hi = clearance_mm + 0.1, 3.0 * radius + clearance_mm
    for _ in range(60):
        h = 0.5 * (lo + hi)
        if effective_radius(Crossing(h, exit_mm, h - clearance_mm), range_rad) < radius:
            lo = h
        else:
            hi = h
    h = 0.5 * (lo + hi)
    return Crossing(h, exit_mm, h - clearance_mm)


@dataclass(frozen=True)
class GloveBuild:
    """The physical glove.  Radii and segment lengths are the paper's; the rest are our assumptions.

    Effective radii (mm): r1 MCP cable at MCP; r1p, r2p, r3p distal cable at
    MCP, PIP, DIP (thumb: MCP, IP).  Working ranges (deg) over which they are
    fitted.  exit_mm, clearance_mm: sleeve exits either side of a joint and
    height of the cable channel above the skin (not in the paper).
    gear_radius_mm: encoder gear (not in the paper; 18 mm keeps a fist in
    the encoder's range).  ff_*: force-feedback cable routing and servo
    flange radius (not in the paper).
    """

    r1: float = 16.25
    r1p: float = 23.25
    r2p: float = 19.31
    r3p: float = 17.42
    range_deg: dict[str, float] = field(default_factory=lambda: {
        "mcp": 90.0, "pip": 100.0, "dip": 80.0, "thumb_mcp": 60.0, "thumb_ip": 80.0})
    exit_mm: float = 5.0
    clearance_mm: float = 3.0
    gear_radius_mm: float = 18.0
    ff_height_mm: float = 10.0
    ff_exit_mm: float = 5.0
    ff_clearance_mm: float = 3.0
    flange_radius_mm: float = 10.0


# Which potentiometer channel senses what (the board wiring, docs/glove.md: ch A = MCP cable, ch B = distal cable,
# ch C = MCP split; thumb ch C = TM bend, ch D = TM split).
def _channels() -> dict[str, dict[str, int]]:
    out = {}
    for finger in FINGERS:
        words = FINGER_WORDS[finger][1:]
        names = ("mcp_cable", "distal_cable", "tm_bend", "tm_split") if finger == "thumb" else \
            ("mcp_cable", "distal_cable", "split")
        out[finger] = dict(zip(names, words, strict=True))
    return out


CHANNELS = _channels()


class GlovePhysics:
    """Counts per potentiometer word and servo back-drive for any 20-joint pose (GLOVE_JOINTS order)."""

    def __init__(self, build: GloveBuild | None = None):
        self.build = b = build or GloveBuild()
        r = {k: v * DEG for k, v in b.range_deg.items()}

        @functools.cache
        def cross(radius: float, joint: str) -> Crossing:
            return solve_crossing(radius, r[joint], b.exit_mm, b.clearance_mm)

        self.mcp_cable = {"long": cross(b.r1, "mcp"), "thumb": cross(b.r1, "thumb_mcp")}
        self.distal_cable = {"long": (cross(b.r1p, "mcp"), cross(b.r2p, "pip"), cross(b.r3p, "dip")),
                             "thumb": (cross(b.r1p, "thumb_mcp"), cross(b.r3p, "thumb_ip"))}
        ff = Crossing(b.ff_height_mm, b.ff_exit_mm, b.ff_height_mm - b.ff_clearance_mm)
        self.ff_cable = ff
        self.counts_per_mm = TURN_COUNTS / (2.0 * math.pi * b.gear_radius_mm)
        self.counts_per_rad = TURN_COUNTS / (2.0 * math.pi)

    @staticmethod
    def _bends(joints: np.ndarray, finger: str) -> tuple[float, ...]:
        j = GLOVE_JOINT_INDEX
        if finger == "thumb":
            return float(joints[j["thumb_mcp"]]), float(joints[j["thumb_ip"]])
        return tuple(float(joints[j[f"{finger}_{n}"]]) for n in ("mcp", "pip", "dip"))

    def counts(self, joints: np.ndarray) -> dict[int, float]:
        """Counts (float) per potentiometer word, relative to the straight hand, positive on flexion."""
        j = GLOVE_JOINT_INDEX
        out: dict[int, float] = {}
        for finger in FINGERS:
            kind = "thumb" if finger == "thumb" else "long"
            bends = self._bends(joints, finger)
            ch = CHANNELS[finger]
            out[ch["mcp_cable"]] = self.mcp_cable[kind].travel(bends[0]) * self.counts_per_mm
            distal = sum(c.travel(t) for c, t in zip(self.distal_cable[kind], bends, strict=True))
            out[ch["distal_cable"]] = distal * self.counts_per_mm
            if finger == "thumb":
                out[ch["tm_bend"]] = float(joints[j["thumb_tm_bend"]]) * self.counts_per_rad
                out[ch["tm_split"]] = float(joints[j["thumb_tm_split"]]) * self.counts_per_rad
            else:
                out[ch["split"]] = float(joints[j[f"{finger}_mcp_split"]]) * self.counts_per_rad
        return out

    def servo_backdrive_ticks(self, joints: np.ndarray, flange_radius_mm: float | None = None) -> np.ndarray:
        """Servo ticks (float) a limp servo is back-driven to, per finger, relative to the straight hand.

        `flange_radius_mm` overrides the build's flange radius (a board built with another flange).
        """
        r = flange_radius_mm if flange_radius_mm is not None else self.build.flange_radius_mm
        out = np.zeros(len(FINGERS))
        for i, finger in enumerate(FINGERS):
            path = sum(self.ff_cable.travel(t) for t in self._bends(joints, finger))
            out[i] = path / r * self.counts_per_rad
        return out
