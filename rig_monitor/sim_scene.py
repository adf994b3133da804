"""The simulated workcell in the live view: every visible geom of the world, posed from sim/both/world.

The monitor compiles the scene's model once (MuJoCo, the `sim` extra; with
the hand whose joints the world state names, workcell.build.build_for_state) and, for each world state it
logs, poses it (free bodies and hinges, workcell.build.set_state) and logs
its geoms under `world/sim` as one batch per shape: boxes (table, palms),
capsules (fingers), cylinders (cups, the film roll), spheres.  The floor
plane and the hidden groups (sites, mount markers) are left out.  Without
MuJoCo, or for a model that does not compile, nothing is drawn and
`problem` says why (the caller logs it once).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from cdf_fabric.messages import SimWorld

ENTITY = "world/sim"
VISIBLE_GROUPS = 3              # MuJoCo's default visible geom groups are 0..2


class SimScene:
    """One scene's model, posed and logged from world states."""

    def __init__(self, robot_files: tuple[str, ...] = ()) -> None:
        self.robot_files = robot_files      # robot files of a world run with `cdf sim --robot` (the monitor's --robot)
        self.scene = ""
        self.problem = ""
        self._key: tuple | None = None
        self._model = None
        self._data = None
        self._by_kind: dict[str, list[int]] = {}    # the model's visible geoms by shape (fixed per model)

    def _load(self, scene: str, joints, robot: str = "") -> bool:
        key = (scene, robot, tuple(sorted(joints)))     # the joints say which hand the world runs
        if key == self._key:
            return self._model is not None
        self._key, self.scene, self._model, self.problem = key, scene, None, ""
        try:
            import mujoco

            from workcell.build import build_for_state
        except ImportError as exc:
            self.problem = f"the sim scene needs MuJoCo (pip install -e '.[sim]'): {exc}"
            return False
        try:
            self._model = build_for_state(scene, joints, robot, self.robot_files)
        except (ValueError, mujoco.FatalError) as exc:
            self.problem = f"scene {scene!r} does not compile here: {exc}"
            return False
        self._data = mujoco.MjData(self._model)
        T = mujoco.mjtGeom
        kinds = {int(T.mjGEOM_BOX): "box", int(T.mjGEOM_CAPSULE): "capsule", int(T.mjGEOM_CYLINDER): "cylinder",
                 int(T.mjGEOM_SPHERE): "sphere"}
        model, self._by_kind = self._model, {}
        for g in range(model.ngeom):
            kind = kinds.get(int(model.geom_type[g]))
            if kind and model.geom_group[g] < VISIBLE_GROUPS and model.geom_rgba[g][3] > 0:
                self._by_kind.setdefault(kind, []).append(g)
        return True

    def shapes(self, msg: SimWorld) -> dict[str, dict[str, np.ndarray]] | None:
        """The posed geoms of this world state by shape ("box", "capsule", "cylinder", "sphere"), as arrays:
        pos (geom centres, world frame), quat (x y z w), size (MuJoCo's geom sizes), axis (local z), rgba."""
        if not self._load(msg.scene, msg.joints, msg.robot):
            return None
        from workcell.build import set_state

        model, data = self._model, self._data
        set_state(model, data, msg.bodies, msg.poses, msg.joints)
        out = {}
        for kind, geoms in self._by_kind.items():
            xmat = data.geom_xmat[geoms].reshape(-1, 3, 3)
            out[kind] = {"pos": data.geom_xpos[geoms].copy(), "quat": np.array([_quat_xyzw(m) for m in xmat]),
                         "size": model.geom_size[geoms].copy(), "axis": xmat[:, :, 2].copy(),
                         "rgba": (model.geom_rgba[geoms] * 255).astype(np.uint8)}
        return out

    def log(self, msg: SimWorld) -> bool:
        """Log the scene in this world state; False (see `problem`) when it cannot be drawn."""
        shapes = self.shapes(msg)
        if shapes is None:
            return False
        for kind, g in shapes.items():
            size = g["size"]
            if kind == "box":
                rr.log(f"{ENTITY}/boxes", rr.Boxes3D(half_sizes=size, centers=g["pos"], quaternions=g["quat"],
                                                    colors=g["rgba"], fill_mode="Solid"))
            elif kind == "capsule":             # rerun's capsule starts at its origin and runs along +z
                rr.log(f"{ENTITY}/capsules", rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0],
                                                          translations=g["pos"] - g["axis"] * size[:, 1:2],
                                                          quaternions=g["quat"], colors=g["rgba"]))
            elif kind == "cylinder":
                rr.log(f"{ENTITY}/cylinders", rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0],
                                                            centers=g["pos"], quaternions=g["quat"],
                                                            colors=g["rgba"], fill_mode="Solid"))
            else:
                rr.log(f"{ENTITY}/spheres", rr.Ellipsoids3D(half_sizes=np.repeat(size[:, :1], 3, axis=1),
                                                           centers=g["pos"], colors=g["rgba"], fill_mode="Solid"))
        return True


def _quat_xyzw(xmat: np.ndarray) -> list[float]:
    """A rotation matrix as a quaternion x, y, z, w."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=float).reshape(9))
    return [q[1], q[2], q[3], q[0]]
