"""`cdf camera` over real Zenoh: stamped JPEG color + PNG depth, the info queryable, unplug and replug."""

from __future__ import annotations

import time

import numpy as np

from camera_bridge.burnin import read_stamp
from cdf_fabric.imagecodec import decode_jpeg, decode_png16
from cdf_fabric.messages import CameraInfo
from cdf_fabric.node import NodeIdentity
from cdf_fabric.schema import decode
from cdf_fabric.streams import CAMERA_COLOR, CAMERA_DEPTH, NODE_STATUS, stream_for_key

from .conftest import wait_for_line
from .helpers.fabric import Collector


def test_name_slot_for_cameras():
    assert CAMERA_COLOR.key("left_wrist") == "camera/left_wrist/color"
    assert NodeIdentity("camera", "head").name == "camera/head"
    assert stream_for_key("camera/head/status") is NODE_STATUS
    assert stream_for_key("camera/head/depth") is CAMERA_DEPTH
    assert stream_for_key("camera/Head!/color") is None
    assert stream_for_key("glove/head/joints") is None          # only cameras take names
    for bad in ("", "Head", "1cam", "a/b", "*"):
        try:
            CAMERA_COLOR.key(bad)
        except ValueError:
            continue
        raise AssertionError(f"{bad!r} accepted as a camera name")


def test_camera_node_publishes_stamped_frames_and_survives_an_unplug(procs, router, zsession):
    session = zsession(router)
    color = Collector(session, "camera/head/color", CAMERA_COLOR)
    depth = Collector(session, "camera/head/depth", CAMERA_DEPTH)
    status = Collector(session, "camera/head/status", NODE_STATUS)
    cam = procs.cdf("camera", "--name", "head", "--source", "emulated", "--width", "320", "--height", "240",
                    "--fps", "30", "--depth", "--unplug-at", "1.5", "--unplug-for", "1.0", "--connect", router)
    wait_for_line(cam, "-> camera/head/color", timeout=15)
    frames = color.wait(10, timeout=15)
    info = None
    deadline = time.monotonic() + 10
    while info is None and time.monotonic() < deadline:
        replies = [r for r in session.get("camera/head/info", timeout=2.0) if r.ok is not None]
        info = decode(CameraInfo, replies[0].ok.payload.to_bytes()) if replies else None
    assert info is not None and (info.width, info.height, info.depth) == (320, 240, True)
    assert info.fx > 0 and info.depth_scale == 0.001
    for msg in frames[:5]:
        stamp = read_stamp(decode_jpeg(msg.data))
        assert stamp is not None and (stamp.index, stamp.t_ns) == (msg.frame_index, msg.src_ns)
        assert (msg.width, msg.height, msg.encoding) == (320, 240, "jpeg")
    echo = procs.cdf("echo", "camera/head/color", "--count", "1", "--connect", router)
    line, _ = echo.communicate(timeout=30)
    assert '"encoding":"jpeg"' in line and '"data":"<' in line, line
    d = depth.wait(3)[0]
    img = decode_png16(d.data)
    assert img.shape == (240, 320) and img.dtype == np.uint16 and (int(img[0, 0]) << 16 | int(img[0, 1])) == d.frame_index
    wait_for_line(cam, "was unplugged", timeout=15)
    wait_for_line(cam, "camera is back", timeout=15)
    n = len(color.items)
    after = color.wait(n + 5, timeout=10)
    indices = [m.frame_index for m in after]
    assert indices == sorted(indices) and len(set(indices)) == len(indices), "frames out of order or repeated"
    gap = max(b - a for a, b in zip(indices, indices[1:], strict=False))
    # the frames of the unplugged second (30) are gone; on a loaded machine the reopen one retry (1 s) later
    # and a reader behind by up to the source's 16-frame buffer add to it, never more
    assert 29 <= gap <= 30 * 2 + 16, f"the unplugged second should show as a gap of 30-76 frames, got {gap}"
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        counters = status.items[-1][1].counters if status.items else {}
        if counters.get("unplugged", 0) >= 1 and counters.get("reconnects", 0) >= 1:
            break
        time.sleep(0.1)
    assert counters.get("unplugged", 0) >= 1 and counters.get("reconnects", 0) >= 1, counters
    assert cam.poll() is None, "the bridge must not exit for an unplug"


def test_missing_extra_is_named(procs, router):
    import importlib.util
    if importlib.util.find_spec("pyrealsense2") is not None:
        return
    proc = procs.cdf("camera", "--name", "head", "--source", "realsense", "--connect", router)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode != 0 and "cdf-teleop[realsense]" in err


def test_monitor_logs_images_decimated(procs, router, tmp_path):
    from rerun.chunk import RrdReader

    from rig_monitor.images import DEPTH_HZ, IMAGE_HZ
    from rig_monitor.rerun_log import TIMELINE

    cam = procs.cdf("camera", "--name", "left_wrist", "--source", "emulated", "--width", "160", "--height", "120",
                    "--depth", "--connect", router)
    wait_for_line(cam, "-> camera/left_wrist/color", timeout=15)
    rrd = tmp_path / "rig.rrd"
    monitor = procs.cdf("monitor", "--save", str(rrd), "--duration", "3", "--connect", router)
    _, err = monitor.communicate(timeout=60)
    assert monitor.returncode == 0, err
    stamps: dict[str, list[int]] = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        if not chunk.is_static:
            stamps.setdefault(chunk.entity_path, []).extend(
                chunk.to_record_batch().column(TIMELINE).cast("int64").to_pylist())
    rows = {entity: len(s) for entity, s in stamps.items()}
    color, depth = rows.get("/cameras/left_wrist/color", 0), rows.get("/cameras/left_wrist/depth", 0)
    assert color >= 2 and depth >= 1, rows
    # over the span of the frames' own capture times: a monitor kept past its 3 s logs longer, not faster
    for entity, hz in (("/cameras/left_wrist/color", IMAGE_HZ), ("/cameras/left_wrist/depth", DEPTH_HZ)):
        span_s = (max(stamps[entity]) - min(stamps[entity])) / 1e9
        assert rows[entity] <= hz * span_s * 1.1 + 2, \
            f"images must be decimated, not logged at 30 Hz: {rows[entity]} {entity} rows in {span_s:.2f} s"
