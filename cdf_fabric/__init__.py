"""Shared core of the CDF teleoperation fabric.

Zenoh session configuration, the wire schemas (msgspec Structs over msgpack), key-expression helpers
and the node runtime.  Device packages (glove_bridge, hand_bridges, ...) build
on this package and never import each other.
"""

__version__ = "0.1.0"
