"""The arm drawn as its links: the robot model's forward kinematics for a measured `ArmState`.

`ArmState.robot` names a robot of the registry (cdf_fabric.robots, or one of
the monitor's `--robot` files); its MJCF model is loaded with MuJoCo (the
`arm` or `sim` extra) and, for the measured joints and the latest lift
height, the chain from the robot base through every body up to the
end-effector site is returned as one polyline in robot_base.  Without MuJoCo
or for an unknown robot the links are not drawn and `problem()` says why.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdf_fabric.errors import ConfigError
from cdf_fabric.robots import find_robot_file, load_robot


class _Chains:
    """One robot's model, data and the body chain of each arm."""

    def __init__(self, path: Path):
        import mujoco

        self.mujoco = mujoco
        self.robot = load_robot(path)
        self.model = mujoco.MjModel.from_xml_path(str(self.robot.model_path))
        self.data = mujoco.MjData(self.model)
        base = self.model.body(self.robot.base_frame).id
        self.qadr: dict[str, np.ndarray] = {}
        self.bodies: dict[str, list[int]] = {}
        self.site: dict[str, int] = {}
        for side, arm in self.robot.arms.items():
            self.qadr[side] = np.array([self.model.joint(j).qposadr[0] for j in arm.joints])
            self.site[side] = self.model.site(arm.ee_site).id
            chain, body = [], int(self.model.site_bodyid[self.site[side]])
            while body not in (base, 0):
                chain.append(body)
                body = int(self.model.body_parentid[body])
            self.bodies[side] = [base, *reversed(chain)]
            self.data.qpos[self.qadr[side]] = arm.home
        self.lift_adr = self.model.joint(self.robot.lift.joint).qposadr[0] if self.robot.lift else None
        if self.lift_adr is not None:
            self.data.qpos[self.lift_adr] = self.robot.lift.home

    def links(self, side: str, joints: list[float], lift: float | None) -> np.ndarray | None:
        if side not in self.qadr or len(joints) != len(self.qadr[side]):
            return None
        self.data.qpos[self.qadr[side]] = joints
        if lift is not None and self.lift_adr is not None:
            self.data.qpos[self.lift_adr] = lift
        self.mujoco.mj_kinematics(self.model, self.data)
        world = np.vstack([self.data.xpos[self.bodies[side]], self.data.site_xpos[self.site[side]]])
        base = self.bodies[side][0]
        # robot_base is the base body's frame, wherever the model puts it in its world
        return (world - self.data.xpos[base]) @ self.data.xmat[base].reshape(3, 3)


class ArmLinks:
    """Link polylines of the arms the monitor sees, by robot name."""

    def __init__(self, robot_files: tuple[str | Path, ...] = ()):
        self.robot_files = robot_files
        self._chains: dict[str, _Chains | None] = {}
        self._problems: dict[str, str] = {}

    def links(self, robot: str, side: str, joints: list[float], lift: float | None = None) -> np.ndarray | None:
        """Points base -> bodies -> end effector (robot_base, m), or None when this arm cannot be drawn."""
        if robot not in self._chains:
            self._chains[robot] = self._load(robot)
        chains = self._chains[robot]
        return None if chains is None else chains.links(side, joints, lift)

    def problem(self, robot: str) -> str:
        """Why `robot`'s arms are not drawn ('' if they are, or it was not seen yet)."""
        return self._problems.get(robot, "")

    def _load(self, robot: str) -> _Chains | None:
        try:
            path = find_robot_file(robot, self.robot_files)
            if path is None:
                raise ConfigError(f"robot {robot!r} is neither shipped nor given with --robot")
            return _Chains(path)
        except ImportError:
            self._problems[robot] = "MuJoCo is not installed (pip install 'cdf-teleop[arm]')"
        except ConfigError as exc:
            self._problems[robot] = str(exc)
        except Exception as exc:  # a model MuJoCo cannot use: said once, never retried at the log rate
            self._problems[robot] = f"{type(exc).__name__}: {exc}"
        return None
