"""Haptics service: hand current -> fingertip force -> LRA waveforms and cable force
feedback (paper Table I), with safety release."""
