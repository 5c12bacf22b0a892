"""Trajectory generators: analytic ``Trajectory`` objects (mecanum.model.reference) with
exact derivatives.

``line``, ``circle`` and ``figure_eight`` are the reference model's own; this module adds the
lemniscate of Bernoulli, the strafing polygon, rotation in place and the piecewise composition
the polygon is built from. Every generator validates its arguments and raises ``TrajError``
(a ``ValueError``) naming the parameter.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..model.reference import Trajectory, circle, figure_eight, from_sympy, line, smoothstep7
from .errors import TrajError

__all__ = ["line", "circle", "figure_eight", "lemniscate", "strafing_polygon", "rotation",
           "piecewise", "polygon_vertices", "ramped"]


def _num(name: str, value: float, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TrajError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise TrajError(f"{name} = {v} is not finite")
    if positive and v <= 0.0:
        raise TrajError(f"{name} = {v} must be > 0")
    return v


def piecewise(parts: Sequence[Trajectory], name: str) -> Trajectory:
    """The parts one after another, each on its own time ``[0, duration_s]``; after the last
    part the last part's own continuation applies (rest-to-rest parts hold their end)."""
    if not parts:
        raise TrajError("piecewise needs at least one part")
    ends = np.cumsum([p.duration_s for p in parts])
    starts = np.concatenate([[0.0], ends[:-1]])

    def fn(t: np.ndarray) -> np.ndarray:
        out = np.zeros((4,) + t.shape + (3,))
        idx = np.clip(np.searchsorted(ends, t, side="right"), 0, len(parts) - 1)
        for i, p in enumerate(parts):
            m = idx == i
            if np.any(m):
                s = p(t[m] - starts[i])
                for k, arr in enumerate(s):
                    out[k][m] = arr
        return out

    return Trajectory(fn, float(ends[-1]), name)


def lemniscate(size_m: float, period_s: float, psi_rad: float = 0.0,
               center_m: Sequence[float] = (0.0, 0.0)) -> Trajectory:
    """Lemniscate of Bernoulli with half-width ``size_m`` (a), once round per ``period_s``,
    heading fixed at ``psi_rad``:

        x = cx + a cos(th) / (1 + sin(th)^2),  y = cy + a sin(th) cos(th) / (1 + sin(th)^2),
        th = 2 pi t / period_s.

    Starts at ``(cx + a, cy)`` moving with its cruise speed (a periodic path has no rest)."""
    import sympy as sp

    a = _num("size_m", size_m, positive=True)
    P = _num("period_s", period_s, positive=True)
    psi = _num("psi_rad", psi_rad)
    cx, cy = _num("center_m[0]", center_m[0]), _num("center_m[1]", center_m[1])
    t = sp.Symbol("t", real=True)
    th = 2 * sp.pi * t / sp.nsimplify(P)
    den = 1 + sp.sin(th) ** 2
    x = sp.Float(cx) + sp.Float(a) * sp.cos(th) / den
    y = sp.Float(cy) + sp.Float(a) * sp.sin(th) * sp.cos(th) / den
    tr = from_sympy(x, y, sp.Float(psi), t, duration_s=P)
    return Trajectory(tr.fn, P, f"lemniscate a={a:g} m, period {P:g} s, heading {psi:g} rad")


def polygon_vertices(sides: int, radius_m: float, center_m: Sequence[float] = (0.0, 0.0),
                     phase_rad: float = 0.0) -> np.ndarray:
    """Vertices (sides, 2) of the regular polygon inscribed in a circle of ``radius_m``,
    counter-clockwise from ``phase_rad``."""
    if isinstance(sides, bool) or not isinstance(sides, (int, np.integer)) or sides < 3:
        raise TrajError(f"sides = {sides!r} must be an integer >= 3")
    r = _num("radius_m", radius_m, positive=True)
    ph = _num("phase_rad", phase_rad)
    cx, cy = _num("center_m[0]", center_m[0]), _num("center_m[1]", center_m[1])
    ang = ph + 2 * math.pi * np.arange(sides) / sides
    return np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], -1)


def strafing_polygon(sides: int, radius_m: float, edge_time_s: float, psi_rad: float = 0.0,
                     center_m: Sequence[float] = (0.0, 0.0), phase_rad: float = 0.0) -> Trajectory:
    """Round a regular polygon and back to the first vertex with the heading fixed at
    ``psi_rad`` (the robot strafes along the edges); each edge takes ``edge_time_s`` and is a
    ``smoothstep7`` rest-to-rest line, so the robot stops smoothly (zero velocity,
    acceleration and jerk) at every corner."""
    v = polygon_vertices(sides, radius_m, center_m, phase_rad)
    T = _num("edge_time_s", edge_time_s, positive=True)
    psi = _num("psi_rad", psi_rad)
    parts = [line((*v[i], psi), (*v[(i + 1) % sides], psi), T) for i in range(sides)]
    return piecewise(parts, f"strafing polygon, {sides} sides, r={radius_m:g} m, "
                            f"{T:g} s per edge, heading {psi:g} rad")


def rotation(angle_rad: float, duration_s: float, pose: Sequence[float] = (0.0, 0.0, 0.0)) -> Trajectory:
    """Rotation in place at ``pose`` (x, y, psi0) by ``angle_rad`` (any size, sign is the
    direction), rest to rest by ``smoothstep7`` over ``duration_s``."""
    ang = _num("angle_rad", angle_rad)
    T = _num("duration_s", duration_s, positive=True)
    x0, y0, p0 = (_num(f"pose[{i}]", pose[i]) for i in range(3))

    def fn(t: np.ndarray) -> np.ndarray:
        s = smoothstep7(t / T)
        out = np.zeros((4,) + t.shape + (3,))
        out[0, ..., 0], out[0, ..., 1] = x0, y0
        for k in range(4):
            out[k, ..., 2] = (p0 if k == 0 else 0.0) + ang * s[k] / T ** k
        return out

    return Trajectory(fn, T, f"rotation by {ang:g} rad in {T:g} s")


def _ramp_up(t: np.ndarray, ramp_s: float) -> tuple[np.ndarray, ...]:
    """Parameter time s(t) and s', s'', s''' of a start from rest: s' = smoothstep7(t / ramp)
    on [0, ramp], 1 after; s = ramp * (7 x^5 - 14 x^6 + 10 x^7 - 5/2 x^8), its integral."""
    x = np.clip(t / ramp_s, 0.0, 1.0)
    S = smoothstep7(x)
    s_in = ramp_s * x ** 5 * (7 - 14 * x + 10 * x ** 2 - 2.5 * x ** 3)
    s = np.where(t <= ramp_s, s_in, 0.5 * ramp_s + (t - ramp_s))
    return s, S[0], S[1] / ramp_s, S[2] / ramp_s ** 2


def ramped(traj: Trajectory, ramp_s: float) -> Trajectory:
    """``traj`` (typically periodic, moving at t = 0 and at its end) started from rest and
    brought to rest: it is run along its own parameter ``s(t)`` whose rate ``s'`` rises from 0
    to 1 by ``smoothstep7`` over ``ramp_s``, stays 1, and falls back to 0 over the last
    ``ramp_s``; the path is the same, covered from ``s = 0`` to ``s = duration_s``, and the
    whole takes ``duration_s + ramp_s``. Velocity, acceleration and jerk are zero at both ends.
    Chain rule: ``q' = f' s'``, ``q'' = f'' s'^2 + f' s''``, ``q''' = f''' s'^3 + 3 f'' s' s''
    + f' s'''``."""
    R = _num("ramp_s", ramp_s)
    if R < 0:
        raise TrajError(f"ramp_s = {R} must be >= 0")
    if R == 0:
        return traj
    P = traj.duration_s
    if R > P:
        raise TrajError(f"ramp_s = {R} must not exceed the trajectory's duration {P:g} s")
    D = P + R

    def fn(t: np.ndarray) -> np.ndarray:
        up = _ramp_up(t, R)
        dn = _ramp_up(D - t, R)
        first = t <= D / 2
        s = np.where(first, up[0], P - dn[0])
        s1 = np.where(first, up[1], dn[1])
        s2 = np.where(first, up[2], -dn[2])
        s3 = np.where(first, up[3], dn[3])
        f = traj(np.clip(s, 0.0, P))
        a, b, c = s1[..., None], s2[..., None], s3[..., None]
        return np.stack([f.pose, f.velocity * a, f.acceleration * a ** 2 + f.velocity * b,
                         f.jerk * a ** 3 + 3 * f.acceleration * a * b + f.velocity * c])

    return Trajectory(fn, D, f"{traj.name}, from and to rest over {R:g} s")
