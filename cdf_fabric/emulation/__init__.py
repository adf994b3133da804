"""Shared machinery of the device emulators (pseudo-terminal serving, fault injection)."""
