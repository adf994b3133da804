"""Simulated camera (`cdf camera --source sim`): renders a camera of the `cdf sim` world offscreen.

The world's state comes from sim/both/world (every free body's pose and every
hinge angle); this source poses its own copy of the scene's model with it and
renders the named model camera with MuJoCo's offscreen renderer (EGL by
default: MUJOCO_GL=egl, software on a machine without a GPU).  Cameras:
`head` (the paper's D455) and `left_wrist`, `right_wrist` (D405s on the
hands); placements in docs/sim.md.

Frames come on the source's own clock (frame k due at open + k / fps); a
frame whose render ends after the next one was due makes that index missing
(a gap in `frame_index`), never a repeated image, so a dataset's fps stays
honest.  `src_ns` is the time of the world state the image shows.  Without a
fresh world state (no `cdf sim`, or none for 1 s) there is no frame
(DeviceTimeout).  Depth (optional) is the rendered depth in millimetres.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from cdf_fabric.errors import DeviceError, DeviceTimeout

from . import CameraSource, CameraUnplugged, Frame, Intrinsics, SourceInfo

STALE_S = 1.0
DEPTH_MAX_MM = 65535


class SimCamera(CameraSource):
    name = "sim"

    def __init__(self, width: int, height: int, fps: float, depth: bool, camera: str, zenoh_cfg,
                 scene: str | None = None):
        """Builds the scene's model and the renderer now, before the node runs (the slow part: seconds on a
        loaded machine); the scene is `scene`, or the one the running world announces (waited for 10 s)."""
        os.environ.setdefault("MUJOCO_GL", "egl")
        self.width, self.height, self.fps, self.depth = width, height, float(fps), depth
        self.camera = camera
        self.zenoh_cfg = zenoh_cfg
        self._session = None
        self._sub = None
        self._t0: float | None = None
        self._last_index = -1
        self._connect()
        msg = self._wait_world(10.0 if scene is None else 2.0)   # a world state names the hand it runs
        if scene is None:
            if msg is None:
                self.close()
                raise DeviceError("no simulated world on sim/both/world: start `cdf sim` first (or give the scene)")
            scene = msg.scene
        same = msg is not None and msg.scene == scene
        self._load(scene, msg.joints if same else None, msg.robot if same else "")

    def _connect(self) -> None:
        from cdf_fabric.pubsub import Latest, Subscription
        from cdf_fabric.session import open_session
        from cdf_fabric.streams import SIM_WORLD

        self._session = open_session(self.zenoh_cfg)
        self._latest = Latest()
        self._sub = Subscription(self._session, SIM_WORLD.key("both"), self._latest, spec=SIM_WORLD)

    # world state -------------------------------------------------------
    def _world(self):
        got = self._latest.get(STALE_S) if self._sub is not None else None
        return None if got is None else got.msg

    def _load(self, scene: str, joints=None, robot: str = "") -> None:
        """Compile the scene; with a world state's joints and robot, with the hand and arms that world runs
        (workcell.build.build_for_state)."""
        import mujoco

        from workcell.build import build, build_for_state

        self._mujoco = mujoco
        try:
            self._model = build(scene) if joints is None else build_for_state(scene, joints, robot)
        except ValueError as exc:     # a world on a robot file this machine does not have
            raise DeviceError(f"cannot build the simulated scene: {exc}") from exc
        self._data = mujoco.MjData(self._model)
        if mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) < 0:
            raise DeviceError(f"scene {scene} has no camera {self.camera!r} (head, left_wrist, right_wrist)")
        self._renderer = mujoco.Renderer(self._model, self.height, self.width)
        self._depth_renderer = None
        if self.depth:
            self._depth_renderer = mujoco.Renderer(self._model, self.height, self.width)
            self._depth_renderer.enable_depth_rendering()
        self.scene = scene

    def _pose(self, msg) -> None:
        from workcell.build import set_state

        set_state(self._model, self._data, msg.bodies, msg.poses, msg.joints)

    # CameraSource ------------------------------------------------------
    def open(self) -> SourceInfo:
        if self._session is None:
            self._connect()
        if self._wait_world(1.0) is None:
            raise CameraUnplugged("no fresh simulated world (sim/both/world): is `cdf sim` running?")
        if self._t0 is None:
            self._t0 = time.monotonic()
        fovy = math.radians(float(self._model.cam_fovy[self._model.camera(self.camera).id]))
        f = self.height / 2 / math.tan(fovy / 2)
        return SourceInfo(model=f"MuJoCo render ({self.camera})", serial=f"sim-{self.camera}", width=self.width,
                          height=self.height, fps=self.fps,
                          intrinsics=Intrinsics(f, f, (self.width - 1) / 2, (self.height - 1) / 2),
                          depth=self.depth, depth_scale_m=0.001 if self.depth else 0.0)

    def _wait_world(self, timeout_s: float):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self._world()
            if msg is not None:
                return msg
            time.sleep(0.05)
        return None

    def read(self, timeout_s: float) -> Frame:
        if self._t0 is None or self._session is None:
            raise CameraUnplugged("sim camera is not open")
        now = time.monotonic()
        index = max(self._last_index + 1, math.ceil((now - self._t0) * self.fps - 1e-9))
        due = self._t0 + index / self.fps
        if due - now > timeout_s:
            raise DeviceTimeout(f"no frame within {timeout_s} s")
        if due > now:
            time.sleep(due - now)
        msg = self._world()
        if msg is None:
            raise DeviceTimeout("no fresh world state (sim/both/world)")
        self._pose(msg)
        self._renderer.update_scene(self._data, camera=self.camera)
        color = self._renderer.render().copy()
        depth = None
        if self._depth_renderer is not None:
            self._depth_renderer.update_scene(self._data, camera=self.camera)
            depth = np.clip(self._depth_renderer.render() * 1000.0, 0, DEPTH_MAX_MM).astype(np.uint16)
        self._last_index = index
        return Frame(index=index, color=color, depth=depth, device_ns=int(round(index * 1e9 / self.fps)),
                     src_ns=msg.src_ns)

    def close(self) -> None:
        """Leave the fabric (the model and renderer stay, for a cheap reopen)."""
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        if self._session is not None:
            self._session.close()
            self._session = None
