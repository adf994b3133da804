"""`cdf demo --sim SCENE`: the demo's rig in front of a simulated workcell.

What changes against the plain demo: `cdf sim --scene SCENE --seed N` joins
the rig, the hand emulators run in `--sim` mode (their motors are the
world's), and the scripted operator (workcell.operator) is played by the
tracker emulator and both glove emulators from one script file on one wall
clock: written before they start (held at its first keyframe) and started
once every process is up, so nothing bypasses the glove and hand bridges.
`SimWatch` follows sim/both/world for the summary (task success, resets).
"""

from __future__ import annotations

import os
import threading
import time

from cdf_fabric.emulation.script import write_script
from cdf_fabric.pubsub import Subscription
from cdf_fabric.streams import SIM_EVENT, SIM_WORLD

START_DELAY_S = 0.5


def script_file(tmp: str) -> str:
    return os.path.join(tmp, "operator.json")


def prepare_script(scene: str, seed: int, tmp: str) -> float:
    """Write the scene's operator script (not started); returns its length in s."""
    from workcell.operator import keyframes, script_length_s

    frames = keyframes(scene, seed)
    write_script(script_file(tmp), frames, start_ns=0)
    return script_length_s(frames)


def start_script(scene: str, seed: int, tmp: str) -> None:
    """Start the operator: every emulator playing the script sees t = 0 at the same wall time."""
    from workcell.operator import keyframes

    write_script(script_file(tmp), keyframes(scene, seed), start_ns=time.time_ns() + int(START_DELAY_S * 1e9))


def scene_hands(scene: str, asked: str) -> str:
    """The hand type of the demo's bridges in front of a scene: the scene's own (the Shadow for
    shadow-gestures), else what --hands asked."""
    from workcell.scene_hands import SCENE_HANDS

    return SCENE_HANDS.get(scene, asked)


def sim_argv(scene: str, seed: int, zc: list[str], hand: str | None = None, arms: bool = False) -> list[str]:
    """`cdf sim` for the demo; `hand`: the bridges' hand type, so world and bridges agree; `arms`: the hands
    ride the demo's emulated arms (the shipped robot the `cdf arm` nodes drive)."""
    from workcell.scene_hands import SIM_HAND_MODELS

    return ["sim", "--scene", scene, "--seed", str(seed), *(["--hand", hand] if hand in SIM_HAND_MODELS else []),
            *(["--arms"] if arms else []), *zc]


def glove_emulator_args(tmp: str, side: str) -> list[str]:
    return ["--script", script_file(tmp), "--script-side", side, "--noise", "0.3"]


def hand_emulator_args(side: str, zc: list[str]) -> list[str]:
    return ["--sim", "--side", side, *zc]


# Live rendered cameras: software EGL costs about 50 ms of CPU per 320x240 frame here, so three cameras at
# 160x120 and 5 Hz (docs/sim.md, bench/sim.py) are what fits next to the rig on 2 cores.
SIM_CAMERA = ("--source", "sim", "--width", "160", "--height", "120", "--fps", "5")


def camera_args() -> list[str]:
    return list(SIM_CAMERA)


def tracker_args(tmp: str) -> list[str]:
    return ["--script", script_file(tmp)]


class SimWatch:
    """Task success seen in the world (ever and at the end), resets, the real-time factor."""

    def __init__(self, session):
        self.lock = threading.Lock()
        self.ever: dict[str, bool] = {}
        self.final: dict[str, bool] = {}
        self.resets = 0
        self.rtf: list[float] = []
        self.reset_reasons: list[str] = []
        self.subs = [Subscription(session, SIM_WORLD.key("both"), self._world, spec=SIM_WORLD),
                     Subscription(session, SIM_EVENT.key("both"), self._event, spec=SIM_EVENT)]

    def _world(self, msg, key: str, recv_ns: int) -> None:
        with self.lock:
            self.final = dict(msg.success)
            for name, ok in msg.success.items():
                self.ever[name] = self.ever.get(name, False) or ok
            self.resets = msg.resets
            self.rtf.append(msg.rtf)

    def _event(self, msg, key: str, recv_ns: int) -> None:
        if msg.event == "reset":
            with self.lock:
                self.reset_reasons.append(msg.reason)

    def summary(self) -> dict:
        with self.lock:
            rtf = sorted(self.rtf)
            return {"success_ever": dict(self.ever), "success_final": dict(self.final), "resets": self.resets,
                    "reset_reasons": list(self.reset_reasons),
                    "rtf_median": rtf[len(rtf) // 2] if rtf else 0.0, "rtf_min": rtf[0] if rtf else 0.0}

    def close(self) -> None:
        for sub in self.subs:
            sub.close()
