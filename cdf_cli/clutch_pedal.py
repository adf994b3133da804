"""`cdf clutch SIDE pedal`: a keyboard (or keyboard-emulating foot pedal) clutch in the terminal.

SPACE toggles the clutch (foot pedals that type a key work the same way),
`r` or ESC releases, `q` releases and quits. A terminal cannot see a key
being held, so the pedal toggles; the arm node's own safety (stale pose,
lost arm state) releases regardless of this helper.
"""

from __future__ import annotations

import select
import sys
import termios
import tty

from cdf_fabric.control import ask
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import CLUTCH_QUERY


def run_pedal(cfg: ZenohConfig, side: str) -> int:
    """Interactive loop; returns 0 on quit, 2 when stdin is not a terminal."""
    if not sys.stdin.isatty():
        print("cdf clutch pedal: needs an interactive terminal (stdin is not a tty)", file=sys.stderr)
        return 2
    key = CLUTCH_QUERY.key(side)
    print(f"clutch {side}: SPACE toggles, r/ESC releases, q quits", flush=True)
    engaged = False
    old = termios.tcgetattr(sys.stdin)
    try:
        tty.setcbreak(sys.stdin.fileno())
        while True:
            ready, _, _ = select.select([sys.stdin], [], [], 0.5)
            if not ready:
                continue
            ch = sys.stdin.read(1)
            if ch == " ":
                action = "release" if engaged else "engage"
            elif ch in ("r", "\x1b"):
                action = "release"
            elif ch == "q":
                ask(cfg, key, {"action": "release"})
                return 0
            else:
                continue
            texts = ask(cfg, key, {"action": action}) or ["error: no arm teleop node answered"]
            engaged = action == "engage" and not any(t.startswith("error") for t in texts)
            print(f"\r{side}: {'; '.join(texts)}          ", flush=True)
    finally:
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, old)
