"""Arm teleoperation: calibrated wrist poses -> clutch -> IK (mink on MuJoCo) -> arm joint commands."""
