"""Cutting a trajectory into the firmware's segments, and the segments as a trajectory.

The firmware (firmware/core/include/mecanum/mec_traj.h) runs a start state followed by
segments, each a duration in microseconds and an end state (x, y, psi with first and second
derivatives, in micro-units, ``mecanum.link.records``); between consecutive states each
coordinate is the quintic Hermite polynomial matching position, velocity and acceleration.

``cut`` samples the source at knots, rounds the states to the wire units, rebuilds the quintic
Hermite from the *rounded* records (what the robot will run) and compares it with the source at
``CHECK_POINTS`` interior points of every segment; a segment whose error exceeds a tolerance is
split in two at its middle, until every segment passes or would become shorter than
``2 * MEC_TRAJ_DURATION_MIN_US`` (then ``SegmentError``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..link.errors import EncodeError
from ..link.records import RECORD_FIELDS, record_bytes
from ..model.reference import Trajectory
from .errors import SegmentError

__all__ = ["Tolerance", "SegmentedTrajectory", "cut", "hermite_trajectory", "quintic_coefficients",
           "CHECK_POINTS", "DURATION_MIN_US", "DURATION_MAX_US"]

DURATION_MIN_US = 1000        # MEC_TRAJ_DURATION_MIN_US
DURATION_MAX_US = 100_000_000  # MEC_TRAJ_DURATION_MAX_US
CHECK_POINTS = 9
# wire units per SI unit, in RECORD_FIELDS[1:] order: x, y, psi, then rates, then accelerations
_SCALE = 1e6


@dataclass(frozen=True)
class Tolerance:
    """Largest error of the segment reconstruction against its source (SI units)."""

    position_m: float = 5e-6
    heading_rad: float = 5e-6
    speed_m_s: float = 5e-4
    rate_rad_s: float = 5e-4
    accel_m_s2: float = 2e-2
    alpha_rad_s2: float = 2e-2

    def as_array(self) -> np.ndarray:
        """(3 derivative orders, 3 axes) in the layout of a state."""
        return np.array([[self.position_m, self.position_m, self.heading_rad],
                         [self.speed_m_s, self.speed_m_s, self.rate_rad_s],
                         [self.accel_m_s2, self.accel_m_s2, self.alpha_rad_s2]])


def quintic_coefficients(s0: np.ndarray, s1: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Coefficients c_0..c_5 in tau = t / T of the quintic Hermite from state s0 to s1.

    s0, s1: (..., 3 orders, n axes) position, velocity, acceleration; T: (...,) durations.
    Returns (..., 6, n)."""
    T = np.asarray(T, dtype=float)[..., None]
    p0, v0, a0 = s0[..., 0, :], s0[..., 1, :] * T, s0[..., 2, :] * T ** 2
    p1, v1, a1 = s1[..., 0, :], s1[..., 1, :] * T, s1[..., 2, :] * T ** 2
    dp = p1 - p0
    c3 = 10 * dp - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * dp + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * dp - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5], -2)


def _eval_quintic(c: np.ndarray, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(4, ..., n): value and time derivatives 1..3 of sum c_j tau^j (c: (..., 6, n))."""
    out = []
    coef = c
    for k in range(4):
        deg = coef.shape[-2]
        acc = np.zeros(np.broadcast_shapes(tau.shape, coef.shape[:-2]) + coef.shape[-1:])
        for j in range(deg - 1, -1, -1):
            acc = acc * tau[..., None] + coef[..., j, :]
        out.append(acc / np.asarray(T, dtype=float)[..., None] ** k)
        coef = coef[..., 1:, :] * np.arange(1, deg)[:, None]
    return np.stack(out)


def _states_from_records(records: np.ndarray) -> np.ndarray:
    """(N, 3 orders, 3 axes) SI states from (N, 10) integer records."""
    return records[:, 1:].reshape(-1, 3, 3).astype(float) / _SCALE


def hermite_trajectory(records: np.ndarray, name: str = "segments") -> Trajectory:
    """The trajectory the firmware runs for records (N+1, 10): record 0 the start state
    (duration 0), then the segments. Before 0 it is the start state; after the end it holds
    the final position with zero velocity and acceleration (as the firmware does)."""
    rec = np.asarray(records, dtype=np.int64)
    st = _states_from_records(rec)
    dur = rec[1:, 0].astype(float) / _SCALE
    knots = np.concatenate([[0.0], np.cumsum(dur)])
    coef = quintic_coefficients(st[:-1], st[1:], dur)
    T_end = float(knots[-1])

    def fn(t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(dur) - 1)
        tau = np.clip((t - knots[i]) / dur[i], 0.0, 1.0)
        out = _eval_quintic(coef[i], tau, dur[i])
        after = t >= T_end
        out[1:, after, :] = 0.0
        out[0, after, :] = st[-1, 0]
        return out

    return Trajectory(fn, T_end, name)


def _records_at(traj: Trajectory, t_us: np.ndarray) -> np.ndarray:
    s = traj(t_us / _SCALE)
    vals = np.stack([s.pose, s.velocity, s.acceleration], 1).reshape(len(t_us), 9)
    if not np.all(np.isfinite(vals)):
        raise SegmentError("the trajectory is not finite at a knot")
    lim = float(2 ** 31 - 1)
    big = np.abs(vals * _SCALE) > lim
    if np.any(big):
        i, j = np.argwhere(big)[0]
        raise SegmentError(f"{RECORD_FIELDS[1 + j]} = {vals[i, j] * _SCALE:.6g} at t = "
                           f"{t_us[i] / _SCALE:g} s does not fit the record's int32")
    rec = np.empty((len(t_us), 10), dtype=np.int64)
    rec[:, 0] = 0
    rec[1:, 0] = np.diff(t_us)
    rec[:, 1:] = np.rint(vals * _SCALE).astype(np.int64)
    return rec


@dataclass
class SegmentedTrajectory:
    """Records (N+1, 10) in RECORD_FIELDS order (record 0 the start state) and the largest
    reconstruction error found against the source, (3 orders, 3 axes) SI."""

    records: np.ndarray
    max_error: np.ndarray
    name: str = "trajectory"
    tolerance: Tolerance = field(default_factory=Tolerance)

    @property
    def count(self) -> int:
        return len(self.records) - 1

    @property
    def duration_s(self) -> float:
        return float(self.records[1:, 0].sum()) / _SCALE

    def trajectory(self) -> Trajectory:
        return hermite_trajectory(self.records, self.name)

    def record_dicts(self) -> list[dict[str, int]]:
        return [dict(zip(RECORD_FIELDS, (int(v) for v in r))) for r in self.records]

    def wire_bytes(self) -> bytes:
        """Records 0..N in the upload's 40-byte form (mecanum.link.records)."""
        try:
            return b"".join(record_bytes(r) for r in self.record_dicts())
        except EncodeError as exc:
            raise SegmentError(str(exc)) from None


def _segment_errors(source: Trajectory, rec: np.ndarray, tol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per segment: worst error / tolerance, and the worst error (N, 3, 3)."""
    st = _states_from_records(rec)
    dur = rec[1:, 0].astype(float) / _SCALE
    start = np.concatenate([[0.0], np.cumsum(dur)])[:-1]
    tau = (np.arange(1, CHECK_POINTS + 1) / (CHECK_POINTS + 1))
    coef = quintic_coefficients(st[:-1], st[1:], dur)                       # (N, 6, 3)
    rec_vals = _eval_quintic(coef[:, None], tau[None, :], dur[:, None])      # (4, N, P, 3)
    src = source(start[:, None] + tau[None, :] * dur[:, None])
    src_vals = np.stack([src.pose, src.velocity, src.acceleration])          # (3, N, P, 3)
    err = np.abs(rec_vals[:3] - src_vals).max(axis=2)                        # (3, N, 3)
    err = np.moveaxis(err, 0, 1)                                             # (N, 3, 3)
    return (err / tol).reshape(len(dur), -1).max(axis=1), err


def cut(source: Trajectory, tolerance: Tolerance | None = None, knot_spacing_s: float = 0.5,
        duration_s: float | None = None) -> SegmentedTrajectory:
    """Cut ``source`` over ``[0, duration_s]`` (default its own) into segments; see module text.

    Raises SegmentError when the tolerance cannot be met with segments of at least
    2 ms, or a state does not fit the record."""
    tol = tolerance or Tolerance()
    tarr = tol.as_array()
    if not np.all(tarr > 0):
        raise SegmentError("every tolerance must be > 0")
    T = source.duration_s if duration_s is None else float(duration_s)
    total_us = int(round(T * _SCALE))
    if not math.isfinite(T) or total_us < DURATION_MIN_US:
        raise SegmentError(f"duration_s = {T} must be at least {DURATION_MIN_US / 1000:g} ms")
    if not (knot_spacing_s > 0 and math.isfinite(knot_spacing_s)):
        raise SegmentError(f"knot_spacing_s = {knot_spacing_s} must be > 0")
    n = max(1, int(math.ceil(total_us / min(knot_spacing_s * _SCALE, DURATION_MAX_US))))
    knots = np.rint(np.linspace(0, total_us, n + 1)).astype(np.int64)
    for _ in range(40):
        rec = _records_at(source, knots)
        ratio, err = _segment_errors(source, rec, tarr)
        bad = np.nonzero(ratio > 1.0)[0]
        if bad.size == 0:
            return SegmentedTrajectory(rec, err.max(axis=0), source.name, tol)
        short = bad[np.diff(knots)[bad] < 2 * DURATION_MIN_US]
        if short.size:
            i = int(short[0])
            raise SegmentError(
                f"the segments cannot follow the trajectory within the tolerance near "
                f"t = {knots[i] / _SCALE:g} s (error {ratio[i]:.3g} times the tolerance with "
                f"{(knots[i + 1] - knots[i]) / 1000:g} ms segments): it is not smooth there")
        mids = (knots[bad] + knots[bad + 1]) // 2
        knots = np.unique(np.concatenate([knots, mids]))
    raise SegmentError("segment refinement did not converge")
