"""Episode video encoder: burned-in indices come back in order, one frame per submitted row."""

from __future__ import annotations

import pytest

from camera_bridge.burnin import read_stamp
from camera_bridge.sources.emulated import EmulatedCamera
from cdf_fabric.imagecodec import encode_jpeg
from episode_recorder.video import VideoEncoder, read_video


def _frames(n: int, size=(320, 240)):
    t = [0.0]
    cam = EmulatedCamera(*size, 30, False, clock=lambda: t[0])
    cam.open()
    out = []
    for k in range(n):
        t[0] = k / 30
        out.append(cam.read(1.0))
    return out


@pytest.mark.parametrize("codec", ["h264", "av1"])
def test_round_trip_keeps_every_index_in_order(tmp_path, codec):
    frames = _frames(40)
    enc = VideoEncoder(tmp_path / "v.mp4", 320, 240, 30, codec=codec)
    rows = [None] + [encode_jpeg(f.color) for f in frames[:20]] + [None] + [encode_jpeg(f.color) for f in frames[20:]]
    for jpeg in rows:
        enc.submit(jpeg)
    stats = enc.close()
    assert (stats.frames, stats.repeats, stats.overflow) == (len(rows), 2, 0)
    video = read_video(tmp_path / "v.mp4")
    assert len(video) == len(rows)
    for k, (t, _) in enumerate(video):
        assert abs(t - k / 30) < 1e-4               # LeRobot's lookup tolerance
    stamps = [read_stamp(img) for _, img in video]
    assert stamps[0] is None                          # grey frame before the first image
    want = [frames[i] for i in range(20)] + [frames[19]] + [frames[i] for i in range(20, 40)]
    assert [(s.index, s.t_ns) for s in stamps[1:]] == [(f.index, f.src_ns) for f in want]
    img = stats.image_stats
    assert img["count"] == [4] and len(img["mean"]) == 3 and img["mean"][0][0][0] > 0.05   # 40 images, every 10th
    assert all(0.0 <= img["min"][c][0][0] <= img["q50"][c][0][0] <= img["max"][c][0][0] <= 1.0 for c in range(3))


def test_corrupt_jpeg_is_a_counted_repeat_and_overflow_keeps_alignment(tmp_path):
    frames = _frames(3)
    enc = VideoEncoder(tmp_path / "v.mp4", 320, 240, 30, max_queue_bytes=1)
    good = encode_jpeg(frames[0].color)
    enc.submit(good)                                  # over the 1-byte budget: queued as a repeat
    enc.submit(b"\xff\xd8 not a jpeg")
    stats = enc.close()
    assert stats.frames == 2 and stats.overflow >= 1
    assert len(read_video(tmp_path / "v.mp4")) == 2


def test_odd_size_and_unknown_codec_are_refused(tmp_path):
    with pytest.raises(ValueError):
        VideoEncoder(tmp_path / "a.mp4", 321, 240, 30)
    with pytest.raises(ValueError):
        VideoEncoder(tmp_path / "b.mp4", 320, 240, 30, codec="mpeg2")
