"""Ruiyan RY-H1 / RY-H2 hand bridges: protocol codec, drivers, retargeting,
hand emulator with contact, and the `cdf hand` node."""
