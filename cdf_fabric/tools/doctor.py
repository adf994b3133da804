"""`cdf doctor`: live nodes (from liveliness) and measured stream rates, as a table."""

from __future__ import annotations

import sys
import threading
import time
from collections import Counter
from typing import TextIO

import zenoh

from ..node import Node, NodeIdentity
from ..session import ZenohConfig
from ..streams import LIVELINESS_PREFIX, stream_for_key


def run_doctor(zenoh_cfg: ZenohConfig, duration_s: float = 3.0, expect: list[str] | None = None,
               out: TextIO = sys.stdout) -> int:
    """Watch the fabric for duration_s; print nodes and rates; 1 if an expected node is missing."""
    counts: Counter[str] = Counter()
    invalid: Counter[str] = Counter()
    lock = threading.Lock()
    with Node(NodeIdentity("doctor", "both"), zenoh_cfg) as node:
        session = node.zenoh_session()

        def on_msg(msg, key, recv_ns):
            with lock:
                counts[key] += 1

        sub = node.subscribe("**", on_msg)
        sub.on_invalid = lambda key, err: invalid.update([key])
        live: set[str] = set()

        def on_live(sample):
            name = str(sample.key_expr).removeprefix(LIVELINESS_PREFIX + "/")
            with lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    live.add(name)
                else:
                    live.discard(name)

        live_sub = session.liveliness().declare_subscriber(f"{LIVELINESS_PREFIX}/**", on_live, history=True)
        start = time.monotonic()
        node.wait(duration_s)
        elapsed = max(time.monotonic() - start, 1e-6)
        live_sub.undeclare()
    live.discard("doctor/both")
    ns = f" in namespace '{zenoh_cfg.namespace}'" if zenoh_cfg.namespace else ""
    out.write(f"Live nodes{ns} ({len(live)}):\n")
    for name in sorted(live):
        out.write(f"  {name}\n")
    out.write(f"\nStreams over {elapsed:.1f} s:\n")
    out.write(f"  {'key':<32} {'schema':<18} {'rate Hz':>9} {'invalid':>8}\n")
    for key in sorted(set(counts) | set(invalid)):
        if key.endswith("doctor/both/status"):
            continue
        spec = stream_for_key(key)
        schema = spec.schema.SCHEMA if spec else "(unknown)"
        out.write(f"  {key:<32} {schema:<18} {counts[key] / elapsed:>9.1f} {invalid[key]:>8}\n")
    missing = [name for name in (expect or []) if name not in live]
    if missing:
        out.write(f"\nMISSING expected node(s): {', '.join(missing)}\n")
        return 1
    return 0
