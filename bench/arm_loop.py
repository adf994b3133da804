"""Arm teleop bench: IK solve time per cycle, command rate and wrist pose -> arm command latency.

    python bench/arm_loop.py [--samples 3000] [--seconds 20] [--no-rig]

1. In process: `ArmIK.step` (mink QP + limits) along the emulated tracker's
   reach trajectory, against one forward-kinematics update of the same model
   (the ratio says how many FK updates one IK cycle costs), >= 2000 cycles.
2. Over the fabric, with the full demo rig running beside it (unless
   --no-rig): `cdf tracker --source emulated` -> `cdf arm --side left
   --backend emulated`, clutch engaged; engaged commands per second (one per
   tracker sample is the target: the tracker's rate is printed beside it) and
   tracker pose sample -> arm/left/command seen on the fabric (src_ns carried
   through), median and p99.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
from rig import REPO, Rig

from arm_teleop.clutch import Clutch, clamp_to_box
from arm_teleop.ik import ArmIK
from cdf_fabric.pubsub import Subscription
from cdf_fabric.robots import load_robot
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import ARM_COMMAND, CLUTCH_STATE, TRACKER_POSE


def ik_timing(samples: int) -> None:
    robot = load_robot()
    ik = ArmIK(robot, "left")
    arm = robot.arm("left")
    q = np.array(arm.home)
    v = np.zeros_like(q)
    ee_pos, ee_rot = ik.forward(q)
    clutch = Clutch()
    clutch.engage([0, 0, 0], np.eye(3), ee_pos, ee_rot)
    step_us, fk_us = [], []
    dt = 0.01
    for i in range(samples):
        t = i * dt
        wrist = np.array([0.05 * math.sin(2 * math.pi * t / 4.0), 0.25 * (0.5 - 0.5 * math.cos(2 * math.pi * t / 6)),
                          0.08 * math.sin(2 * math.pi * t / 5.0)])
        target, rot = clutch.target(wrist, np.eye(3))
        target, _ = clamp_to_box(target, arm.workspace_min, arm.workspace_max)
        t0 = time.perf_counter()
        q, v = ik.step(q, v, target, rot, dt)
        t1 = time.perf_counter()
        ik.forward(q)
        t2 = time.perf_counter()
        step_us.append((t1 - t0) * 1e6)
        fk_us.append((t2 - t1) * 1e6)
    s, f = np.array(step_us), np.array(fk_us)
    print(f"IK step (mink QP + limits), {samples} cycles: median {np.median(s):.0f} us, p99 {np.percentile(s, 99):.0f} us"
          f"  (target p99 <= 2000 us)")
    print(f"FK update alone (baseline):              median {np.median(f):.0f} us, p99 {np.percentile(f, 99):.0f} us;"
          f"  IK step / FK update (medians) = {np.median(s) / np.median(f):.1f}x")


def fabric(seconds: float, with_rig: bool) -> None:
    rig = Rig()
    demo = None
    try:
        rig.router()
        if with_rig:
            demo_log = tempfile.NamedTemporaryFile("w+", prefix="arm_loop_demo_", suffix=".log", delete=False)
            # the demo's own arms stay off: this bench's arm node is the one measured
            demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--mode", "client", "--connect",
                                     rig.endpoint, "--duration", str(seconds + 30), "--arms", "off"], cwd=REPO,
                                    stdout=demo_log, stderr=subprocess.STDOUT)
        rig.start("arm", "--side", "left", "--backend", "emulated", "--allow-uncalibrated", "--connect", rig.endpoint,
                  ready="running")
        if not with_rig:
            rig.start("tracker", "--source", "emulated", "--connect", rig.endpoint, ready="running")
        session = open_session(ZenohConfig(connect=[rig.endpoint]))
        lat: list[float] = []
        engaged_t: list[float] = []
        poses_t: list[float] = []
        lock = threading.Lock()

        def on_cmd(msg, key, recv_ns):
            if msg.engaged:
                with lock:
                    lat.append((recv_ns - msg.src_ns) / 1e6)
                    engaged_t.append(time.monotonic())

        releases: list[str] = []

        def on_clutch(msg, key, recv_ns):
            if not msg.engaged:
                with lock:
                    releases.append(msg.reason)

        def on_pose(msg, key, recv_ns):
            with lock:
                poses_t.append(time.monotonic())

        subs = [Subscription(session, ARM_COMMAND.key("left"), on_cmd, spec=ARM_COMMAND),
                Subscription(session, TRACKER_POSE.key("left"), on_pose, spec=TRACKER_POSE),
                Subscription(session, CLUTCH_STATE.key("left"), on_clutch, spec=CLUTCH_STATE)]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            out = subprocess.run([sys.executable, "-m", "cdf_cli", "clutch", "left", "on", "--connect", rig.endpoint],
                                 capture_output=True, text=True, cwd=REPO)
            if out.returncode == 0:
                break
            time.sleep(0.5)
        time.sleep(2.0)
        with lock:
            lat.clear(), engaged_t.clear(), poses_t.clear(), releases.clear()
        time.sleep(seconds)
        with lock:
            n, rate = len(lat), len(engaged_t) / seconds
            pose_rate = len(poses_t) / seconds
            a = np.array(lat)
        for sub in subs:
            sub.close()
        session.close()
        label = "with the full demo rig" if with_rig else "alone"
        print(f"arm command rate {label}: {rate:.1f} engaged commands/s for {pose_rate:.1f} tracker poses/s "
              f"(target: one per sample, >= 100/s); clutch releases in the window: {releases or 'none'}")
        if demo is not None and not pose_rate:
            demo_log.seek(0)
            print("the demo rig published no tracker pose; its last output:\n" + demo_log.read()[-3000:])
        if n:
            print(f"tracker pose sample -> arm/left/command on the fabric, {n} samples: median {np.median(a):.2f} ms, "
                  f"p99 {np.percentile(a, 99):.2f} ms")
    finally:
        rig.close()
        if demo is not None and demo.poll() is None:
            demo.terminate()
            demo.wait(30)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--no-rig", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("CDF_HEARTBEAT_DIR", tempfile.mkdtemp(prefix="cdf-hb-"))
    ik_timing(args.samples)
    fabric(args.seconds, not args.no_rig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
