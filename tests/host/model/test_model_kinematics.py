"""Kinematics: FK(IK) identity, the no-slip constraint from first principles, redundancy."""

import math

import numpy as np
import pytest

from mecanum.model import (InputError, Robot, body_to_world, forward_kinematics, forward_kinematics_exact,
                           forward_kinematics_world, inverse_kinematics_body, inverse_kinematics_world,
                           left_null_vector, slip_residual, thesis_constraint_matrix, world_jacobian,
                           world_to_body)
from mecanum.model.testing import random_robot

N_GEOMETRIES = 200


def test_fk_of_ik_is_identity_for_random_geometries():
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(N_GEOMETRIES):
        r = random_robot(rng, with_motor=False)
        nu = rng.normal(0, 1, (20, 3))
        back = forward_kinematics(r, inverse_kinematics_body(r, nu))
        worst = max(worst, float(np.abs(back.nu - nu).max()))
        assert np.abs(back.residual_rad_s).max() < 1e-12 * np.abs(r.K).max()
        for wheels in [(1, 2, 3), (1, 2, 4), (1, 3, 4), (2, 3, 4), (3, 1, 4)]:
            phi = inverse_kinematics_body(r, nu)
            idx = [w - 1 for w in wheels]
            ex = forward_kinematics_exact(r, phi[:, idx], wheels)
            worst = max(worst, float(np.abs(ex.nu - nu).max()))
            free = ex.free_wheel - 1
            assert np.abs(ex.implied_rate_rad_s - phi[:, free]).max() < 1e-12 * max(1, np.abs(phi).max())
    assert worst < 1e-12


def test_world_frame_fk_of_ik_is_identity():
    rng = np.random.default_rng(2)
    r = random_robot(rng)
    psi = rng.uniform(-4, 4, 50)
    qd = rng.normal(0, 1, (50, 3))
    phi = inverse_kinematics_world(r, psi, qd)
    np.testing.assert_allclose(phi, np.einsum("nij,nj->ni", world_jacobian(r, psi), qd), atol=1e-12)
    np.testing.assert_allclose(forward_kinematics_world(r, psi, phi).nu, qd, atol=1e-12)
    np.testing.assert_allclose(body_to_world(psi, world_to_body(psi, qd)), qd, atol=1e-14)


def test_wheel_rates_satisfy_no_slip_at_the_contact_point():
    """Independent of K: rigid-body velocity of each wheel centre in the world, contact point
    velocity v_O - R phi_dot e1 (thesis 2.1), zero component along the roller axis."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = random_robot(rng, with_motor=False)
        psi = rng.uniform(-math.pi, math.pi)
        xd, yd, w = rng.normal(0, 1, 3)
        phi = inverse_kinematics_world(r, psi, [xd, yd, w])
        e1 = np.array([math.cos(psi), math.sin(psi)])
        for i in range(4):
            rel = np.array([r.a_m[i] * math.cos(psi) - r.b_m[i] * math.sin(psi),
                            r.a_m[i] * math.sin(psi) + r.b_m[i] * math.cos(psi)])
            vO = np.array([xd, yd]) + w * np.array([-rel[1], rel[0]])
            vQ = vO - r.R_m * phi[i] * e1
            s = np.array([math.sin(psi + r.delta_rad[i]), -math.cos(psi + r.delta_rad[i])])
            assert abs(vQ @ s) < 1e-13 * (1 + np.abs(phi).max())
        # and the thesis's matrix form of section 2.2 is the same statement
        A, rr = thesis_constraint_matrix(r, psi)
        np.testing.assert_allclose(A @ [xd, yd, w], rr * phi, atol=1e-13)


def test_symmetric_45_deg_matches_section_2_5_wheel_rates():
    # The thesis's simplified wheel-rate formulas of section 2.5 (l1 = l2 = l, d1 = d2 = d).
    l, d, R = 0.1, 0.05, 0.01
    r = Robot.from_dimensions(l, l, d, d, np.radians([45, -45, -45, 45]), R)
    rng = np.random.default_rng(4)
    for _ in range(20):
        psi = rng.uniform(-3, 3)
        xd, yd, pd = rng.normal(0, 1, 3)
        c, s = math.cos(psi), math.sin(psi)
        thesis = np.array([xd * (c + s) - yd * (c - s) - pd * (l + d),
                           xd * (c - s) + yd * (c + s) + pd * (l + d),
                           xd * (c - s) + yd * (c + s) - pd * (l + d),
                           xd * (c + s) + yd * (s - c) + pd * (l + d)]) / R
        np.testing.assert_allclose(inverse_kinematics_world(r, psi, [xd, yd, pd]), thesis, atol=1e-10)


def test_null_vector_and_slip_residual():
    rng = np.random.default_rng(5)
    for _ in range(50):
        r = random_robot(rng, with_motor=False)
        n = left_null_vector(r)
        assert abs(np.linalg.norm(n) - 1) < 1e-14
        assert np.abs(r.K.T @ n).max() < 1e-12 * np.abs(r.K).max()
        phi = inverse_kinematics_body(r, rng.normal(0, 1, 3))
        slip = rng.normal()
        bad = phi + slip * n
        assert abs(slip_residual(r, bad) - slip) < 1e-12 * (1 + np.abs(phi).max())
        fk = forward_kinematics(r, bad)
        assert abs(fk.residual_rad_s - slip) < 1e-12 * (1 + np.abs(phi).max())
        # the least-squares velocity ignores the slip component entirely
        np.testing.assert_allclose(fk.nu, forward_kinematics(r, phi).nu, atol=1e-12)


def test_symmetric_null_vector_is_the_alternating_pattern():
    r = Robot.from_dimensions(0.1, 0.1, 0.05, 0.05, np.radians([45, -45, -45, 45]), 0.01)
    np.testing.assert_allclose(left_null_vector(r), np.array([1, 1, -1, -1]) / 2, atol=1e-14)


def test_broadcasting_shapes():
    r = random_robot(np.random.default_rng(6))
    nu = np.zeros((2, 5, 3))
    assert inverse_kinematics_body(r, nu).shape == (2, 5, 4)
    assert forward_kinematics(r, np.zeros((7, 4))).nu.shape == (7, 3)
    assert world_jacobian(r, np.zeros((2, 3))).shape == (2, 3, 4, 3)
    assert world_jacobian(r, 0.3).shape == (4, 3)


def test_refuses_bad_shapes():
    r = random_robot(np.random.default_rng(7))
    with pytest.raises(InputError, match=r"nu must have 3 components in its last axis, got shape \(4,\)"):
        inverse_kinematics_body(r, np.zeros(4))
    with pytest.raises(InputError, match=r"phi_dot must have 4 components"):
        forward_kinematics(r, np.zeros(3))
    with pytest.raises(InputError, match=r"rates_rad_s must have 3 components"):
        forward_kinematics_exact(r, np.zeros(4))
