"""Feasibility of a trajectory for a robot, and uniform time scaling.

Limits checked on a dense time grid (``samples``):

- ``wheel_rate``: ``max_i |phi_dot_i| <= wheel_rate_limit_rad_s``; default the wheel's no-load
  speed at the supply limit, ``C_u U_limit / C_v`` (faster, the motor cannot even hold speed);
- ``voltage``: ``max_i |U_i| <= supply_voltage_limit_v`` with ``U`` the minimum-energy voltages
  of the feedforward (mecanum.model.allocation.feedforward);
- ``acceleration``: ``|(x_ddot, y_ddot)| <= accel_limit_m_s2`` and ``angular_acceleration``:
  ``|psi_ddot| <= alpha_limit_rad_s2``; the robot profiles carry no traction limit, so the
  defaults are the ranges of the segment records (100 m/s^2, 1000 rad/s^2), which the firmware
  refuses beyond;
- ``speed`` / ``turn_rate``: the record ranges of the velocities (per component, 20 m/s,
  100 rad/s);
- ``hitch_angle``: with a trailer, ``|hitch angle| <= hitch_limit_rad`` (see ``trailer_path``).

Uniform time scaling by ``k`` (``t -> k t``) divides velocities by ``k`` and accelerations by
``k^2``. Wheel rates scale by ``1/k``; the minimum-energy voltage of each wheel is
``U = A / k^2 + B / k`` with ``B = C_v phi_dot / C_u`` (back EMF) and ``A`` the torque part
(accelerations and products of velocities), so the smallest ``k`` is found in closed form per
sample: the first ``u = 1/k > 0`` where ``|A u^2 + B u|`` reaches the limit. The hitch angle of
a trailer depends on the path only, not on the timing: no time scaling changes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..link.limits import signal_range
from ..model.allocation import feedforward
from ..model.geometry import Robot
from ..model.reference import Trajectory
from .errors import TrajError

__all__ = ["Limits", "QuantityReport", "FeasibilityReport", "check", "time_scale", "trailer_path",
           "sample_times", "default_wheel_rate_limit"]


def _record_limit(fieldname: str) -> float:
    r = signal_range("MEC_TRAJ_SEGMENT", fieldname)
    if r is None:
        raise TrajError(f"the protocol definition gives no range for record field {fieldname}")
    return min(abs(r[0]), abs(r[1])) / 1e6


def default_wheel_rate_limit(robot: Robot) -> float:
    """No-load wheel speed at the supply limit [rad/s] (inf for a robot without motor)."""
    if robot.motor is None or not math.isfinite(robot.supply_voltage_limit_v):
        return math.inf
    return robot.cu_n_m_per_v * robot.supply_voltage_limit_v / robot.cv_n_m_s_per_rad


@dataclass(frozen=True)
class Limits:
    """Limits of a check; ``None`` takes the default described in the module text."""

    wheel_rate_rad_s: float | None = None
    voltage_v: float | None = None
    accel_m_s2: float | None = None
    alpha_rad_s2: float | None = None
    trailer_rod_m: float | None = None
    hitch_limit_rad: float = math.radians(60.0)

    def resolved(self, robot: Robot) -> dict[str, float]:
        def pos(name: str, v: float) -> float:
            v = float(v)
            if not v > 0 or math.isnan(v):
                raise TrajError(f"{name} = {v} must be > 0")
            return v
        out = {
            "wheel_rate": pos("wheel_rate_rad_s", default_wheel_rate_limit(robot)
                              if self.wheel_rate_rad_s is None else self.wheel_rate_rad_s),
            "voltage": pos("voltage_v", robot.supply_voltage_limit_v
                           if self.voltage_v is None else self.voltage_v),
            "acceleration": pos("accel_m_s2", _record_limit("ax_um_s2")
                                if self.accel_m_s2 is None else self.accel_m_s2),
            "angular_acceleration": pos("alpha_rad_s2", _record_limit("alpha_urad_s2")
                                        if self.alpha_rad_s2 is None else self.alpha_rad_s2),
            "speed": _record_limit("vx_um_s"),
            "turn_rate": _record_limit("omega_urad_s"),
        }
        if self.trailer_rod_m is not None:
            pos("trailer_rod_m", self.trailer_rod_m)
            out["hitch_angle"] = pos("hitch_limit_rad", self.hitch_limit_rad)
        return out


_UNITS = {"wheel_rate": "rad/s", "voltage": "V", "acceleration": "m/s^2",
          "angular_acceleration": "rad/s^2", "speed": "m/s", "turn_rate": "rad/s",
          "hitch_angle": "rad"}
_WORDS = {"wheel_rate": "wheel rate", "voltage": "motor voltage", "acceleration": "acceleration",
          "angular_acceleration": "angular acceleration", "speed": "speed",
          "turn_rate": "turn rate", "hitch_angle": "trailer hitch angle"}


@dataclass(frozen=True)
class QuantityReport:
    """One limited quantity: its peak, limit, where, and the time scale that brings it inside
    (``inf`` when no time scaling can, ``<= 1`` when it is already inside)."""

    name: str
    peak: float
    limit: float
    time_s: float
    wheel: int | None
    k_required: float

    @property
    def ratio(self) -> float:
        return self.peak / self.limit

    def sentence(self) -> str:
        where = f" on wheel {self.wheel}" if self.wheel else ""
        return (f"{_WORDS[self.name]}{where} reaches {self.peak:.4g} {_UNITS[self.name]} at "
                f"t = {self.time_s:.3f} s, limit {self.limit:.4g} {_UNITS[self.name]}")


@dataclass
class FeasibilityReport:
    quantities: list[QuantityReport]
    duration_s: float
    samples: int
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def k_required(self) -> float:
        """Smallest uniform time scale making every limit hold (may be < 1: there is margin)."""
        return max(q.k_required for q in self.quantities)

    @property
    def feasible(self) -> bool:
        return all(q.peak <= q.limit for q in self.quantities)

    @property
    def limiting(self) -> QuantityReport:
        return max(self.quantities, key=lambda q: q.k_required)

    def sentence(self) -> str:
        lim = self.limiting
        if self.feasible:
            return (f"feasible; closest to its limit: the {lim.sentence()} "
                    f"({100 * lim.ratio:.1f} % of it)")
        if not math.isfinite(self.k_required):
            return (f"infeasible at any speed: the {lim.sentence()}, and slowing down does "
                    "not change it (it depends on the path only)")
        return (f"infeasible: the {lim.sentence()}; slowing down by a factor "
                f"{self.k_required:.4f} (duration {self.duration_s:.3f} s -> "
                f"{self.duration_s * self.k_required:.3f} s) makes it feasible")

    def lines(self) -> list[str]:
        return [f"{q.name:22s} peak {q.peak:10.4g} limit {q.limit:10.4g} {_UNITS[q.name]:8s} "
                f"({100 * q.ratio:6.1f} %) at t = {q.time_s:8.3f} s"
                + (f" wheel {q.wheel}" if q.wheel else "") for q in self.quantities]


def sample_times(duration_s: float, samples: int | None = None) -> np.ndarray:
    n = samples or int(min(max(2001, duration_s * 500), 50001))
    return np.linspace(0.0, duration_s, n)


def trailer_path(traj: Trajectory, t_s: np.ndarray, rod_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Trailer heading theta and hitch angle along the trajectory.

    The trailer is the conventional axle of mecanum.model.trailer with a fixed joint and the
    rod along its centre line (Scenario.CONVENTIONAL_FIXED, alpha = 0), starting straight
    behind the robot (theta(0) = psi(0)). Its axle centre T = G - l (cos theta, sin theta)
    cannot slip sideways, which gives ``theta_dot = (-sin theta x_dot + cos theta y_dot) / l``,
    integrated with scipy's solve_ivp (rtol 1e-9). Returns (theta, hitch angle wrapped to
    [-pi, pi)) at ``t_s``."""
    from scipy.integrate import solve_ivp

    def f(t: float, th: np.ndarray) -> np.ndarray:
        v = traj(np.array(t)).velocity
        return np.array([(-math.sin(th[0]) * v[0] + math.cos(th[0]) * v[1]) / rod_m])

    psi0 = float(traj(np.array(0.0)).pose[2])
    T = float(t_s[-1])
    if T <= 0:
        return np.full_like(t_s, psi0), np.zeros_like(t_s)
    sol = solve_ivp(f, (0.0, T), [psi0], t_eval=t_s, rtol=1e-9, atol=1e-11,
                    max_step=max(T / 200, 1e-3))
    theta = sol.y[0]
    psi = traj(t_s).pose[:, 2]
    hitch = (theta - psi + math.pi) % (2 * math.pi) - math.pi
    return theta, hitch


def _first_crossing(A: np.ndarray, B: np.ndarray, L: float) -> np.ndarray:
    """Smallest u > 0 with |A u^2 + B u| = L, elementwise (inf where never)."""
    best = np.full(np.broadcast_shapes(A.shape, B.shape), np.inf)
    with np.errstate(all="ignore"):
        for s in (1.0, -1.0):
            lin = np.abs(A) < 1e-300
            u_lin = np.where(lin & (B * s > 0), s * L / B, np.inf)
            disc = B * B + 4 * A * s * L
            root = np.sqrt(np.where(disc >= 0, disc, np.nan))
            for r in ((-B + root) / (2 * A), (-B - root) / (2 * A)):
                ok = ~lin & np.isfinite(r) & (r > 0)
                best = np.minimum(best, np.where(ok, r, np.inf))
            best = np.minimum(best, np.where(lin & np.isfinite(u_lin) & (u_lin > 0), u_lin, np.inf))
    return best


def check(traj: Trajectory, robot: Robot, limits: Limits | None = None,
          samples: int | None = None) -> FeasibilityReport:
    """Every limit of the module text on ``samples`` times over ``[0, duration_s]``."""
    lim = (limits or Limits()).resolved(robot)
    if robot.motor is None:
        raise TrajError(f"robot {robot.name} has no motor: its voltages cannot be checked")
    t = sample_times(traj.duration_s, samples)
    s = traj(t)
    psi = s.pose[:, 2]
    ff = feedforward(robot, psi, s.velocity, s.acceleration)
    phi = ff.phi_dot_rad_s
    U = ff.voltages_v
    B = robot.cv_n_m_s_per_rad * phi / robot.cu_n_m_per_v
    A = U - B
    reps: list[QuantityReport] = []

    def add(name: str, vals: np.ndarray, k_of: np.ndarray, per_wheel: bool) -> None:
        a = np.abs(vals)
        idx = np.unravel_index(int(np.argmax(a)), a.shape)
        k_arr = np.asarray(k_of)
        reps.append(QuantityReport(name, float(a[idx]), lim[name], float(t[idx[0]]),
                                   int(idx[1]) + 1 if per_wheel else None,
                                   float(np.max(k_arr)) if k_arr.size else 0.0))

    add("wheel_rate", phi, np.abs(phi) / lim["wheel_rate"], True)
    add("voltage", U, 1.0 / _first_crossing(A, B, lim["voltage"]), True)
    acc = np.hypot(s.acceleration[:, 0], s.acceleration[:, 1])
    add("acceleration", acc, np.sqrt(acc / lim["acceleration"]), False)
    add("angular_acceleration", s.acceleration[:, 2],
        np.sqrt(np.abs(s.acceleration[:, 2]) / lim["angular_acceleration"]), False)
    vmax = np.abs(s.velocity[:, :2]).max(axis=1)
    add("speed", vmax, vmax / lim["speed"], False)
    add("turn_rate", s.velocity[:, 2], np.abs(s.velocity[:, 2]) / lim["turn_rate"], False)
    series = {"t_s": t, "pose": s.pose, "wheel_rate_rad_s": phi, "voltage_v": U}
    if "hitch_angle" in lim:
        rod = (limits or Limits()).trailer_rod_m
        theta, hitch = trailer_path(traj, t, float(rod))
        over = np.abs(hitch) > lim["hitch_angle"]
        add("hitch_angle", hitch, np.where(over, np.inf, 0.0), False)
        series["trailer_theta_rad"] = theta
        series["hitch_angle_rad"] = hitch
    for k, v in lim.items():
        series[f"limit_{k}"] = np.array(v)
    return FeasibilityReport(reps, traj.duration_s, len(t), series)


def time_scale(traj: Trajectory, k: float) -> Trajectory:
    """``traj`` slowed down uniformly by ``k`` (> 0): ``q_k(t) = q(t / k)``."""
    k = float(k)
    if not (k > 0 and math.isfinite(k)):
        raise TrajError(f"time scale k = {k} must be finite and > 0")

    def fn(t: np.ndarray) -> np.ndarray:
        s = traj(t / k)
        return np.stack([s.pose, s.velocity / k, s.acceleration / k ** 2, s.jerk / k ** 3])

    return Trajectory(fn, traj.duration_s * k, f"{traj.name} (slowed x{k:.6g})")
