"""Emulated Ruiyan hands (RY-H2, RY-H1) with virtual objects, on a pseudo-terminal."""
