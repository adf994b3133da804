"""Camera images: burned-in stamps survive JPEG; depth PNG is lossless; bad bytes are clear errors."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from camera_bridge.burnin import burn_stamp, read_stamp
from camera_bridge.sources import CameraUnplugged, make_source
from camera_bridge.sources.emulated import EmulatedCamera
from cdf_fabric.errors import MessageError
from cdf_fabric.imagecodec import decode_jpeg, decode_png16, encode_jpeg, encode_png16, jpeg_size


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (160, 120)])
def test_stamp_survives_jpeg(size):
    cam = make_source("emulated", *size, 60, depth=True)
    cam.open()
    for _ in range(5):
        frame = cam.read(1.0)
        for quality in (40, 85):
            data = encode_jpeg(frame.color, quality)
            assert jpeg_size(data) == size
            stamp = read_stamp(decode_jpeg(data))
            assert stamp is not None and (stamp.index, stamp.t_ns) == (frame.index, frame.src_ns)
        depth = decode_png16(encode_png16(frame.depth))
        assert np.array_equal(depth, frame.depth)
        assert (int(depth[0, 0]) << 16) | int(depth[0, 1]) == frame.index


def test_misread_stamp_is_none_not_a_wrong_index():
    img = np.zeros((120, 160, 3), np.uint8)
    burn_stamp(img, 1234, 99)
    img[0:5, 0:5] = 255 - img[0:5, 0:5]          # flip one bit's square
    assert read_stamp(img) is None


def test_png16_lossless_and_readable_with_other_filters():
    rng = np.random.default_rng(1)
    depth = rng.integers(0, 65535, (37, 51), dtype=np.uint16)
    assert np.array_equal(decode_png16(encode_png16(depth)), depth)
    # a PNG written with filters 0, 2, 3 and 4 (as other tools do) decodes to the same pixels
    raw = depth.astype(">u2").view(np.uint8).reshape(37, 102)
    rows, prev = [], np.zeros(102, np.int32)
    for i, line in enumerate(raw.astype(np.int32)):
        f = (0, 2, 3, 4)[i % 4]
        left = np.concatenate([[0, 0], line[:-2]])
        upleft = np.concatenate([[0, 0], prev[:-2]])
        if f == 0:
            pred = np.zeros(102, np.int32)
        elif f == 2:
            pred = prev
        elif f == 3:
            pred = (left + prev) // 2
        else:
            p = left + prev - upleft
            pa, pb, pc = abs(p - left), abs(p - prev), abs(p - upleft)
            pred = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, prev, upleft))
        rows.append(bytes([f]) + ((line - pred) % 256).astype(np.uint8).tobytes())
        prev = line
    png = encode_png16(depth)
    head = png[:png.index(b"IDAT") - 4]
    body = zlib.compress(b"".join(rows))
    import struct
    idat = struct.pack(">I", len(body)) + b"IDAT" + body + struct.pack(">I", zlib.crc32(b"IDAT" + body))
    assert np.array_equal(decode_png16(head + idat + png[png.index(b"IEND") - 4:]), depth)


@pytest.mark.parametrize("data", [b"", b"garbage", b"\x89PNG\r\n\x1a\n\x00\x00", b"\xff\xd8\xff\xe0broken"])
def test_bad_image_bytes_are_message_errors(data):
    with pytest.raises(MessageError):
        decode_png16(data)
    with pytest.raises(MessageError):
        decode_jpeg(data)


def test_emulated_unplug_and_replug():
    t = [0.0]
    cam = EmulatedCamera(160, 120, 30, False, unplug_at_s=1.0, unplug_for_s=0.5, buffer_frames=8, clock=lambda: t[0])
    cam.open()
    t[0] = 0.5                                    # 0.5 s late: the driver buffer kept the newest 8
    late = [cam.read(1.0) for _ in range(8)]
    assert [f.index for f in late] == list(range(8, 16))
    # each carries its own capture time (7 periods between the first and the last), not the time it was read
    assert (late[-1].src_ns - late[0].src_ns) / 1e6 >= 7 * 1000 / 30 - 1
    t[0] = 1.2
    with pytest.raises(CameraUnplugged):
        cam.read(1.0)
    with pytest.raises(CameraUnplugged):
        cam.open()
    t[0] = 1.6
    cam.open()
    assert cam.read(1.0).index == 48              # the frames while unplugged are missing, not renumbered


def test_missing_extras_name_the_extra():
    from camera_bridge.sources import MissingExtra
    for kind, extra in (("realsense", "realsense"), ("uvc", "uvc")):
        try:
            make_source(kind, 640, 480, 30, False)
        except MissingExtra as exc:
            assert f"cdf-teleop[{extra}]" in str(exc)
        else:  # the module is installed here: nothing to check
            pass
