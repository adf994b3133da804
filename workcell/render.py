"""Render a recorded episode's world states again, at any size: `python -m workcell.render DATASET EPISODE`.

The recorder stores one world state per sim/both/world message
(sim/episode_<start_ns>.jsonl, named in the episode's `sim` metadata).  This
renders one camera of the scene for every stored state into an H.264 MP4
whose frame times are the states' simulated times (variable frame rate: one
frame per recorded state, none invented):

    python -m workcell.render DATASET 0 --camera head --size 640x480 --out head.mp4
"""

from __future__ import annotations

import argparse
import json
import os
from fractions import Fraction
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")     # before mujoco is imported: it picks its GL backend then

import av  # noqa: E402
import mujoco  # noqa: E402

from .build import build, build_for_state, set_state  # noqa: E402

MS = Fraction(1, 1000)


def episode_world(dataset: Path, episode: int) -> tuple[str, Path]:
    """(scene, world states file) of one episode, from meta/cdf_episodes.json."""
    entries = json.loads((dataset / "meta" / "cdf_episodes.json").read_text())
    entry = next((e for e in entries if e.get("episode_index") == episode), None)
    if entry is None or not entry.get("sim", {}).get("world_file"):
        raise SystemExit(f"episode {episode} of {dataset} has no recorded world states")
    return entry["sim"]["scene"], dataset / entry["sim"]["world_file"]


def render(scene: str, states: Path, camera: str, width: int, height: int, out: Path) -> int:
    """Render every state of `states` from `camera` into `out`; returns the frame count."""
    rows = [json.loads(line) for line in states.read_text().splitlines() if line.strip()]
    # the hand and the robot the world ran
    model = build_for_state(scene, rows[0]["joints"], rows[0].get("robot", "")) if rows else build(scene)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height, width)
    frames, last_pts = 0, -1
    with av.open(str(out), "w", format="mp4") as container:
        # The encoder's clock counts milliseconds (rate 1000: a time base, not a frame rate). Recorded
        # states can be 2 ms apart, then 70 ms (a starved world publishes in bursts); at rate 30 two of
        # them became one 1/30 s tick and the muxer refused the repeated time (EINVAL) mid-episode.
        stream = container.add_stream("libx264", rate=1000)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        t0 = rows[0]["sim_time"] if rows else 0.0
        for row in rows:
            pts = round((row["sim_time"] - t0) * 1000)
            if pts <= last_pts:          # a world reset restarts sim_time: keep the frames in order
                pts = last_pts + 1
            set_state(model, data, row["bodies"], row["poses"], row["joints"])
            renderer.update_scene(data, camera=camera)
            frame = av.VideoFrame.from_ndarray(renderer.render(), format="rgb24")
            frame.pts, frame.time_base = pts, MS
            container.mux(stream.encode(frame))
            last_pts = pts
            frames += 1
        container.mux(stream.encode())
    renderer.close()
    return frames


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m workcell.render", description=__doc__.splitlines()[0])
    p.add_argument("dataset", type=Path)
    p.add_argument("episode", type=int)
    p.add_argument("--camera", default="head", help="head, left_wrist or right_wrist (default head)")
    p.add_argument("--size", default="640x480", help="WxH, both even (default 640x480)")
    p.add_argument("--out", type=Path, default=None, help="output MP4 (default <camera>_episode_<N>.mp4)")
    args = p.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    scene, states = episode_world(args.dataset, args.episode)
    out = args.out or Path(f"{args.camera}_episode_{args.episode}.mp4")
    n = render(scene, states, args.camera, width, height, out)
    print(f"rendered {n} frames of episode {args.episode} ({scene}, {args.camera} {width}x{height}) -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
