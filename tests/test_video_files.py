"""LeRobot v3.0 chunk files (episodes appended to one MP4) and the frame -> row slot assignment."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from camera_bridge.burnin import read_stamp
from camera_bridge.sources.emulated import EmulatedCamera
from cdf_fabric.imagecodec import encode_jpeg
from episode_recorder.frame_slots import FrameSlots
from episode_recorder.video import VideoEncoder, read_video
from episode_recorder.video_files import append_video, frame_count, next_file


def _episode(path, first: int, n: int, codec: str) -> None:
    t = [first / 30]
    cam = EmulatedCamera(160, 120, 30, False, clock=lambda: t[0])
    cam.open()
    enc = VideoEncoder(path, 160, 120, 30, codec=codec)
    for k in range(n):
        t[0] = (first + k) / 30
        enc.submit(encode_jpeg(cam.read(1.0).color))
    enc.close()


@pytest.mark.parametrize("codec", ["h264", "av1"])
def test_episodes_appended_to_one_chunk_file_keep_their_frames_and_times(tmp_path, codec):
    chunk = tmp_path / "videos" / "k" / "chunk-000" / "file-000.mp4"
    starts = []
    for n in (17, 25, 9):
        _episode(tmp_path / "ep.mp4", 0, n, codec)
        starts.append(append_video(tmp_path / "ep.mp4", chunk, 30))
    assert not (tmp_path / "ep.mp4").exists()
    assert starts == [0.0, 17 / 30, 42 / 30]
    assert frame_count(chunk) == 51
    video = read_video(chunk)
    assert len(video) == 51
    for k, (t, _) in enumerate(video):
        assert abs(t - k / 30) < 1e-4, (k, t)          # LeRobot's lookup tolerance, across the joins
    got = [read_stamp(img).index for _, img in video]
    assert got == list(range(17)) + list(range(25)) + list(range(9))


def test_a_file_over_the_size_limit_starts_the_next_one(tmp_path):
    cur = tmp_path / "file-000.mp4"
    assert next_file(0, 0, None, 10) == (0, 0)
    cur.write_bytes(b"x" * 1000)
    assert next_file(0, 0, cur, 10, limit_mb=1) == (0, 0)
    assert next_file(0, 0, cur, 2 * 1024 * 1024, limit_mb=1) == (0, 1)
    assert next_file(0, 999, cur, 2 * 1024 * 1024, limit_mb=1) == (1, 0)


def _msg(index: int, t_s: float, t0_ns: int):
    return SimpleNamespace(frame_index=index, src_ns=t0_ns + round(t_s * 1e9), width=4, height=4, data=b"")


def test_frames_go_to_the_slot_of_their_capture_time_whatever_the_jitter_and_phase():
    t0 = 10**18
    slots = FrameSlots(30, lag=5)
    slots.begin(t0)
    # a camera half a period out of phase with the rows, +-5 ms of capture jitter: one frame per slot
    jitter = [0.005, -0.005, 0.004, -0.003, 0.0, 0.005, -0.005]
    for i in range(60):
        slots(_msg(100 + i, (i + 0.5) / 30 + jitter[i % len(jitter)], t0), "k", t0)
    got = [slots.close_slot(s) for s in range(60)]
    assert got[0] is None
    assert [m.frame_index for m in got[1:]] == list(range(100, 159)), "every frame once, in order"
    assert slots.skipped == 0 and slots.late == 0 and slots.lost == 0
    slots(_msg(161, 90.5 / 30, t0), "k", t0)          # slot 91 (the camera's phase), still open; 160 never came
    assert slots.lost == 1
    slots(_msg(162, 0.5, t0), "k", t0)                # slot 15 was closed: late, not in the video
    assert slots.late == 1
    slots(_msg(163, 90.5 / 30 + 0.002, t0), "k", t0)  # slot 91 taken: an outlier, to the free neighbour 92
    slots(_msg(164, 91.5 / 30, t0), "k", t0)          # slot 92 and both neighbours taken (a faster camera)
    assert slots.skipped == 1
    assert [slots.close_slot(s).frame_index for s in (91, 92)] == [161, 163]
