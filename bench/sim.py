"""Simulated workcell bench: physics step time, render time per camera, real-time factor, glove -> fingertip latency.

    python bench/sim.py [--steps 3000] [--renders 200] [--seconds 40] [--no-rig]

1. In process (workcell.World, cups scene, the left hand closed on a cup so
   contacts are live): World.step(1) (drives, guard, current filter and
   mj_step) against a bare mujoco.mj_step of the same model and state; the
   ratio says what our per-step Python costs on top of MuJoCo.  >= 2000 steps.
   The same with the shipped robot's arms (`cdf sim --arms`): the arms held
   at home by the world (their joints posed after each step), the hands on
   their flanges.
2. In process: offscreen render (MUJOCO_GL=egl) of each camera (head,
   left_wrist, right_wrist) at the live demo size 160x120 and at 640x480,
   >= 200 renders each; ratio = one render / one physics step (how many
   physics steps a frame costs).
3. The full rig: `cdf demo --sim empty --duration S` (every process, three
   live sim cameras at 160x120 / 5 Hz, the scripted gestures), with this
   script's own client on the fabric: the real-time factor (sim/both/world
   `rtf`, over 1 s windows) median and min, the physics step time cdf sim
   reports, the camera rates, and the glove sample -> simulated fingertip
   latency: for every fresh hand/left/command (its src_ns is the glove
   sample's time) while the index moves, the time until the world's index
   motor (sim/left/hand/state) reaches that command's position, median and p99.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

import numpy as np
from rig import REPO, free_port

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from cdf_fabric.pubsub import Subscription  # noqa: E402
from cdf_fabric.session import ZenohConfig, open_session  # noqa: E402
from cdf_fabric.streams import CAMERA_COLOR, HAND_COMMAND, NODE_STATUS, SIM_HAND_STATE, SIM_WORLD  # noqa: E402
from workcell.world import World  # noqa: E402

LEFT_GRASP = (-0.7071068, 0.0, 0.0, 0.7071068)


def _stats(name: str, values, unit: str = "ms", extra: str = "") -> float:
    a = np.asarray(values, dtype=float)
    med = float(np.median(a))
    print(f"  {name:<34} median {med:8.3f} {unit}  p99 {np.percentile(a, 99):8.3f} {unit}  (n={a.size}){extra}")
    return med


def grasping_world() -> World:
    w = World("cups", seed=1)
    cup = w.data.body("cup_b").xpos.copy()
    w.set_wrist("left", (cup[0] - 0.068, cup[1] + 0.053, 0.80), LEFT_GRASP)
    w.step(700)
    w.command_hand("left", [0.0, 1.0, 1.0, 1.0, 1.0, 1.0], [3.0] * 6, [1.0] * 6, [True] * 6)
    w.step(500)
    return w


def _step_times(w: World, steps: int) -> tuple[list[float], list[float]]:
    """ms per World.step(1) and per bare mj_step of the same model, alternating, `steps` of each."""
    ours, bare = [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        w.step(1)
        t1 = time.perf_counter()
        mujoco.mj_step(w.model, w.data)
        t2 = time.perf_counter()
        ours.append((t1 - t0) * 1e3)
        bare.append((t2 - t1) * 1e3)
    return ours, bare


def physics(steps: int) -> float:
    w = grasping_world()
    ours, bare = _step_times(w, steps)
    print(f"physics, cups scene, left hand closed on a cup ({w.data.ncon} contacts), timestep "
          f"{w.model.opt.timestep * 1e3:.0f} ms:")
    a = _stats("World.step(1)", ours)
    b = _stats("bare mj_step (baseline)", bare)
    print(f"  ratio World.step / mj_step: {a / b:.2f} (our drives + guard + current filter on top of MuJoCo); "
          f"a 2 ms step leaves {2.0 / a:.1f}x headroom for real time")
    return a


def physics_arms(steps: int) -> None:
    from cdf_fabric.robots import DEFAULT_ROBOT, load_robot

    w = World("cups", seed=1, robot=load_robot(DEFAULT_ROBOT))
    w.step(500)
    ours, bare = _step_times(w, steps)
    print("physics with the arms (cups scene, the shipped robot held at home, hands on its flanges):")
    a = _stats("World.step(1), arms", ours)
    b = _stats("bare mj_step (baseline)", bare)
    print(f"  ratio World.step / mj_step with the arms: {a / b:.2f}")


def rendering(renders: int, step_ms: float) -> None:
    w = grasping_world()
    print(f"offscreen rendering (MUJOCO_GL={os.environ.get('MUJOCO_GL')}):")
    for width, height in ((160, 120), (640, 480)):
        r = mujoco.Renderer(w.model, height, width)
        for cam in ("head", "left_wrist", "right_wrist"):
            r.update_scene(w.data, camera=cam)
            r.render()                              # first render builds the GL context's buffers
            times = []
            for _ in range(renders):
                t0 = time.perf_counter()
                r.update_scene(w.data, camera=cam)
                r.render()
                times.append((time.perf_counter() - t0) * 1e3)
            med = _stats(f"{cam} {width}x{height}", times, extra="")
            print(f"    = {med / step_ms:.0f} physics steps per frame; {1000 / med:.1f} frames/s on one core")
        r.close()


class Probe:
    """This script's own view of the rig (handlers only append; analysis after the run)."""

    def __init__(self, session):
        self.lock = threading.Lock()
        self.commands: list[tuple[int, float]] = []     # (glove sample src_ns, index stroke target)
        self.states: list[tuple[int, float]] = []       # (world src_ns, index stroke)
        self.rtf: list[float] = []
        self.step_ms: list[float] = []
        self.frames: dict[str, list[float]] = {c: [] for c in ("head", "left_wrist", "right_wrist")}
        self.subs = [Subscription(session, HAND_COMMAND.key("left"), self._cmd, spec=HAND_COMMAND),
                     Subscription(session, SIM_HAND_STATE.key("left"), self._state, spec=SIM_HAND_STATE),
                     Subscription(session, SIM_WORLD.key("both"), self._world, spec=SIM_WORLD),
                     Subscription(session, NODE_STATUS.key("both", "sim"), self._status, spec=NODE_STATUS)]
        for cam in self.frames:
            self.subs.append(Subscription(session, CAMERA_COLOR.key(cam), self._frame(cam), spec=CAMERA_COLOR))

    def _cmd(self, msg, key, recv_ns):
        if not msg.holding and len(msg.motor) == 6:
            with self.lock:
                self.commands.append((msg.src_ns, msg.motor[2] / 4095.0))

    def _state(self, msg, key, recv_ns):
        with self.lock:
            self.states.append((msg.src_ns, msg.position[2]))

    def _world(self, msg, key, recv_ns):
        self.rtf.append(msg.rtf)

    def _status(self, msg, key, recv_ns):
        if "step_ms" in msg.stats:
            self.step_ms.append(msg.stats["step_ms"])

    def _frame(self, cam):
        return lambda msg, key, recv_ns: self.frames[cam].append(time.monotonic())

    def close(self):
        for s in self.subs:
            s.close()

    def latencies_ms(self) -> list[float]:
        """Glove sample -> the world's index reaching that sample's commanded position, while it moves."""
        with self.lock:
            cmds, states = list(self.commands), list(self.states)
        if len(cmds) < 3 or not states:
            return []
        st = np.array(states)
        out = []
        for k in range(1, len(cmds)):
            (t_prev, prev), (t, target) = cmds[k - 1], cmds[k]
            if abs(target - prev) < 0.002 or t <= t_prev:      # not moving: no motion to arrive
                continue
            rising = target > prev
            later = st[st[:, 0] >= t]
            hit = np.flatnonzero(later[:, 1] >= target - 0.005) if rising else np.flatnonzero(later[:, 1] <= target + 0.005)
            if hit.size:
                out.append((later[hit[0], 0] - t) / 1e6)
        return out


def full_rig(seconds: float) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--sim", "empty", "--duration", str(seconds),
                             "--listen", ep, "--save", os.path.join("/tmp", f"bench-sim-{os.getpid()}.rrd")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO)
    probe = session = None
    lines: list[str] = []
    try:
        for line in demo.stdout:
            lines.append(line)
            if "processes up" in line:
                break
        if demo.poll() is not None or not any("processes up" in ln for ln in lines):
            demo.wait(30)
            print(f"full rig: the demo did not come up (exit {demo.returncode}):\n{''.join(lines[-30:])}")
            return
        session = open_session(ZenohConfig(connect=[ep]))
        probe = Probe(session)
        t0 = time.monotonic()
        for line in demo.stdout:
            lines.append(line)
        ran = time.monotonic() - t0
        demo.wait(30)
    finally:
        if demo.poll() is None:
            demo.terminate()
            demo.wait(30)
        if probe is not None:
            probe.close()
        if session is not None:
            session.close()
    print(f"full rig: cdf demo --sim empty --duration {seconds:g} (exit {demo.returncode}), observed {ran:.0f} s:")
    if probe.rtf:
        rtf = np.asarray(probe.rtf)
        print(f"  real-time factor (1 s windows)     median {np.median(rtf):.4f}  min {rtf.min():.4f}  "
              f"p1 {np.percentile(rtf, 1):.4f}  (n={rtf.size}); >= 0.99 in {100 * np.mean(rtf >= 0.99):.0f} % "
              "of windows")
    if probe.step_ms:
        _stats("physics step (cdf sim's own median)", probe.step_ms)
    for cam, times in probe.frames.items():
        rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0
        print(f"  camera {cam:<12} {rate:5.2f} frames/s (live 160x120, 5 Hz asked)")
    lat = probe.latencies_ms()
    if len(lat) >= 1:
        _stats("glove sample -> sim index at it", lat, extra=" (motion still follows the drive's 3 strokes/s ramp)")
    else:
        print("  no glove -> fingertip samples (did the index move?)")
    print("  demo tail:", "".join(lines[-6:]).strip()[:800])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--renders", type=int, default=200, help="per camera and size (>= 200)")
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--no-rig", action="store_true", help="only the in-process parts")
    p.add_argument("--rig-only", action="store_true", help="only the full-rig part")
    args = p.parse_args()
    if not args.rig_only:
        step_ms = physics(max(2000, args.steps))
        physics_arms(max(2000, args.steps))
        rendering(max(200, args.renders), step_ms)
    if not args.no_rig:
        full_rig(args.seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
