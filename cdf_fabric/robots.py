"""The robot registry: robot files (a TOML beside an MJCF model) loaded into a typed `RobotSpec`.

A robot is data, not code: adding one is a new TOML + MJCF pair (docs/arms.md);
the shipped ones sit in `robot_models/`.  Readers: the arm teleop node and its
emulated arm (IK and limits), the recorder layout, the monitor (it draws the
arm whose `ArmState.robot` names a robot here or in its `--robot` files).
Joint position limits are read from the model's joint ranges, so they live in
one place; the TOML adds the arm joint lists, end-effector sites, home pose,
velocity/acceleration limits and the workspace box.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError
from .streams import SIDES

ROBOTS_DIR = Path(__file__).resolve().parent / "robot_models"
DEFAULT_ROBOT = ROBOTS_DIR / "agibot-like.toml"
MAX_ARM_JOINTS = 16


@dataclass(frozen=True)
class ArmSpec:
    """One arm of a robot: its joints (in command order), frame and limits."""

    side: str
    joints: tuple[str, ...]
    ee_site: str
    home: tuple[float, ...]
    max_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]
    workspace_min: tuple[float, float, float]
    workspace_max: tuple[float, float, float]
    lower: tuple[float, ...] = ()          # from the model's joint ranges
    upper: tuple[float, ...] = ()


@dataclass(frozen=True)
class LiftSpec:
    """The vertical lift: one joint shared by both arms, commanded by one node."""

    joint: str
    home: float
    max_velocity: float
    commanded_by: str
    lower: float = 0.0
    upper: float = 0.0


@dataclass(frozen=True)
class RobotSpec:
    name: str
    model_path: Path
    base_frame: str
    arms: dict[str, ArmSpec]
    lift: LiftSpec | None

    def arm(self, side: str) -> ArmSpec:
        if side not in self.arms:
            raise ConfigError(f"robot {self.name!r} has no {side} arm (it has {sorted(self.arms)})")
        return self.arms[side]


def _floats(table: dict, key: str, n: int | None, where: str) -> tuple[float, ...]:
    value = table.get(key)
    if not isinstance(value, list) or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                              for v in value):
        raise ConfigError(f"{where}: {key} must be a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise ConfigError(f"{where}: {key} must have {n} values, got {len(value)}")
    if not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{where}: {key} must be finite")
    return tuple(float(v) for v in value)


def _joint_range(model, name: str, where: str) -> tuple[float, float]:
    import mujoco

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        raise ConfigError(f"{where}: joint {name!r} is not in the model")
    if not model.jnt_limited[jid]:
        raise ConfigError(f"{where}: joint {name!r} has no range in the model (a limit is required)")
    lo, hi = model.jnt_range[jid]
    return float(lo), float(hi)


def _arm(side: str, table: dict, model, where: str) -> ArmSpec:
    import mujoco

    joints = table.get("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise ConfigError(f"{where}: joints must be a non-empty list of joint names")
    if len(joints) > MAX_ARM_JOINTS:
        raise ConfigError(f"{where}: at most {MAX_ARM_JOINTS} joints per arm")
    n = len(joints)
    ee = table.get("ee_site")
    if not isinstance(ee, str) or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ee) < 0:
        raise ConfigError(f"{where}: ee_site {ee!r} is not a site of the model")
    ranges = [_joint_range(model, j, where) for j in joints]
    home = _floats(table, "home", n, where)
    for j, h, (lo, hi) in zip(joints, home, ranges, strict=True):
        if not lo <= h <= hi:
            raise ConfigError(f"{where}: home of {j} ({h}) is outside its range [{lo}, {hi}]")
    vel = _floats(table, "max_velocity", n, where)
    acc = _floats(table, "max_acceleration", n, where)
    if min(vel) <= 0 or min(acc) <= 0:
        raise ConfigError(f"{where}: velocity and acceleration limits must be > 0")
    wmin, wmax = _floats(table, "workspace_min", 3, where), _floats(table, "workspace_max", 3, where)
    if any(a >= b for a, b in zip(wmin, wmax, strict=True)):
        raise ConfigError(f"{where}: workspace_min must be below workspace_max on every axis")
    return ArmSpec(side, tuple(joints), ee, home, vel, acc, wmin, wmax,  # type: ignore[arg-type]
                   tuple(r[0] for r in ranges), tuple(r[1] for r in ranges))


def robot_name(path: str | Path) -> str:
    """The name a robot file gives its robot (its `name`, else the file's stem), without loading the model."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"robot file {path}: {exc}") from exc
    return str(data.get("name", path.stem))


def find_robot_file(name: str, extra_files: tuple[str | Path, ...] = ()) -> Path | None:
    """The robot file of robot `name`: among `extra_files` first, then the shipped ones; None if unknown."""
    for path in (*map(Path, extra_files), *sorted(ROBOTS_DIR.glob("*.toml"))):
        if robot_name(path) == name:
            return path
    return None


def load_robot(path: str | Path = DEFAULT_ROBOT) -> RobotSpec:
    """Read and check a robot file; raises ConfigError with one clear line."""
    import mujoco

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"robot file {path}: {exc}") from exc
    model_name = data.get("model")
    if not isinstance(model_name, str):
        raise ConfigError(f"robot file {path}: 'model' must name an MJCF file")
    model_path = (path.parent / model_name).resolve()
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except (ValueError, OSError) as exc:
        raise ConfigError(f"robot file {path}: model {model_path}: {exc}") from exc
    base = data.get("base_frame", "base")
    if not isinstance(base, str) or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base) < 0:
        raise ConfigError(f"robot file {path}: base_frame {base!r} is not a body of the model")
    arms_table = data.get("arms")
    if not isinstance(arms_table, dict) or not arms_table:
        raise ConfigError(f"robot file {path}: needs [arms.left] and/or [arms.right]")
    arms = {}
    for side, table in arms_table.items():
        if side not in SIDES or not isinstance(table, dict):
            raise ConfigError(f"robot file {path}: arms.{side} must be a table, side one of {SIDES}")
        arms[side] = _arm(side, table, model, f"robot file {path} [arms.{side}]")
    lift = None
    if "lift" in data:
        t = data["lift"]
        where = f"robot file {path} [lift]"
        if not isinstance(t, dict) or not isinstance(t.get("joint"), str):
            raise ConfigError(f"{where}: needs joint = NAME")
        lo, hi = _joint_range(model, t["joint"], where)
        home, vmax = _floats({"v": [t.get("home"), t.get("max_velocity")]}, "v", 2, where)
        owner = t.get("commanded_by", "left")
        if owner not in arms:
            raise ConfigError(f"{where}: commanded_by must name one of the robot's arms {sorted(arms)}")
        if not lo <= home <= hi or vmax <= 0:
            raise ConfigError(f"{where}: home must be in [{lo}, {hi}] and max_velocity > 0")
        lift = LiftSpec(t["joint"], home, vmax, owner, lo, hi)
    name = data.get("name", path.stem)
    return RobotSpec(str(name), model_path, base, arms, lift)
