"""Per-motor readings of the last reply, held through a missed reply for a bounded time.

A motor that misses one reply (a bus timeout, a CRC error) has not stopped
pushing on an object: publishing 0 A for it would tell haptics the contact
ended (the cable lock let go for one cycle, then took the cable again).
Its last current and pressure (the contact) are kept for `hold_s` (100 ms);
its velocity is not (its position is frozen at the last reply, so it reads 0); a motor silent
for longer reports 0 (unknown: no force, no motion) and its status is NO_REPLY
in hand/{side}/state either way.
"""

from __future__ import annotations

import numpy as np


class MotorReadings:
    """Current (A) and pressure of each motor's newest reply, held; velocity (counts/s) of this cycle's."""

    def __init__(self, motors: int, hold_s: float):
        self.hold_s = hold_s
        self.current = np.zeros(motors)
        self.pressure = [0] * motors
        self._at = np.full(motors, -np.inf)      # monotonic time of each motor's newest reply
        self.held = 0                            # readings carried over a missed reply (counted)

    def absorb(self, replies, current_unit_a: float, velocity_unit: float,
               now: float) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """Take this cycle's replies (None: no reply); returns current, velocity and pressure per motor."""
        current, velocity, pressure = np.zeros(len(replies)), np.zeros(len(replies)), [0] * len(replies)
        for i, r in enumerate(replies):
            if r is not None:
                self.current[i], self.pressure[i], self._at[i] = r.current * current_unit_a, r.pressure, now
                velocity[i] = r.velocity * velocity_unit
            elif now - self._at[i] <= self.hold_s:
                self.held += 1
            else:
                continue                          # silent too long: unknown, reported as 0
            current[i], pressure[i] = self.current[i], self.pressure[i]
        return current, velocity, pressure
