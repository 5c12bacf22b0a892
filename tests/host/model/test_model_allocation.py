"""Minimum-energy allocation against a numerical constrained optimizer (scipy SLSQP)."""

import numpy as np
import pytest
from scipy.optimize import minimize

from mecanum.model import (InputError, exceeds_supply_limit, inverse_dynamics, min_energy_torques,
                           min_energy_voltages, voltage_ratio)
from mecanum.model.testing import random_robot, random_state

N = 25
#: On these scaled quadratic problems SLSQP reaches about 1e-14 relative; 1e-9 leaves it margin
#: and is far below any real difference between minimisers.
RTOL = 1e-9


def slsqp(cost_grad, A, b, x0):
    """Minimise cost(x) subject to A x = b with SLSQP, on a problem scaled to O(1)."""
    xs = np.linalg.norm(b) / np.linalg.norm(A, 2)     # magnitude of a solution, from A and b only
    rs = np.linalg.norm(A, axis=1, keepdims=True) * xs
    As, bs = A * xs / rs, b / rs[:, 0]

    def f(z):
        c, g = cost_grad(z * xs)
        return c / xs ** 2, g / xs

    res = minimize(lambda z: f(z)[0], np.asarray(x0) / xs, jac=lambda z: f(z)[1], method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda z: As @ z - bs, "jac": lambda z: As}],
                   options={"ftol": 1e-15, "maxiter": 500})
    assert res.success, res.message
    return res.x * xs


def test_min_energy_torques_equal_slsqp_on_random_states():
    rng = np.random.default_rng(21)
    for _ in range(N):
        r = random_robot(rng)
        st = random_state(rng)
        F = inverse_dynamics(r, st["psi"], st["q_dot"], st["q_ddot"]).force_body
        M = min_energy_torques(r, F)
        ref = slsqp(lambda x: (x @ x, 2 * x), r.K.T, F, rng.normal(0, 1, 4))
        np.testing.assert_allclose(M, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())
        np.testing.assert_allclose(r.K.T @ M, F, rtol=1e-12, atol=1e-12 * np.abs(F).max())


def test_weighted_min_energy_torques_equal_slsqp():
    rng = np.random.default_rng(22)
    for _ in range(N):
        r = random_robot(rng)
        F = rng.normal(0, 5, 3)
        w = rng.uniform(0.2, 5.0, 4)
        M = min_energy_torques(r, F, weights=w)
        ref = slsqp(lambda x: (x @ (w * x), 2 * w * x), r.K.T, F, np.zeros(4))
        np.testing.assert_allclose(M, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())


def test_min_energy_voltages_equal_slsqp_on_random_states():
    rng = np.random.default_rng(23)
    for _ in range(N):
        r = random_robot(rng)
        st = random_state(rng)
        inv = inverse_dynamics(r, st["psi"], st["q_dot"], st["q_ddot"])
        U = min_energy_voltages(r, inv.nu, inv.force_body)
        cu, cv = r.cu_n_m_per_v, r.cv_n_m_s_per_rad
        # constraint in U: K^T (cu U - cv phi_dot) = F
        A = r.K.T * cu
        b = inv.force_body + cv * r.K.T @ inv.phi_dot_rad_s
        ref = slsqp(lambda x: (x @ x, 2 * x), A, b, np.zeros(4))
        np.testing.assert_allclose(U, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())
        # identical motors: the voltage minimum is reached at the torque minimum
        np.testing.assert_allclose(U, (inv.torques_n_m + cv * inv.phi_dot_rad_s) / cu,
                                   rtol=1e-10, atol=1e-12 * np.abs(U).max())


def test_min_energy_voltages_with_different_motors_equal_slsqp():
    rng = np.random.default_rng(24)
    for _ in range(N):
        r = random_robot(rng)
        nu = rng.normal(0, 1, 3)
        F = rng.normal(0, 3, 3)
        cu = r.cu_n_m_per_v * rng.uniform(0.5, 2.0, 4)
        cv = r.cv_n_m_s_per_rad * rng.uniform(0.5, 2.0, 4)
        U = min_energy_voltages(r, nu, F, cu, cv)
        phid = r.K @ nu
        A = r.K.T * cu
        b = F + r.K.T @ (cv * phid)
        ref = slsqp(lambda x: (x @ x, 2 * x), A, b, np.zeros(4))
        np.testing.assert_allclose(U, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())
        # the torques they give do produce F
        np.testing.assert_allclose(r.K.T @ (cu * U - cv * phid), F, atol=1e-10 * np.abs(F).max())


def test_symmetric_case_matches_the_thesis_allocation():
    """Thesis 2.5: with A = M2 + M3, B = M1 + M4, C = M2 - M1 + M4 - M3 the minimum is
    M1 = B/2 - C/4, M2 = A/2 + C/4, M3 = A/2 - C/4, M4 = B/2 + C/4."""
    rng = np.random.default_rng(25)
    r = random_robot(rng, symmetric=True)
    for _ in range(10):
        M = min_energy_torques(r, rng.normal(0, 1, 3))
        A_, B_, C_ = M[1] + M[2], M[0] + M[3], M[1] - M[0] + M[3] - M[2]
        np.testing.assert_allclose(M, [B_ / 2 - C_ / 4, A_ / 2 + C_ / 4, A_ / 2 - C_ / 4, B_ / 2 + C_ / 4],
                                   atol=1e-12 * np.abs(M).max())


def test_supply_limit_helper():
    r = random_robot(np.random.default_rng(26)).replace(supply_voltage_limit_v=6.0)
    U = np.array([[1.0, -5.9, 2.0, 0.0], [0.0, 0.0, 6.5, -1.0]])
    np.testing.assert_allclose(voltage_ratio(r, U), [5.9 / 6, 6.5 / 6])
    assert exceeds_supply_limit(r, U)
    assert not exceeds_supply_limit(r, U[:1])


def test_allocation_refusals():
    r = random_robot(np.random.default_rng(27))
    with pytest.raises(InputError, match=r"weights for wheel 2 = 0.0 must be > 0"):
        min_energy_torques(r, np.ones(3), weights=[1.0, 0.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"weights must be a scalar or have 4 entries"):
        min_energy_torques(r, np.ones(3), weights=[1.0, 1.0])
    with pytest.raises(InputError, match=r"force_body must have 3 components"):
        min_energy_torques(r, np.ones(4))
    with pytest.raises(InputError, match=r"cu_n_m_per_v for wheel 3 = -1.0 must be > 0"):
        min_energy_voltages(r, np.zeros(3), np.ones(3), cu_n_m_per_v=[1, 1, -1, 1])
    with pytest.raises(InputError, match=r"cv_n_m_s_per_rad for wheel 1 = -0.1 must be >= 0"):
        min_energy_voltages(r, np.zeros(3), np.ones(3), cv_n_m_s_per_rad=[-0.1, 0, 0, 0])
