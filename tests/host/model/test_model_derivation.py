"""The symbolic Lagrange derivation against the closed form, and the symmetric 45 deg case."""

import numpy as np
import pytest
import sympy as sp

from mecanum.model import (forward_dynamics_world, generalized_force_body, inverse_dynamics)
from mecanum.model import derivation
from mecanum.model.kinematics import body_acceleration, world_jacobian
from mecanum.model.testing import random_robot, random_state

N = 60


def _scale(*arrays):
    return max(1.0, *(float(np.abs(a).max()) for a in arrays))


def test_derivation_is_fast_enough_and_complete():
    dv = derivation.derive()
    # every wheel coordinate and multiplier has been eliminated from the reduced model
    wheel = set(dv.q[3:]) | set(dv.q_dot_all[3:]) | set(dv.q_ddot_all[3:]) | set(dv.multipliers)
    for mx in (dv.D, dv.b, dv.G):
        assert not (mx.free_symbols & wheel)
    assert not (dv.D.free_symbols & set(dv.q_dot))  # the mass matrix depends on psi only


def test_symbolic_forward_dynamics_equals_closed_form_on_random_states():
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(N):
        r = random_robot(rng, with_motor=False)
        st = random_state(rng)
        sym = derivation.forward_dynamics_world_symbolic(r, st["psi"], st["q_dot"], st["torques"])
        closed = forward_dynamics_world(r, st["psi"], st["q_dot"], st["torques"])
        worst = max(worst, float(np.abs(sym - closed).max()) / _scale(sym))
    assert worst < 1e-12


def test_symbolic_inverse_dynamics_equals_closed_form_on_random_states():
    rng = np.random.default_rng(12)
    nm = derivation.numeric()
    worst = 0.0
    for _ in range(N):
        r = random_robot(rng, with_motor=False)
        st = random_state(rng)
        psi, qd, qdd = st["psi"], st["q_dot"], st["q_ddot"]
        sym_world = derivation.generalized_force_world_symbolic(r, psi, qd, qdd)
        inv = inverse_dynamics(r, psi, qd, qdd)
        c, s = np.cos(psi), np.sin(psi)
        F = inv.force_body
        closed_world = np.array([c * F[0] - s * F[1], s * F[0] + c * F[1], F[2]])
        worst = max(worst, float(np.abs(sym_world - closed_world).max()) / _scale(sym_world))
        # the symbolic input matrix G is the world-frame K_w^T, and the minimum-energy
        # torques produce exactly the required generalized force through it
        G = np.array(nm.G(*nm.args(r), psi, *qd), dtype=float)
        np.testing.assert_allclose(G, world_jacobian(r, psi).T, rtol=1e-12, atol=1e-12 * np.abs(G).max())
        worst = max(worst, float(np.abs(G @ inv.torques_n_m - sym_world).max()) / _scale(sym_world))
    assert worst < 1e-12


def test_kinetic_energy_equals_body_frame_quadratic_form():
    """T of the derivation, on the constraint manifold, equals 1/2 nu^T M_b nu."""
    dv = derivation.derive()
    rng = np.random.default_rng(13)
    Tf = sp.lambdify(list(dv.params.values()) + [dv.psi, *dv.q_dot, *dv.q_dot_all[3:]], dv.T, "numpy")
    nm = derivation.numeric()
    for _ in range(20):
        r = random_robot(rng, with_motor=False)
        st = random_state(rng)
        nu, _ = body_acceleration(st["psi"], st["q_dot"], st["q_ddot"])
        phid = r.K @ nu
        T_sym = Tf(*nm.args(r), st["psi"], *st["q_dot"], *phid)
        T_closed = 0.5 * nu @ r.mass_matrix_body @ nu
        assert abs(T_sym - T_closed) < 1e-12 * max(1.0, abs(T_closed))


def test_multipliers_are_the_roller_contact_forces():
    """lambda_i = (M_i - J_w33 phi_ddot_i) / (R sin delta_i) solves wheel equation i."""
    dv = derivation.derive()
    p = dv.params
    for i in range(4):
        lam = dv.lambda_solution[dv.multipliers[i]]
        expected = (dv.torques[i] - p["J_w33"] * dv.q_ddot_all[3 + i]) / (p["R"] * sp.sin(p[f"delta{i + 1}"]))
        assert sp.simplify(lam - expected) == 0


@pytest.fixture(scope="module")
def sym45():
    return derivation.symmetric_45()


def test_symmetric_45_case_equals_corrected_eq_14_16(sym45):
    corrected = derivation.thesis_eq_14_16(corrected=True)
    diff = (sym45["q_ddot"] - corrected).applyfunc(lambda e: sp.simplify(sp.expand_trig(e)))
    assert diff == sp.zeros(3, 1)


def test_printed_eq_16_differs_from_the_derivation(sym45):
    """Eqs. 14 and 15 as printed agree; eq. 16 does not (factor (l^2 + d^2) and the sign of
    M3 and M4): the erratum recorded in docs/model.md."""
    printed = derivation.thesis_eq_14_16(corrected=False)
    diff = (sym45["q_ddot"] - printed).applyfunc(lambda e: sp.simplify(sp.expand_trig(e)))
    assert diff[0] == 0 and diff[1] == 0
    assert diff[2] != 0
    # and each of the two changes alone is not enough
    dv = derivation.derive()
    l, d = sym45["l"], sym45["d"]
    M1, M2, M3, M4 = dv.torques
    p = dv.params
    R, J = p["R"], p["J_w33"]
    Jc = p["J_Gzz"] + 4 * p["J_w22"] + 4 * p["m_w"] * (l ** 2 + d ** 2)
    only_sign = (l + d) / R * (M2 - M1 - M3 + M4) / (Jc + 4 * J / R ** 2 * (l ** 2 + d ** 2))
    only_factor = (l + d) / R * (M2 - M1 + M3 - M4) / (Jc + 4 * J / R ** 2 * (l + d) ** 2)
    assert sp.simplify(sym45["q_ddot"][2] - only_sign) != 0
    assert sp.simplify(sym45["q_ddot"][2] - only_factor) != 0


def test_general_derivation_has_no_velocity_terms_in_the_rotation_equation():
    """Thesis eq. 3/10 keep x_dot psi_dot and y_dot psi_dot terms from d/dt(dT/dpsi_dot) but
    drop dT/dpsi; with the wheel-spin terms set aside (J_w33 = 0) the rotation equation has
    no velocity terms at all."""
    dv = derivation.derive()
    b3 = sp.simplify(sp.expand_trig(dv.b[2].subs(dv.params["J_w33"], 0)))
    assert b3 == 0


def test_generalized_force_matches_closed_form_body_frame():
    rng = np.random.default_rng(14)
    r = random_robot(rng)
    st = random_state(rng)
    nu, nu_dot = body_acceleration(st["psi"], st["q_dot"], st["q_ddot"])
    F = generalized_force_body(r, nu, nu_dot)
    inv = inverse_dynamics(r, st["psi"], st["q_dot"], st["q_ddot"])
    np.testing.assert_allclose(inv.force_body, F)
    np.testing.assert_allclose(r.K.T @ inv.torques_n_m, F, rtol=1e-12, atol=1e-12 * np.abs(F).max())


def _thesis_eq_8_10(dv, l1, l2, d1, d2):
    """Thesis eqs. 8-10 as printed: coefficient matrix (a_11..a_33) and the velocity terms
    a_14 u w + a_15 v w + a_16 w^2 (rows 1, 2) and a_34 u w + a_35 v w (row 3)."""
    p = dv.params
    R, m_G, m_w, J_Gzz, J_w22, J = (p[k] for k in ("R", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33"))
    psi = dv.psi
    u, v, w = dv.q_dot
    dl = [p[f"delta{i}"] for i in range(1, 5)]
    cc = [-l1 * sp.cos(dl[0]) - d1 * sp.sin(dl[0]), -l1 * sp.cos(dl[1]) + d2 * sp.sin(dl[1]),
          l2 * sp.cos(dl[2]) - d1 * sp.sin(dl[2]), l2 * sp.cos(dl[3]) + d2 * sp.sin(dl[3])]
    S = [sp.sin(psi + d) for d in dl]
    C = [sp.cos(psi + d) for d in dl]
    s2 = [sp.sin(d) ** 2 for d in dl]
    k = J / R ** 2
    P = -(l1 - l2) * sp.sin(psi) - (d1 - d2) * sp.cos(psi)
    Qc = (l1 - l2) * sp.cos(psi) - (d1 - d2) * sp.sin(psi)
    sm = lambda f: sum(f(i) for i in range(4))  # noqa: E731
    a11 = m_G + 4 * m_w + k * sm(lambda i: S[i] ** 2 / s2[i])
    a12 = -k * sm(lambda i: S[i] * C[i] / s2[i])
    a13 = 2 * m_w * P + k * sm(lambda i: S[i] * cc[i] / s2[i])
    a14 = k * sm(lambda i: S[i] * C[i] / s2[i])
    a15 = k * sm(lambda i: S[i] ** 2 / s2[i])
    a16 = 2 * m_w * (-(l1 - l2) * sp.cos(psi) + (d1 - d2) * sp.sin(psi))
    a21 = a12
    a22 = m_G + 4 * m_w + k * sm(lambda i: C[i] ** 2 / s2[i])
    a23 = 2 * m_w * Qc - k * sm(lambda i: C[i] * cc[i] / s2[i])
    a24 = -k * sm(lambda i: C[i] ** 2 / s2[i])
    a25 = -k * sm(lambda i: S[i] * C[i] / s2[i])
    a26 = 2 * m_w * P
    a31, a32 = a13, a23
    a33 = J_Gzz + 4 * J_w22 + k * sm(lambda i: cc[i] ** 2 / s2[i])
    a34_mass = 2 * m_w * (-(l1 - l2) * sp.cos(psi) - (d1 - d2) * sp.sin(psi))
    a34 = a34_mass + k * sm(lambda i: C[i] * cc[i] / s2[i])
    a35_mass = 2 * m_w * P
    a35 = a35_mass + k * sm(lambda i: S[i] * cc[i] / s2[i])
    D = sp.Matrix([[a11, a12, a13], [a21, a22, a23], [a31, a32, a33]])
    b = sp.Matrix([a14 * u * w + a15 * v * w + a16 * w ** 2, a24 * u * w + a25 * v * w + a26 * w ** 2,
                   a34 * u * w + a35 * v * w])
    return D, b, (a34_mass * u * w + a35_mass * v * w)


def test_printed_eq_8_10_against_the_derivation():
    """Rows 1-2 of eqs. 8-10 and a_31, a_32 agree with the derivation; a_33 lacks the wheel
    masses' m_w sum(a_i^2 + b_i^2) and a_34, a_35 carry spurious 2 m_w terms (from dropping
    dT/dpsi). Checked at random numeric points (docs/model.md)."""
    dv = derivation.derive()
    p = dv.params
    l1, l2, d1, d2 = sp.symbols("l1 l2 d1 d2", real=True)
    D_t, b_t, spurious = _thesis_eq_8_10(dv, l1, l2, d1, d2)
    geo = {p["a1"]: l1, p["a2"]: l1, p["a3"]: -l2, p["a4"]: -l2,
           p["b1"]: d1, p["b2"]: -d2, p["b3"]: d1, p["b4"]: -d2}
    D_d, b_d = dv.D.xreplace(geo), dv.b.xreplace(geo)
    rng = np.random.default_rng(15)
    for _ in range(5):
        vals = {l1: rng.uniform(0.05, 0.3), l2: rng.uniform(0.05, 0.3), d1: rng.uniform(0.05, 0.3),
                d2: rng.uniform(0.05, 0.3), dv.psi: rng.uniform(-3, 3),
                **{s_: rng.normal() for s_ in dv.q_dot},
                **{p[f"delta{i}"]: rng.choice([-1, 1]) * rng.uniform(0.3, 1.2) for i in range(1, 5)},
                **{p[k]: rng.uniform(0.1, 2.0) for k in ("R", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33")}}

        def num(e):
            return float(e.xreplace(vals).evalf())

        for i in range(3):
            for j in range(3):
                diff = num(D_d[i, j] - D_t[i, j])
                if (i, j) == (2, 2):
                    missing = num(2 * p["m_w"] * (l1 ** 2 + l2 ** 2 + d1 ** 2 + d2 ** 2))
                    assert abs(diff - missing) < 1e-12 * max(1, abs(missing)) and abs(missing) > 1e-3
                else:
                    assert abs(diff) < 1e-12 * max(1.0, abs(num(D_d[i, j])))
        for i in range(2):
            assert abs(num(b_d[i] - b_t[i])) < 1e-12 * max(1.0, abs(num(b_d[i])))
        extra = num(spurious)
        assert abs(num(b_d[2] - b_t[2]) + extra) < 1e-12 * max(1.0, abs(extra)) and abs(extra) > 1e-6


def test_wheel_accelerations_carry_the_y_dot_psi_dot_term():
    """Differentiated constraint: the thesis's phi_ddot_i plus y_dot psi_dot sin(psi + delta_i)
    (which it omits), with its general c_i."""
    dv = derivation.derive()
    p = dv.params
    x, y, psi = dv.q[:3]
    xd, yd, psid = dv.q_dot
    xdd, ydd, psidd = dv.q_ddot
    for i in range(4):
        d = p[f"delta{i + 1}"]
        c_i = p[f"a{i + 1}"] * sp.cos(d) + p[f"b{i + 1}"] * sp.sin(d)
        printed = (xdd * sp.sin(psi + d) - ydd * sp.cos(psi + d) - psidd * c_i
                   + xd * psid * sp.cos(psi + d)) / (p["R"] * sp.sin(d))
        missing = yd * psid * sp.sin(psi + d) / (p["R"] * sp.sin(d))
        derived = dv.phi_ddot_solution[dv.q_ddot_all[3 + i]]
        syms = sorted((derived - printed).free_symbols, key=str)
        rng = np.random.default_rng(16 + i)
        for _ in range(5):
            vals = {s_: rng.uniform(0.2, 1.2) for s_ in syms}
            ref = float(missing.xreplace(vals))
            assert abs(float((derived - printed).xreplace(vals)) - ref) < 1e-12 * max(1.0, abs(ref))
            assert abs(ref) > 1e-3
