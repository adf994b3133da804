"""The simulated workcell: one MuJoCo world, its hands' motor drives and its safety guard.

Motor drives: each motor holds the emulator's latest command (target
stroke, speed, current limit) and moves a setpoint towards the target at
the commanded speed with a bounded acceleration (the drive's own ramp); the
actuator is a position servo on that setpoint whose torque is capped by the
current limit (through the 65 mA per N map of hands.py).  The reported current is the
actuator torque through the 65 mA per N map, low-passed by the drive's
current filter, so it rises when a finger presses on something.

A motor never commanded (or faulted) holds its position the way the real
lead-screw drive does (it is not backdrivable) and draws no current.

Arms (a world built with a robot): each arm is stiff and position-controlled,
as the real one is: its joints (and the lift) are set around every physics
step (`set_arm`, `set_lift`, from workcell/arms.py), and the hand mount rides
the end-effector site through the hand adapter (build.arm_adapter), clamped
into the same workspace box and approached at the same bounded speed as a
tracker target.  A reset keeps the arms where they are and puts the hands on
their flanges (not back at home).

Guard: a non-finite state or a body faster than MAX_SPEED resets the world
to the scene's start (a logged event, counted in `resets`); a non-finite or
out-of-range command is refused (counted), never applied.  Wrist targets
are clamped to the workspace box and approached at bounded speed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from cdf_fabric.hands import AMPS_PER_NEWTON

from .build import HOME, arm_adapter, build, moving_joints
from .hands import JOINT_HANDS, SIM_HANDS, SimMotor
from .joint_hand import JointServos
from .scene_hands import scene_hand
from .scenes import DETECTORS, place_objects

log = logging.getLogger(__name__)
BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)

SIDES = ("left", "right")
MAX_SPEED = 100.0                # m/s or rad/s of any dof: above this the state is unstable (a struck 30 g cup spins at ~25 rad/s)
WORKSPACE = ((0.10, 1.00), (-0.60, 0.60), (0.70, 1.50))   # wrist mount box (m), world frame
MOUNT_SPEED = 1.0                # m/s the mount follows a jump in the wrist target
MOUNT_TURN = 6.0                 # rad/s
ACCEL = 10.0                     # strokes/s^2: drive ramp acceleration (a free finger reads < 6.5 mA = 0.1 N)
HOLD_NM = 0.5                    # a motor without a command holds by its lead screw (not backdrivable), no current
CURRENT_TAU_S = 0.020            # current filter time constant


class Drives:
    """Every motor drive of the world, vectorised (one row per motor; stroke fractions)."""

    def __init__(self, motors: list[SimMotor], actuators: list[int], strokes: list[float]):
        n = len(motors)
        self.motors = motors
        self.actuators = np.array(actuators, dtype=int)
        self.stroke = np.array(strokes, dtype=float)
        self.lever = np.array([mt.lever_m for mt in motors])
        self.target = np.zeros(n)
        self.speed = np.full(n, 3.0)
        self.current_limit = np.ones(n)
        self.enabled = np.zeros(n, dtype=bool)
        self.setpoint = np.zeros(n)
        self.rate = np.zeros(n)
        self.current = np.zeros(n)      # filtered, A

    def clear(self) -> None:
        self.setpoint[:] = 0.0
        self.rate[:] = 0.0
        self.current[:] = 0.0

    def step(self, model: mujoco.MjModel, data: mujoco.MjData, dt: float) -> None:
        """Ramp setpoints towards the targets (speed- and acceleration-limited) and apply them."""
        goal = np.where(self.enabled, self.target, self.setpoint)
        gap = goal - self.setpoint
        want = np.sign(gap) * np.minimum(self.speed, np.sqrt(2 * ACCEL * np.abs(gap)))   # arrive at rest
        self.rate += np.clip(want - self.rate, -ACCEL * dt, ACCEL * dt)
        self.setpoint = np.clip(self.setpoint + self.rate * dt, 0.0, 1.0)
        arrived = (np.abs(goal - self.setpoint) < 1e-6) & (np.abs(self.rate) < ACCEL * dt)
        self.setpoint[arrived] = goal[arrived]
        self.rate[arrived] = 0.0
        data.ctrl[self.actuators] = self.setpoint * self.stroke
        limit = np.where(self.enabled, self.current_limit / AMPS_PER_NEWTON * self.lever, HOLD_NM)
        model.actuator_forcerange[self.actuators, 0] = -limit
        model.actuator_forcerange[self.actuators, 1] = limit

    def measure(self, data: mujoco.MjData, alpha: float) -> None:
        """Filter the current from the actuator torque (65 mA per N at the fingertip); 0 without a command."""
        amps = np.where(self.enabled, data.actuator_force[self.actuators] / self.lever * AMPS_PER_NEWTON, 0.0)
        self.current += alpha * (amps - self.current)


@dataclass
class HandSim:
    hand: str
    rows: slice                       # this hand's rows in the world's Drives
    link_bodies: list[set[int]]
    mount_target: tuple[np.ndarray, np.ndarray] = field(default_factory=lambda: (np.zeros(3), np.zeros(4)))
    mount_settled: bool = False
    flange_seen: np.ndarray = field(default_factory=lambda: np.zeros(3))   # with arms: the last flange mount seen


@dataclass
class ArmSim:
    """One arm of the robot in the world: where its joints live and the hand adapter on its flange."""
    qadr: np.ndarray
    dofadr: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    site: int
    adapter_pos: np.ndarray
    adapter_rot: np.ndarray
    joints: np.ndarray                # the driver's latest measured joints (home until the first state)


@dataclass
class Counters:
    steps: int = 0
    resets: int = 0
    refused_commands: int = 0
    clamped_poses: int = 0


class World:
    """A scene's world: `command_hand`, `set_wrist` (or `set_arm` / `set_lift` with a robot), `step`,
    `hand_state`, `snapshot`."""

    def __init__(self, scene: str, seed: int = 0, hand: str | None = None, robot=None):
        self.scene = scene
        self.seed = seed
        self.robot = robot
        hand = scene_hand(scene, hand)
        self.model = build(scene, hand, robot)
        self.data = mujoco.MjData(self.model)
        self.counters = Counters()
        self.events: list[tuple[float, str]] = []
        motors, acts, strokes = [], [], []
        self.hands = {}
        # a joint-servo hand (Shadow) has one row per joint instead of motor drives
        self.servos = {side: JointServos(self.model, side, JOINT_HANDS[hand]) for side in SIDES} \
            if hand in JOINT_HANDS else {}
        for side in SIDES:
            first = len(motors)
            links = []
            for motor in SIM_HANDS.get(hand, ()):
                act = self.model.actuator(f"{side}_{motor.actuator}").id
                motors.append(motor)
                acts.append(act)
                strokes.append(float(self.model.actuator_ctrlrange[act][1]))
                links.append({self.model.body(f"{side}_{b}").id for b in motor.links})
            pos, quat = HOME[side]
            self.hands[side] = HandSim(hand, slice(first, len(motors)), links,
                                       (np.array(pos, float), np.array(quat, float)))
        self.drives = Drives(motors, acts, strokes)
        self.motor_actuators = np.array(acts, dtype=int)   # a motor's position: its actuator's length (joint or tendon)
        self.mocap = {side: self.model.body(f"{side}_mount").mocapid[0] for side in SIDES}
        self.free_bodies = [self.model.body(self.model.jnt_bodyid[j]).name for j in range(self.model.njnt)
                            if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self.named_joints = [(self.model.joint(j).name, self.model.jnt_qposadr[j]) for j in moving_joints(self.model)]
        self.arms = {side: self._arm(side) for side in robot.arms} if robot is not None else {}
        self.lift: tuple[int, int, float, float] | None = None       # qpos adr, dof adr, lower, upper
        self.lift_value = 0.0
        if robot is not None and robot.lift is not None:
            j = self.model.joint(robot.lift.joint)
            self.lift = (int(j.qposadr[0]), int(j.dofadr[0]), robot.lift.lower, robot.lift.upper)
            self.lift_value = robot.lift.home
        self.placed: dict[str, tuple] = {}
        self._start()

    def _arm(self, side: str) -> ArmSim:
        arm = self.robot.arm(side)
        joints = [self.model.joint(name) for name in arm.joints]
        pos, rot = arm_adapter(self.model, self.robot, side)
        return ArmSim(np.array([int(j.qposadr[0]) for j in joints]), np.array([int(j.dofadr[0]) for j in joints]),
                      np.array(arm.lower), np.array(arm.upper), self.model.site(arm.ee_site).id, pos, rot,
                      np.array(arm.home, float))

    # state -------------------------------------------------------------
    def _start(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._bad_warnings = 0
        self.placed = place_objects(self.scene, self.model, self.data, self.seed)
        for side, h in self.hands.items():
            pos, quat = HOME[side]
            self.data.mocap_pos[self.mocap[side]] = pos
            self.data.mocap_quat[self.mocap[side]] = quat
            h.mount_settled = False
        self.drives.clear()
        if self.arms:
            self._hands_on_flanges()
        mujoco.mj_forward(self.model, self.data)
        for servos in self.servos.values():
            servos.reset(self.data)

    def reset(self, reason: str) -> None:
        """Back to the scene's start; logged and counted."""
        self.counters.resets += 1
        self.events.append((float(self.data.time), reason))
        log.warning("cdf sim: world reset at t=%.3f s: %s", self.data.time, reason)
        self._start()

    def unstable(self) -> str:
        """Why the current state cannot continue ('' when it can).

        MuJoCo itself resets the data to the model's reference pose when it
        meets a NaN or a huge value (a warning counter, no exception): that
        counts as unstable too, and the world restarts from the scene's start.
        """
        d = self.data
        bad = sum(int(d.warning[w].number) for w in BAD_WARNINGS)
        if bad != self._bad_warnings:
            self._bad_warnings = bad
            return "non-finite state (MuJoCo reset the data: NaN, Inf or huge value in the state)"
        speed = float(np.max(np.abs(d.qvel)))      # NaN propagates: max of an array with a NaN is NaN
        if speed <= MAX_SPEED and math.isfinite(float(np.sum(d.qpos))):
            return ""
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "non-finite state"
        fastest = int(np.argmax(np.abs(d.qvel)))
        if speed > MAX_SPEED:
            joint = self.model.joint(self.model.dof_jntid[fastest]).name
            return f"{joint} moves at {speed:.0f} (limit {MAX_SPEED:.0f} m/s or rad/s)"
        return ""

    # commands ----------------------------------------------------------
    def command_hand(self, side: str, target, speed, current_limit, enabled) -> bool:
        """Latest motor commands of one hand (stroke fractions, strokes/s, A); refused if malformed.

        A joint-servo hand takes joint range fractions and `enabled` (joint_hand.py)."""
        if side in self.servos:
            if not self.servos[side].command(self.data, target, enabled):
                self.counters.refused_commands += 1
                return False
            return True
        rows = self.hands[side].rows
        n = rows.stop - rows.start
        arrays = [np.asarray(a, dtype=float) for a in (target, speed, current_limit)]
        if any(a.shape != (n,) or not np.all(np.isfinite(a)) for a in arrays) or len(enabled) != n:
            self.counters.refused_commands += 1
            return False
        t, s, c = arrays
        dr = self.drives
        dr.target[rows] = np.clip(t, 0.0, 1.0)
        dr.speed[rows] = np.clip(s, 0.0, 100.0)
        dr.current_limit[rows] = np.clip(c, 0.0, 20.0)
        dr.enabled[rows] = np.asarray(enabled, dtype=bool)
        return True

    def set_wrist(self, side: str, position, quat_xyzw) -> bool:
        """A wrist target for one hand's mount (world frame); clamped into WORKSPACE, refused if non-finite."""
        p = np.asarray(position, dtype=float)
        q = np.asarray(quat_xyzw, dtype=float)
        if p.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))) \
                or np.linalg.norm(q) < 1e-6:
            self.counters.refused_commands += 1
            return False
        clamped = self._clamped(p)
        if not np.allclose(clamped, p):
            self.counters.clamped_poses += 1
        wxyz = np.array([q[3], q[0], q[1], q[2]]) / np.linalg.norm(q)
        self.hands[side].mount_target = (clamped, wxyz)
        self.hands[side].mount_settled = False
        return True

    def set_arm(self, side: str, joints) -> bool:
        """The arm driver's measured joints of one side (robot file order); refused if malformed, clipped to range."""
        arm = self.arms.get(side)
        q = np.asarray(joints, dtype=float)
        if arm is None or q.shape != arm.joints.shape or not np.all(np.isfinite(q)):
            self.counters.refused_commands += 1
            return False
        arm.joints = np.clip(q, arm.lower, arm.upper)
        self.data.qpos[arm.qadr] = arm.joints     # posed now; each step keeps it there (_pose_arms)
        return True

    def set_lift(self, position: float) -> bool:
        """The lift's measured height (m); refused if there is no lift or it is not finite."""
        if self.lift is None or not math.isfinite(position):
            self.counters.refused_commands += 1
            return False
        self.lift_value = min(max(float(position), self.lift[2]), self.lift[3])
        self.data.qpos[self.lift[0]] = self.lift_value
        return True

    # stepping ----------------------------------------------------------
    def _pose_arms(self) -> None:
        """Stiff arms: joints where the driver measured them, at rest (after every step and at a start;
        set_arm / set_lift pose a new measurement at once)."""
        d = self.data
        for arm in self.arms.values():
            d.qpos[arm.qadr] = arm.joints
            d.qvel[arm.dofadr] = 0.0
        if self.lift is not None:
            d.qpos[self.lift[0]] = self.lift_value
            d.qvel[self.lift[1]] = 0.0

    def _flange_mount(self, arm: ArmSim) -> tuple[np.ndarray, np.ndarray]:
        """The hand mount pose (position, wxyz) on an arm's flange, from the data's current kinematics."""
        site_rot = self.data.site_xmat[arm.site].reshape(3, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (site_rot @ arm.adapter_rot).ravel())
        return self.data.site_xpos[arm.site] + site_rot @ arm.adapter_pos, quat

    def _hands_on_flanges(self) -> None:
        """At a (re)start the hands sit where the arms hold them: mounts and hand bodies on the flanges
        (the arms keep the driver's joints across a reset; the hands do not travel back from home)."""
        self._pose_arms()
        mujoco.mj_kinematics(self.model, self.data)
        for side, arm in self.arms.items():
            pos, quat = self._flange_mount(arm)
            pos = self._clamped(pos)
            self.data.mocap_pos[self.mocap[side]] = pos
            self.data.mocap_quat[self.mocap[side]] = quat
            root = self.model.body(f"{side}_hand")
            adr = self.model.jnt_qposadr[root.jntadr[0]]
            self.data.qpos[adr:adr + 3] = pos
            self.data.qpos[adr + 3:adr + 7] = quat
            self.hands[side].mount_target = (pos, quat)
            self.hands[side].mount_settled = True

    @staticmethod
    def _clamped(pos: np.ndarray) -> np.ndarray:
        return np.array([min(max(float(v), lo), hi) for v, (lo, hi) in zip(pos, WORKSPACE, strict=True)])

    def _arm_mount_targets(self) -> None:
        """Each hand mount's target: its arm's flange through the hand adapter (last step's kinematics),
        clamped into WORKSPACE like a tracker target (an arm may reach below the table top)."""
        for side, arm in self.arms.items():
            pos, quat = self._flange_mount(arm)
            h = self.hands[side]
            if np.array_equal(pos, h.flange_seen) and np.array_equal(quat, h.mount_target[1]):
                continue
            h.flange_seen = pos
            clamped = self._clamped(pos)
            if not np.allclose(clamped, pos):
                self.counters.clamped_poses += 1
            h.mount_target = (clamped, quat)
            h.mount_settled = False

    def _mounts(self, dt: float) -> None:
        if self.arms:
            self._arm_mount_targets()
        for side, h in self.hands.items():
            i = self.mocap[side]
            goal_p, goal_q = h.mount_target
            if h.mount_settled or not goal_q.any():
                continue
            p = self.data.mocap_pos[i]
            step = goal_p - p
            dist = float(np.linalg.norm(step))
            if dist > MOUNT_SPEED * dt:
                step *= MOUNT_SPEED * dt / dist
            self.data.mocap_pos[i] = p + step
            q = np.array(self.data.mocap_quat[i])
            if np.dot(q, goal_q) < 0:
                goal_q = -goal_q
            angle = 2 * math.acos(min(1.0, abs(float(np.dot(q, goal_q)))))
            u = 1.0 if angle < 1e-9 else min(1.0, MOUNT_TURN * dt / angle)
            out = (1 - u) * q + u * goal_q                     # nlerp: small steps
            self.data.mocap_quat[i] = out / np.linalg.norm(out)
            h.mount_settled = dist <= MOUNT_SPEED * dt and u >= 1.0

    def step(self, n: int = 1) -> None:
        """Advance n physics steps; resets (logged) if the state became unstable."""
        dt = float(self.model.opt.timestep)
        alpha = dt / (CURRENT_TAU_S + dt)
        for _ in range(n):
            self.drives.step(self.model, self.data, dt)
            self._mounts(dt)
            mujoco.mj_step(self.model, self.data)
            self._pose_arms()           # the integrator let a stiff arm sag for one step: back where it was measured
            self.counters.steps += 1
            why = self.unstable()
            if why:
                self.reset(why)
                continue
            self.drives.measure(self.data, alpha)

    # readout -----------------------------------------------------------
    def contact_forces(self, side: str) -> list[float]:
        """Normal contact force (N) on the links each motor of a hand drives."""
        h = self.hands[side]
        out = [0.0] * len(h.link_bodies)
        f6 = np.zeros(6)
        con = self.data.contact
        for c in range(self.data.ncon):
            bodies = (self.model.geom_bodyid[con.geom1[c]], self.model.geom_bodyid[con.geom2[c]])
            for k, links in enumerate(h.link_bodies):
                if bodies[0] in links or bodies[1] in links:
                    mujoco.mj_contactForce(self.model, self.data, c, f6)
                    out[k] += abs(float(f6[0]))
        return out

    def hand_state(self, side: str) -> dict[str, list[float]]:
        """Per motor (per joint for a joint-servo hand): position and velocity (strokes or range fractions,
        per s), current (A), contact force (N)."""
        if side in self.servos:
            return self.servos[side].state(self.model, self.data)
        rows = self.hands[side].rows
        stroke = self.drives.stroke[rows]
        acts = self.motor_actuators[rows]
        pos = np.clip(self.data.actuator_length[acts] / stroke, 0.0, 1.0)
        vel = np.clip(self.data.actuator_velocity[acts] / stroke, -100.0, 100.0)
        return {"position": pos.tolist(), "velocity": vel.tolist(),
                "current": np.clip(self.drives.current[rows], -20.0, 20.0).tolist(),
                "contact": [min(500.0, f) for f in self.contact_forces(side)]}

    def success(self) -> dict[str, bool]:
        return DETECTORS[self.scene](self.model, self.data)

    def snapshot(self) -> tuple[list[float], dict[str, float]]:
        """Free body poses (7 per body of `free_bodies`: x y z qw qx qy qz) and every hinge and slide joint's
        value (fingers, arms, lift): what a renderer needs."""
        poses: list[float] = []
        for name in self.free_bodies:
            b = self.data.body(name)
            poses.extend(float(v) for v in (*b.xpos, *b.xquat))
        joints = {name: float(self.data.qpos[adr]) for name, adr in self.named_joints}
        return poses, joints
