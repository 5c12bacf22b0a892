"""One test per erratum of docs/errata.md: the thesis's printed expression (transcribed here)
and the corrected one, both against the independent derivation.

References: ``mecanum.model.derivation.derive()`` (Lagrange with multipliers from the kinetic
energy of the general robot, sympy), the wheel-centre positions differentiated here, and the
trailer's symbolic constraints of test_thesis_trailer.py.  Comparisons are numeric at random values of
every symbol: "differs" means a difference far above rounding, "matches" means below 1e-9
relative.  Each test asserts both, so it fails if the printed expression were in fact right or
the correction wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from mecanum.model.derivation import derive, symmetric_45
from mecanum.model.trailer import Scenario

from test_thesis_trailer import symbolic_constraints


# ---- helpers -------------------------------------------------------------------------------
def _values(exprs, seed):
    syms = sorted(set().union(*(sp.sympify(e).free_symbols for e in exprs)), key=str)
    rng = np.random.default_rng(seed)
    vals = {s: float(rng.uniform(0.3, 1.3) * rng.choice([-1, 1]) if "delta" not in str(s)
                     else rng.uniform(0.2, 1.3) * rng.choice([-1, 1])) for s in syms}
    # Positive physical parameters stay positive.
    for s in syms:
        if str(s) in ("R", "R_t", "l", "p", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33", "l_1", "l_2",
                      "d_1", "d_2", "d", "l_r", "d_r"):
            vals[s] = abs(vals[s])
    return vals


def rel_diff(a, b, trials=3):
    """Largest |a - b| / (|a| + |b| + 1e-300) over random values of all symbols (double)."""
    a, b = sp.sympify(a), sp.sympify(b)
    syms = sorted(a.free_symbols | b.free_symbols, key=str)
    fa = sp.lambdify(syms, a, "math")
    fb = sp.lambdify(syms, b, "math")
    worst = 0.0
    for seed in range(trials):
        vals = _values([a, b], seed)
        args = [vals[s_] for s_ in syms]
        va, vb = complex(fa(*args)), complex(fb(*args))
        worst = max(worst, abs(va - vb) / (abs(va) + abs(vb) + 1e-300))
    return worst


def assert_erratum(printed, corrected, reference):
    assert rel_diff(printed, reference) > 1e-6, "the printed expression is right after all"
    assert rel_diff(corrected, reference) < 1e-9, "the correction does not match the derivation"


def assert_confirmed(printed, reference):
    assert rel_diff(printed, reference) < 1e-9


@pytest.fixture(scope="module")
def dv():
    return derive()


@pytest.fixture(scope="module")
def th(dv):
    """Thesis symbols: l1, l2, d1, d2 substituted for the general wheel positions."""
    l1, l2, d1, d2 = sp.symbols("l_1 l_2 d_1 d_2", positive=True)
    p = dv.params
    sub = {p["a1"]: l1, p["a2"]: l1, p["a3"]: -l2, p["a4"]: -l2,
           p["b1"]: d1, p["b2"]: -d2, p["b3"]: d1, p["b4"]: -d2}
    x, y, psi = dv.q[:3]
    xd, yd, psid = dv.q_dot_all[:3]
    xdd, ydd, psidd = dv.q_ddot_all[:3]
    return dict(l1=l1, l2=l2, d1=d1, d2=d2, sub=sub, x=x, y=y, psi=psi, xd=xd, yd=yd, psid=psid,
                xdd=xdd, ydd=ydd, psidd=psidd, **{k: v for k, v in p.items()})


def _c(th):
    """The thesis's per-wheel psi_dot coefficients (-l1 cos d1 - d1 sin d1, ...), i.e. -c_i."""
    l1, l2, d1, d2 = th["l1"], th["l2"], th["d1"], th["d2"]
    dl = [th[f"delta{i}"] for i in range(1, 5)]
    return [-l1 * sp.cos(dl[0]) - d1 * sp.sin(dl[0]), -l1 * sp.cos(dl[1]) + d2 * sp.sin(dl[1]),
            l2 * sp.cos(dl[2]) - d1 * sp.sin(dl[2]), l2 * sp.cos(dl[3]) + d2 * sp.sin(dl[3])]


def _P(th):
    l1, l2, d1, d2, psi = th["l1"], th["l2"], th["d1"], th["d2"], th["psi"]
    return (-(l1 - l2) * sp.sin(psi) - (d1 - d2) * sp.cos(psi),
            (l1 - l2) * sp.cos(psi) - (d1 - d2) * sp.sin(psi))


def _wheel_velocity(th, i):
    psi, xd, yd, psid = th["psi"], th["xd"], th["yd"], th["psid"]
    a = [th["l1"], th["l1"], -th["l2"], -th["l2"]][i]
    b = [th["d1"], -th["d2"], th["d1"], -th["d2"]][i]
    # d/dt of G + Rot(psi) (a, b)
    return (xd + psid * (-a * sp.sin(psi) - b * sp.cos(psi)), yd + psid * (a * sp.cos(psi) - b * sp.sin(psi)))


# ---- section 2.4: kinetic energy ---------------------------------------------------------------
def test_E01_v2_squared_uses_l1(th):
    xd, yd, psid, psi, l1, l2, d2 = (th[k] for k in ("xd", "yd", "psid", "psi", "l1", "l2", "d2"))
    vx, vy = _wheel_velocity(th, 1)
    reference = vx**2 + vy**2

    def v2(l):
        return (xd**2 + yd**2 + (l**2 + d2**2) * psid**2 + 2 * xd * psid * (-l * sp.sin(psi) + d2 * sp.cos(psi))
                + 2 * yd * psid * (l * sp.cos(psi) + d2 * sp.sin(psi)))

    assert_erratum(v2(l2), v2(l1), reference)


def test_v1_v3_v4_squared_confirmed(th):
    xd, yd, psid, psi, l1, l2, d1, d2 = (th[k] for k in ("xd", "yd", "psid", "psi", "l1", "l2", "d1", "d2"))
    s, c = sp.sin(psi), sp.cos(psi)
    printed = [
        xd**2 + yd**2 + (l1**2 + d1**2) * psid**2 + 2 * xd * psid * (-l1 * s - d1 * c) + 2 * yd * psid * (l1 * c - d1 * s),
        xd**2 + yd**2 + (l2**2 + d1**2) * psid**2 + 2 * xd * psid * (l2 * s - d1 * c) + 2 * yd * psid * (-l2 * c - d1 * s),
        xd**2 + yd**2 + (l2**2 + d2**2) * psid**2 + 2 * xd * psid * (l2 * s + d2 * c) + 2 * yd * psid * (-l2 * c + d2 * s),
    ]
    for expr, i in zip(printed, (0, 2, 3)):
        vx, vy = _wheel_velocity(th, i)
        assert_confirmed(expr, vx**2 + vy**2)


def _T_printed(th, parallel_axis):
    m_G, m_w, J_Gzz, J_w22, J_w33 = (th[k] for k in ("m_G", "m_w", "J_Gzz", "J_w22", "J_w33"))
    xd, yd, psid = th["xd"], th["yd"], th["psid"]
    phid = derive().q_dot_all[3:]
    P, Q = _P(th)
    T = (sp.Rational(1, 2) * (m_G + 4 * m_w) * (xd**2 + yd**2) + 2 * m_w * xd * psid * P + 2 * m_w * yd * psid * Q
         + sp.Rational(1, 2) * J_w33 * sum(p**2 for p in phid) + sp.Rational(1, 2) * (J_Gzz + 4 * J_w22) * psid**2)
    if parallel_axis:
        T += m_w * (th["l1"]**2 + th["l2"]**2 + th["d1"]**2 + th["d2"]**2) * psid**2
    return T


def test_E02_total_kinetic_energy_lacks_parallel_axis_term(dv, th):
    assert_erratum(_T_printed(th, False), _T_printed(th, True), dv.T.subs(th["sub"]))


def test_E03_kinetic_energy_depends_on_psi(dv, th):
    dT_dpsi = sp.diff(dv.T.subs(th["sub"]), th["psi"])
    # Printed: "the kinetic energy does not depend directly on q_a", i.e. dT/dpsi = 0.
    xd, yd, psid, m_w = th["xd"], th["yd"], th["psid"], th["m_w"]
    P, Q = _P(th)
    corrected = 2 * m_w * psid * (xd * sp.diff(P, th["psi"]) + yd * sp.diff(Q, th["psi"]))
    assert_erratum(sp.Integer(0), corrected, dT_dpsi)
    # ... and it vanishes for the centred robot, where the thesis's statement holds.
    centred = dT_dpsi.subs({th["l2"]: th["l1"], th["d2"]: th["d1"]})
    assert rel_diff(centred + 1, sp.Integer(1)) < 1e-12


def test_E04_dT_dydot_printed_with_y_ddot(dv, th):
    m_G, m_w = th["m_G"], th["m_w"]
    _, Q = _P(th)
    reference = sp.diff(dv.T.subs(th["sub"]), th["yd"])
    printed = (m_G + 4 * m_w) * th["ydd"] + 2 * m_w * th["psid"] * Q
    corrected = (m_G + 4 * m_w) * th["yd"] + 2 * m_w * th["psid"] * Q
    assert_erratum(printed, corrected, reference)


def test_E05_dT_dpsidot_lacks_parallel_axis_term(dv, th):
    m_w, J_Gzz, J_w22 = th["m_w"], th["J_Gzz"], th["J_w22"]
    P, Q = _P(th)
    reference = sp.diff(dv.T.subs(th["sub"]), th["psid"])
    printed = 2 * m_w * th["xd"] * P + 2 * m_w * th["yd"] * Q + (J_Gzz + 4 * J_w22) * th["psid"]
    corrected = printed + 2 * m_w * (th["l1"]**2 + th["l2"]**2 + th["d1"]**2 + th["d2"]**2) * th["psid"]
    assert_erratum(printed, corrected, reference)


# ---- section 2.4: constraints and Lagrange equations --------------------------------------------
def test_E06_constraints_before_eq1_use_positions_and_phi4_ddot(dv, th):
    x, y, psi, xd, yd, psid, R = (th[k] for k in ("x", "y", "psi", "xd", "yd", "psid", "R"))
    dl = [th[f"delta{i}"] for i in range(1, 5)]
    phid = dv.q_dot_all[3:]
    phidd = dv.q_ddot_all[3:]
    c = _c(th)
    for i in range(4):
        reference = dv.constraints[i].subs(th["sub"])
        def row(px, py, ph):
            return px * sp.sin(psi + dl[i]) - py * sp.cos(psi + dl[i]) + c[i] * psid - R * ph * sp.sin(dl[i])
        corrected = row(xd, yd, phid[i])
        printed = row(x, y, phid[i]) if i < 3 else row(xd, yd, phidd[i])
        assert_erratum(printed, corrected, reference)


def _lagrange_lhs_rhs(th, k, corrected):
    """Thesis eqs. 1-3 as LHS - RHS, printed or corrected."""
    m_G, m_w, J_Gzz, J_w22 = (th[k2] for k2 in ("m_G", "m_w", "J_Gzz", "J_w22"))
    psi, xd, yd, psid, xdd, ydd, psidd = (th[k2] for k2 in ("psi", "xd", "yd", "psid", "xdd", "ydd", "psidd"))
    lams = derive().multipliers
    dl = [th[f"delta{i}"] for i in range(1, 5)]
    P, Q = _P(th)
    dP, dQ = sp.diff(P, psi), sp.diff(Q, psi)
    m = m_G + 4 * m_w
    if k == 0:
        return (m * xdd + 2 * m_w * psidd * P + 2 * m_w * psid**2 * dP
                - sum(lams[i] * sp.sin(psi + dl[i]) for i in range(4)))
    if k == 1:
        return (m * ydd + 2 * m_w * psidd * Q + 2 * m_w * psid**2 * dQ
                + sum(lams[i] * sp.cos(psi + dl[i]) for i in range(4)))
    c = _c(th)
    lhs = 2 * m_w * xdd * P + 2 * m_w * ydd * Q + (J_Gzz + 4 * J_w22) * psidd
    if corrected:
        lhs += 2 * m_w * (th["l1"]**2 + th["l2"]**2 + th["d1"]**2 + th["d2"]**2) * psidd
    else:
        lhs += 2 * m_w * xd * psid * dP + 2 * m_w * yd * psid * dQ
    return lhs - sum(lams[i] * c[i] for i in range(4))


def test_eq1_eq2_confirmed(dv, th):
    for k in (0, 1):
        assert_confirmed(_lagrange_lhs_rhs(th, k, False), dv.lagrange[k].subs(th["sub"]))


def test_E07_eq3_spurious_velocity_terms_and_missing_parallel_axis(dv, th):
    assert_erratum(_lagrange_lhs_rhs(th, 2, False), _lagrange_lhs_rhs(th, 2, True),
                   dv.lagrange[2].subs(th["sub"]))


def test_eq4_to_7_and_multipliers_confirmed(dv, th):
    R = th["R"]
    for i in range(4):
        d = th[f"delta{i + 1}"]
        printed = (dv.torques[i] - th["J_w33"] * dv.q_ddot_all[3 + i]) / (R * sp.sin(d))
        assert_confirmed(printed, dv.lambda_solution[dv.multipliers[i]])


def _phi_ddot(th, i, corrected):
    psi, xd, yd, psid, xdd, ydd, psidd, R = (th[k] for k in ("psi", "xd", "yd", "psid", "xdd", "ydd", "psidd", "R"))
    d = th[f"delta{i + 1}"]
    num = (xdd * sp.sin(psi + d) - ydd * sp.cos(psi + d) + psidd * _c(th)[i] + xd * psid * sp.cos(psi + d))
    if corrected:
        num += yd * psid * sp.sin(psi + d)
    return num / (R * sp.sin(d))


def test_E09_phi_ddot_lacks_y_dot_psi_dot_term(dv, th):
    for i in range(4):
        reference = dv.phi_ddot_solution[dv.q_ddot_all[3 + i]].subs(th["sub"])
        assert_erratum(_phi_ddot(th, i, False), _phi_ddot(th, i, True), reference)


# ---- the a_ij coefficients of eqs. 8-10 -----------------------------------------------------
def _coefficients(dv, th):
    """a_ij from the derivation's reduced model D q_ddot + b = G M (same scaling as the thesis:
    f_k = G M is sum_i M_i A_ik / (R sin delta_i))."""
    D = dv.D.subs(th["sub"])
    b = dv.b.subs(th["sub"])
    xd, yd, psid = th["xd"], th["yd"], th["psid"]
    a = {}
    for k in range(3):
        bk = sp.expand(b[k])
        a[(k + 1, 1)], a[(k + 1, 2)], a[(k + 1, 3)] = D[k, 0], D[k, 1], D[k, 2]
        a[(k + 1, 4)] = sp.diff(bk, xd, psid)
        a[(k + 1, 5)] = sp.diff(bk, yd, psid)
        a[(k + 1, 6)] = sp.diff(bk, psid, 2) / 2
        rest = sp.expand(bk - a[(k + 1, 4)] * xd * psid - a[(k + 1, 5)] * yd * psid - a[(k + 1, 6)] * psid**2)
        assert rel_diff(rest + 1, sp.Integer(1)) < 1e-12  # no x_dot^2, y_dot^2, x_dot y_dot terms
    return a


def _printed_a(th):
    m_G, m_w, J_Gzz, J_w22, J33, R, psi = (th[k] for k in ("m_G", "m_w", "J_Gzz", "J_w22", "J_w33", "R", "psi"))
    dl = [th[f"delta{i}"] for i in range(1, 5)]
    c = _c(th)
    S = [sp.sin(psi + d) for d in dl]
    C = [sp.cos(psi + d) for d in dl]
    s2 = [sp.sin(d)**2 for d in dl]
    k = J33 / R**2
    P, Q = _P(th)
    l1, l2, d1, d2 = th["l1"], th["l2"], th["d1"], th["d2"]

    def sm(f):
        return sum(f(i) / s2[i] for i in range(4))

    m = m_G + 4 * m_w
    a = {
        (1, 1): m + k * sm(lambda i: S[i]**2),
        (1, 2): -k * sm(lambda i: S[i] * C[i]),
        (1, 3): 2 * m_w * P + k * sm(lambda i: S[i] * c[i]),
        (1, 4): k * sm(lambda i: S[i] * C[i]),
        (1, 5): k * sm(lambda i: S[i]**2),
        (1, 6): 2 * m_w * (-(l1 - l2) * sp.cos(psi) + (d1 - d2) * sp.sin(psi)),
        (2, 1): -k * sm(lambda i: S[i] * C[i]),
        (2, 2): m + k * sm(lambda i: C[i]**2),
        (2, 3): 2 * m_w * Q - k * sm(lambda i: C[i] * c[i]),
        (2, 4): -k * sm(lambda i: C[i]**2),
        (2, 5): -k * sm(lambda i: S[i] * C[i]),
        (2, 6): 2 * m_w * (-(l1 - l2) * sp.sin(psi) - (d1 - d2) * sp.cos(psi)),
        (3, 1): 2 * m_w * P + k * sm(lambda i: S[i] * c[i]),
        (3, 2): 2 * m_w * Q - k * sm(lambda i: C[i] * c[i]),
        (3, 3): J_Gzz + 4 * J_w22 + k * sm(lambda i: c[i]**2),
        (3, 4): 2 * m_w * (-(l1 - l2) * sp.cos(psi) - (d1 - d2) * sp.sin(psi)) + k * sm(lambda i: C[i] * c[i]),
        (3, 5): 2 * m_w * (-(l1 - l2) * sp.sin(psi) - (d1 - d2) * sp.cos(psi)) + k * sm(lambda i: S[i] * c[i]),
        (3, 6): sp.Integer(0),
    }
    corrected = dict(a)
    corrected[(3, 3)] = a[(3, 3)] + 2 * m_w * (l1**2 + l2**2 + d1**2 + d2**2)
    corrected[(3, 4)] = k * sm(lambda i: C[i] * c[i])
    corrected[(3, 5)] = k * sm(lambda i: S[i] * c[i])
    return a, corrected


@pytest.fixture(scope="module")
def coefficients(dv, th):
    return _coefficients(dv, th), _printed_a(th)


def test_a_coefficients_rows_1_2_and_a31_a32_a36_confirmed(coefficients):
    derived, (printed, _) = coefficients
    for key in [(1, j) for j in range(1, 7)] + [(2, j) for j in range(1, 7)] + [(3, 1), (3, 2)]:
        assert_confirmed(printed[key], derived[key])
    assert rel_diff(derived[(3, 6)] + 1, sp.Integer(1)) < 1e-12  # eq. 10 has no psi_dot^2 term


@pytest.mark.parametrize("key", [(3, 3), (3, 4), (3, 5)], ids=["E10_a33", "E11_a34", "E12_a35"])
def test_E10_E12_a33_a34_a35(coefficients, key):
    derived, (printed, corrected) = coefficients
    assert_erratum(printed[key], corrected[key], derived[key])


def test_f_functions_confirmed(dv, th):
    G = dv.G.subs(th["sub"])
    R, psi = th["R"], th["psi"]
    dl = [th[f"delta{i}"] for i in range(1, 5)]
    M = dv.torques
    c = _c(th)
    f = [sum(M[i] * sp.sin(psi + dl[i]) / (R * sp.sin(dl[i])) for i in range(4)),
         -sum(M[i] * sp.cos(psi + dl[i]) / (R * sp.sin(dl[i])) for i in range(4)),
         sum(M[i] * c[i] / (R * sp.sin(dl[i])) for i in range(4))]
    for k in range(3):
        assert_confirmed(f[k], sum(G[k, i] * M[i] for i in range(4)))


# ---- section 2.5: the symmetric robot ------------------------------------------------------------
@pytest.fixture(scope="module")
def sym():
    return symmetric_45()


def _eq14_16(dv, sym, corrected, pattern=None):
    p = dv.params
    l, d = sym["l"], sym["d"]
    R, m_G, m_w, J_Gzz, J_w22, J33 = (p[k] for k in ("R", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33"))
    M1, M2, M3, M4 = dv.torques
    psi = dv.psi
    xd, yd, psid = dv.q_dot
    m = m_G + 4 * m_w
    Jc = J_Gzz + 4 * J_w22 + 4 * m_w * (l**2 + d**2)
    c, s = sp.cos(psi), sp.sin(psi)
    A = m + 4 * J33 / R**2
    xdd = (-4 * J33 / R**2 * yd * psid + (c + s) / R * (M1 + M4) + (c - s) / R * (M2 + M3)) / A
    ydd = (4 * J33 / R**2 * xd * psid - (c - s) / R * (M1 + M4) + (c + s) / R * (M2 + M3)) / A
    pattern = corrected if pattern is None else pattern
    torque = (M2 - M1 - M3 + M4) if pattern else (M2 - M1 + M3 - M4)
    factor = (l + d)**2 if corrected else (l**2 + d**2)
    psidd = (l + d) / R * torque / (Jc + 4 * J33 / R**2 * factor)
    return xdd, ydd, psidd


def test_eq14_eq15_confirmed(dv, sym):
    printed = _eq14_16(dv, sym, False)
    for k in (0, 1):
        assert_confirmed(printed[k], sym["q_ddot"][k])


def test_E13_eq16_inertia_factor_and_torque_pattern(dv, sym):
    printed = _eq14_16(dv, sym, False)[2]
    corrected = _eq14_16(dv, sym, True)[2]
    assert_erratum(printed, corrected, sym["q_ddot"][2])
    # Each half of the erratum on its own: the torque pattern alone and the factor alone.
    assert rel_diff(_eq14_16(dv, sym, False, pattern=True)[2], sym["q_ddot"][2]) > 1e-6
    assert rel_diff(_eq14_16(dv, sym, True, pattern=False)[2], sym["q_ddot"][2]) > 1e-6


def _ABC(dv, sym, corrected):
    p = dv.params
    l, d = sym["l"], sym["d"]
    R, m_G, m_w, J_Gzz, J_w22, J33 = (p[k] for k in ("R", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33"))
    psi = dv.psi
    xd, yd, psid = dv.q_dot
    xdd, ydd, psidd = dv.q_ddot
    m = m_G + 4 * m_w
    k = 4 * J33 / R**2
    Jc = J_Gzz + 4 * J_w22 + 4 * m_w * (l**2 + d**2)
    X = xdd * (m + k) + k * yd * psid
    Y = ydd * (m + k) - k * xd * psid
    A = R * sp.sqrt(2) / 2 * (X * sp.cos(psi + sp.pi / 4) + Y * sp.sin(psi + sp.pi / 4))
    if corrected:
        B = R * sp.sqrt(2) / 2 * (X * sp.sin(psi + sp.pi / 4) - Y * sp.cos(psi + sp.pi / 4))
        C = R / (l + d) * psidd * (Jc + k * (l + d)**2)
    else:  # B with psi where psi_dot belongs; C with (l^2 + d^2)
        Xp = xdd * (m + k) + k * yd * psi
        Yp = ydd * (m + k) - k * xd * psi
        B = R * sp.sqrt(2) / 2 * (Xp * sp.sin(psi + sp.pi / 4) - Yp * sp.cos(psi + sp.pi / 4))
        C = R / (l + d) * psidd * (Jc + k * (l**2 + d**2))
    return A, B, C


def _torque_combinations(dv, sym):
    """M2 + M3, M1 + M4 and M2 - M1 + M4 - M3 the derived dynamics need for a motion."""
    D, b, G = sym["D"], sym["b"], sym["G"]
    F = D * sp.Matrix(dv.q_ddot) + b  # = G M
    # Any torques with G M = F; G has full row rank, so these combinations are determined.
    Ms = sp.Matrix(dv.torques)
    sol = sp.solve(list(G * Ms - F), dv.torques[:3], dict=True)[0]
    M = [sol.get(m_, m_) for m_ in dv.torques]
    return M[1] + M[2], M[0] + M[3], M[1] - M[0] + M[3] - M[2]


def test_E14_E15_B_uses_psi_and_C_uses_l2_plus_d2(dv, sym):
    refA, refB, refC = _torque_combinations(dv, sym)
    pA, pB, pC = _ABC(dv, sym, False)
    cA, cB, cC = _ABC(dv, sym, True)
    assert_confirmed(pA, refA)
    assert_erratum(pB, cB, refB)
    assert_erratum(pC, cC, refC)


def test_E13_rearranged_combination_M2_M1_M3_M4_is_not_what_eq16_gives(dv, sym):
    # "M2 - M1 + M3 - M4 = R/(l+d) psi_ddot (...)" printed before the definition of C; the later
    # "M2 - M1 + M4 - M3 = C" is the right combination.
    D, b, G = sym["D"], sym["b"], sym["G"]
    row = G[2, :]
    M1, M2, M3, M4 = dv.torques
    psi_row = sum(row[i] * dv.torques[i] for i in range(4))
    printed_pattern = M2 - M1 + M3 - M4
    corrected_pattern = M2 - M1 + M4 - M3
    ratio_c = sp.simplify(psi_row / corrected_pattern)
    assert not ratio_c.free_symbols & set(dv.torques)
    ratio_p = sp.simplify(psi_row / printed_pattern)
    assert ratio_p.free_symbols & set(dv.torques)


def test_minimum_energy_torques_of_section_2_5_confirmed(dv, sym):
    # M_min = (B/2 - C/4, A/2 + C/4, A/2 - C/4, B/2 + C/4) is the least-norm solution of G M = F.
    rng = np.random.default_rng(5)
    G = sym["G"]
    for _ in range(3):
        vals = _values([G], int(rng.integers(1000)))
        Gn = np.array(G.evalf(subs=vals), dtype=float)
        F = rng.normal(size=3)
        M_star = np.linalg.lstsq(Gn, F, rcond=None)[0]
        A, B, C = M_star[1] + M_star[2], M_star[0] + M_star[3], M_star[1] - M_star[0] + M_star[3] - M_star[2]
        np.testing.assert_allclose([B / 2 - C / 4, A / 2 + C / 4, A / 2 - C / 4, B / 2 + C / 4], M_star, atol=1e-12)


# ---- section 2.5: motor constants and the energy argument ---------------------------------------
def test_E16_motor_constants_units():
    from sympy.physics import units as u

    U_n = 6 * u.volt
    mNm = u.newton * u.meter / 1000
    M_n = sp.Rational(404, 100) * mNm
    omega_n = sp.Rational(5068, 10) * u.radian / u.second
    M_1 = sp.Rational(105, 10) * mNm
    Cu = M_1 / U_n
    Cv = (M_1 - M_n) / omega_n
    cu = float(u.convert_to(Cu, u.newton * u.meter / u.volt) / (u.newton * u.meter / u.volt))
    cv = float(u.convert_to(Cv, u.newton * u.meter * u.second / u.radian) / (u.newton * u.meter * u.second / u.radian))
    assert cu == pytest.approx(1.75e-3, rel=1e-12)
    assert cv == pytest.approx(1.2747e-5, rel=1e-4)
    # Printed: 1.75 N/V and 0.013 N s.  N/V is not a torque per volt: the dimensions differ
    # by a length, and the numbers are those of mN m/V and mN m s/rad.
    from sympy.physics.units.systems.si import dimsys_SI

    dim_printed = dimsys_SI.get_dimensional_dependencies(u.force / u.voltage)
    dim_true = dimsys_SI.get_dimensional_dependencies(u.force * u.length / u.voltage)
    assert dim_printed != dim_true
    assert cu * 1e3 == pytest.approx(1.75) and round(cv * 1e3, 3) == 0.013


def test_E17_power_is_not_proportional_to_voltage_squared_but_minima_coincide():
    # DC motor: U = R_a I + k omega, M = k I.  Electrical power U I; Joule loss R_a I^2.
    R_a, k = 2.0, 0.01
    omega = 300.0
    U = np.array([1.0, 2.0, 4.0])
    I = (U - k * omega) / R_a
    P = U * I
    assert np.ptp(P / U**2) > 0.1  # P is not proportional to U^2 when the motor turns
    M = k * I
    np.testing.assert_allclose(R_a * I**2 / M**2, R_a / k**2)  # Joule loss is proportional to M^2
    # The minimum of sum U^2 is the minimum of sum M^2 for identical motors (alpha = 0 on the
    # null-space line M* + alpha n), because C_v phi_dot = C_v K nu is orthogonal to n.
    from mecanum.model.geometry import Robot
    from mecanum.model.kinematics import left_null_vector

    robot = Robot.from_dimensions(0.1, 0.1, 0.05, 0.05, (math.pi / 4, -math.pi / 4, -math.pi / 4, math.pi / 4), 0.01)
    rng = np.random.default_rng(0)
    K, n = robot.K, left_null_vector(robot)
    cu, cv = 1.75e-3, 1.2747e-5
    for _ in range(5):
        nu, F = rng.normal(size=3), rng.normal(size=3)
        M_star = K @ np.linalg.solve(K.T @ K, F)
        alphas = np.linspace(-1, 1, 2001)
        cost_U = [np.sum(((M_star + a * n) + cv * (K @ nu)) ** 2) / cu**2 for a in alphas]
        cost_M = [np.sum((M_star + a * n) ** 2) for a in alphas]
        assert abs(alphas[int(np.argmin(cost_U))]) < 1e-9 and abs(alphas[int(np.argmin(cost_M))]) < 1e-9


def test_wheel_rate_formulas_of_section_2_5_confirmed(dv, sym):
    psi = dv.psi
    xd, yd, psid = dv.q_dot
    R = dv.params["R"]
    l, d = sym["l"], sym["d"]
    c, s = sp.cos(psi), sp.sin(psi)
    printed = [
        (xd * (c + s) - yd * (c - s) - psid * (l + d)) / R,
        (xd * (c - s) + yd * (c + s) + psid * (l + d)) / R,
        (xd * (c - s) + yd * (c + s) - psid * (l + d)) / R,
        (xd * (c + s) + yd * (s - c) + psid * (l + d)) / R,
    ]
    p = dv.params
    sub = {p["delta1"]: sp.pi / 4, p["delta4"]: sp.pi / 4, p["delta2"]: -sp.pi / 4, p["delta3"]: -sp.pi / 4,
           p["a1"]: l, p["a2"]: l, p["a3"]: -l, p["a4"]: -l, p["b1"]: d, p["b2"]: -d, p["b3"]: d, p["b4"]: -d}
    for i in range(4):
        f = dv.constraints[i].subs(sub)
        phid = dv.q_dot_all[3 + i]
        reference = -f.subs(phid, 0) / sp.diff(f, phid)
        assert_confirmed(printed[i], reference)


# ---- section 2.6: the trailer equations -------------------------------------------------------
def _trailer_syms():
    names = "x y psi beta theta l p R R_t delta_5 delta_6 alpha"
    return dict(zip(names.split(), sp.symbols(names, real=True)))


def _qd_map(q):
    return {name: sp.Symbol(f"qd{j}", real=True) for j, name in enumerate(map(str, q))}


def test_E21_scenario1_rolling_of_wheel5_sign(th):
    q, params, C, _ = symbolic_constraints(Scenario.CONVENTIONAL_FREE)
    s = _trailer_syms()
    qd = _qd_map(q)
    beta, theta, l, p = s["beta"], s["theta"], s["l"], s["p"]
    xd, yd, bd, tdot = qd["x"], qd["y"], qd["beta"], qd["theta"]
    reference = sum(C[4, j] * sp.Symbol(f"qd{j}", real=True) for j in range(len(q)))
    R_t = s["R_t"]
    ph5 = qd["phi5"]

    def row(sign):
        return xd * sp.cos(theta) + yd * sp.sin(theta) + sign * bd * l * sp.sin(beta - theta) - tdot * p - R_t * ph5

    assert_erratum(row(-1), row(+1), reference)
    # The matrix form printed after it has the right sign: (cos, sin, 0, l sin(beta - theta), -p).
    matrix_row = xd * sp.cos(theta) + yd * sp.sin(theta) + l * sp.sin(beta - theta) * bd - p * tdot - R_t * ph5
    assert_confirmed(matrix_row, reference)
    side = -xd * sp.sin(theta) + yd * sp.cos(theta) - bd * l * sp.cos(beta - theta)
    assert_confirmed(side, sum(C[6, j] * sp.Symbol(f"qd{j}", real=True) for j in range(len(q))))


def test_E22_scenario2_matrix_side_slip_row_sign():
    q, params, C, _ = symbolic_constraints(Scenario.CONVENTIONAL_FIXED)
    s = _trailer_syms()
    qd = _qd_map(q)
    theta, l = s["theta"], s["l"]
    reference = sum(C[6, j] * sp.Symbol(f"qd{j}", real=True) for j in range(len(q))).subs(s["alpha"], 0)

    def row(sign):
        return -qd["x"] * sp.sin(theta) + qd["y"] * sp.cos(theta) + sign * l * qd["theta"]

    assert_erratum(row(+1), row(-1), reference)  # matrix prints +l; the scalar equation -l is right


def _mecanum_rows_printed(q, scenario, corrected):
    s = _trailer_syms()
    qd = _qd_map(q)
    beta = s["beta"] if scenario is Scenario.MECANUM_FREE else s["theta"]
    theta, l, p, Rt, d5, d6 = s["theta"], s["l"], s["p"], s["R_t"], s["delta_5"], s["delta_6"]
    xd, yd, tdot = qd["x"], qd["y"], qd["theta"]
    bd = qd.get("beta", tdot)
    if scenario is Scenario.MECANUM_FREE:
        if corrected:
            r5 = (xd * sp.sin(theta + d5) - yd * sp.cos(theta + d5) + bd * l * sp.cos(beta - theta - d5)
                  - tdot * p * sp.sin(d5) - Rt * qd["phi5"] * sp.sin(d5))
            r6 = (xd * sp.sin(theta + d6) - yd * sp.cos(theta + d6) + bd * l * sp.cos(beta - theta - d6)
                  + tdot * p * sp.sin(d6) - Rt * qd["phi6"] * sp.sin(d6))
        else:  # the printed matrix of scenario 3
            r5 = (xd * sp.sin(theta + d5) - yd * sp.cos(theta + d5) + bd * l * sp.cos(beta - theta - d5)
                  + tdot * (l * sp.cos(d5) - p * sp.sin(d5)) - Rt * qd["phi5"] * sp.sin(d5))
            r6 = (xd * sp.sin(theta + d6) - yd * sp.cos(theta + d6) + bd * l * sp.cos(beta - theta - d5)
                  + tdot * (l * sp.cos(d6) + p * sp.sin(d6)) - Rt * qd["phi6"] * sp.sin(d6))
    else:
        r5 = (xd * sp.sin(theta + d5) - yd * sp.cos(theta + d5) + tdot * (l * sp.cos(d5) - p * sp.sin(d5))
              - Rt * qd["phi5"] * sp.sin(d5))
        r6 = (xd * sp.sin(theta + d6) - yd * sp.cos(theta + d6) + tdot * (l * sp.cos(d6) + p * sp.sin(d6))
              - Rt * qd["phi6"] * sp.sin(d6))
    return r5, r6


def test_E23_E24_scenario3_rows():
    q, params, C, _ = symbolic_constraints(Scenario.MECANUM_FREE)
    refs = [sum(C[k, j] * sp.Symbol(f"qd{j}", real=True) for j in range(len(q))) for k in (4, 5)]
    printed = _mecanum_rows_printed(q, Scenario.MECANUM_FREE, False)
    corrected = _mecanum_rows_printed(q, Scenario.MECANUM_FREE, True)
    for k in range(2):
        assert_erratum(printed[k], corrected[k], refs[k])
    # The scalar equation printed for wheel 6 (delta_5 in the rod term, p cos(delta_5)):
    s = _trailer_syms()
    qd = _qd_map(q)
    th_, l, p, Rt, d5, d6, beta = (s[k] for k in ("theta", "l", "p", "R_t", "delta_5", "delta_6", "beta"))
    eq6 = (qd["x"] * sp.sin(th_ + d6) - qd["y"] * sp.cos(th_ + d6) + qd["beta"] * l * sp.cos(beta - th_ - d5)
           + qd["theta"] * p * sp.cos(d5) - Rt * qd["phi6"] * sp.sin(d6))
    assert rel_diff(eq6, refs[1]) > 1e-6


def test_E25_scenario4_matrix_confirmed_scalar_equations_use_wheel_centre_velocity():
    q, params, C, _ = symbolic_constraints(Scenario.MECANUM_FIXED)
    refs = [sum(C[k, j] * sp.Symbol(f"qd{j}", real=True) for j in range(len(q))).subs(_trailer_syms()["alpha"], 0)
            for k in (4, 5)]
    printed = _mecanum_rows_printed(q, Scenario.MECANUM_FIXED, True)
    for k in range(2):
        assert_confirmed(printed[k], refs[k])
    # Read literally (x_dot_O5 with the rod and axle terms added again) the equation counts the
    # rod and axle motion twice: with the wheel-centre velocity the extra terms must be absent.
    s = _trailer_syms()
    qd = _qd_map(q)
    th_, l, p, d5 = s["theta"], s["l"], s["p"], s["delta_5"]
    vx5 = qd["x"] + qd["theta"] * (l * sp.sin(th_) - p * sp.cos(th_))
    vy5 = qd["y"] - qd["theta"] * (l * sp.cos(th_) + p * sp.sin(th_))
    literal = (vx5 * sp.sin(th_ + d5) - vy5 * sp.cos(th_ + d5) + qd["theta"] * (l * sp.cos(d5) - p * sp.sin(d5))
               - s["R_t"] * qd["phi5"] * sp.sin(d5))
    assert rel_diff(literal, refs[0]) > 1e-6
    without_extra = vx5 * sp.sin(th_ + d5) - vy5 * sp.cos(th_ + d5) - s["R_t"] * qd["phi5"] * sp.sin(d5)
    assert_confirmed(without_extra, refs[0])
