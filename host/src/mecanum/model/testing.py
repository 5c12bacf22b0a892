"""Random robots and states for property tests (here, not in a conftest, so every test
suite — host, firmware, cross — can draw from the same distributions)."""

from __future__ import annotations

import math

import numpy as np

from .errors import GeometryError
from .geometry import Robot
from .motor import Motor

__all__ = ["random_robot", "random_motor", "random_state", "finite_difference_check"]


def random_motor(rng: np.random.Generator) -> Motor:
    """A plausible small DC motor: U_n 3-24 V, stall torque 1.5-4 times the nominal torque."""
    M_n = rng.uniform(2e-3, 0.1)
    return Motor(name="random", U_n_v=rng.uniform(3.0, 24.0), M_n_n_m=M_n,
                 omega_n_rad_s=rng.uniform(100.0, 1000.0), M_stall_n_m=M_n * rng.uniform(1.5, 4.0))


def random_robot(rng: np.random.Generator, with_motor: bool = True, symmetric: bool = False) -> Robot:
    """A valid robot with random geometry (wheel positions perturbed from a rectangle, G
    off-centre, roller angles of either sign between 15 and 75 deg), inertias and motor.

    ``symmetric=True`` keeps the rectangle centred on G with +-45 deg rollers (thesis 2.5).
    """
    for _ in range(100):
        if symmetric:
            l, d = rng.uniform(0.05, 0.3, 2)
            a = np.array([l, l, -l, -l])
            b = np.array([d, -d, d, -d])
            delta = np.radians([45.0, -45.0, -45.0, 45.0])
        else:
            l1, l2, d1, d2 = rng.uniform(0.05, 0.3, 4)
            a = np.array([l1, l1, -l2, -l2]) + rng.normal(0, 0.02, 4)
            b = np.array([d1, -d2, d1, -d2]) + rng.normal(0, 0.02, 4)
            mag = rng.uniform(math.radians(15), math.radians(75), 4)
            sign = np.array([1, -1, -1, 1]) * np.where(rng.random(4) < 0.15, -1, 1)
            delta = mag * sign
        try:
            return Robot(a_m=a, b_m=b, delta_rad=delta, R_m=rng.uniform(0.02, 0.1),
                         m_G_kg=rng.uniform(0.5, 20.0), m_w_kg=rng.uniform(0.05, 1.0),
                         J_Gzz_kg_m2=rng.uniform(0.01, 1.0), J_w22_kg_m2=rng.uniform(1e-5, 1e-2),
                         J_w33_kg_m2=rng.uniform(1e-5, 1e-2),
                         motor=random_motor(rng) if with_motor else None,
                         gear_ratio=rng.uniform(1.0, 50.0), supply_voltage_limit_v=24.0,
                         name="random")
        except GeometryError:
            continue
    raise RuntimeError("could not draw a valid random robot")  # pragma: no cover


def random_state(rng: np.random.Generator) -> dict:
    """Random world-frame state: heading, velocity, acceleration (O(1) magnitudes), torques."""
    return {"psi": rng.uniform(-math.pi, math.pi), "q_dot": rng.normal(0, 1, 3),
            "q_ddot": rng.normal(0, 1, 3), "torques": rng.normal(0, 1, 4)}


def finite_difference_check(f, df, t: np.ndarray, h: float = 1e-4) -> float:
    """Largest |df(t) - (f(t+h) - f(t-h)) / 2h| relative to max(1, |df|) over ``t``."""
    fd = (f(t + h) - f(t - h)) / (2 * h)
    exact = df(t)
    return float(np.max(np.abs(exact - fd)) / max(1.0, float(np.max(np.abs(exact)))))
