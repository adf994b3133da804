"""Haptic output to the glove: the wire codes and the caps, one definition for both ends.

The haptics policy writes `haptics/{side}/command` within these caps and the
glove bridge clamps whatever arrives to them again before anything reaches
the board (defence in depth: a buggy, spoofed or hand-written command cannot
pull harder on a finger than the policy ever would).  keyexprs.md
("Haptic caps") documents the same table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .messages import FF_MODES

# Force-feedback servo modes, as carried in `ff_mode` (names in FF_MODES).
FF_OFF = FF_MODES.index("off")
FF_FOLLOW = FF_MODES.index("follow")
FF_LOCK = FF_MODES.index("lock")

# LRA channels: (mode byte, gain byte); mode 0xFF means off (board register 0x00B0).
LRA_OFF_BYTE = 0xFF
LRA_OFF = (LRA_OFF_BYTE, LRA_OFF_BYTE)
LRA_OFF_WORD = (LRA_OFF_BYTE << 8) | LRA_OFF_BYTE


@dataclass(frozen=True)
class HapticCaps:
    """The most the glove may ever be asked to do.

    tension_n: extra cable tension in lock mode (N), per finger.
    pwm: servo PWM torque word (board scale 0..1000).
    lra_gain: LRA gain byte.
    lra_modes: LRA mode bytes that may play (chip modes 1-4); any other mode is off.
    """

    tension_n: float = 3.0
    pwm: int = 600
    lra_gain: int = 0x7F
    lra_modes: frozenset[int] = frozenset({0x01, 0x02, 0x03, 0x04})

    def tension(self, value: float) -> float:
        """Tension clamped to [0, tension_n]; non-finite counts as 0."""
        if not math.isfinite(value) or value <= 0.0:
            return 0.0
        return min(self.tension_n, float(value))

    def pwm_word(self, value: int) -> int:
        """PWM torque word clamped to [0, pwm]."""
        return max(0, min(self.pwm, int(value)))

    def lra_word(self, mode: int, gain: int) -> int:
        """One LRA register word, (mode << 8) | gain, with the gain capped and unknown modes off."""
        if mode not in self.lra_modes:
            return LRA_OFF_WORD
        return (mode << 8) | max(0, min(self.lra_gain, int(gain)))

    def lra_pair(self, mode: int, gain: int) -> tuple[int, int]:
        """The (mode, gain) pair `lra_word` would write."""
        word = self.lra_word(mode, gain)
        return word >> 8, word & 0xFF


CAPS = HapticCaps()


def caps_table(caps: HapticCaps = CAPS) -> str:
    """The cap table as the markdown keyexprs.md embeds (a test keeps the two equal)."""
    modes = ", ".join(f"0x{m:02X}" for m in sorted(caps.lra_modes))
    return "\n".join([
        "| quantity | cap | applied to |",
        "| --- | --- | --- |",
        f"| lock-mode cable tension | {caps.tension_n:g} N per finger | `ff_tension` (NaN/negative -> 0) |",
        f"| servo PWM torque word | {caps.pwm} of 1000 | every torque word the bridge writes (0x0045) |",
        f"| LRA gain byte | 0x{caps.lra_gain:02X} | `lra_gain` |",
        f"| LRA mode byte | {modes}, else off | `lra_mode` (0x{LRA_OFF_BYTE:02X} = off) |",
    ])


if __name__ == "__main__":
    print(caps_table())
