"""Trajectories through waypoints read from a CSV file.

File format: a header row naming the columns, then one row per waypoint. Columns (any order,
all four required, no others): ``t_s`` (time, s, strictly increasing, first row any finite
value: the trajectory is shifted to start at 0), ``x_m``, ``y_m`` (world position, m),
``psi_rad`` (heading, rad, unwrapped: a jump of more than pi is taken as given). Blank lines
and lines starting with ``#`` are ignored. At least two waypoints.

Time parameterisation (``mode``):

- ``stop``: a minimum-jerk quintic ``10 s^3 - 15 s^4 + 6 s^5`` between consecutive waypoints,
  from rest to rest: the robot stops at every waypoint (C2, jerk jumps at the waypoints);
- ``spline``: a C2 cubic spline through all waypoints with zero velocity at the first and last
  (``scipy.interpolate.CubicSpline``, clamped ends): the robot passes through without stopping.
"""

from __future__ import annotations

import csv
import io
import math
import os
from typing import Sequence

import numpy as np

from ..model.reference import Trajectory
from ._text import read_text
from .errors import WaypointError

__all__ = ["COLUMNS", "read_waypoints", "parse_waypoints", "from_waypoints"]

COLUMNS = ("t_s", "x_m", "y_m", "psi_rad")


def parse_waypoints(text: str, source: str = "waypoints") -> np.ndarray:
    """Waypoints (n, 4) in COLUMNS order from CSV text; raises WaypointError naming the line
    and column of the first fault."""
    rows = [(i + 1, r) for i, r in enumerate(csv.reader(io.StringIO(text)))]
    rows = [(n, [c.strip() for c in r]) for n, r in rows
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise WaypointError(f"{source}: empty file, expected a header with columns {', '.join(COLUMNS)}")
    hline, header = rows[0]
    for c in header:
        if c not in COLUMNS:
            raise WaypointError(f"{source} line {hline}: unknown column {c!r} "
                                f"(the columns are {', '.join(COLUMNS)})")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise WaypointError(f"{source} line {hline}: column {dup[0]!r} appears twice")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise WaypointError(f"{source} line {hline}: missing column {missing[0]!r}")
    order = [header.index(c) for c in COLUMNS]
    out = []
    for n, r in rows[1:]:
        if len(r) != len(header):
            raise WaypointError(f"{source} line {n}: {len(r)} values, expected {len(header)}")
        vals = []
        for c, j in zip(COLUMNS, order):
            try:
                v = float(r[j])
            except ValueError:
                raise WaypointError(f"{source} line {n}: column {c} = {r[j]!r} is not a number") from None
            if not math.isfinite(v):
                raise WaypointError(f"{source} line {n}: column {c} = {r[j]!r} is not finite")
            vals.append(v)
        out.append(vals)
    if len(out) < 2:
        raise WaypointError(f"{source}: {len(out)} waypoint(s), at least 2 are needed")
    w = np.array(out)
    bad = np.nonzero(np.diff(w[:, 0]) <= 0)[0]
    if bad.size:
        n = rows[1 + bad[0] + 1][0]
        raise WaypointError(f"{source} line {n}: time t_s = {w[bad[0] + 1, 0]:g} s is not after "
                            f"the previous waypoint's {w[bad[0], 0]:g} s (time must increase)")
    return w


def read_waypoints(path: str | os.PathLike) -> np.ndarray:
    return parse_waypoints(read_text(path, "waypoint file", WaypointError), str(path))


def from_waypoints(waypoints: Sequence[Sequence[float]] | np.ndarray, mode: str = "stop",
                   name: str = "waypoints") -> Trajectory:
    """A trajectory through waypoints (n, 4) = (t_s, x_m, y_m, psi_rad); see the module text."""
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 4 or w.shape[0] < 2:
        raise WaypointError(f"waypoints must have shape (n >= 2, 4), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise WaypointError("waypoints must be finite")
    if np.any(np.diff(w[:, 0]) <= 0):
        raise WaypointError("waypoint times t_s must increase strictly")
    t = w[:, 0] - w[0, 0]
    q = w[:, 1:]
    T = float(t[-1])
    if mode == "spline":
        from scipy.interpolate import CubicSpline

        sp = CubicSpline(t, q, axis=0, bc_type="clamped")
        d = [sp.derivative(k) for k in (1, 2, 3)]

        def fn(tt: np.ndarray) -> np.ndarray:
            tc = np.clip(tt, 0.0, T)
            inside = ((tt >= 0) & (tt <= T))[..., None]
            return np.stack([sp(tc)] + [np.where(inside, dk(tc), 0.0) for dk in d])

        return Trajectory(fn, T, f"{name}: C2 cubic spline through {len(t)} waypoints")
    if mode != "stop":
        raise WaypointError(f"mode must be 'stop' or 'spline', got {mode!r}")

    def fn(tt: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        h = (t[i + 1] - t[i])
        s = np.clip((tt - t[i]) / h, 0.0, 1.0)
        inside = (tt > 0) & (tt < T)
        dq = q[i + 1] - q[i]
        b = (s ** 3 * (10 - 15 * s + 6 * s ** 2),
             30 * s ** 2 * (1 - s) ** 2,
             60 * s * (1 - s) * (1 - 2 * s),
             60 * (1 - 6 * s + 6 * s ** 2))
        out = [q[i] + dq * b[0][..., None]]
        for k in (1, 2, 3):
            out.append(np.where(inside[..., None], dq * (b[k] / h ** k)[..., None], 0.0))
        return np.stack(out)

    return Trajectory(fn, T, f"{name}: minimum-jerk stops at {len(t)} waypoints")
