"""Does a `cdf demo --record DIR` episode hold every camera frame, in order, aligned with its joint rows?

    python bench/demo_video.py [--seconds 60] [--episodes 1] [--size 320x240] [--lerobot PYTHON]
    python bench/demo_video.py --dataset DIR          # check a dataset that exists already

Runs `cdf demo --duration S --record DIR` (three emulated cameras, the whole
rig) --episodes times into one dataset, then for every episode and camera:

- decodes the camera's chunk MP4 with PyAV and takes the frames between the
  episode's `from_timestamp` and `to_timestamp` (LeRobot v3.0: several
  episodes share one file);
- checks one frame per parquet row, frame k at `from_timestamp + timestamp[k]`
  (LeRobot's loader tolerance, 1e-4 s);
- reads the emulated camera's burned-in frame index back from each decoded
  frame and compares it with the row's `NAME.frame_index` column;
- counts, over the frame indices in the video: lost (a jump forward: a camera
  frame in no row), duplicated (the same frame in two rows) and out of order
  (a step back); target 0 for each.

With --lerobot PYTHON (a Python with `lerobot-dataset`, made by
scripts/check_lerobot.sh; default: $CDF_LEROBOT_PYTHON or /tmp/lerobot-check)
LeRobot's own `LeRobotDataset` (PyAV backend) then loads every --stride-th row
of every camera, and each image's burned-in index is checked against the row.
Exit code 0 when every check holds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))
from rig import free_port  # noqa: E402

from camera_bridge.burnin import read_stamp  # noqa: E402

LEROBOT_TOLERANCE_S = 1e-4


def run_demo(dataset: Path, seconds: float, size: str, tmp: Path) -> float:
    """One `cdf demo --record`; returns its wall time. Raises when the demo fails."""
    argv = [sys.executable, "-m", "cdf_cli", "demo", "--duration", str(seconds), "--record", str(dataset),
            "--camera-size", size, "--listen", f"tcp/127.0.0.1:{free_port()}", "--save", str(tmp / "demo.rrd")]
    t0 = time.monotonic()
    run = subprocess.run(argv, capture_output=True, text=True, cwd=REPO, timeout=seconds + 300)
    if run.returncode != 0:
        raise RuntimeError(f"cdf demo exited {run.returncode}:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    return time.monotonic() - t0


def decode_between(path: Path, t_from: float, t_to: float) -> list[tuple[float, np.ndarray]]:
    """(time s, RGB) of every frame of `path` with t_from - tol <= t < t_to - tol."""
    out = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            t = float(frame.pts * stream.time_base)
            if t_from - LEROBOT_TOLERANCE_S <= t < t_to - LEROBOT_TOLERANCE_S:
                out.append((t, frame.to_ndarray(format="rgb24")))
    return out


def check_dataset(root: Path) -> tuple[list[dict], bool]:
    """Per (episode, camera) results of the PyAV checks, and whether all hold."""
    info = json.loads((root / "meta" / "info.json").read_text())
    cams = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    names = info["features"]["observation.cameras"]["names"]
    episodes = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    sidecar = {e["episode_index"]: e for e in json.loads((root / "meta" / "cdf_episodes.json").read_text())}
    results, ok = [], True
    for ep in episodes:
        data = pq.read_table(root / info["data_path"].format(chunk_index=ep["data/chunk_index"],
                                                             file_index=ep["data/file_index"]))
        data = data.filter(pa.array(np.asarray(data.column("episode_index").to_pylist()) == ep["episode_index"]))
        ts = np.asarray(data.column("timestamp").to_pylist(), dtype=np.float64)
        cam_cols = np.asarray(data.column("observation.cameras").to_pylist())
        for key in cams:
            cam = key.removeprefix("observation.images.")
            want = cam_cols[:, names.index(f"{cam}.frame_index")].astype(int)
            t_from, t_to = ep[f"videos/{key}/from_timestamp"], ep[f"videos/{key}/to_timestamp"]
            path = root / info["video_path"].format(video_key=key, chunk_index=ep[f"videos/{key}/chunk_index"],
                                                   file_index=ep[f"videos/{key}/file_index"])
            video = decode_between(path, t_from, t_to)
            stamps = [read_stamp(img) for _, img in video]
            got = np.asarray([s.index if s is not None else -1 for s in stamps])
            times = np.asarray([t - t_from for t, _ in video])
            steps = np.diff(got) if len(got) > 1 else np.zeros(0, int)
            r = {"episode": ep["episode_index"], "camera": cam, "rows": len(ts), "frames": len(video),
                 "file": str(path.relative_to(root)), "from_s": t_from, "to_s": t_to,
                 "unreadable": int((got < 0).sum()),
                 "time_mismatch": int(len(times) != len(ts) or np.abs(times - ts).max() > LEROBOT_TOLERANCE_S),
                 "index_mismatch": int(len(got) != len(want) or (got != want).sum()),
                 "lost": int(steps[steps > 1].sum() - (steps > 1).sum()) if len(steps) else 0,
                 "duplicated": int((steps == 0).sum()), "out_of_order": int((steps < 0).sum()),
                 "first_index": int(got[0]) if len(got) else -1, "last_index": int(got[-1]) if len(got) else -1,
                 "qa": sidecar.get(ep["episode_index"], {}).get("cameras", {}).get(cam)}
            r["ok"] = (r["frames"] == r["rows"] and not r["unreadable"] and not r["time_mismatch"]
                       and not r["index_mismatch"] and not r["lost"] and not r["duplicated"]
                       and not r["out_of_order"])
            ok &= r["ok"]
            results.append(r)
    return results, ok


LOADER = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    from ledataset.datasets.lerobot_dataset import LeRobotDataset
    root, stride, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    t0 = time.monotonic()
    d = LeRobotDataset("local/cdf", root=root, video_backend="pyav")
    keys = d.meta.video_keys
    picks = sorted(set(range(0, len(d), stride)) | {len(d) - 1})
    frames = {k: [] for k in keys}
    for i in picks:
        item = d[i]
        for k in keys:
            frames[k].append((item[k].numpy() * 255).round().astype(np.uint8).transpose(1, 2, 0))
    np.savez(out, picks=np.asarray(picks), **{k: np.stack(v) for k, v in frames.items()})
    print(json.dumps({"len": len(d), "episodes": d.meta.total_episodes, "keys": keys,
                      "shape": list(item[keys[0]].shape), "dtype": str(item[keys[0]].dtype),
                      "seconds": time.monotonic() - t0}))
""")


def check_with_lerobot(python: str, root: Path, stride: int, tmp: Path) -> tuple[dict, bool]:
    """LeRobot's own loader on every stride-th row: decoded shape and burned-in index per camera."""
    out = tmp / "lerobot_frames.npz"
    run = subprocess.run([python, "-c", LOADER, str(root), str(stride), str(out)], capture_output=True, text=True,
                         timeout=3600, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    if run.returncode != 0:
        return {"error": run.stderr[-3000:]}, False
    report = json.loads(run.stdout.strip().splitlines()[-1])
    info = json.loads((root / "meta" / "info.json").read_text())
    names = info["features"]["observation.cameras"]["names"]
    table = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    cam_cols = np.asarray(table.column("observation.cameras").to_pylist())
    npz = np.load(out)
    picks = npz["picks"]
    ok = report["len"] == table.num_rows
    report["checked"] = {}
    for key in report["keys"]:
        cam = key.removeprefix("observation.images.")
        want = cam_cols[picks, names.index(f"{cam}.frame_index")].astype(int)
        got = np.asarray([s.index if (s := read_stamp(img)) is not None else -1 for img in npz[key]])
        bad = int((got != want).sum())
        report["checked"][cam] = {"rows": len(picks), "wrong_or_unreadable": bad}
        ok &= bad == 0
    return report, ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--episodes", type=int, default=1, help="demo runs recorded into the one dataset")
    ap.add_argument("--size", default="320x240", help="--camera-size of the demo")
    ap.add_argument("--dataset", default=None, help="check this dataset instead of recording one")
    ap.add_argument("--lerobot", default=os.environ.get("CDF_LEROBOT_PYTHON", "/tmp/lerobot-check/bin/python"))
    ap.add_argument("--stride", type=int, default=1, help="LeRobot loader: check every N-th row")
    ap.add_argument("--json", default=None, help="write the results here too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="cdf-demo-video-") as tmpdir:
        tmp = Path(tmpdir)
        root = Path(args.dataset) if args.dataset else tmp / "ds"
        if not args.dataset:
            for n in range(args.episodes):
                wall = run_demo(root, args.seconds, args.size, tmp)
                print(f"demo {n + 1}/{args.episodes}: {args.seconds:g} s at {args.size}, {wall:.0f} s wall", flush=True)
        results, ok = check_dataset(root)
        for r in results:
            qa = r["qa"] or {}
            print(f"episode {r['episode']} {r['camera']:<12} rows {r['rows']:5d} frames {r['frames']:5d} "
                  f"[{r['from_s']:.3f}, {r['to_s']:.3f}) s of {r['file']}  indices {r['first_index']}..{r['last_index']}"
                  f"  lost {r['lost']} duplicated {r['duplicated']} out-of-order {r['out_of_order']} "
                  f"unreadable {r['unreadable']} time-mismatch {r['time_mismatch']} "
                  f"row-mismatch {r['index_mismatch']}  (QA: received {qa.get('received')} lost {qa.get('lost')} "
                  f"skipped {qa.get('skipped')} repeated {qa.get('repeated')} missing {qa.get('missing')} "
                  f"late {qa.get('late')})  {'OK' if r['ok'] else 'FAIL'}", flush=True)
        report: dict = {"pyav": results}
        if args.lerobot and Path(args.lerobot).exists():
            lr, lr_ok = check_with_lerobot(args.lerobot, root, args.stride, tmp)
            report["lerobot"] = lr
            print(f"LeRobot loader ({args.lerobot}): {json.dumps(lr)}  {'OK' if lr_ok else 'FAIL'}", flush=True)
            ok &= lr_ok
        else:
            print(f"LeRobot loader: skipped ({args.lerobot} does not exist; scripts/check_lerobot.sh makes it)")
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=1, default=str))
    print("ALL OK" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
