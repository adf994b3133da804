"""Encoder words -> 20 finger joint angles (paper eq. 1-3), and its inverse.

Per long finger (index..pinky) the board has three potentiometers:
  ch A  MCP measurement cable   -> MCP bend   (eq. 1: theta1 = r_g * theta_em / r1)
  ch B  DIP measurement cable   -> DIP, and PIP through the coupling (eq. 2, 3)
  ch C  direct encoder          -> MCP split
The thumb has four: A MCP cable -> MCP, B distal cable -> IP, C TM bend and
D TM split (direct encoders).  This channel-to-joint reading is inferred
(the board wiring, docs/glove.md) and is an overridable table (`ChannelMap`).

The DIP cable runs over MCP, PIP and DIP (eq. 3):
  r_g * theta_ed = r1' * theta1 + r2' * theta2 + r3' * theta3
with the PIP/DIP coupling of eq. 2, theta2 = (theta3 + 0.230) / 0.989.
Unit choice for 0.230 / 0.989: degrees.  In degrees an open finger
(theta3 = 0) gives theta2 = 0.23 deg, i.e. about zero; in radians the same
formula would put a flat finger's PIP at 13.3 deg, which contradicts the
calibrated flat pose.  So theta2_deg = (theta3_deg + 0.230) / 0.989 and the
solve for theta3 is done with c0 = 0.230 deg expressed in radians.

The thumb's distal cable spans MCP and IP only:
  r_g * theta_ed = r1' * theta_mcp + r3' * theta_ip.

Everything here is a pure function of the words and a typed config, so it
works offline on recorded `glove/{side}/raw` data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.joints import FINGERS, GLOVE_JOINT_INDEX, GLOVE_JOINTS

from .registers import ADC_COUNTS_PER_TURN, POT_WORDS, signed_offset_word

DEG = math.pi / 180.0


@dataclass(frozen=True)
class FingerGeometry:
    """Cable radii (mm) of one finger; defaults are the paper's values."""

    r1: float = 16.25        # MCP cable at the MCP joint
    r1p: float = 23.25       # DIP cable at MCP  (r1')
    r2p: float = 19.31       # DIP cable at PIP  (r2')
    r3p: float = 17.42       # DIP cable at DIP  (r3')


@dataclass(frozen=True)
class KinematicsConfig:
    """Parameters of the encoder -> joint model.

    r_g: radius of the gear on each encoder (mm).  Not in the paper; the
      default 18 mm keeps a full fist (MCP 90, PIP 90, DIP 80 deg: about 92 mm
      of DIP cable travel) inside the encoder's ~320 deg electrical range.
      Calibration fits the remaining per-joint scale.
    counts_per_turn: ADC counts per encoder turn (12-bit: 0.0879 deg/count,
      the lab host uses 0.087).
    coupling_c0_deg, coupling_c1: eq. 2 constants, in degrees (see module doc).
    direct_scale: joint radians per encoder radian for the direct encoders
      (MCP split, thumb TM): 1.0, the encoder sits on the joint axis.
    channel_sign: +1 / -1 per position word index, to flip a channel mounted
      the other way (the board already undoes its inverted channel B).
    """

    r_g: float = 18.0
    counts_per_turn: int = ADC_COUNTS_PER_TURN
    coupling_c0_deg: float = 0.230
    coupling_c1: float = 0.989
    direct_scale: float = 1.0
    fingers: dict[str, FingerGeometry] = field(default_factory=lambda: {f: FingerGeometry() for f in FINGERS})
    channel_sign: dict[int, int] = field(default_factory=dict)

    @property
    def rad_per_count(self) -> float:
        return 2 * math.pi / self.counts_per_turn


# Which position word feeds which model input.
@dataclass(frozen=True)
class ChannelMap:
    """Position-word index of each model input, per finger (overridable)."""

    mcp_cable: dict[str, int] = field(default_factory=lambda: {"thumb": 1, "index": 6, "middle": 10, "ring": 14, "pinky": 18})
    distal_cable: dict[str, int] = field(default_factory=lambda: {"thumb": 2, "index": 7, "middle": 11, "ring": 15, "pinky": 19})
    split: dict[str, int] = field(default_factory=lambda: {"thumb": 4, "index": 8, "middle": 12, "ring": 16, "pinky": 20})
    thumb_tm_bend: int = 3

    def __post_init__(self) -> None:
        used = [*self.mcp_cable.values(), *self.distal_cable.values(), *self.split.values(), self.thumb_tm_bend]
        pots = {w for w, _, _ in POT_WORDS}
        if sorted(used) != sorted(pots):
            raise ValueError(f"channel map must use each of the 16 potentiometer words once, got {sorted(used)}")


DEFAULT_CHANNELS = ChannelMap()


def words_to_counts(words: list[int] | np.ndarray) -> np.ndarray:
    """21 board words -> signed counts relative to the stored zero (wrap undone)."""
    return np.array(counts_from_words([int(w) for w in words]), dtype=np.int64)


def pip_from_dip(dip: float, cfg: KinematicsConfig) -> float:
    """Eq. 2 in degrees: PIP (rad) from DIP (rad)."""
    return ((dip / DEG + cfg.coupling_c0_deg) / cfg.coupling_c1) * DEG


def counts_to_joints(counts: np.ndarray, cfg: KinematicsConfig = KinematicsConfig(),
                     channels: ChannelMap = DEFAULT_CHANNELS) -> np.ndarray:
    """Signed counts (21) -> 20 joint angles (rad) in GLOVE_JOINTS order (uncalibrated)."""
    k = cfg.rad_per_count

    def enc(word: int) -> float:
        return float(counts[word]) * k * cfg.channel_sign.get(word, 1)

    out = np.zeros(len(GLOVE_JOINTS))
    c0 = cfg.coupling_c0_deg * DEG
    c1 = cfg.coupling_c1
    for finger in FINGERS:
        g = cfg.fingers[finger]
        theta_em = enc(channels.mcp_cable[finger])
        theta_ed = enc(channels.distal_cable[finger])
        mcp = cfg.r_g * theta_em / g.r1                                       # eq. 1
        split = enc(channels.split[finger]) * cfg.direct_scale
        cable = cfg.r_g * theta_ed - g.r1p * mcp                              # eq. 3, MCP share removed
        if finger == "thumb":
            out[GLOVE_JOINT_INDEX["thumb_mcp"]] = mcp
            out[GLOVE_JOINT_INDEX["thumb_ip"]] = cable / g.r3p
            out[GLOVE_JOINT_INDEX["thumb_tm_split"]] = split
            out[GLOVE_JOINT_INDEX["thumb_tm_bend"]] = enc(channels.thumb_tm_bend) * cfg.direct_scale
        else:
            dip = (cable - g.r2p * c0 / c1) / (g.r2p / c1 + g.r3p)           # eq. 2 into eq. 3
            out[GLOVE_JOINT_INDEX[f"{finger}_mcp"]] = mcp
            out[GLOVE_JOINT_INDEX[f"{finger}_dip"]] = dip
            out[GLOVE_JOINT_INDEX[f"{finger}_pip"]] = pip_from_dip(dip, cfg)
            out[GLOVE_JOINT_INDEX[f"{finger}_mcp_split"]] = split
    return out


def words_to_joints(words: list[int] | np.ndarray, cfg: KinematicsConfig = KinematicsConfig(),
                    channels: ChannelMap = DEFAULT_CHANNELS) -> np.ndarray:
    """21 board words -> 20 joint angles (rad), uncalibrated."""
    return counts_to_joints(words_to_counts(words), cfg, channels)


_SIGNED_COUNTS = tuple(signed_offset_word(w) for w in range(0x10000))   # every word's counts: a lookup per word


def counts_from_words(words: list[int]) -> list[int]:
    """`words_to_counts` as a plain list (the board loop's version)."""
    if len(words) != 21:
        raise ValueError(f"expected 21 words, got {len(words)}")
    table = _SIGNED_COUNTS
    return [table[w] for w in words]


def joints_to_encoder_angles(joints: np.ndarray, cfg: KinematicsConfig = KinematicsConfig(),
                             channels: ChannelMap = DEFAULT_CHANNELS) -> dict[int, float]:
    """Inverse model: 20 joint angles -> encoder angle (rad) per potentiometer word.

    PIP is taken from the joints as given (an operator whose PIP breaks the
    coupling is measured as if it obeyed it: the glove does not sense PIP).
    """
    j = GLOVE_JOINT_INDEX
    out: dict[int, float] = {}
    for finger in FINGERS:
        g = cfg.fingers[finger]
        if finger == "thumb":
            mcp, distal = joints[j["thumb_mcp"]], g.r3p * joints[j["thumb_ip"]]
            out[channels.thumb_tm_bend] = joints[j["thumb_tm_bend"]] / cfg.direct_scale
            split = joints[j["thumb_tm_split"]]
        else:
            mcp = joints[j[f"{finger}_mcp"]]
            distal = g.r2p * joints[j[f"{finger}_pip"]] + g.r3p * joints[j[f"{finger}_dip"]]
            split = joints[j[f"{finger}_mcp_split"]]
        out[channels.mcp_cable[finger]] = mcp * g.r1 / cfg.r_g
        out[channels.distal_cable[finger]] = (g.r1p * mcp + distal) / cfg.r_g
        out[channels.split[finger]] = split / cfg.direct_scale
    return {w: a * cfg.channel_sign.get(w, 1) for w, a in out.items()}


def joints_to_counts(joints: np.ndarray, cfg: KinematicsConfig = KinematicsConfig(),
                     channels: ChannelMap = DEFAULT_CHANNELS) -> dict[int, float]:
    """Inverse model in counts (float, not rounded) per potentiometer word."""
    return {w: a / cfg.rad_per_count for w, a in joints_to_encoder_angles(joints, cfg, channels).items()}
