"""CDF-Glove bridge: board driver (Modbus RTU), kinematics, cable following,
calibration, firmware-faithful board emulator, and the `cdf glove` node."""
