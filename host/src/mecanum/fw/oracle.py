"""Double-precision references for firmware behaviour the physical model does not cover.

The reference model (:mod:`mecanum.model`) is the oracle for kinematics, dynamics and the
minimum-energy allocation. The firmware adds a few things of its own, specified in its
headers; this module implements each of them again, from the specification and in double
precision, so the core can be compared with something it did not write:

- :func:`saturate`: the supply saturation of ``mec_alloc.h`` (null-space min-max, then
  uniform scaling), solved exactly by enumerating the breakpoints of a convex
  piecewise-linear function.
- :func:`quintic_segment`: the quintic Hermite segment of ``mec_traj.h``, by solving the
  6x6 boundary-condition system (not the closed form a C implementation would use).
- :func:`integrate_odometry`: the pose from per-step body displacements, midpoint or exact
  arc, vectorised over millions of steps.
- :func:`counter_delta`: the signed difference of two wrapping encoder counter readings.
- :func:`smooth_drive`, :func:`encoder_counts`, :func:`reference_poses`: a random smooth drive,
  its quantised encoder counts and the double-precision odometry of those counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SaturationResult", "saturate", "minmax_null_step", "quintic_segment",
           "integrate_odometry", "counter_delta", "smooth_drive", "encoder_counts",
           "reference_poses", "traj_coefficient_peak"]


# ---- supply saturation -------------------------------------------------------------------

def minmax_null_step(volt_v: np.ndarray, null: np.ndarray) -> tuple[float, float]:
    """``(alpha, f)`` minimising ``f(alpha) = max_i |U_i + alpha n_i|``.

    ``f`` is convex and piecewise linear, so its minimum is at a point where two of the
    lines ``+-(U_i + alpha n_i)`` cross (or where one of them is zero); every such point is
    evaluated.
    """
    U = np.asarray(volt_v, dtype=float)
    n = np.asarray(null, dtype=float)
    cands = [0.0]
    for p in range(4):
        if n[p] != 0.0:
            cands.append(-U[p] / n[p])
        for q in range(p + 1, 4):
            for s in (1.0, -1.0):
                den = n[p] - s * n[q]
                if den != 0.0:
                    cands.append((s * U[q] - U[p]) / den)
    alphas = np.array(cands)
    f = np.max(np.abs(U[None, :] + alphas[:, None] * n[None, :]), axis=1)
    k = int(np.argmin(f))
    return float(alphas[k]), float(f[k])


@dataclass(frozen=True)
class SaturationResult:
    """Reference supply saturation.

    Attributes:
        volt_v: the saturated voltages (4,).
        null_used: the null vector was used (the input exceeded the limit).
        scaled: the voltages were scaled down after the null step.
        peak_after_null_v: ``min_alpha max_i |U_i + alpha n_i|``.
    """

    volt_v: np.ndarray
    null_used: bool
    scaled: bool
    peak_after_null_v: float


def saturate(volt_v, null, limit_v: float) -> SaturationResult:
    """The saturation of ``mec_alloc_saturate`` in double precision."""
    U = np.asarray(volt_v, dtype=float)
    if not limit_v > 0.0:
        raise ValueError(f"limit_v = {limit_v} must be > 0")
    if np.max(np.abs(U)) <= limit_v:
        return SaturationResult(U.copy(), False, False, float(np.max(np.abs(U))))
    alpha, peak = minmax_null_step(U, null)
    out = U + alpha * np.asarray(null, dtype=float)
    scaled = peak > limit_v
    if scaled:
        out = out * (limit_v / peak)
    return SaturationResult(out, True, scaled, peak)


# ---- trajectory segments -------------------------------------------------------------------

def quintic_segment(start: np.ndarray, end: np.ndarray, duration_s: float, t_s) -> np.ndarray:
    """Position, velocity and acceleration of the quintic Hermite segment at times ``t_s``.

    Args:
        start, end: (3, k) arrays of (position, velocity, acceleration) for k coordinates.
        duration_s: segment length T.
        t_s: times in [0, T], any shape.

    Returns:
        array of shape (3,) + t.shape + (k,): position, velocity, acceleration.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    T = float(duration_s)
    # Rows: p(0), p'(0), p''(0), p(T), p'(T), p''(T) of sum c_j t^j.
    A = np.zeros((6, 6))
    for j in range(6):
        A[0, j] = 1.0 if j == 0 else 0.0
        A[1, j] = 1.0 if j == 1 else 0.0
        A[2, j] = 2.0 if j == 2 else 0.0
        A[3, j] = T**j
        A[4, j] = j * T ** (j - 1) if j >= 1 else 0.0
        A[5, j] = j * (j - 1) * T ** (j - 2) if j >= 2 else 0.0
    rhs = np.vstack([start, end])              # (6, k)
    c = np.linalg.solve(A, rhs)                # (6, k)
    t = np.asarray(t_s, dtype=float)[..., None]
    pos = sum(c[k] * t**k for k in range(6))
    vel = sum(k * c[k] * t ** (k - 1) for k in range(1, 6))
    acc = sum(k * (k - 1) * c[k] * t ** (k - 2) for k in range(2, 6))
    return np.stack(np.broadcast_arrays(pos, vel, acc))


def traj_coefficient_peak(prev, end, dur_us: int, lib) -> float:
    """How close a segment comes to the coefficient limit of mec_traj.h (1.0 = at it).

    ``prev``, ``end``: the nine wire integers (um, urad and their rates) of the start and end
    states; ``lib`` supplies the ``MEC_TRAJ_FRAC_*_MIN`` constants (the binding's ``lib``).
    Per segment, each of the nine polynomials (offset, velocity and acceleration of x, y and
    psi, in v = tau - 1/2) must have the sum of its coefficients' magnitudes below
    2^(31 - MEC_TRAJ_FRAC_*_MIN) in its unit (m, turns, m/s, m/s^2); beyond, the core refuses
    the segment with MEC_ERR_TRAJ_VALUE.
    """
    T = dur_us * 1e-6
    a = np.asarray(prev, dtype=float).reshape(3, 3) * 1e-6
    b = np.asarray(end, dtype=float).reshape(3, 3) * 1e-6
    M = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                  [1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5], [0, 0, 2, 6, 12, 20]], dtype=float)
    rhs = np.vstack([a[0] * 0, a[1] * T, a[2] * T * T, b[0] - a[0], b[1] * T, b[2] * T * T])
    c = np.linalg.solve(M, rhs)            # (6, 3): offset polynomial in tau
    c[:, 2] /= 2 * math.pi                 # heading in turns
    B = np.array([[math.comb(j, i) * 0.5 ** (j - i) if i <= j else 0.0 for j in range(6)]
                  for i in range(6)])
    cv = B @ c                             # coefficients of v^i, v = tau - 1/2
    i = np.arange(6)[:, None]
    vel = (i * cv)[1:] / T
    acc = (i * (i - 1) * cv)[2:] / T**2
    vel[:, 2] *= 2 * math.pi               # rates of psi are in rad
    acc[:, 2] *= 2 * math.pi

    def lim(name: str) -> float:
        return 2.0 ** (31 - getattr(lib, f"MEC_TRAJ_FRAC_{name}_MIN"))

    pos_lim = np.array([lim("POS"), lim("POS"), lim("PSI")])
    return float(max(np.max(np.abs(cv).sum(axis=0) / pos_lim),
                     np.max(np.abs(vel).sum(axis=0)) / lim("VEL"),
                     np.max(np.abs(acc).sum(axis=0)) / lim("ACC")))


# ---- odometry --------------------------------------------------------------------------------

def counter_delta(new: np.ndarray, old: np.ndarray, bits: int) -> np.ndarray:
    """Signed difference ``new - old`` of wrapping ``bits``-bit counters, in [-2^(b-1), 2^(b-1))."""
    if bits not in (16, 32):
        raise ValueError(f"bits = {bits} must be 16 or 32")
    m = 1 << bits
    d = (np.asarray(new, dtype=np.int64) - np.asarray(old, dtype=np.int64)) % m
    return np.where(d >= m // 2, d - m, d)


def integrate_odometry(disp_body: np.ndarray, pose0=(0.0, 0.0, 0.0),
                       method: str = "midpoint") -> np.ndarray:
    """Poses after each step from body-frame displacements ``(dx, dy, dpsi)`` per step.

    ``midpoint``: the step's translation is rotated by the heading at the middle of the step.
    ``exact``: the step is an arc at constant body velocity, ``Rot(psi) E(dpsi) (dx, dy)``
    with ``E = [[s, -c'], [c', s]]``, ``s = sin(dpsi)/dpsi``, ``c' = (1 - cos dpsi)/dpsi``.
    The heading is a plain cumulative sum (not wrapped). Returns (N, 3).
    """
    d = np.asarray(disp_body, dtype=float)
    x0, y0, psi0 = (float(v) for v in pose0)
    dpsi = d[:, 2]
    psi_end = psi0 + np.cumsum(dpsi)
    psi_start = psi_end - dpsi
    if method == "midpoint":
        ang = psi_start + 0.5 * dpsi
        c, s = np.cos(ang), np.sin(ang)
        wx = c * d[:, 0] - s * d[:, 1]
        wy = s * d[:, 0] + c * d[:, 1]
    elif method == "exact":
        small = np.abs(dpsi) < 1e-4
        h = np.where(small, 1.0, dpsi)
        sinc = np.where(small, 1.0 - dpsi**2 / 6.0 + dpsi**4 / 120.0, np.sin(h) / h)
        cosc = np.where(small, dpsi / 2.0 - dpsi**3 / 24.0, (1.0 - np.cos(h)) / h)
        bx = sinc * d[:, 0] - cosc * d[:, 1]
        by = cosc * d[:, 0] + sinc * d[:, 1]
        c, s = np.cos(psi_start), np.sin(psi_start)
        wx = c * bx - s * by
        wy = s * bx + c * by
    else:
        raise ValueError(f"method = {method!r} must be 'midpoint' or 'exact'")
    # math.fsum-grade accuracy is not needed: 3.6e6 steps of millimetres sum with an error
    # far below a micrometre in double precision.
    x = x0 + np.cumsum(wx)
    y = y0 + np.cumsum(wy)
    return np.column_stack([x, y, psi_end])


def smooth_drive(rng, n_steps: int, dt_s: float, radius_m: float = 1000.0):
    """World pose samples of a smooth random drive; returns (body velocity at step midpoints
    (n_steps, 3), start pose).

    x(t), y(t) are sums of sinusoids (slow wide loops, medium turns, fast wiggles) with
    |(x_dot, y_dot)| <= 2.9 m/s; the heading turns steadily plus sinusoids, |psi_dot| <= 9.5
    rad/s. The path stays inside ``radius_m`` of the origin.
    """
    t = (np.arange(n_steps) + 0.5) * dt_s
    comps = [(250.0, 0.004), (20.0, 0.025), (0.4, 1.2)]  # amplitude m, angular rate rad/s
    vmax_axis = 2.9 / math.sqrt(2.0)
    scale = vmax_axis / sum(a * w for a, w in comps)
    center = rng.uniform(-1, 1, 2)
    center *= (radius_m - 1.1 * sum(a for a, _ in comps) * scale) / max(1e-9, np.linalg.norm(center)) \
        * rng.uniform(0, 1)
    xd = np.zeros(n_steps)
    yd = np.zeros(n_steps)
    x0 = center[0]
    y0 = center[1]
    for a, w in comps:
        a *= scale
        wx, wy = w * rng.uniform(0.8, 1.2), w * rng.uniform(0.8, 1.2)
        px, py = rng.uniform(0, 2 * math.pi, 2)
        xd += a * wx * np.cos(wx * t + px)
        yd += a * wy * np.cos(wy * t + py)
        x0 += a * math.sin(px)
        y0 += a * math.sin(py)
    w0 = rng.uniform(-2.0, 2.0)
    psi0 = rng.uniform(-math.pi, math.pi)
    psid = np.full(n_steps, w0)
    for b, w in [(3.0, 0.8), (0.5, 6.0)]:
        wk = w * rng.uniform(0.8, 1.2)
        ph = rng.uniform(0, 2 * math.pi)
        psid += b * wk * np.cos(wk * t + ph)
        psi0 += b * math.sin(ph)
    # Heading at the step midpoints (integrate the rate; the exact value does not matter,
    # only that the drive is smooth).
    psi = psi0 + np.cumsum(psid) * dt_s - 0.5 * psid * dt_s
    c, s = np.cos(psi), np.sin(psi)
    nu = np.column_stack([c * xd + s * yd, -s * xd + c * yd, psid])
    return nu, (x0, y0, psi0)


def encoder_counts(robot, nu: np.ndarray, dt_s: float, cpr: int) -> np.ndarray:
    """Cumulative counts (n_steps + 1, 4), int64, from the wheel angles of the drive."""
    phi = np.vstack([np.zeros((1, 4)), np.cumsum(nu @ robot.K.T, axis=0) * dt_s])
    return np.floor(phi * (cpr / (2 * math.pi))).astype(np.int64)


def reference_poses(robot, cum_counts: np.ndarray, cpr: int, pose0, method: str) -> np.ndarray:
    """Double-precision poses after every step of the same counts (N, 3)."""
    pinv = np.linalg.pinv(robot.K)
    d = np.diff(cum_counts, axis=0).astype(float) * (2 * math.pi / cpr)
    disp = d @ pinv.T
    # The heading from the cumulative counts directly (exact integers), so 3.6 million steps
    # of summation add nothing to the reference's own error.
    rel = (cum_counts[1:] - cum_counts[0]).astype(float) * (2 * math.pi / cpr)
    psi_abs = pose0[2] + rel @ pinv[2]
    disp[:, 2] = np.diff(np.concatenate([[pose0[2]], psi_abs]))
    out = integrate_odometry(disp, pose0, method)
    out[:, 2] = psi_abs
    return out
