"""The hand registry: one name -> `HandSpec` table, every fact about a robot hand type as data.

In the style of python-can's interface registry: a consumer never branches on a
hand's name, it looks the name up here and reads the spec.  The readers are the
wire schemas (`hand` choices and array lengths in cdf_fabric.messages), the hand
bridge (hand_bridges.models builds the joint <-> motor map named by `motor_map`,
hand_bridges.retarget loads `retarget`, a bus is opened only for a `bus`), the
haptics force estimate (`force_motors`), the recorder layout (joint names), the
monitor (`skeleton`, joint names) and the CLI's hand choices.

Adding a hand = one `register(HandSpec(...))` (here for a shipped hand, so the
wire contract lists it: regenerate keyexprs.md) plus its retarget file.  The
wire schemas are built from the table when cdf_fabric.messages is imported, so a
hand registered later is known to every consumer but is not a wire value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .joints import FINGERS

DEG = math.pi / 180.0
AMPS_PER_NEWTON = 0.065     # the paper's calibration: 1 N of fingertip force = 65 mA of motor current


@dataclass(frozen=True)
class HandSpec:
    """One hand type.  Joint i of every hand array on the wire is `joints[i]`."""

    name: str
    joints: tuple[str, ...]                   # wire order, the largest variant
    limits: tuple[tuple[float, float], ...]   # (lo, hi) per joint, rad
    joint_counts: tuple[int, ...]             # array lengths a message may have (names: joints[:n]); first = default
    motor_ids: tuple[int, ...] = ()           # bus id per joint (the largest variant); () = no motors (simulation)
    bus: str = ""                             # motor bus: "ruiyan", "sim" (the simulated world's sim/ keys), "" = none
    motor_map: str = "none"                   # joint <-> motor word map in hand_bridges.models (MOTOR_MAPS)
    force_motors: tuple[int, ...] = ()        # index into hand/{side}/current read per finger, thumb..pinky
    retarget: str = ""                        # default retarget config: a file of hand_bridges/configs/, or a path
    skeleton: tuple[tuple[str, str, float], ...] = ()   # (glove joint, hand joint, weight): the monitor's picture

    def __post_init__(self) -> None:
        n = len(self.joints)
        if len(self.limits) != n:
            raise ValueError(f"{self.name}: {len(self.limits)} limits for {n} joints")
        if not self.joint_counts or max(self.joint_counts) != n or min(self.joint_counts) < 1:
            raise ValueError(f"{self.name}: joint_counts {self.joint_counts} must end at {n} joints")
        if self.motor_ids and len(self.motor_ids) != n:
            raise ValueError(f"{self.name}: {len(self.motor_ids)} motor ids for {n} joints")
        if self.force_motors and (len(self.force_motors) != len(FINGERS)
                                  or max(self.force_motors) >= min(self.joint_counts)):
            raise ValueError(f"{self.name}: force_motors needs one index per finger within every variant")
        unknown = {h for _, h, _ in self.skeleton} - set(self.joints)
        if unknown:
            raise ValueError(f"{self.name}: skeleton names unknown joints {sorted(unknown)}")

    def count(self, extended: bool = False) -> int:
        """Joints of the default variant, or of the largest one (`--sixteen` for RY-H1)."""
        return max(self.joint_counts) if extended else self.joint_counts[0]

    def joint_names(self, count: int) -> tuple[str, ...]:
        """Joint names of an array of `count` entries; KeyError for a length this hand does not have."""
        if count not in self.joint_counts:
            raise KeyError(f"{self.name} has {self.joint_counts} joints, not {count}")
        return self.joints[:count]


_REGISTRY: dict[str, HandSpec] = {}


def register(spec: HandSpec) -> HandSpec:
    """Add a hand type; a second spec of the same name is refused (unregister it first)."""
    if spec.name in _REGISTRY:
        raise ValueError(f"hand type {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove a hand type (tests that registered one of their own)."""
    _REGISTRY.pop(name, None)


def hand_spec(name: str) -> HandSpec:
    """The spec of a hand type; KeyError naming the known types for an unknown one."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown hand type {name!r}; known: {', '.join(_REGISTRY)}") from None


def hand_types(bus: str | None = None) -> tuple[str, ...]:
    """Registered hand types in registration order (only those on `bus` if given)."""
    return tuple(n for n, s in _REGISTRY.items() if bus is None or s.bus == bus)


def hand_joint_names(hand: str, count: int) -> tuple[str, ...]:
    """Joint names of a hand type for an array of `count` entries (RY-H1 may have 16)."""
    return hand_spec(hand).joint_names(count)


def _deg(pairs) -> tuple[tuple[float, float], ...]:
    return tuple((lo * DEG, hi * DEG) for lo, hi in pairs)


# RY-H2: motor IDs 1..6, each joint one motor, 0..4095 over its stroke.
RY_H2_JOINTS = ("thumb_rotation", "thumb_bend", "index", "middle", "ring", "pinky")
RY_H2 = register(HandSpec(
    name="ry-h2", joints=RY_H2_JOINTS,
    limits=_deg((0.0, s) for s in (110.0, 30.0, 84.0, 90.0, 90.0, 88.0)),
    joint_counts=(6,), motor_ids=tuple(range(1, 7)), bus="ruiyan", motor_map="stroke",
    force_motors=(1, 2, 3, 4, 5),                 # thumb bend, index, middle, ring, pinky
    retarget="ry-h2.json",
    # each finger's one stroke angle spread over MCP / PIP / DIP
    skeleton=(("thumb_tm_split", "thumb_rotation", 1 / 3), ("thumb_ip", "thumb_bend", 1.0),
              ("thumb_mcp", "thumb_bend", 1.0),
              *((f"{f}_{j}", f, 1 / 1.8) for f in FINGERS[1:] for j in ("mcp", "pip", "dip")))))

# RY-H1: motor IDs 1..15 (swing, proximal, distal per finger), optional 16th (thumb second joint).
RY_H1 = register(HandSpec(
    name="ry-h1", joints=(*(f"{f}_{j}" for f in FINGERS for j in ("swing", "proximal", "distal")), "thumb_second"),
    limits=_deg([(-20.0, 20.0), (0.0, 90.0), (0.0, 75.0)] * 5 + [(0.0, 110.0)]),
    joint_counts=(15, 16), motor_ids=tuple(range(1, 17)), bus="ruiyan", motor_map="ruiyan-pair",
    force_motors=(2, 5, 8, 11, 14),               # distal motor of each finger
    retarget="ry-h1.json",
    skeleton=(("thumb_tm_split", "thumb_swing", 1.0), ("thumb_tm_bend", "thumb_proximal", 1.0),
              ("thumb_ip", "thumb_distal", 1.0),
              *((f"{f}_{g}", f"{f}_{h}", 1.0) for f in FINGERS[1:]
                for g, h in (("mcp_split", "swing"), ("mcp", "proximal"), ("pip", "distal"), ("dip", "distal"))))))

# Shadow Dexterous Hand in simulation, 24 joints (prefix rh_/lh_ dropped), wrist first: no motors.
_SHADOW_FINGERS = (("index", "FF"), ("middle", "MF"), ("ring", "RF"), ("pinky", "LF"))
SHADOW_JOINTS = (
    "WRJ2", "WRJ1",
    "FFJ4", "FFJ3", "FFJ2", "FFJ1",
    "MFJ4", "MFJ3", "MFJ2", "MFJ1",
    "RFJ4", "RFJ3", "RFJ2", "RFJ1",
    "LFJ5", "LFJ4", "LFJ3", "LFJ2", "LFJ1",
    "THJ5", "THJ4", "THJ3", "THJ2", "THJ1",
)
_SHADOW_LIMITS_RAD = {
    "WRJ2": (-0.524, 0.175), "WRJ1": (-0.698, 0.489),
    "J4": (-0.349, 0.349), "J3": (-0.262, 1.571), "J2": (0.0, 1.571), "J1": (0.0, 1.571),
    "LFJ5": (0.0, 0.785), "THJ5": (-1.047, 1.047), "THJ4": (0.0, 1.222), "THJ3": (-0.209, 0.209),
    "THJ2": (-0.698, 0.698), "THJ1": (-0.262, 1.571),
}
_SHADOW_LIMITS = tuple(_SHADOW_LIMITS_RAD.get(n, _SHADOW_LIMITS_RAD.get(n[-2:])) for n in SHADOW_JOINTS)
_SHADOW_SKELETON = (*((f"{f}_{g}", f"{p}{h}", 1.0) for f, p in _SHADOW_FINGERS
                      for g, h in (("mcp_split", "J4"), ("mcp", "J3"), ("pip", "J2"), ("dip", "J1"))),
                    ("thumb_tm_split", "THJ5", 1.0), ("thumb_tm_bend", "THJ4", 1.0),
                    ("thumb_mcp", "THJ2", 1.0), ("thumb_ip", "THJ1", 1.0))
# The Shadow-class hand in the simulated workcell: its "bus" is the world (sim/{side}/hand/command and
# /state, one row per joint), its state is measured by the physics (`cdf sim`, workcell/shadow_hand.xml).
SHADOW = register(HandSpec(
    name="shadow", joints=SHADOW_JOINTS, limits=_SHADOW_LIMITS, joint_counts=(24,), bus="sim",
    force_motors=(23, 5, 9, 13, 18),              # THJ1, FFJ1, MFJ1, RFJ1, LFJ1: the distal rows, as the paper reads
    retarget="shadow.json", skeleton=_SHADOW_SKELETON))
# No hand at all: the bridge echoes its joint targets as the state, marked `simulated` (not a measurement).
# The hardware-free hand of tests and of rigs without a world; `shadow` is the one with physics.
SHADOW_SIM = register(HandSpec(
    name="shadow-sim", joints=SHADOW_JOINTS, limits=_SHADOW_LIMITS, joint_counts=(24,),
    retarget="shadow.json", skeleton=_SHADOW_SKELETON))

DEFAULT_HAND = RY_H2.name
