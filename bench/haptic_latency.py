"""Contact -> haptics latency, broken down by hop, on the full emulated rig.

    python bench/haptic_latency.py [--trials 20]     (>= 200 trials for a p99; fewer print the max)

Processes on loopback: router, glove emulator (operator alternates flat and
fist on SIGUSR1) + glove bridge, RY-H2 emulator with an object at 40 % of the
index stroke + hand bridge, haptics.  Each trial closes the hand onto the
object and opens it again.  Timestamps (all wall clock on this machine):
  onset     hand emulator: the index motor touches the object (--trace-contact)
  current   hand/left/current: src_ns = when the hand bridge read the reply
            showing >= 0.1 N, pub_ns = when it published it
  command   haptics/left/command with the index at level >= 1: pub_ns
  lra       glove emulator: the LRA write with the index waveform arrives (--trace-writes)
and for cable force feedback:
  current1N hand/left/current first showing >= 1 N (src_ns)
  lock      glove/left/servo first showing the index servo locked (pub_ns, right after the write)
Hops: hand bus = current - onset; fabric+policy = command - current.pub;
glove = lra - command (fabric hop + wait for the glove cycle + glove bus).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time

import numpy as np
from rig import Rig  # noqa: I001

from cdf_fabric.pubsub import Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import GLOVE_SERVO, HAND_CURRENT, HAPTICS_COMMAND
from glove_bridge.registers import LRA_OFF, Reg


class Timeline:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.events: list[tuple[str, int, int]] = []   # (kind, t_ns, aux_ns)

    def add(self, kind: str, t_ns: int, aux_ns: int = 0) -> None:
        with self.lock:
            self.events.append((kind, t_ns, aux_ns))

    def first(self, kind: str, after_ns: int, before_ns: int) -> tuple[int, int] | None:
        with self.lock:
            for k, t, aux in self.events:
                if k == kind and after_ns <= t < before_ns:
                    return t, aux
        return None


def read_lines(proc, on_line) -> None:
    def run() -> None:
        for line in proc.stdout:
            if line.startswith("{"):
                try:
                    on_line(json.loads(line))
                except json.JSONDecodeError:   # a line interleaved with another print: skip it
                    continue
    threading.Thread(target=run, daemon=True).start()


P99_MIN_SAMPLES = 200     # below this a "p99" is the maximum of a few trials: call it that


def stats(values: list[float]) -> str:
    arr = np.asarray(values)
    tail = (f"p99 {np.percentile(arr, 99):6.2f} ms" if len(arr) >= P99_MIN_SAMPLES else
            f"max {np.max(arr):6.2f} ms")
    return f"median {np.median(arr):6.2f} ms  {tail}  (n={len(arr)})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20)
    args = parser.parse_args()
    rig = Rig()
    tl = Timeline()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            rig.router()
            glove_link, hand_link = os.path.join(tmp, "glove"), os.path.join(tmp, "hand")
            glove_emu = rig.start("emulate", "glove", "--link", glove_link, "--pose-sequence", "flat,fist",
                                  "--noise", "0", "--drift", "0", "--trace-writes", ready="ready", drain=False)
            hand_emu = rig.start("emulate", "hand", "ry-h2", "--link", hand_link, "--object", "index:0.4",
                                 "--trace-contact", ready="ready", drain=False)

            def on_glove_write(d: dict) -> None:
                if d["write"] == Reg.LRA and d["values"][1] != LRA_OFF:
                    tl.add("lra", d["t_ns"])

            def on_contact(d: dict) -> None:
                if d["contact"] == 3 and d["touching"]:
                    tl.add("onset", d["t_ns"])

            rig.start("glove", "--side", "left", "--port", glove_link, "--connect", rig.endpoint, ready="running")
            rig.start("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", rig.endpoint,
                      ready="running")
            rig.start("haptics", "--side", "left", "--connect", rig.endpoint, ready="running")
            read_lines(glove_emu, on_glove_write)
            read_lines(hand_emu, on_contact)
            session = open_session(ZenohConfig(connect=[rig.endpoint]))

            def on_current(msg, key, t):
                if msg.force[2] >= 0.1:
                    tl.add("current", msg.src_ns, msg.pub_ns)
                if msg.force[2] >= 1.0:
                    tl.add("current1N", msg.src_ns, msg.pub_ns)

            def on_command(msg, key, t):
                if msg.level[1] >= 1:
                    tl.add("command", msg.pub_ns, msg.src_ns)

            def on_servo(msg, key, t):
                if msg.mode[1] == 2:
                    tl.add("lock", msg.pub_ns)

            subs = [Subscription(session, "hand/left/current", on_current, spec=HAND_CURRENT),
                    Subscription(session, "haptics/left/command", on_command, spec=HAPTICS_COMMAND),
                    Subscription(session, "glove/left/servo", on_servo, spec=GLOVE_SERVO)]
            time.sleep(2.0)
            windows = []
            for _ in range(args.trials):
                t0 = time.time_ns()
                glove_emu.send_signal(signal.SIGUSR1)      # close onto the object
                time.sleep(1.2)
                glove_emu.send_signal(signal.SIGUSR1)      # open
                time.sleep(1.0)
                windows.append((t0, time.time_ns()))
            for sub in subs:
                sub.close()
            session.close()
        finally:
            rig.close()
    rows = {k: [] for k in ("hand bus", "fabric+policy", "glove", "total", "force 1N -> servo lock")}
    for start, end in windows:
        onset = tl.first("onset", start, end)
        cur = tl.first("current", start, end)
        cmd = tl.first("command", start, end)
        lra = tl.first("lra", start, end)
        c1 = tl.first("current1N", start, end)
        lock = tl.first("lock", start, end)
        if not (onset and cur and cmd and lra):
            continue
        rows["hand bus"].append((cur[0] - onset[0]) / 1e6)
        rows["fabric+policy"].append((cmd[0] - cur[1]) / 1e6)
        rows["glove"].append((lra[0] - cmd[0]) / 1e6)
        rows["total"].append((lra[0] - onset[0]) / 1e6)
        if c1 and lock:
            rows["force 1N -> servo lock"].append((lock[0] - c1[0]) / 1e6)
    print(f"contact -> haptics on the emulated rig, {args.trials} trials (RY-H2 at 460800, glove board at 500000)")
    for name, values in rows.items():
        if values:
            print(f"  {name:<24} {stats(values)}")
    if rows["total"]:
        software = [f + g for f, g in zip(rows["fabric+policy"], rows["glove"], strict=True)]
        print(f"  {'software (fabric+policy+glove hop)':<24} {stats(software)}")
        # No ratio: the paper's figure includes the real RS485 bus, the real motors' current sensing
        # and the servo's mechanics; this rig's buses, motors and servos are emulated.
        print("paper: about 200 ms force-feedback latency on the real hardware (bus, motors, servo mechanics); "
              "not comparable with this emulated rig, so no ratio is given")
    return 0


if __name__ == "__main__":
    sys.exit(main())
