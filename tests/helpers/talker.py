"""Test helper process: a Node that publishes glove/{side}/joints at a fixed rate.

Used by the multi-process fabric tests; it uses only the public node runtime.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from cdf_fabric.messages import GloveJoints
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args
from cdf_fabric.streams import GLOVE_JOINTS


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--side", default="left")
    parser.add_argument("--hz", type=float, default=100.0)
    parser.add_argument("--value", type=float, default=None, help="every angle at this value (default: moving)")
    add_zenoh_args(parser)
    args = parser.parse_args()
    with Node(NodeIdentity("talker", args.side), zenoh_config_from_args(args)) as node:
        pub = node.publisher(GLOVE_JOINTS)
        t0 = time.monotonic()

        def step() -> None:
            phase = time.monotonic() - t0
            angles = [0.5 * math.sin(phase + i) for i in range(20)] if args.value is None else [args.value] * 20
            pub.put(GloveJoints(angles=angles, calib_hash=""))

        print("talker ready", flush=True)
        node.run_loop(args.hz, step)
    return 0


if __name__ == "__main__":
    sys.exit(main())
