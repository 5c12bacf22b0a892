"""Fitting a trajectory to a robot by uniform time scaling (see ``feasibility``).

``fit`` works on what the robot runs: the segment records. Slowing records down by ``k``
multiplies every duration by ``k`` and divides velocities by ``k`` and accelerations by
``k^2``, which scales the quintic Hermite exactly up to the rounding to wire units; the result
is checked again and ``k`` raised by the remaining excess (rounding, and peaks between the
samples of the first check) until it is feasible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.geometry import Robot
from .errors import TrajError
from .feasibility import FeasibilityReport, Limits, check
from .segments import DURATION_MAX_US, SegmentedTrajectory

__all__ = ["scale_records", "FitResult", "fit"]


def scale_records(seg: SegmentedTrajectory, k: float) -> SegmentedTrajectory:
    """The records slowed down uniformly by ``k`` (durations rounded to whole microseconds)."""
    if not (k > 0 and math.isfinite(k)):
        raise TrajError(f"time scale k = {k} must be finite and > 0")
    r = seg.records.astype(float)
    out = np.empty_like(seg.records)
    out[:, 0] = np.rint(r[:, 0] * k)
    out[:, 1:4] = seg.records[:, 1:4]
    out[:, 4:7] = np.rint(r[:, 4:7] / k)
    out[:, 7:10] = np.rint(r[:, 7:10] / k ** 2)
    if np.any(out[1:, 0] > DURATION_MAX_US) or np.any(out[1:, 0] < 1000):
        raise TrajError(f"slowing down by {k:.6g} gives a segment outside the firmware's "
                        "duration range [1 ms, 100 s]")
    return SegmentedTrajectory(out, seg.max_error, seg.name, seg.tolerance)


@dataclass
class FitResult:
    k: float
    segmented: SegmentedTrajectory
    before: FeasibilityReport
    after: FeasibilityReport


def fit(seg: SegmentedTrajectory, robot: Robot, limits: Limits | None = None) -> FitResult:
    """Slow ``seg`` down by the smallest ``k >= 1`` that makes it feasible.

    Raises TrajError when no time scaling helps (a trailer hitch angle) or it does not
    converge."""
    before = check(seg.trajectory(), robot, limits)
    if before.feasible:
        return FitResult(1.0, seg, before, before)
    k = before.k_required
    if not math.isfinite(k):
        raise TrajError(before.sentence())
    for _ in range(8):
        scaled = scale_records(seg, k)
        after = check(scaled.trajectory(), robot, limits)
        if after.feasible:
            return FitResult(k, scaled, before, after)
        k *= max(after.k_required, 1.0) * (1 + 1e-7)
    raise TrajError(f"time scaling did not converge (last k = {k:.6g}): {after.sentence()}")
