"""Kinematic and dynamic simulation of the robot (double precision).

Integrators: ``rk4`` (fixed step, numpy, vectorised over a batch of states) or any
``scipy.integrate.solve_ivp`` method (``"RK45"``, ``"DOP853"``, ``"Radau"``, ...), chosen by
``method``. Results are sampled at the given times ``t_s`` (the fixed-step integrator steps
exactly on them, ``substeps`` times between consecutive samples).

State layouts:

- kinematic: ``[x, y, psi, phi_1, phi_2, phi_3, phi_4]`` (7)
- dynamic:   ``[x, y, psi, v_x, v_y, omega, phi_1, phi_2, phi_3, phi_4]`` (10), body-frame
  velocity; wheel rates are ``K nu`` (the constraints hold exactly, so they are not states).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from .allocation import feedforward
from .dynamics import forward_dynamics_body
from .errors import InputError
from .geometry import Robot
from .kinematics import forward_kinematics, forward_kinematics_exact, world_to_body
from .reference import Trajectory

__all__ = [
    "rk4", "integrate", "KinematicResult", "simulate_kinematic", "wheel_angles_along",
    "DynamicResult", "simulate_dynamic", "initial_state", "open_loop_voltages",
]


def _times(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"t_s must be a 1-D array of at least 2 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("t_s must be finite and strictly increasing")
    return t


def rk4(f: Callable[[float, np.ndarray], np.ndarray], t_s, y0, substeps: int = 1) -> np.ndarray:
    """Classical fixed-step Runge-Kutta 4 on the grid ``t_s``.

    Args:
        f: ``f(t, y) -> dy/dt`` for ``y`` of shape ``y0.shape`` (a batch of states works if
            ``f`` broadcasts over leading axes).
        t_s: sample times, strictly increasing (steps need not be uniform).
        y0: state at ``t_s[0]``.
        substeps: RK4 steps between consecutive samples (>= 1).

    Returns:
        ``Y`` of shape ``(len(t_s),) + y0.shape``. Error is O(h^4) per unit time.
    """
    t = _times(t_s)
    if int(substeps) != substeps or substeps < 1:
        raise InputError(f"substeps = {substeps} must be an integer >= 1")
    y = np.array(y0, dtype=float)
    out = np.empty((t.size,) + y.shape)
    out[0] = y
    for k in range(t.size - 1):
        h = (t[k + 1] - t[k]) / substeps
        tk = t[k]
        for j in range(int(substeps)):
            tj = tk + j * h
            k1 = f(tj, y)
            k2 = f(tj + h / 2, y + h / 2 * k1)
            k3 = f(tj + h / 2, y + h / 2 * k2)
            k4 = f(tj + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1] = y
    return out


def integrate(f: Callable[[float, np.ndarray], np.ndarray], t_s, y0, method: str = "rk4",
              substeps: int = 1, rtol: float = 1e-10, atol: float = 1e-12,
              max_step: float = np.inf) -> np.ndarray:
    """Integrate ``dy/dt = f(t, y)`` with ``rk4`` or a ``solve_ivp`` method; samples at ``t_s``.

    Raises:
        InputError: bad time grid, or the adaptive integrator failed (message from scipy).
    """
    t = _times(t_s)
    if method == "rk4":
        return rk4(f, t, y0, substeps)
    y0 = np.asarray(y0, dtype=float)
    if y0.ndim != 1:
        raise InputError("solve_ivp integrates one state at a time (y0 must be 1-D); use rk4 for batches")
    sol = solve_ivp(f, (t[0], t[-1]), y0, method=method, t_eval=t, rtol=rtol, atol=atol, max_step=max_step)
    if not sol.success:
        raise InputError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol.y.T


# ---- kinematic simulation ---------------------------------------------------------------


@dataclass(frozen=True)
class KinematicResult:
    """Kinematic simulation output, sampled at ``t_s``.

    Attributes:
        t_s: (N,); pose: (N, 3) ``(x, y, psi)``; nu: (N, 3) body velocity;
        phi_rad: (N, 4) wheel angles; phi_dot_rad_s: (N, 4) wheel rates of the rigid motion
        (equal to the given rates of the known wheels; the free wheel's is the implied one);
        residual_rad_s: (N,) slip residual of the given rates (least squares only, else zeros).
    """

    t_s: np.ndarray
    pose: np.ndarray
    nu: np.ndarray
    phi_rad: np.ndarray
    phi_dot_rad_s: np.ndarray
    residual_rad_s: np.ndarray


def simulate_kinematic(robot: Robot, wheel_rates: Callable[[float], Sequence[float]], t_s,
                       pose0: Sequence[float] = (0.0, 0.0, 0.0), known_wheels: Sequence[int] | None = None,
                       method: str = "rk4", substeps: int = 1, rtol: float = 1e-10,
                       atol: float = 1e-12) -> KinematicResult:
    """Pose from wheel rates given as functions of time (thesis section 2.2, figs. 2.4-2.5).

    Args:
        wheel_rates: ``wheel_rates(t)`` -> 4 rates [rad/s] (least squares over four wheels), or
            3 rates of ``known_wheels`` (exact from three wheels, thesis style).
        known_wheels: None for least squares, else three wheel numbers 1..4.
        pose0: initial ``(x, y, psi)``; wheel angles start at 0.
    """
    pose0 = np.asarray(pose0, dtype=float)
    if pose0.shape != (3,):
        raise InputError("pose0 must be (x, y, psi)")
    K = robot.K

    def nu_of(t: float) -> tuple[np.ndarray, float]:
        rates = np.asarray(wheel_rates(t), dtype=float)
        if known_wheels is None:
            if rates.shape != (4,):
                raise InputError(f"wheel_rates(t) must return 4 rates, got shape {rates.shape}")
            fk = forward_kinematics(robot, rates)
            return fk.nu, float(fk.residual_rad_s)
        if rates.shape != (3,):
            raise InputError(f"wheel_rates(t) must return 3 rates (wheels {tuple(known_wheels)}), "
                             f"got shape {rates.shape}")
        return forward_kinematics_exact(robot, rates, known_wheels).nu, 0.0

    nu_of(float(np.asarray(t_s, dtype=float).reshape(-1)[0]))  # validate shapes and wheels up front

    def f(t: float, y: np.ndarray) -> np.ndarray:
        nu, _ = nu_of(t)
        c, s = np.cos(y[2]), np.sin(y[2])
        return np.concatenate([[c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]], K @ nu])

    t = _times(t_s)
    Y = integrate(f, t, np.concatenate([pose0, np.zeros(4)]), method, substeps, rtol, atol)
    nus, res = zip(*(nu_of(tk) for tk in t))
    nu = np.array(nus)
    return KinematicResult(t_s=t, pose=Y[:, :3], nu=nu, phi_rad=Y[:, 3:], phi_dot_rad_s=nu @ K.T,
                           residual_rad_s=np.array(res))


def wheel_angles_along(robot: Robot, trajectory: Trajectory, t_s, method: str = "rk4",
                       substeps: int = 4, rtol: float = 1e-10, atol: float = 1e-12) -> np.ndarray:
    """Wheel angles ``phi_i(t)`` [rad] (N, 4) that follow ``trajectory``, integrating inverse
    kinematics from ``phi(t_s[0]) = 0`` (thesis figs. 2.6-2.8)."""
    K = robot.K

    def f(t: float, y: np.ndarray) -> np.ndarray:
        s = trajectory(t)
        return K @ world_to_body(s.pose[2], s.velocity)

    return integrate(f, t_s, np.zeros(4), method, substeps, rtol, atol)


# ---- dynamic simulation ------------------------------------------------------------------


@dataclass(frozen=True)
class DynamicResult:
    """Dynamic simulation output, sampled at ``t_s``.

    Attributes:
        t_s: (N,); pose: (N, 3); nu: (N, 3) body velocity; phi_rad: (N, 4) wheel angles;
        phi_dot_rad_s: (N, 4) wheel rates ``K nu``; torques_n_m: (N, 4) wheel torques applied;
        voltages_v: (N, 4) applied voltages, or None when driven by torques.
    """

    t_s: np.ndarray
    pose: np.ndarray
    nu: np.ndarray
    phi_rad: np.ndarray
    phi_dot_rad_s: np.ndarray
    torques_n_m: np.ndarray
    voltages_v: np.ndarray | None


def initial_state(trajectory: Trajectory, t0_s: float = 0.0) -> np.ndarray:
    """Dynamic state (10,) matching ``trajectory`` at ``t0_s``, wheel angles 0."""
    s = trajectory(t0_s)
    return np.concatenate([s.pose, world_to_body(s.pose[2], s.velocity), np.zeros(4)])


def simulate_dynamic(robot: Robot, t_s, state0, torques: Callable[[float], Sequence[float]] | None = None,
                     voltages: Callable[[float], Sequence[float]] | None = None, method: str = "rk4",
                     substeps: int = 1, rtol: float = 1e-10, atol: float = 1e-12,
                     max_step: float = np.inf) -> DynamicResult:
    """Motion under wheel torques or motor voltages given as functions of time.

    Exactly one of ``torques(t)`` [N m] or ``voltages(t)`` [V] (4 values each) must be given;
    voltages act through ``M = C_u U - C_v phi_dot`` with the robot's motor and gearbox.
    ``state0`` is the 10-state (see the module docstring). Torques and voltages are not
    clipped: the supply limit is checked by ``allocation.exceeds_supply_limit``.

    Raises:
        InputError: neither or both inputs, bad shapes, or the integrator failed.
        GeometryError: voltages given but the robot has no motor.
    """
    if (torques is None) == (voltages is None):
        raise InputError("give exactly one of torques(t) or voltages(t)")
    y0 = np.asarray(state0, dtype=float)
    if y0.shape[-1:] != (10,):
        raise InputError(f"state0 must have 10 entries [x, y, psi, v_x, v_y, omega, phi_1..phi_4], "
                         f"got shape {y0.shape}")
    K = robot.K
    if voltages is not None:
        cu, cv = robot.cu_n_m_per_v, robot.cv_n_m_s_per_rad

    def torque_at(t: float, nu: np.ndarray) -> np.ndarray:
        if torques is not None:
            M = np.asarray(torques(t), dtype=float)
            if M.shape[-1:] != (4,):
                raise InputError(f"torques(t) must return 4 torques, got shape {M.shape}")
            return M
        U = np.asarray(voltages(t), dtype=float)
        if U.shape[-1:] != (4,):
            raise InputError(f"voltages(t) must return 4 voltages, got shape {U.shape}")
        return cu * U - cv * (nu @ K.T)

    def f(t: float, y: np.ndarray) -> np.ndarray:
        psi, nu = y[..., 2], y[..., 3:6]
        c, s = np.cos(psi), np.sin(psi)
        nu_dot = forward_dynamics_body(robot, nu, torque_at(t, nu))
        pose_dot = np.stack([c * nu[..., 0] - s * nu[..., 1], s * nu[..., 0] + c * nu[..., 1], nu[..., 2]], -1)
        return np.concatenate([pose_dot, nu_dot, nu @ K.T], -1)

    t = _times(t_s)
    Y = integrate(f, t, y0, method, substeps, rtol, atol, max_step)
    nu = Y[..., 3:6]
    M = np.array([torque_at(tk, nu[k]) for k, tk in enumerate(t)])
    U = None if voltages is None else np.array([np.asarray(voltages(tk), dtype=float) for tk in t])
    return DynamicResult(t_s=t, pose=Y[..., :3], nu=nu, phi_rad=Y[..., 6:], phi_dot_rad_s=nu @ K.T,
                         torques_n_m=M, voltages_v=U)


def open_loop_voltages(robot: Robot, trajectory: Trajectory) -> Callable[[float], np.ndarray]:
    """``U(t)``: minimum-energy voltages that make the robot follow ``trajectory`` exactly.

    Feeding them to ``simulate_dynamic`` from ``initial_state(trajectory)`` reproduces the
    trajectory up to integration error (the open-loop check of the tests).
    """
    robot._need_motor()

    def U(t: float) -> np.ndarray:
        s = trajectory(t)
        return feedforward(robot, s.pose[..., 2], s.velocity, s.acceleration).voltages_v

    return U


def open_loop_torques(robot: Robot, trajectory: Trajectory) -> Callable[[float], np.ndarray]:
    """``M(t)``: minimum-energy torques that make the robot follow ``trajectory`` exactly."""

    def M(t: float) -> np.ndarray:
        s = trajectory(t)
        return feedforward(robot, s.pose[..., 2], s.velocity, s.acceleration).torques_n_m

    return M


__all__ += ["open_loop_torques"]
