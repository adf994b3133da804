"""Encode and decode time per message kind: the hand-written codec vs the msgspec one, same run.

The old codec (cdf_fabric/schema.py and messages.py before the msgspec port)
is read from git history into a temporary package, so both run in one
process on the same payloads.  Each call is timed on its own
(perf_counter_ns); old and new are measured in interleaved blocks
(old, new, old, new, ...) so a busy moment of the shared machine hits both.
Printed per kind: median and p99 over all samples, and the spread of the
per-block medians.  Encode includes the producer-side validation in both.

    python bench/schema_codec.py [--samples 2000] [--blocks 3]
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cdf_fabric import messages as new_messages
from cdf_fabric import schema as new_schema

REPO = Path(__file__).resolve().parent.parent
OLD_COMMIT = "291652a"   # last commit with the hand-written codec


def load_old_codec(tmp: Path):
    """Import the pre-msgspec schema and messages modules from git as package `old_codec`."""
    pkg = tmp / "old_codec"
    pkg.mkdir()
    for name in ("schema.py", "messages.py"):
        text = subprocess.run(["git", "-C", str(REPO), "show", f"{OLD_COMMIT}:cdf_fabric/{name}"],
                              check=True, capture_output=True, text=True).stdout
        (pkg / name).write_text(text)
    (pkg / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("from cdf_fabric.errors import *  # noqa\n")
    (pkg / "joints.py").write_text("from cdf_fabric.joints import *  # noqa\n"
                                   "from cdf_fabric.messages import HAND_TYPES  # noqa\n"
                                   "from cdf_fabric.hands import hand_spec, hand_types  # noqa\n"
                                   "HAND_JOINT_COUNTS = {h: hand_spec(h).joint_counts for h in hand_types()}\n")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("old_codec.schema"), importlib.import_module("old_codec.messages")


HEADER = dict(seq=123456, src_ns=1_765_000_000_000_000_000, pub_ns=1_765_000_000_000_100_000)
KINDS = {
    "glove.raw": ("GloveRaw", dict(words=list(range(500, 521)))),
    "glove.joints": ("GloveJoints", dict(angles=[0.0137 * i for i in range(20)], calib_hash="3f2a9c01d4e5b6a7")),
    "glove.servo": ("GloveServo", dict(position=[0.11, 0.52, 0.93, 1.2, 0.4], target=[0.1, 0.5, 0.9, 1.2, 0.4],
                                       mode=[1, 1, 2, 0, 1], torque=[300, 300, 600, 0, 300])),
    "haptics.command": ("HapticsCommand", dict(level=[0, 1, 2, 3, 0], lra_mode=[255, 1, 1, 255, 255, 255],
                                               lra_gain=[255, 54, 90, 255, 255, 255], ff_mode=[1, 1, 1, 2, 1],
                                               ff_tension=[0.0, 0.0, 0.0, 0.5, 0.0],
                                               force=[0.0, 0.2, 0.7, 1.5, 0.0], released=False, reason="")),
    "haptics.release": ("HapticsRelease", dict(reason="force_cap", detail="index 3.2 N > 3.0 N")),
    "hand.command ry-h2": ("HandCommand", dict(hand="ry-h2", target=[0.3] * 6, motor=[1200] * 6)),
    "hand.state ry-h1": ("HandState", dict(hand="ry-h1", position=[0.2] * 15, velocity=[0.01] * 15,
                                           status=[0] * 15, pressure=[12] * 15)),
    "hand.current ry-h1": ("HandCurrent", dict(hand="ry-h1", current=[0.065] * 15, force=[1.0] * 15)),
    "tracker.pose": ("TrackerPose", dict(position=[0.1, 0.2, 0.3], quat=[0.0, 0.0, 0.0, 1.0],
                                         lin_vel=[0.01, 0.0, 0.0], ang_vel=[0.0, 0.02, 0.0],
                                         frame="robot_base", valid=True, serial="LHR-1234ABCD")),
    "node.status": ("NodeStatus", dict(node="glove/left", health="ok",
                                       counters={f"drop_{r}": 3 for r in ("range", "type", "length", "version")},
                                       stats={"loop_hz": 250.0, "jitter_us": 41.5, "sw_us": 180.2},
                                       config_hash="ff00aa11", uptime_s=1234.5)),
}


def time_calls(fn, n: int) -> list[float]:
    """Per-call wall time (us) of n calls of fn()."""
    clock = time.perf_counter_ns
    out = []
    for _ in range(n):
        t0 = clock()
        fn()
        out.append((clock() - t0) / 1000)
    return out


def p99(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=100)[98]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000, help="calls timed per kind, implementation and block")
    ap.add_argument("--blocks", type=int, default=3, help="interleaved blocks (old, new) per kind")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old_schema, old_messages = load_old_codec(Path(tmp))
        impls = {"old": (old_schema, old_messages), "new": (new_schema, new_messages)}
        # samples[kind][impl][op] = all per-call times; medians[...] = one median per block
        samples: dict = {k: {i: {"enc": [], "dec": []} for i in impls} for k in KINDS}
        medians: dict = {k: {i: {"enc": [], "dec": []} for i in impls} for k in KINDS}
        sizes: dict = {}
        for _ in range(args.blocks):
            for kind, (cls_name, fields) in KINDS.items():
                for impl, (schema, messages) in impls.items():
                    cls = getattr(messages, cls_name)
                    msg = cls(**fields, **HEADER)
                    payload = msg.encode()
                    assert schema.decode(cls, payload) == msg
                    sizes[kind, impl] = len(payload)
                    for op, fn in (("enc", msg.encode), ("dec", lambda c=cls, p=payload, s=schema: s.decode(c, p))):
                        xs = time_calls(fn, args.samples)
                        samples[kind][impl][op] += xs
                        medians[kind][impl][op].append(statistics.median(xs))
    print(f"schema codec, us per call: {args.samples} samples x {args.blocks} interleaved blocks per cell; "
          "median [min-max of block medians] / p99")
    print(f"{'kind':<20} {'bytes':>5}  {'encode old':>26} {'encode new':>26}  {'decode old':>26} "
          f"{'decode new':>26}  {'enc x':>6} {'dec x':>6}")
    for kind in KINDS:
        cells = []
        for op in ("enc", "dec"):
            for impl in impls:
                xs, meds = samples[kind][impl][op], medians[kind][impl][op]
                cells.append(f"{statistics.median(xs):6.2f} [{min(meds):5.2f}-{max(meds):5.2f}] / {p99(xs):6.2f}")
        speed = [statistics.median(samples[kind]["old"][op]) / statistics.median(samples[kind]["new"][op])
                 for op in ("enc", "dec")]
        size = sizes[kind, "new"]
        print(f"{kind:<20} {size:>5}  {cells[0]:>26} {cells[1]:>26}  {cells[2]:>26} {cells[3]:>26}  "
              f"{speed[0]:5.1f}x {speed[1]:5.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
