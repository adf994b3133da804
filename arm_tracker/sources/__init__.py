"""Pose sources behind one interface; each hardware source lives behind an optional extra."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdf_fabric.errors import DeviceError, MissingExtra  # noqa: F401  (MissingExtra: re-exported for callers)


@dataclass
class TrackerSample:
    """One tracker's pose as a source reports it, in the tracker world frame."""

    serial: str
    position: np.ndarray        # m
    quat: np.ndarray            # x, y, z, w
    valid: bool
    t_ns: int
    lin_vel: np.ndarray | None = None
    ang_vel: np.ndarray | None = None


class PoseSource:
    """Base of every pose source: `poll()` returns the newest sample of each tracker it sees."""

    name = "source"

    def open(self) -> None: ...

    def close(self) -> None: ...

    def poll(self) -> list[TrackerSample]:
        raise NotImplementedError


def make_source(kind: str, **options) -> PoseSource:
    """The source named `kind`; a missing extra is an error naming it, never a silent fallback."""
    if kind == "emulated":
        from .emulated import EmulatedSource
        return EmulatedSource(**options)
    if kind == "openvr":
        from .openvr_source import OpenVRSource
        return OpenVRSource()
    if kind == "survive":
        from .survive_source import SurviveSource
        return SurviveSource()
    raise ValueError(f"unknown tracker source {kind!r}: use openvr, survive or emulated")
