"""Kinematics without slip along the roller axes (docs/conventions.md, thesis section 2.2).

All functions broadcast over leading axes: a ``nu`` of shape (..., 3) gives wheel rates of
shape (..., 4), a ``psi`` of shape (...) gives matrices of shape (..., 4, 3).

Body velocity ``nu = (v_x, v_y, omega)`` [m/s, m/s, rad/s]; world velocity
``q_dot = (x_dot, y_dot, psi_dot)``; wheel rates ``phi_dot`` [rad/s] at the wheel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import GeometryError, InputError
from .geometry import Robot

__all__ = [
    "rot", "world_to_body", "body_to_world", "body_jacobian", "world_jacobian",
    "thesis_constraint_matrix", "inverse_kinematics_body", "inverse_kinematics_world",
    "left_null_vector", "slip_residual", "LeastSquaresFK", "forward_kinematics",
    "forward_kinematics_world", "ExactFK", "forward_kinematics_exact", "body_acceleration",
]


def _last(name: str, x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have {n} components in its last axis, got shape {arr.shape}")
    return arr


def rot(psi) -> np.ndarray:
    """Rotation matrices ``Rot(psi)`` taking body to world components, shape (..., 2, 2)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def world_to_body(psi, q_dot) -> np.ndarray:
    """``nu = (Rot(-psi) (x_dot, y_dot), psi_dot)``, shape (..., 3)."""
    q_dot = _last("q_dot", q_dot, 3)
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    x, y = q_dot[..., 0], q_dot[..., 1]
    return np.stack(np.broadcast_arrays(c * x + s * y, -s * x + c * y, q_dot[..., 2]), -1)


def body_to_world(psi, nu) -> np.ndarray:
    """``q_dot = (Rot(psi) (v_x, v_y), omega)``, shape (..., 3)."""
    nu = _last("nu", nu, 3)
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    vx, vy = nu[..., 0], nu[..., 1]
    return np.stack(np.broadcast_arrays(c * vx - s * vy, s * vx + c * vy, nu[..., 2]), -1)


def body_acceleration(psi, q_dot, q_ddot) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame velocity and its time derivative from world velocity and acceleration.

    Returns ``(nu, nu_dot)`` with ``nu_dot = (Rot(-psi) a - omega (z x v), psi_ddot)``, where
    ``z x v = (-v_y, v_x)``: the derivative of the body-frame components themselves, which is
    what ``phi_ddot = K nu_dot`` needs.
    """
    nu = world_to_body(psi, q_dot)
    a_b = world_to_body(psi, q_ddot)
    w = nu[..., 2]
    nu_dot = np.stack([a_b[..., 0] + w * nu[..., 1], a_b[..., 1] - w * nu[..., 0], a_b[..., 2]], -1)
    return nu, nu_dot


def body_jacobian(robot: Robot) -> np.ndarray:
    """The constant body-frame matrix ``K`` (4, 3): ``phi_dot = K nu``."""
    return robot.K


def world_jacobian(robot: Robot, psi) -> np.ndarray:
    """``K_w(psi) = K diag(Rot(-psi), 1)``, shape (..., 4, 3): ``phi_dot = K_w q_dot``."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
    K = robot.K
    # Columns of K diag(Rot(-psi), 1): Rot(-psi) = [[c, s], [-s, c]].
    col0 = K[:, 0] * c - K[:, 1] * s
    col1 = K[:, 0] * s + K[:, 1] * c
    col2 = np.broadcast_to(K[:, 2], col0.shape)
    return np.stack([col0, col1, col2], -1)


def thesis_constraint_matrix(robot: Robot, psi) -> tuple[np.ndarray, np.ndarray]:
    """The thesis's section 2.2 form ``A(psi) q_dot = diag(r) phi_dot``.

    Returns ``(A, r)``: ``A`` (..., 4, 3) with rows
    ``(sin(psi + delta_i), -cos(psi + delta_i), -(a_i cos delta_i + b_i sin delta_i))`` and
    ``r = R sin(delta_i)`` (4,). ``A = diag(r) K_w(psi)``; the trailer model builds on it.
    """
    psi = np.asarray(psi, dtype=float)[..., None]
    d = robot.delta_rad
    c = robot.a_m * np.cos(d) + robot.b_m * np.sin(d)
    A = np.stack([np.sin(psi + d), -np.cos(psi + d), np.broadcast_to(-c, np.broadcast_shapes(psi.shape, c.shape))], -1)
    return A, robot.R_m * np.sin(d)


def inverse_kinematics_body(robot: Robot, nu) -> np.ndarray:
    """Wheel rates ``phi_dot = K nu`` [rad/s], shape (..., 4)."""
    return _last("nu", nu, 3) @ robot.K.T


def inverse_kinematics_world(robot: Robot, psi, q_dot) -> np.ndarray:
    """Wheel rates from the world-frame velocity: ``K nu`` with ``nu = world_to_body(psi, q_dot)``."""
    return inverse_kinematics_body(robot, world_to_body(psi, q_dot))


def left_null_vector(robot: Robot) -> np.ndarray:
    """Unit vector ``n`` (4,) spanning the null space of ``K^T``; sign: its first component
    with ``|n_i| > 1e-6`` is positive (wheel 1's for every usual geometry).

    Every rigid motion gives ``n . phi_dot = 0``.
    """
    return robot.left_null_vector


def slip_residual(robot: Robot, phi_dot) -> np.ndarray:
    """``r = n . phi_dot`` [rad/s], the part of the wheel rates no rigid motion explains."""
    return _last("phi_dot", phi_dot, 4) @ left_null_vector(robot)


@dataclass(frozen=True)
class LeastSquaresFK:
    """Result of least-squares forward kinematics.

    Attributes:
        nu: body velocity ``K^+ phi_dot``, shape (..., 3).
        residual_rad_s: ``n . phi_dot``, shape (...): zero for consistent wheel rates.
    """

    nu: np.ndarray
    residual_rad_s: np.ndarray


def forward_kinematics(robot: Robot, phi_dot) -> LeastSquaresFK:
    """Least squares over all four wheels: ``nu = (K^T K)^-1 K^T phi_dot`` and the slip residual."""
    phi_dot = _last("phi_dot", phi_dot, 4)
    return LeastSquaresFK(nu=phi_dot @ robot.K_pinv.T, residual_rad_s=slip_residual(robot, phi_dot))


def forward_kinematics_world(robot: Robot, psi, phi_dot) -> LeastSquaresFK:
    """As ``forward_kinematics`` but the velocity is returned in the world frame (``q_dot``)."""
    fk = forward_kinematics(robot, phi_dot)
    return LeastSquaresFK(nu=body_to_world(psi, fk.nu), residual_rad_s=fk.residual_rad_s)


@dataclass(frozen=True)
class ExactFK:
    """Result of forward kinematics from three wheels.

    Attributes:
        nu: body velocity solving the three chosen rows exactly, shape (..., 3).
        implied_rate_rad_s: the rate the remaining wheel must have, shape (...).
        free_wheel: the remaining wheel's number (1..4).
    """

    nu: np.ndarray
    implied_rate_rad_s: np.ndarray
    free_wheel: int


def _wheel_choice(wheels: Sequence[int]) -> tuple[int, int, int]:
    try:
        w = tuple(int(i) for i in wheels)
    except (TypeError, ValueError) as exc:
        raise InputError(f"wheels must be three wheel numbers from 1 to 4, got {wheels!r}") from exc
    if len(w) != 3 or len(set(w)) != 3 or not all(1 <= i <= 4 for i in w):
        raise InputError(f"wheels must be three different wheel numbers from 1 to 4 (thesis "
                         f"numbering), got {wheels!r}")
    return w  # type: ignore[return-value]


def forward_kinematics_exact(robot: Robot, rates_rad_s, wheels: Sequence[int] = (1, 2, 3)) -> ExactFK:
    """Body velocity from the rates of three chosen wheels (thesis section 2.2).

    Args:
        rates_rad_s: rates of the chosen wheels in the order given by ``wheels``, shape (..., 3).
        wheels: three different wheel numbers 1..4 (thesis numbering).

    Raises:
        InputError: bad wheel choice or shape.
        GeometryError: the chosen three rows of ``K`` are singular (the remaining wheel's
            rate is then free and the motion is not determined by these three).
    """
    w = _wheel_choice(wheels)
    rates = _last("rates_rad_s", rates_rad_s, 3)
    idx = [i - 1 for i in w]
    free = ({0, 1, 2, 3} - set(idx)).pop()
    K3 = robot.K[idx]
    sv = np.linalg.svd(K3, compute_uv=False)
    if sv[-1] <= 1e-9 * sv[0]:
        raise GeometryError(
            f"wheels {w[0]}, {w[1]}, {w[2]} do not determine the motion: their rows of K are "
            f"rank deficient for this geometry (delta and positions); use a set that includes "
            f"wheel {free + 1}")
    nu = rates @ np.linalg.inv(K3).T
    return ExactFK(nu=nu, implied_rate_rad_s=nu @ robot.K[free], free_wheel=free + 1)
