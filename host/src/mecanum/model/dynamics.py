"""Closed-form dynamics used at run time (docs/conventions.md, body-frame form).

With ``m = m_G + 4 m_w``, ``c = m_w sum_i (a_i, b_i)``, ``I_z = J_Gzz + 4 J_w22 + m_w sum_i
(a_i^2 + b_i^2)``, ``z x v = (-v_y, v_x)`` and ``nu_dot`` the derivative of the body-frame
components of the velocity, the wheel torques ``M`` and the motion satisfy

    K^T M = M_b nu_dot + h(nu)
    M_b   = [[m, 0, -c_y], [0, m, c_x], [-c_y, c_x, I_z]] + J_w33 K^T K
    h(nu) = (-m omega v_y - omega^2 c_x,  m omega v_x - omega^2 c_y,  omega (c . v))

This is the Lagrange-with-multipliers result (``mecanum.model.derivation`` derives it
symbolically in the world frame and the tests compare the two): the rigid part is
``F_lin = m a_b + omega_dot (z x c) - omega^2 c``, ``tau = I_z omega_dot + (z x c) . a_b``
with ``a_b = nu_dot_lin + omega (z x v)``, and the multipliers ``lambda_i = (M_i - J_w33
phi_ddot_i) / (R sin delta_i)`` turn the wheel equations into the ``J_w33 K^T K nu_dot`` term.

All functions broadcast over leading axes of their array arguments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .geometry import Robot
from .kinematics import body_acceleration, body_to_world, world_to_body

__all__ = [
    "bias_body", "generalized_force_body", "forward_dynamics_body", "forward_dynamics_world",
    "InverseDynamics", "inverse_dynamics",
]


def _last(name: str, x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have {n} components in its last axis, got shape {arr.shape}")
    return arr


def bias_body(robot: Robot, nu) -> np.ndarray:
    """Velocity-dependent term ``h(nu)`` [N, N, N m], shape (..., 3)."""
    nu = _last("nu", nu, 3)
    vx, vy, w = nu[..., 0], nu[..., 1], nu[..., 2]
    m = robot.m_total_kg
    cx, cy = robot.first_moment_kg_m
    return np.stack([-m * w * vy - w * w * cx, m * w * vx - w * w * cy, w * (cx * vx + cy * vy)], -1)


def generalized_force_body(robot: Robot, nu, nu_dot) -> np.ndarray:
    """``F_b = M_b nu_dot + h(nu)``: the body-frame force the wheels must give, ``K^T M = F_b``."""
    return _last("nu_dot", nu_dot, 3) @ robot.mass_matrix_body.T + bias_body(robot, nu)


def forward_dynamics_body(robot: Robot, nu, torques_n_m) -> np.ndarray:
    """Accelerations ``nu_dot = M_b^-1 (K^T M - h(nu))`` from wheel torques, shape (..., 3)."""
    M = _last("torques_n_m", torques_n_m, 4)
    rhs = M @ robot.K - bias_body(robot, nu)
    return rhs @ robot.mass_matrix_body_inv.T


def forward_dynamics_world(robot: Robot, psi, q_dot, torques_n_m) -> np.ndarray:
    """World-frame accelerations ``(x_ddot, y_ddot, psi_ddot)`` from wheel torques."""
    nu = world_to_body(psi, q_dot)
    nu_dot = forward_dynamics_body(robot, nu, torques_n_m)
    w = nu[..., 2]
    a_b = np.stack([nu_dot[..., 0] - w * nu[..., 1], nu_dot[..., 1] + w * nu[..., 0], nu_dot[..., 2]], -1)
    return body_to_world(psi, a_b)


@dataclass(frozen=True)
class InverseDynamics:
    """What a trajectory state requires of the wheels (arrays broadcast over leading axes).

    Attributes:
        nu, nu_dot: body velocity and its derivative, (..., 3).
        phi_dot_rad_s, phi_ddot_rad_s2: wheel rates ``K nu`` and accelerations ``K nu_dot``, (..., 4).
        force_body: generalized body-frame force ``F_b`` [N, N, N m], (..., 3).
        torques_n_m: minimum-energy wheel torques ``K (K^T K)^-1 F_b``, (..., 4).
    """

    nu: np.ndarray
    nu_dot: np.ndarray
    phi_dot_rad_s: np.ndarray
    phi_ddot_rad_s2: np.ndarray
    force_body: np.ndarray
    torques_n_m: np.ndarray


def inverse_dynamics(robot: Robot, psi, q_dot, q_ddot) -> InverseDynamics:
    """Required generalized force and minimum-energy torques for a world-frame trajectory state.

    Args:
        psi: heading [rad], shape (...).
        q_dot: ``(x_dot, y_dot, psi_dot)``, shape (..., 3).
        q_ddot: ``(x_ddot, y_ddot, psi_ddot)``, shape (..., 3).
    """
    from .allocation import min_energy_torques  # allocation imports this module

    nu, nu_dot = body_acceleration(psi, _last("q_dot", q_dot, 3), _last("q_ddot", q_ddot, 3))
    F = generalized_force_body(robot, nu, nu_dot)
    K = robot.K
    return InverseDynamics(nu=nu, nu_dot=nu_dot, phi_dot_rad_s=nu @ K.T, phi_ddot_rad_s2=nu_dot @ K.T,
                           force_body=F, torques_n_m=min_energy_torques(robot, F))
