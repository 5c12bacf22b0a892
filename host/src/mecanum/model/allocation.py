"""Minimum-energy allocation of wheel torques and motor voltages, for any geometry.

Three equations ``K^T M = F_b`` fix four torques up to ``M + alpha n`` (``n`` spans the null
space of ``K^T``). Of those, the one of least weighted energy ``sum_i w_i M_i^2`` is

    M* = W^-1 K (K^T W^-1 K)^-1 F_b          (W = diag(w); W = I gives K (K^T K)^-1 F_b)

For voltages with per-wheel constants ``M_i = C_u,i U_i - C_v,i phi_dot_i`` the constraint is
``B U = g`` with ``B = K^T diag(C_u)`` and ``g = F_b + K^T diag(C_v) phi_dot``; the least
``sum U_i^2`` is ``U* = B^T (B B^T)^-1 g``. With identical motors this is
``(M* + C_v phi_dot) / C_u``: ``phi_dot = K nu`` lies in the range of ``K``, orthogonal to
``n``, so both minima are reached at the same ``alpha = 0`` (docs/conventions.md).
These are the closed forms; the tests check them against a numerical constrained optimizer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .geometry import Robot
from .kinematics import inverse_kinematics_body

__all__ = [
    "min_energy_torques", "min_energy_voltages", "voltage_ratio", "exceeds_supply_limit",
    "Feedforward", "feedforward",
]


def _last(name: str, x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have {n} components in its last axis, got shape {arr.shape}")
    return arr


def _per_wheel(name: str, value, positive: bool) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (4,):
        raise InputError(f"{name} must be a scalar or have 4 entries (wheels 1..4), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} = {arr.tolist()} must be finite")
    if positive and np.any(arr <= 0):
        bad = int(np.argmax(arr <= 0)) + 1
        raise InputError(f"{name} for wheel {bad} = {arr[bad - 1]} must be > 0")
    if not positive and np.any(arr < 0):
        bad = int(np.argmax(arr < 0)) + 1
        raise InputError(f"{name} for wheel {bad} = {arr[bad - 1]} must be >= 0")
    return arr


def min_energy_torques(robot: Robot, force_body, weights=None) -> np.ndarray:
    """Torques of least ``sum w_i M_i^2`` with ``K^T M = F_b`` [N m], shape (..., 4).

    Args:
        force_body: ``F_b`` (..., 3).
        weights: optional positive per-wheel weights ``w_i`` (4,); default all 1.

    Raises:
        InputError: bad shapes or a weight that is not finite and positive.
    """
    F = _last("force_body", force_body, 3)
    if weights is None:
        return F @ robot.min_energy_allocation.T
    K = robot.K
    winv = 1.0 / _per_wheel("weights", 1.0 if weights is None else weights, positive=True)
    KW = K * winv[:, None]                      # W^-1 K
    G = KW @ np.linalg.inv(K.T @ KW)            # (4, 3)
    return F @ G.T


def min_energy_voltages(robot: Robot, nu, force_body, cu_n_m_per_v=None,
                        cv_n_m_s_per_rad=None) -> np.ndarray:
    """Voltages of least ``sum U_i^2`` that make the wheels give ``F_b`` at velocity ``nu`` [V].

    Args:
        nu: body velocity (..., 3); the wheel rates are ``K nu``.
        force_body: ``F_b`` (..., 3).
        cu_n_m_per_v, cv_n_m_s_per_rad: optional per-wheel motor constants at the wheel (scalar
            or (4,)); default the robot's own motor through its gearbox.

    Raises:
        InputError: bad shapes or constants; GeometryError: the robot has no motor and no
            constants were given.
    """
    nu = _last("nu", nu, 3)
    F = _last("force_body", force_body, 3)
    if cu_n_m_per_v is None and cv_n_m_s_per_rad is None:
        # identical motors: the minimum is at the minimum-energy torques (module docstring)
        return (F @ robot.min_energy_allocation.T
                + robot.cv_n_m_s_per_rad * inverse_kinematics_body(robot, nu)) / robot.cu_n_m_per_v
    cu = _per_wheel("cu_n_m_per_v", robot.cu_n_m_per_v if cu_n_m_per_v is None else cu_n_m_per_v, True)
    cv = _per_wheel("cv_n_m_s_per_rad", robot.cv_n_m_s_per_rad if cv_n_m_s_per_rad is None
                    else cv_n_m_s_per_rad, False)
    K = robot.K
    phi_dot = inverse_kinematics_body(robot, nu)
    B = K.T * cu[None, :]                        # (3, 4)
    g = F + (phi_dot * cv) @ K                   # F_b + K^T diag(C_v) phi_dot
    G = B.T @ np.linalg.inv(B @ B.T)             # (4, 3)
    return g @ G.T


def voltage_ratio(robot: Robot, voltages_v) -> np.ndarray:
    """``max_i |U_i| / U_limit`` over the last axis: above 1 means the supply cannot give it."""
    U = _last("voltages_v", voltages_v, 4)
    return np.max(np.abs(U), axis=-1) / robot.supply_voltage_limit_v


def exceeds_supply_limit(robot: Robot, voltages_v) -> bool:
    """True if any voltage anywhere in ``voltages_v`` (..., 4) exceeds the supply limit."""
    return bool(np.any(voltage_ratio(robot, voltages_v) > 1.0))


@dataclass(frozen=True)
class Feedforward:
    """Everything the wheels need for one trajectory state (arrays over leading axes).

    Attributes:
        nu, nu_dot: (..., 3); phi_dot_rad_s: (..., 4); force_body: (..., 3);
        torques_n_m: minimum-energy torques (..., 4);
        voltages_v: minimum-energy voltages (..., 4), or None if the robot has no motor.
    """

    nu: np.ndarray
    nu_dot: np.ndarray
    phi_dot_rad_s: np.ndarray
    force_body: np.ndarray
    torques_n_m: np.ndarray
    voltages_v: np.ndarray | None


def feedforward(robot: Robot, psi, q_dot, q_ddot) -> Feedforward:
    """Inverse kinematics, inverse dynamics and minimum-energy allocation in one call."""
    from .dynamics import inverse_dynamics

    inv = inverse_dynamics(robot, psi, q_dot, q_ddot)
    U = None
    if robot.motor is not None:
        U = min_energy_voltages(robot, inv.nu, inv.force_body)
    return Feedforward(nu=inv.nu, nu_dot=inv.nu_dot, phi_dot_rad_s=inv.phi_dot_rad_s,
                       force_body=inv.force_body, torques_n_m=inv.torques_n_m, voltages_v=U)
