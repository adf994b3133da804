"""`cdf camera --source sim`: the head camera renders the `cdf sim` world (the cups are in the image)."""

from __future__ import annotations

import numpy as np
import pytest
import simplejpeg

pytest.importorskip("mujoco")

from cdf_fabric.streams import CAMERA_COLOR  # noqa: E402

from .conftest import wait_for_line  # noqa: E402
from .helpers.fabric import Collector  # noqa: E402


def test_head_camera_renders_the_cups(procs, router, zsession):
    sim = procs.cdf("sim", "--scene", "cups", "--connect", router)
    wait_for_line(sim, "running scene cups")
    cam = procs.cdf("camera", "--name", "head", "--source", "sim", "--width", "160", "--height", "120",
                    "--fps", "5", "--connect", router)
    s = zsession(router)
    frames = Collector(s, CAMERA_COLOR.key("head"), CAMERA_COLOR)
    wait_for_line(cam, "-> camera/head/color")
    got = frames.wait(3, timeout=30)
    img = simplejpeg.decode_jpeg(got[-1].data)
    assert img.shape == (120, 160, 3)
    r, g, b = (img[..., k].astype(int) for k in range(3))
    red = (r > 150) & (g < 110) & (b < 110)          # cup_a (0.9, 0.3, 0.25)
    blue = (b > 130) & (r < 110)                     # cup_b (0.25, 0.5, 0.9)
    assert red.sum() > 20 and blue.sum() > 20, (red.sum(), blue.sum())
    assert np.mean(np.flatnonzero(blue.any(axis=0))) < np.mean(np.flatnonzero(red.any(axis=0))), \
        "cup_b (+y, the robot's left) is left of cup_a in the head image"
    indices = [m.frame_index for m in got]
    assert indices == sorted(set(indices)), "no frame is sent twice"
