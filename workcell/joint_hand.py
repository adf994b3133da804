"""A joint-servo hand in the world (the Shadow-class model): one row per joint on the sim/ keys.

Commands carry a target per joint as a fraction of the joint's range (0 =
its lower limit) and an `enabled` flag per joint.  Each actuator is a
position servo: a joint actuator takes its joint's target, a coupled pair's
tendon (J0 = J1 + J2) takes the sum of the pair's targets.  An actuator any
of whose joints is not enabled holds where it was when it lost its command
(the servo keeps that length), so a hand never told anything stays put.
Speed and current limit are not used: the hand bridge's smoother already
bounds the velocity, and this model's servos have fixed force ranges (the
model file).

State, per joint: position and velocity (fractions of the range, per s),
current (the driving actuator's load beyond the joint's own spring and
damper, over the joint's lever, through the 65 mA per N map of hands.py)
and the normal contact force on the joint's link.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cdf_fabric.hands import AMPS_PER_NEWTON

from .hands import SimJoint


class JointServos:
    """The joint servos of one side's hand."""

    def __init__(self, model: mujoco.MjModel, side: str, rows: tuple[SimJoint, ...]):
        joints = [model.joint(f"{side}_{r.joint}") for r in rows]
        self.qadr = np.array([model.jnt_qposadr[j.id] for j in joints], dtype=int)
        self.dadr = np.array([model.jnt_dofadr[j.id] for j in joints], dtype=int)
        self.lo = np.array([model.jnt_range[j.id][0] for j in joints])
        self.span = np.array([model.jnt_range[j.id][1] - model.jnt_range[j.id][0] for j in joints])
        self.lever = np.array([r.lever_m for r in rows])
        self.row_actuator = np.array([model.actuator(f"{side}_{r.actuator}").id for r in rows], dtype=int)
        self.actuators = sorted(set(self.row_actuator.tolist()))
        self.rows_of = {a: np.flatnonzero(self.row_actuator == a) for a in self.actuators}
        self.bodies = [model.body(f"{side}_{r.link}").id for r in rows]
        self.target = np.zeros(len(rows))             # rad
        self.enabled = np.zeros(len(rows), dtype=bool)
        self.hold: dict[int, float] = {}              # actuator -> the length it holds without a command

    @property
    def size(self) -> int:
        return len(self.qadr)

    def reset(self, data: mujoco.MjData) -> None:
        """No command: every actuator holds the length it has now."""
        self.enabled[:] = False
        self.hold.clear()
        self.apply(data)

    def command(self, data: mujoco.MjData, target, enabled) -> bool:
        """Store one command (fractions of each joint's range); False if malformed (nothing applied)."""
        t = np.asarray(target, dtype=float)
        if t.shape != (self.size,) or not np.all(np.isfinite(t)) or len(enabled) != self.size:
            return False
        self.target = self.lo + np.clip(t, 0.0, 1.0) * self.span
        self.enabled = np.asarray(enabled, dtype=bool)
        self.apply(data)
        return True

    def apply(self, data: mujoco.MjData) -> None:
        """Set every servo: the summed target of its joints, or the length it holds."""
        for act, rows in self.rows_of.items():
            if self.enabled[rows].all():
                self.hold.pop(act, None)
                data.ctrl[act] = float(self.target[rows].sum())
            else:
                data.ctrl[act] = self.hold.setdefault(act, float(data.actuator_length[act]))

    def state(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, list[float]]:
        """Per joint: position, velocity (range fractions, per s), current (A), contact force (N)."""
        pos = np.clip((data.qpos[self.qadr] - self.lo) / self.span, 0.0, 1.0)
        vel = np.clip(data.qvel[self.dadr] / self.span, -100.0, 100.0)
        # the servo's load beyond the joint's own spring and damper (not qfrc_passive: it holds the gravity
        # compensation too), so a free finger reads about 0 and a finger pressing on something its push
        load = data.actuator_force[self.row_actuator] + data.qfrc_spring[self.dadr] + data.qfrc_damper[self.dadr]
        current = np.clip(load / self.lever * AMPS_PER_NEWTON, -20.0, 20.0)
        contact = [0.0] * self.size
        f6 = np.zeros(6)
        rows_on: dict[int, list[int]] = {}
        for i, b in enumerate(self.bodies):
            rows_on.setdefault(b, []).append(i)
        con = data.contact
        for c in range(data.ncon):
            for geom in (con.geom1[c], con.geom2[c]):
                rows = rows_on.get(int(model.geom_bodyid[geom]), ())
                if rows:
                    mujoco.mj_contactForce(model, data, c, f6)
                for i in rows:                       # every row whose link is the touched body
                    contact[i] = min(500.0, contact[i] + abs(float(f6[0])))
        return {"position": pos.tolist(), "velocity": vel.tolist(), "current": current.tolist(), "contact": contact}
