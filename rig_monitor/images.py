"""Camera images in the live view, decimated, never decoded by the monitor.

Color frames go to rerun as `EncodedImage` (the JPEG bytes as received; the
viewer decodes them), at most `IMAGE_HZ` per camera, so the monitor's cost is
a copy of the payload.  Depth frames, rarer still (`DEPTH_HZ`), are decoded
from PNG and logged as `DepthImage` in metres so the viewer colours them.

Entities: cameras/<name>/color, cameras/<name>/depth.
"""

from __future__ import annotations

import rerun as rr

from cdf_fabric import messages as m
from cdf_fabric.imagecodec import decode_png16

# The viewer's data budget for images (docs/monitor-record.md): a 320x240 JPEG is about 10 kB, so three
# cameras at 2 Hz are about 60 kB/s, still most of the monitor's stream; at 5 Hz they were 85 % of it and
# a software-rendered browser viewer fell behind.
IMAGE_HZ = 2.0
DEPTH_HZ = 1.0
# the paper's cameras: each side's tab shows its wrist camera and the head camera
SIDE_CAMERAS = {"left": ("left_wrist", "head"), "right": ("right_wrist", "head")}


def period_ns(key: str, default_ns: int) -> int:
    """The monitor's sampling period for a key: images far slower than the control streams."""
    if key.startswith("camera/") or "/camera/" in key:
        return int(1e9 / (DEPTH_HZ if key.endswith("/depth") else IMAGE_HZ))
    return default_ns


def log_image(name: str, stream: str, msg: m.CameraImage, depth_scale: float = 0.001) -> None:
    """Log one camera frame (the caller has decimated and set the time)."""
    if stream == "color":
        rr.log(f"cameras/{name}/color", rr.EncodedImage(contents=msg.data, media_type="image/jpeg"))
    elif stream == "depth":
        rr.log(f"cameras/{name}/depth", rr.DepthImage(decode_png16(msg.data), meter=1.0 / depth_scale))


def camera_views(side: str) -> list:
    """The image views of one side's tab (empty views until a camera publishes)."""
    import rerun.blueprint as rrb

    return [rrb.Spatial2DView(origin=f"cameras/{name}", name=f"{name} camera") for name in SIDE_CAMERAS[side]]
