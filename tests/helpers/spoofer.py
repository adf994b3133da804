"""Test helper process: a second producer of a command stream (a careless or hostile client).

`glove`: publishes glove/{side}/joints with every angle at --value (e.g. a fist);
`haptics`: publishes haptics/{side}/command locking every finger at full tension
with every LRA on.  It is an ordinary Node (own producer id and token), so a
single-producer consumer that is bound elsewhere must refuse it.
"""

from __future__ import annotations

import argparse
import sys

from cdf_fabric.messages import GloveJoints, HapticsCommand
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import add_zenoh_args, zenoh_config_from_args
from cdf_fabric.streams import GLOVE_JOINTS, HAPTICS_COMMAND


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("stream", choices=("glove", "haptics"))
    parser.add_argument("--side", default="left")
    parser.add_argument("--hz", type=float, default=100.0)
    parser.add_argument("--value", type=float, default=1.4, help="glove: every joint angle (rad)")
    add_zenoh_args(parser)
    args = parser.parse_args()
    with Node(NodeIdentity("spoofer", args.side), zenoh_config_from_args(args)) as node:
        if args.stream == "glove":
            pub = node.publisher(GLOVE_JOINTS)
            def make():
                return GloveJoints(angles=[args.value] * 20, calib_hash="")
        else:
            pub = node.publisher(HAPTICS_COMMAND)
            def make():
                return HapticsCommand(level=[3] * 5, lra_mode=[1] * 6, lra_gain=[0x7F] * 6, ff_mode=[2] * 5,
                                      ff_tension=[20.0] * 5, force=[5.0] * 5, released=False, reason="")
        print("spoofer ready", flush=True)
        node.run_loop(args.hz, lambda: pub.put(make()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
