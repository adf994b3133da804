"""Arm tracker: VIVE Tracker 3.0 wrist poses (OpenVR, libsurvive, emulated), frame calibration, node."""
