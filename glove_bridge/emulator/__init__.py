"""Firmware-faithful emulator of the CDF control board, served over a pseudo-terminal."""
