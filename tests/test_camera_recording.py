"""Cameras in episodes: burned-in indices survive the MP4 round trip, aligned with the parquet rows; an unplug."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq

from camera_bridge.burnin import read_stamp
from episode_recorder.video import read_video

from .conftest import wait_for_line


def _column(table, feature: str, names: list[str], name: str) -> np.ndarray:
    values = np.asarray(table.column(feature).to_pylist())
    return values[:, names.index(name)]


def test_recorded_videos_align_with_rows_and_survive_an_unplug(procs, router, tmp_path):
    cams = [procs.cdf("camera", "--name", "head", "--source", "emulated", "--width", "320", "--height", "240",
                      "--connect", router),
            procs.cdf("camera", "--name", "left_wrist", "--source", "emulated", "--width", "320", "--height", "240",
                      "--unplug-at", "1.0", "--unplug-for", "1.0", "--unplug-every", "3.0", "--connect", router)]
    for cam in cams:
        wait_for_line(cam, "-> camera/", timeout=15)
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--duration", "5", "--cameras", "head,left_wrist",
                    "--connect", router)
    stdout, stderr = rec.communicate(timeout=90)
    assert rec.returncode == 0, stdout + stderr
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    feat = info["features"]["observation.images.head"]
    assert feat["dtype"] == "video" and feat["shape"] == [240, 320, 3]
    assert feat["info"]["video.codec"] == "h264" and feat["info"]["video.pix_fmt"] == "yuv420p"
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    table = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    rows = table.num_rows
    names = info["features"]["observation.cameras"]["names"]
    qa = json.loads((out / "meta" / "cdf_episodes.json").read_text())[0]["cameras"]
    timestamps = np.asarray(table.column("timestamp").to_pylist())
    for cam in ("head", "left_wrist"):
        key = f"observation.images.{cam}"
        ep = episodes[0]
        assert ep[f"videos/{key}/from_timestamp"] == 0.0
        assert abs(ep[f"videos/{key}/to_timestamp"] - rows / info["fps"]) < 1e-6
        path = out / info["video_path"].format(video_key=key, chunk_index=ep[f"videos/{key}/chunk_index"],
                                               file_index=ep[f"videos/{key}/file_index"])
        video = read_video(path)
        assert len(video) == rows, f"{cam}: {len(video)} video frames for {rows} rows"
        assert np.allclose([t for t, _ in video], timestamps, atol=1e-4), "frame k is at row k's timestamp"
        stamps = [read_stamp(img) for _, img in video]
        assert all(s is not None for s in stamps), f"{cam}: unreadable stamp in the video"
        got = [s.index for s in stamps]
        assert got == _column(table, "observation.cameras", names, f"{cam}.frame_index").astype(int).tolist()
        assert all(b >= a for a, b in zip(got, got[1:], strict=False)), f"{cam}: frames out of order"
        repeats = sum(b == a for a, b in zip(got, got[1:], strict=False))
        jumps = sum(b - a - 1 for a, b in zip(got, got[1:], strict=False) if b > a + 1)
        q = qa[cam]
        assert q["rows"] == rows and q["missing"] == 0
        assert repeats == q["repeated"], (cam, repeats, q)
        # every index jump in the video is a frame the QA reports lost or skipped (the QA also counts gaps
        # that arrive after the episode's last row, so it may report more)
        assert jumps <= q["lost"] + q["skipped"] + q["late"], (cam, jumps, q)
        capture = _column(table, "observation.cameras", names, f"{cam}.capture_t")
        assert np.all(np.diff(capture) >= 0)
    # every 3 s the wrist camera is gone for 1 s (a 5 s episode holds one such second at least): its rows
    # repeat its last frame, then it comes back
    assert qa["left_wrist"]["repeated"] >= 15 and qa["left_wrist"]["lost"] >= 15, qa["left_wrist"]
    left = [read_stamp(img).index for _, img in read_video(out / info["video_path"].format(
        video_key="observation.images.left_wrist", chunk_index=0, file_index=0))]
    assert max(b - a for a, b in zip(left, left[1:], strict=False)) >= 15, "the unplug shows as a jump in the video"
    assert qa["head"]["repeated"] < qa["left_wrist"]["repeated"]


def test_replay_republishes_the_recorded_images(procs, router, tmp_path, zsession):
    from cdf_fabric.imagecodec import decode_jpeg
    from cdf_fabric.streams import CAMERA_COLOR

    from .helpers.fabric import Collector

    cam = procs.cdf("camera", "--name", "head", "--source", "emulated", "--width", "320", "--height", "240",
                    "--connect", router)
    wait_for_line(cam, "-> camera/", timeout=15)
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--duration", "1.5", "--cameras", "head", "--connect", router)
    stdout, stderr = rec.communicate(timeout=90)
    assert rec.returncode == 0, stdout + stderr
    cam.terminate()
    cam.wait(20)
    table = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    info = json.loads((out / "meta" / "info.json").read_text())
    recorded = _column(table, "observation.cameras", info["features"]["observation.cameras"]["names"],
                       "head.frame_index").astype(int).tolist()
    images = Collector(zsession(router), "camera/head/color", CAMERA_COLOR)
    replay = procs.cdf("replay", str(out), "--connect", router)
    stdout, stderr = replay.communicate(timeout=60)
    assert replay.returncode == 0, stdout + stderr
    got = images.wait(len(recorded), timeout=10)
    assert [m.frame_index for m in got] == list(range(len(recorded)))
    assert [read_stamp(decode_jpeg(m.data)).index for m in got] == recorded


def test_lerobot_own_loader_decodes_our_video_features(procs, router, tmp_path):
    """LeRobot's LeRobotDataset (PyAV video backend) on a recorded episode with a camera, when
    CDF_LEROBOT_PYTHON names a Python that has it (scripts/check_lerobot.sh sets one up)."""
    import os
    import subprocess

    import pytest

    python = os.environ.get("CDF_LEROBOT_PYTHON")
    if not python:
        pytest.skip("set CDF_LEROBOT_PYTHON to a Python with lerobot-dataset (scripts/check_lerobot.sh)")
    backend = os.environ.get("CDF_LEROBOT_VIDEO_BACKEND", "pyav")
    cam = procs.cdf("camera", "--name", "head", "--source", "emulated", "--width", "320", "--height", "240",
                    "--connect", router)
    wait_for_line(cam, "-> camera/", timeout=15)
    out = tmp_path / "ds"
    for seconds in ("2", "1.5"):                    # two episodes: the second's frames come from its own file
        rec = procs.cdf("record", "--out", str(out), "--duration", seconds, "--cameras", "head", "--connect", router)
        stdout, stderr = rec.communicate(timeout=90)
        assert rec.returncode == 0, stdout + stderr
    code = ("import sys, numpy as np\n"
            "from ledataset.datasets.lerobot_dataset import LeRobotDataset as D\n"
            f"d = D('local/cdf', root={str(out)!r}, video_backend={backend!r})\n"
            "picks = [0, 7, len(d) - 20, len(d) - 1]\n"
            "imgs = [d[i]['observation.images.head'] for i in picks]\n"
            "print(len(d), d.meta.total_episodes, tuple(imgs[0].shape), str(imgs[0].dtype))\n"
            f"np.save({str(tmp_path / 'frames.npy')!r}, np.stack([(i.numpy() * 255).round().astype(np.uint8) "
            "for i in imgs]))\n"
            f"np.save({str(tmp_path / 'picks.npy')!r}, np.asarray(picks))\n")
    run = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert run.returncode == 0, run.stderr[-3000:]
    assert "(3, 240, 320) torch.float32" in run.stdout, run.stdout
    table = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    info = json.loads((out / "meta" / "info.json").read_text())
    want = _column(table, "observation.cameras", info["features"]["observation.cameras"]["names"],
                   "head.frame_index").astype(int)
    assert run.stdout.split()[:2] == [str(table.num_rows), "2"], run.stdout
    frames, picks = np.load(tmp_path / "frames.npy"), np.load(tmp_path / "picks.npy")
    for img, row in zip(frames, picks, strict=True):
        stamp = read_stamp(img.transpose(1, 2, 0))
        assert stamp is not None and stamp.index == want[row], (row, stamp, want[row])
