"""Glove guardian reaction time: from SIGKILL / SIGSTOP of a torqued bridge to torque off + LRAs off on the board.

    python bench/glove_guardian.py [--samples 200] [--modes kill,stop]

Starts the board emulator (--trace-writes: the board's own receive times)
and, per sample, a stand-in bridge process: it opens the port exactly as the
bridge does, writes torque off + LRAs off, starts its guardian
(glove_bridge.guardian.start_guardian), beats its heartbeat every cycle, arms
the guardian and torques all five servos and one LRA.  The bench then kills
(SIGKILL) or freezes (SIGSTOP) it and measures, on the emulator's clock, when
both torque off and LRAs off arrived.  Prints median, p99 and max per mode.
(The stand-in skips Zenoh and the kinematics so that a sample costs ~0.5 s;
the guardian, the port handling and the heartbeat are the real ones.)
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

LRA_OFF_WORD = 0xFFFF


def stand_in(link: str, hb_path: str) -> int:
    """A torqued bridge without the fabric: port, guardian, heartbeat, servo writes."""
    from cdf_fabric.heartbeat import Heartbeat
    from glove_bridge.board import BoardConfig, open_board
    from glove_bridge.guardian import start_guardian

    cfg = BoardConfig(port=link)
    board = open_board(cfg, 5.0)       # waits while the previous sample's guardian still holds the port
    board.safe_state()
    guardian = start_guardian(cfg, hb_path, 0.1)
    guardian.wait_ready()
    hb = Heartbeat(hb_path)
    guardian.arm()
    board.write_servo_targets([2048] * 5)
    board.write_torque([600] * 5)
    board.write_lra_words([0x0136] + [LRA_OFF_WORD] * 5)
    print("hot", flush=True)
    while True:
        hb.beat()
        board.read_positions()
        time.sleep(0.004)


class Trace:
    def __init__(self, proc: subprocess.Popen):
        self.writes: list[dict] = []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            if line.startswith("{"):
                self.writes.append(json.loads(line))

    def safe_at(self, since_ns: int) -> int | None:
        torque = lra = None
        for d in list(self.writes):
            if d["t_ns"] < since_ns:
                continue
            if torque is None and d["write"] == 0x45 and not any(d["values"][0::2]):
                torque = d["t_ns"]
            if lra is None and d["write"] == 0xB0 and d["values"] == [LRA_OFF_WORD] * 6:
                lra = d["t_ns"]
        return max(torque, lra) if torque and lra else None


def sample(link: str, hb: str, trace: Trace, sig: int) -> float:
    proc = subprocess.Popen([sys.executable, __file__, "--stand-in", link, hb], stdout=subprocess.PIPE, text=True)
    try:
        assert "hot" in proc.stdout.readline()
        t0 = time.time_ns()
        proc.send_signal(sig)
        deadline = time.monotonic() + 5
        while (t := trace.safe_at(t0)) is None:
            if time.monotonic() > deadline:
                raise RuntimeError("no torque off + LRAs off within 5 s")
            time.sleep(0.002)
        return (t - t0) / 1e6
    finally:
        proc.kill()
        proc.wait()


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--modes", default="kill,stop")
    p.add_argument("--stand-in", nargs=2, metavar=("LINK", "HB"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.stand_in:
        return stand_in(*args.stand_in)
    tmp = tempfile.mkdtemp(prefix="cdf-guardian-bench-")
    link, hb = os.path.join(tmp, "glove"), os.path.join(tmp, "glove.left.hb")
    emu = subprocess.Popen([sys.executable, "-m", "cdf_cli", "emulate", "glove", "--link", link, "--pose", "flat",
                            "--trace-writes"], stdout=subprocess.PIPE, text=True)
    while "ready" not in emu.stdout.readline():
        pass
    trace = Trace(emu)
    try:
        for mode in args.modes.split(","):
            sig = {"kill": signal.SIGKILL, "stop": signal.SIGSTOP}[mode]
            ms = np.array([sample(link, hb, trace, sig) for _ in range(args.samples)])
            print(f"SIG{mode.upper()} -> torque off + LRAs off on the board: median {np.median(ms):.1f} ms, "
                  f"p99 {np.percentile(ms, 99):.1f} ms, max {ms.max():.1f} ms over {len(ms)} samples", flush=True)
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait(5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
