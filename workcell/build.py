"""Compose a scene's MuJoCo model from this folder's MJCF files.

workcell.xml (table, head camera, physics options) + the scene's objects
(cups.xml, film_roll.xml, ...) + one hand per side: the RY-H2 (ry_h2.xml), or
the Shadow-class hand (shadow_hand.xml) where the scene or `--hand` asks.  Each hand is a free
body welded to a mocap body (`<side>_mount`): the wrist pose from the
tracker moves the mount and the weld drags the hand after it, so a target
inside the table presses the hand on the table instead of teleporting it
through.  The left hand is the right-hand file mirrored in y, so both come
from one model file.

With a robot (`cdf sim --arms` / `--robot FILE`, a robot file of docs/arms.md)
the robot's MJCF stands at ROBOT_BASE, its base's front face at the table's
front edge, and each mount rides its arm's end-effector site through a fixed
hand adapter (`arm_adapter`: the mount's pose in the flange frame at the robot
file's home joints; the shipped robot's home puts its flanges at HOME, so the
adapter is the hand's rotation on the flange and under a millimetre of offset).  The arm is
position-controlled and stiff: the world sets its joints from the arm driver's
measured state (workcell/world.py); its links are drawn and rendered but do not
collide (contype 0 in the robot file), the hands on them do.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import mujoco
import numpy as np

from .scene_hands import SIM_HAND_MODELS, scene_hand

log = logging.getLogger(__name__)
# MuJoCo's own warnings go to our log, not to stdout and a MUJOCO_LOG.TXT in the working directory.
mujoco.set_mju_user_warning(lambda text: log.warning("mujoco: %s", text.strip()))
MODELS = Path(__file__).resolve().parent / "models"
SCENE_FILES = {"cups": "cups.xml", "film-roll": "film_roll.xml", "shadow-gestures": None, "empty": None}
HAND_FILES = {"ry-h2": "ry_h2.xml", "ry-h1": "ry_h1.xml", "shadow": "shadow_hand.xml"}     # one per scene_hands.SIM_HAND_MODELS
# Neutral mount poses (before the first tracker pose): above the table's near edge, palms facing in.
HOME = {"left": ((0.40, 0.25, 0.95), (0.7071068, -0.7071068, 0.0, 0.0)),
        "right": ((0.40, -0.25, 0.95), (0.7071068, 0.7071068, 0.0, 0.0))}
# The robot base in the world (ASSUMED): 0.15 m behind the table's front edge (x 0.30), so both hands
# reach the whole task area; its base box (0.18 m half depth, no contacts) reaches 3 cm under the table.
ROBOT_BASE = (0.15, 0.0, 0.0)
# With the robot, the head camera (D455) sits just in front of its head (ASSUMED; the workcell's own head camera
# would look at the back of it), still looking at the table centre.
MAX_ADAPTER_M = 0.05     # a hand adapter longer than this means the robot's home is not at the home mounts
ROBOT_HEAD_CAMERA = {"pos": (0.26, 0.0, 1.30), "xyaxes": (0, -1, 0, 0.851, 0, 0.526)}
# D405 wrist camera (fovy 58, ASSUMED mount): under the wrist on the palm side (0.035 m below the palm's
# centre plane), looking along the fingers and 20 deg towards the palm side: it sees the fingers and a grasped object.
WRIST_CAMERA = {"pos": (0.0, 0.0, -0.035), "xyaxes": (0, -1, 0, 0.342, 0, 0.94), "fovy": 58.0}


def _mirror_y(spec: mujoco.MjSpec) -> None:
    """Reflect a model in its xz plane: positions y -> -y, hinge axes a -> -(Ma) (axial vectors)."""
    for body in spec.bodies:
        body.pos[1] = -body.pos[1]
    for geom in spec.geoms:
        geom.pos[1] = -geom.pos[1]
        if not np.isnan(geom.fromto[0]):
            geom.fromto[1], geom.fromto[4] = -geom.fromto[1], -geom.fromto[4]
    for site in spec.sites:
        site.pos[1] = -site.pos[1]
    for joint in spec.joints:
        joint.axis = [-joint.axis[0], joint.axis[1], -joint.axis[2]]


def hand_spec(side: str, hand: str = "ry-h2") -> mujoco.MjSpec:
    """The model of one side's hand (each file is the right hand)."""
    spec = mujoco.MjSpec.from_file(str(MODELS / HAND_FILES[hand]))
    if side == "left":
        _mirror_y(spec)
        if hand == "ry-h1":
            _swap_pair_motors(spec)
    return spec


def _swap_pair_motors(spec: mujoco.MjSpec) -> None:
    """A left RY-H1 swaps motors 1 and 2 of each finger (Ruiyan): m1 drives the pair tendon m2 drives on the right."""
    acts = {a.name: a for a in spec.actuators}
    for finger in range(5):
        first, second = acts[f"m{3 * finger + 1}"], acts[f"m{3 * finger + 2}"]
        first.target, second.target = second.target, first.target


def scene_spec(scene: str, hand: str | None = None, robot=None) -> mujoco.MjSpec:
    """The whole world of a scene as an (uncompiled) MjSpec, with `scene_hand(scene, hand)` on both wrists
    and, with `robot` (a cdf_fabric.robots.RobotSpec), the robot's arms under them."""
    hand = scene_hand(scene, hand)
    if scene not in SCENE_FILES:
        raise ValueError(f"unknown scene {scene!r}; known: {sorted(SCENE_FILES)}")
    spec = mujoco.MjSpec.from_file(str(MODELS / "workcell.xml"))
    objects = SCENE_FILES[scene]
    if objects:
        with warnings.catch_warnings():      # object names stay unprefixed (cup_a, roll): they are unique
            warnings.simplefilter("ignore")
            spec.attach(mujoco.MjSpec.from_file(str(MODELS / objects)), prefix="", frame=spec.worldbody.add_frame())
    if robot is not None:
        _attach_robot(spec, robot)
    for side in ("left", "right"):
        pos, quat = HOME[side]
        mount = spec.worldbody.add_body(name=f"{side}_mount", mocap=True, pos=pos, quat=quat)
        mount.add_site(name=f"{side}_mount", size=[0.008, 0, 0], rgba=[0.2, 0.9, 0.2, 0.5], group=5)  # not rendered
        frame = spec.worldbody.add_frame(pos=pos, quat=quat)
        root = frame.attach_body(hand_spec(side, hand).body("hand"), f"{side}_", "")
        root.add_freejoint(name=f"{side}_wrist")
        cam = root.add_camera(name=f"{side}_wrist", pos=list(WRIST_CAMERA["pos"]), fovy=WRIST_CAMERA["fovy"])
        cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        cam.alt.xyaxes = list(WRIST_CAMERA["xyaxes"])
        # data: anchor 0, relative pose identity, torque scale 1 (the spec's default data is a joint polycoef)
        spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1=f"{side}_mount", name2=f"{side}_hand",
                          objtype=mujoco.mjtObj.mjOBJ_BODY, solref=[0.02, 1.0],
                          data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0])
    return spec


def _attach_robot(spec: mujoco.MjSpec, robot) -> None:
    """The robot's bodies at the world origin, without its actuators (the world sets its joints)."""
    child = mujoco.MjSpec.from_file(str(robot.model_path))
    for actuator in list(child.actuators):
        child.delete(actuator)
    for geom in child.geoms:          # the world sets the arm's joints: its links must push on nothing
        geom.contype, geom.conaffinity = 0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec.attach(child, prefix="", frame=spec.worldbody.add_frame(pos=list(ROBOT_BASE)))
    head = spec.camera("head")
    head.pos = list(ROBOT_HEAD_CAMERA["pos"])
    head.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    head.alt.xyaxes = list(ROBOT_HEAD_CAMERA["xyaxes"])


def build(scene: str, hand: str | None = None, robot=None) -> mujoco.MjModel:
    """Compile a scene (with `scene_hand(scene, hand)` on both wrists, and `robot`'s arms if given)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scene_spec(scene, hand, robot).compile()


def moving_joints(model: mujoco.MjModel) -> list[int]:
    """The joints a world state carries by name: hinges (fingers, arms) and slides (the robot's lift)."""
    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    return [j for j in range(model.njnt) if int(model.jnt_type[j]) in kinds]


def robot_named(name: str, robot_files=()):
    """The robot a world state names (its `robot`), from `robot_files` or the shipped ones; None for ''.

    Raises ValueError when no known robot file has that name (a world run with `cdf sim --robot FILE`
    is drawn with that FILE given again)."""
    if not name:
        return None
    from cdf_fabric.robots import find_robot_file, load_robot

    path = find_robot_file(name, tuple(robot_files))
    if path is None:
        raise ValueError(f"the world runs robot {name!r}: not a shipped robot; pass its robot file")
    return load_robot(path)


def build_for_state(scene: str, joints, robot: str = "", robot_files=()) -> mujoco.MjModel:
    """The scene's model as a world state shows it: the hand whose hinge joints are all in the state's
    `joints` (a world run with `cdf sim --hand` other than the scene's own; the scene's own hand first),
    on the robot the state names (`cdf sim --arms`, its `robot`; see robot_named)."""
    names = set(joints)
    spec = robot_named(robot, robot_files)
    own = scene_hand(scene)
    for hand in (own, *(h for h in SIM_HAND_MODELS if h != own)):
        model = build(scene, hand, spec)
        named = {model.joint(j).name for j in moving_joints(model)}
        if named and named <= names:
            return model
    return build(scene, robot=spec)


def arm_adapter(model: mujoco.MjModel, robot, side: str) -> tuple[np.ndarray, np.ndarray]:
    """The fixed hand adapter of one side: mount pose in the end-effector site's frame (position, 3x3),
    chosen so that at the robot file's home joints (lift at home) the mount is at HOME."""
    data = mujoco.MjData(model)
    arm = robot.arm(side)
    for name, value in zip(arm.joints, arm.home, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = value
    if robot.lift is not None:
        data.qpos[model.joint(robot.lift.joint).qposadr[0]] = robot.lift.home
    mujoco.mj_kinematics(model, data)
    site = model.site(arm.ee_site).id
    ee_p, ee_r = data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()
    pos, quat = HOME[side]
    home_r = np.zeros(9)
    mujoco.mju_quat2Mat(home_r, np.array(quat, float))
    offset = ee_r.T @ (np.array(pos) - ee_p)
    if np.linalg.norm(offset) > MAX_ADAPTER_M:
        raise ValueError(f"robot {robot.name}: at its home joints the {side} flange is {np.linalg.norm(offset):.3f} m "
                         f"from the home mount {pos} (at most {MAX_ADAPTER_M} m): give the robot file a home posture "
                         "that holds the hands there (docs/sim.md, Arms)")
    return offset, ee_r.T @ home_r.reshape(3, 3)


def set_state(model: mujoco.MjModel, data: mujoco.MjData, bodies, poses, joints) -> None:
    """Pose a model from a world state (free body poses, 7 per body; joint values by name) for rendering."""
    for i, body in enumerate(bodies):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0 or model.body_jntnum[bid] < 1:
            continue
        adr = model.jnt_qposadr[model.body_jntadr[bid]]
        data.qpos[adr:adr + 7] = poses[7 * i:7 * i + 7]
    for name, angle in joints.items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid >= 0:
            data.qpos[model.jnt_qposadr[jid]] = angle
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
