"""Smooth analytic reference trajectories ``(x(t), y(t), psi(t))`` with exact derivatives.

A ``Trajectory`` evaluated at times ``t`` (any shape) returns a ``TrajectorySample`` whose
fields ``pose``, ``velocity``, ``acceleration`` and ``jerk`` have shape ``t.shape + (3,)``
(world frame: metres, radians and their time derivatives). Every derivative is analytic:
closed forms for the line, circle and figure-eight with a sinusoidal heading, symbolic
differentiation (sympy, done once and cached) for expressions and the tangent heading.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from .errors import InputError

__all__ = [
    "TrajectorySample", "Trajectory", "line", "circle", "figure_eight", "from_callables",
    "from_sympy", "smoothstep7",
]


class TrajectorySample(NamedTuple):
    """Pose and its first three time derivatives, each of shape ``t.shape + (3,)``."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """A reference trajectory.

    Attributes:
        fn: maps an array of times to an array of shape ``(4,) + t.shape + (3,)`` holding the
            pose and its first three derivatives.
        duration_s: the natural length of the trajectory [s] (simulations may go beyond it).
        name: description.
    """

    fn: Callable[[np.ndarray], np.ndarray]
    duration_s: float
    name: str = "trajectory"

    def __call__(self, t) -> TrajectorySample:
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise InputError("trajectory time t must be finite")
        out = np.asarray(self.fn(t), dtype=float)
        return TrajectorySample(out[0], out[1], out[2], out[3])


def _check(name: str, value: float, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} = {value!r} is not a number") from exc
    if not math.isfinite(v):
        raise InputError(f"{name} = {v} is not finite")
    if positive and v <= 0:
        raise InputError(f"{name} = {v} must be > 0")
    return v


def _pack(*coords: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Three coordinates' (f, f', f'', f''') into shape (4, ..., 3)."""
    return np.stack([np.stack(np.broadcast_arrays(*(c[k] for c in coords)), -1) for k in range(4)])


def smoothstep7(tau) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``s = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7`` on [0, 1] (clamped outside) and its
    derivatives with respect to ``tau``: 0 -> 1 with zero velocity, acceleration and jerk at
    both ends."""
    tau = np.asarray(tau, dtype=float)
    inside = (tau > 0) & (tau < 1)
    x = np.clip(tau, 0.0, 1.0)
    s = x ** 4 * (35 - 84 * x + 70 * x ** 2 - 20 * x ** 3)
    d1 = 140 * x ** 3 * (1 - x) ** 3
    d2 = 420 * x ** 2 * (1 - x) ** 2 * (1 - 2 * x)
    d3 = 840 * x * (1 - x) * (1 - 5 * x + 5 * x ** 2)
    return s, np.where(inside, d1, 0.0), np.where(inside, d2, 0.0), np.where(inside, d3, 0.0)


def line(start_pose: Sequence[float], end_pose: Sequence[float], duration_s: float) -> Trajectory:
    """From rest at ``start_pose`` to rest at ``end_pose`` (x, y, psi) along a straight line,
    heading turning in step, timed by ``smoothstep7``; holds the end pose after ``duration_s``."""
    p0 = np.array([_check(f"start_pose[{i}]", v) for i, v in enumerate(start_pose)])
    p1 = np.array([_check(f"end_pose[{i}]", v) for i, v in enumerate(end_pose)])
    if p0.shape != (3,) or p1.shape != (3,):
        raise InputError("start_pose and end_pose must be (x, y, psi)")
    T = _check("duration_s", duration_s, positive=True)
    dp = p1 - p0

    def fn(t: np.ndarray) -> np.ndarray:
        s, s1, s2, s3 = smoothstep7(t / T)
        k = [s, s1 / T, s2 / T ** 2, s3 / T ** 3]
        return np.stack([(p0 if i == 0 else 0.0) + dp * np.asarray(k[i])[..., None] for i in range(4)])

    return Trajectory(fn, T, f"line {p0.tolist()} -> {p1.tolist()} in {T:g} s")


def circle(center_m: Sequence[float], radius_m: float, period_s: float, phase_rad: float = 0.0,
           heading: str = "tangent", psi0_rad: float = 0.0, psi_rate_rad_s: float = 0.0) -> Trajectory:
    """Uniform motion on a circle, counter-clockwise for ``period_s > 0``.

    ``heading``: ``"tangent"`` (psi along the velocity, plus ``psi0_rad``) or ``"free"``
    (``psi = psi0 + psi_rate t``, independent of the path: a Mecanum robot can do that).
    """
    cx, cy = (_check("center_m[0]", center_m[0]), _check("center_m[1]", center_m[1]))
    r = _check("radius_m", radius_m, positive=True)
    P = _check("period_s", period_s)
    if P == 0:
        raise InputError("period_s must be non-zero")
    w = 2 * math.pi / P
    th0 = _check("phase_rad", phase_rad)
    psi0 = _check("psi0_rad", psi0_rad)
    rate = _check("psi_rate_rad_s", psi_rate_rad_s)
    if heading not in ("tangent", "free"):
        raise InputError(f"heading must be 'tangent' or 'free', got {heading!r}")

    def fn(t: np.ndarray) -> np.ndarray:
        th = th0 + w * t
        c, s = np.cos(th), np.sin(th)
        x = (cx + r * c, -r * w * s, -r * w ** 2 * c, r * w ** 3 * s)
        y = (cy + r * s, r * w * c, -r * w ** 2 * s, -r * w ** 3 * c)
        if heading == "tangent":
            base = psi0 + th + math.copysign(math.pi / 2, w)
            p = (base, np.full_like(t, w), np.zeros_like(t), np.zeros_like(t))
        else:
            p = (psi0 + rate * t, np.full_like(t, rate), np.zeros_like(t), np.zeros_like(t))
        return _pack(x, y, p)

    return Trajectory(fn, abs(P), f"circle r={r:g} m, period {P:g} s, heading {heading}")


def figure_eight(width_m: float, height_m: float, period_s: float, heading: str = "tangent",
                 psi0_rad: float = 0.0, psi_amplitude_rad: float = 0.0,
                 center_m: Sequence[float] = (0.0, 0.0)) -> Trajectory:
    """Lissajous figure-eight ``x = W/2 sin(w t)``, ``y = H/2 sin(2 w t)``, ``w = 2 pi / period``.

    ``heading``: ``"tangent"`` (psi along the velocity plus ``psi0_rad``; the speed never
    vanishes on this curve so the heading is smooth) or ``"sinusoid"``
    (``psi = psi0 + psi_amplitude sin(w t)``).
    """
    W = _check("width_m", width_m, positive=True)
    H = _check("height_m", height_m, positive=True)
    P = _check("period_s", period_s, positive=True)
    psi0 = _check("psi0_rad", psi0_rad)
    amp = _check("psi_amplitude_rad", psi_amplitude_rad)
    cx, cy = (_check("center_m[0]", center_m[0]), _check("center_m[1]", center_m[1]))
    if heading == "tangent":
        import sympy as sp

        t = sp.Symbol("t", real=True)
        w = 2 * sp.pi / sp.nsimplify(P)
        x = sp.Float(W) / 2 * sp.sin(w * t)
        y = sp.Float(H) / 2 * sp.sin(2 * w * t)
        # The tangent turns through less than 2 pi on this curve, centred on -pi/2 (its
        # direction at w t = pi/2): rotating the velocity by +pi/2 keeps atan2 off its cut.
        xd, yd = sp.diff(x, t), sp.diff(y, t)
        psi = sp.Float(psi0) - sp.pi / 2 + sp.atan2(xd, -yd)
        traj = from_sympy(x + cx, y + cy, psi, t)
        return Trajectory(traj.fn, P, f"figure-eight {W:g} x {H:g} m, period {P:g} s, tangent heading")
    if heading != "sinusoid":
        raise InputError(f"heading must be 'tangent' or 'sinusoid', got {heading!r}")
    w = 2 * math.pi / P

    def fn(t: np.ndarray) -> np.ndarray:
        a, b = W / 2, H / 2
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        x = (cx + a * s1, a * w * c1, -a * w ** 2 * s1, -a * w ** 3 * c1)
        y = (cy + b * s2, 2 * b * w * c2, -4 * b * w ** 2 * s2, -8 * b * w ** 3 * c2)
        p = (psi0 + amp * s1, amp * w * c1, -amp * w ** 2 * s1, -amp * w ** 3 * c1)
        return _pack(x, y, p)

    return Trajectory(fn, P, f"figure-eight {W:g} x {H:g} m, period {P:g} s, sinusoidal heading")


def from_callables(x: Sequence[Callable], y: Sequence[Callable], psi: Sequence[Callable],
                   duration_s: float, name: str = "trajectory") -> Trajectory:
    """A trajectory from, per coordinate, four callables ``(f, f', f'', f''')`` of ``t``.

    The caller vouches for the derivatives (``check_derivatives`` in the tests compares them
    with finite differences).
    """
    for label, fs in (("x", x), ("y", y), ("psi", psi)):
        if len(fs) != 4 or not all(callable(f) for f in fs):
            raise InputError(f"{label} must be four callables (value and derivatives 1 to 3)")
    T = _check("duration_s", duration_s, positive=True)

    def fn(t: np.ndarray) -> np.ndarray:
        def ev(f):
            return np.broadcast_to(np.asarray(f(t), dtype=float), t.shape)
        return _pack(*(tuple(ev(f) for f in fs) for fs in (x, y, psi)))

    return Trajectory(fn, T, name)


@functools.lru_cache(maxsize=64)
def _lambdified(exprs: tuple, t_symbol) -> Callable[[np.ndarray], np.ndarray]:
    import sympy as sp

    derivs = []
    for k in range(4):
        for e in exprs:
            derivs.append(sp.diff(e, t_symbol, k) if k else e)
    f = sp.lambdify(t_symbol, derivs, "numpy", cse=True)

    def fn(t: np.ndarray) -> np.ndarray:
        vals = np.stack(np.broadcast_arrays(t, *f(t))[1:], -1)   # t.shape + (12,)
        return np.moveaxis(vals.reshape(t.shape + (4, 3)), -2, 0)

    return fn


def from_sympy(x, y, psi, t_symbol, duration_s: float = 10.0, name: str | None = None) -> Trajectory:
    """A trajectory from sympy expressions in ``t_symbol``; derivatives are symbolic."""
    import sympy as sp

    exprs = tuple(sp.sympify(e) for e in (x, y, psi))
    T = _check("duration_s", duration_s, positive=True)
    return Trajectory(_lambdified(exprs, t_symbol), T,
                      name or f"x={exprs[0]}, y={exprs[1]}, psi={exprs[2]}")
