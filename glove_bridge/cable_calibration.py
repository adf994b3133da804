"""Cable calibration: fit the cable model to the real glove from passive servo readings.

With torque off, a flexing finger pulls its force-feedback cable taut and
back-drives its servo, so the servo position read while the operator moves
(flat -> fist -> spread) is where the servo must be for the cable to be just
taut.  Per finger, a least-squares line maps the model's taut position
(eq. 4-7 with zero slack, from the calibrated joint angles) onto it:

    measured ticks = scale x model ticks + offset_ticks

`scale` absorbs the unknown flange radius r_s and guide geometry (a 7 %
error is 2 mm of cable in a fist: all of the slack); `offset_ticks` the
servo zero.  The bridge then commands scale x (model + slack) + offset.
Servo words refresh at 50 Hz, so only samples taken while the finger was
steady (its joints moved less than STEADY_RAD over STEADY_S) are fitted.
Offsets are relative to the board's zero: recalibrating the glove
(`cdf calibrate glove` zeroes the board) writes a file without a cable fit.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import replace

import numpy as np

from cdf_fabric.errors import ConfigError, DeviceError
from cdf_fabric.joints import FINGERS

from .board import GloveBoard
from .cable import CableConfig, CableFollower
from .calibration import CableCalibration, GloveCalibration
from .kinematics import DEG, KinematicsConfig, counts_to_joints, words_to_counts
from .registers import SERVO_WORDS

MIN_RANGE_TICKS = 300.0      # the fist must move each cable this much (about 5 mm at r_s 10 mm)
SCALE_RANGE = (0.5, 2.0)
MAX_RESIDUAL_TICKS = 65.0    # RMS; 1 mm of cable at r_s 10 mm, half the slack
STEADY_RAD = 1.0 * DEG
STEADY_S = 0.04


class CableRecorder:
    """Reads the board in a thread: (model taut ticks, measured servo ticks) of steady samples."""

    def __init__(self, board: GloveBoard, calibration: GloveCalibration, kin: KinematicsConfig,
                 cable: CableConfig):
        self.board, self.calibration, self.kin = board, calibration, kin
        self.model = CableFollower(replace(cable, sigma=0.0))
        self.model_ticks: list[np.ndarray] = []
        self.measured: list[np.ndarray] = []
        self.reads = self.failures = 0
        self._recent: deque[tuple[float, np.ndarray]] = deque()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cable-recorder", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                words = self.board.read_positions()
            except DeviceError:
                self.failures += 1
                continue
            self.reads += 1
            now = time.monotonic()
            counts = words_to_counts(words)
            joints = self.calibration.apply(counts_to_joints(counts, self.kin), self.kin)
            self._recent.append((now, joints))
            while len(self._recent) > 1 and self._recent[1][0] <= now - STEADY_S:
                self._recent.popleft()
            steady = now - self._recent[0][0] >= STEADY_S and all(
                np.max(np.abs(joints - j)) < STEADY_RAD for _, j in self._recent)
            if steady:
                self.model_ticks.append(self.model.model_ticks(joints))
                self.measured.append(counts[list(SERVO_WORDS)].astype(float))
            time.sleep(0.002)


def fit_cable(model: np.ndarray, measured: np.ndarray) -> dict[str, CableCalibration]:
    """Per-finger least squares of measured on model ticks (arrays N x 5); ConfigError if unusable."""
    if len(model) < 20:
        raise ConfigError(f"only {len(model)} steady samples: hold each pose still for a moment, then recalibrate")
    out: dict[str, CableCalibration] = {}
    for i, finger in enumerate(FINGERS):
        x, y = model[:, i], measured[:, i]
        span = float(np.ptp(x))
        if span < MIN_RANGE_TICKS:
            raise ConfigError(f"{finger}: the cable moved only {span:.0f} model ticks between the poses "
                              f"(need {MIN_RANGE_TICKS:.0f}); close the fist fully and recalibrate")
        scale, offset = np.polyfit(x, y, 1)
        residual = float(np.sqrt(np.mean((scale * x + offset - y) ** 2)))
        if not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:
            hint = " (servo turns the other way: check servo_sign)" if scale < 0 else ""
            raise ConfigError(f"{finger}: cable scale {scale:.2f} is outside {SCALE_RANGE}{hint}; check that the "
                              "cable is on its servo and the servo limp, then recalibrate")
        if residual > MAX_RESIDUAL_TICKS:
            raise ConfigError(f"{finger}: the cable model fits with {residual:.0f} ticks RMS error (max "
                              f"{MAX_RESIDUAL_TICKS:.0f}); the cable slips or the pose was not held; recalibrate")
        out[finger] = CableCalibration(scale=float(scale), offset_ticks=float(offset), residual_ticks=residual,
                                       samples=len(x))
    return out
