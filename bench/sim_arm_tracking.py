"""How closely the simulated hands follow a scripted wrist through the arms, in simulated time (one process).

    python bench/sim_arm_tracking.py [--scene cups] [--seeds 0,1,2]

The scene's operator script (workcell.operator) is sampled every 10 ms and
fed through what `cdf demo --sim` runs, minus the processes: the clutch
(engaged at the first keyframe against the arm's home, arm_teleop.clutch),
the workspace box, one IK step per sample (arm_teleop.ik, as `cdf arm`), the
world's arm driver model (KinematicJoints at 5 ms) into the world
(`World.set_arm`, 5 physics steps per sample).  Prints, per seed and side,
the distance between the world's hand mount and the scripted wrist: median,
p99 and max over the script (>= 1400 samples), and the world's task
success.  It isolates the mapping and the IK from the machine's load: the
same figure in `cdf demo --sim` adds the rig's latency.
"""

from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np

from arm_teleop.clutch import Clutch, clamp_to_box
from arm_teleop.emulator.kinematic import arm_joints
from arm_teleop.ik import ArmIK
from cdf_fabric.emulation.script import OperatorScript, write_script
from cdf_fabric.robots import DEFAULT_ROBOT, load_robot
from cdf_fabric.transforms import quat_to_matrix
from workcell.operator import keyframes
from workcell.world import World

SIDES = ("left", "right")
DT = 0.01
START_NS = 10**18


def run(scene: str, seed: int) -> dict:
    robot = load_robot(DEFAULT_ROBOT)
    frames = keyframes(scene, seed)
    path = os.path.join(tempfile.mkdtemp(prefix="cdf-track-"), "script.json")
    write_script(path, frames, start_ns=START_NS)
    script = OperatorScript(path)
    world = World(scene, seed, None, robot)
    iks = {s: ArmIK(robot, s) for s in SIDES}
    drives = {s: arm_joints(robot.arm(s)) for s in SIDES}
    q = {s: np.array(robot.arm(s).home) for s in SIDES}
    v = {s: np.zeros(len(q[s])) for s in SIDES}
    clutches = {}
    for s in SIDES:
        iks[s].set_lift(robot.lift.home)
        first = script.sample(s, 1)                       # before the start: the first keyframe
        ee_pos, ee_rot = iks[s].forward(q[s])
        clutches[s] = Clutch()
        clutches[s].engage(first.pos, quat_to_matrix(first.quat), ee_pos, ee_rot)
    errors: dict[str, list[float]] = {s: [] for s in SIDES}
    t = 0.0
    while t < frames[-1]["t"] + 1.0:
        now = START_NS + int(t * 1e9)
        for s in SIDES:
            sample = script.sample(s, now)
            target_pos, target_rot = clutches[s].target(sample.pos, quat_to_matrix(sample.quat))
            target_pos, _ = clamp_to_box(target_pos, robot.arm(s).workspace_min, robot.arm(s).workspace_max)
            q[s], v[s] = iks[s].step(q[s], v[s], target_pos, target_rot, DT)
            drives[s].set_target(q[s])
        for _ in range(2):
            for s in SIDES:
                drives[s].step(DT / 2)
        for s in SIDES:
            world.set_arm(s, drives[s].q)
        world.step(round(DT / float(world.model.opt.timestep)))
        t += DT
        for s in SIDES:
            wrist = np.array(script.sample(s, START_NS + int(t * 1e9)).pos)
            errors[s].append(float(np.linalg.norm(world.data.mocap_pos[world.mocap[s]] - wrist)))
    return {"errors": errors, "success": world.success(), "resets": world.counters.resets}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="cups", choices=("cups", "film-roll", "shadow-gestures"))
    ap.add_argument("--seeds", default="0,1,2")
    args = ap.parse_args()
    for seed in (int(x) for x in args.seeds.split(",")):
        r = run(args.scene, seed)
        for s in SIDES:
            e = np.array(r["errors"][s]) * 1e3
            print(f"{args.scene} seed {seed} {s}: mount - scripted wrist: median {np.median(e):.2f} mm, "
                  f"p99 {np.percentile(e, 99):.2f} mm, max {e.max():.2f} mm over {e.size} samples", flush=True)
        print(f"  world resets {r['resets']}; success (no glove in this bench: the hand never closes) {r['success']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
