"""Symbolic derivation of the general dynamics by Lagrange's equations with multipliers.

Independent of the closed form in ``dynamics.py``: this works in the world frame, from the
kinetic energy, exactly as thesis section 2.4 sets out to do, but for the general robot
(wheel ``i`` at ``(a_i, b_i)`` relative to G, any roller angles, G off-centre allowed).

1. Generalized coordinates ``q = (x, y, psi, phi_1..phi_4)``.
2. Kinetic energy of the body (``m_G`` at G, ``J_Gzz``) and four wheels (``m_w`` at the wheel
   centres ``O_i = G + Rot(psi) (a_i, b_i)``, ``J_w22`` about the vertical, ``J_w33`` about
   the spin axis): ``T = 1/2 m_G |v_G|^2 + 1/2 J_Gzz psi_dot^2 + sum_i (1/2 m_w |v_Oi|^2
   + 1/2 J_w22 psi_dot^2 + 1/2 J_w33 phi_dot_i^2)``. (An axisymmetric wheel's inertia about
   any axis normal to its spin axis is the same, so the spin does not change ``J_w22``.)
3. Constraints from the contact point: ``v_Qi = v_Oi - R phi_dot_i e_1`` (thesis section 2.1)
   and no slip along the roller axis ``s_i = (sin(psi + delta_i), -cos(psi + delta_i))``:
   ``f_i = v_Qi . s_i = 0``; ``A[i, a] = d f_i / d q_dot_a``.
4. Lagrange: ``d/dt dT/dq_dot_a - dT/dq_a = Q_a + sum_i lambda_i A[i, a]`` with the motor
   torques as the only generalized forces, ``Q_phi_i = M_i`` (the reaction on the body is about
   the horizontal wheel axle and does no work in planar motion). Note ``dT/dpsi != 0`` when
   the wheels' first moment ``c`` is non-zero; the thesis drops this term.
5. Each wheel equation holds one multiplier: solve it for ``lambda_i``; differentiate the
   constraint in time and solve it for ``phi_ddot_i``; substitute both into the three rigid
   equations. What remains is linear in the accelerations and torques:

       D(psi) q_ddot + b(psi, q_dot) = G(psi) M,      q_ddot = (x_ddot, y_ddot, psi_ddot).

``derive()`` returns all intermediate expressions (for the errata comparison against thesis
equations 1-16) and is cached; ``numeric()`` returns lambdified functions of them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

from .geometry import Robot

__all__ = ["Derivation", "derive", "numeric", "SymbolicModel", "forward_dynamics_world_symbolic",
           "generalized_force_world_symbolic", "symmetric_45", "thesis_eq_14_16"]


@dataclass(frozen=True)
class Derivation:
    """All symbolic results (sympy objects).

    Attributes:
        q, q_dot_all, q_ddot_all: symbols of the 7 coordinates ``(x, y, psi, phi1..phi4)``,
            their rates and accelerations (time derivatives are taken by the chain rule).
        params: dict name -> symbol (``a1..a4``, ``b1..b4``, ``delta1..delta4``, ``R``,
            ``m_G``, ``m_w``, ``J_Gzz``, ``J_w22``, ``J_w33``).
        torques: ``(M1, M2, M3, M4)``; multipliers: ``(lambda1..lambda4)``.
        T: kinetic energy; constraints: the 4 ``f_i`` (each ``= 0``); A: 4x7 constraint matrix.
        lagrange: the 7 equations (expressions ``= 0``) with the multipliers.
        lambda_solution: dict multiplier -> expression; phi_ddot_solution: dict
            ``phidd_i`` -> expression (from the differentiated constraint).
        psi, q_dot, q_ddot: symbols ``psi``, ``(xd, yd, psid)``, ``(xdd, ydd, psidd)``.
        D, b, G: the reduced model ``D q_ddot + b = G M`` in plain symbols (3x3, 3x1, 3x4).
    """

    q: tuple
    q_dot_all: tuple
    q_ddot_all: tuple
    params: dict
    torques: tuple
    multipliers: tuple
    T: sp.Expr
    constraints: tuple
    A: sp.Matrix
    lagrange: tuple
    lambda_solution: dict
    phi_ddot_solution: dict
    psi: sp.Symbol
    q_dot: tuple
    q_ddot: tuple
    D: sp.Matrix
    b: sp.Matrix
    G: sp.Matrix


@functools.lru_cache(maxsize=1)
def derive() -> Derivation:
    """Run the derivation (about a second; cached for the process)."""
    # Coordinates, rates and accelerations are plain symbols; the total time derivative of
    # an expression in them is the chain rule sum_k (d/dq_k) q_dot_k + (d/dq_dot_k) q_ddot_k.
    q = sp.symbols("x y psi phi1:5", real=True)
    qd = sp.symbols("xd yd psid phid1:5", real=True)
    qdd = sp.symbols("xdd ydd psidd phidd1:5", real=True)
    x, y, psi = q[:3]
    a = sp.symbols("a1:5", real=True)
    b_ = sp.symbols("b1:5", real=True)
    dl = sp.symbols("delta1:5", real=True)
    R, m_G, m_w, J_Gzz, J_w22, J_w33 = sp.symbols("R m_G m_w J_Gzz J_w22 J_w33", positive=True)
    params = {**{f"a{i + 1}": a[i] for i in range(4)}, **{f"b{i + 1}": b_[i] for i in range(4)},
              **{f"delta{i + 1}": dl[i] for i in range(4)}, "R": R, "m_G": m_G, "m_w": m_w,
              "J_Gzz": J_Gzz, "J_w22": J_w22, "J_w33": J_w33}
    Ms = sp.symbols("M1:5", real=True)
    lams = sp.symbols("lambda1:5", real=True)

    def ddt(e):
        return sum(sp.diff(e, q[k]) * qd[k] + sp.diff(e, qd[k]) * qdd[k] for k in range(7))

    c, s = sp.cos(psi), sp.sin(psi)
    O = [(x + a[i] * c - b_[i] * s, y + a[i] * s + b_[i] * c) for i in range(4)]
    vO = [(ddt(ox), ddt(oy)) for ox, oy in O]
    T = (m_G * (qd[0] ** 2 + qd[1] ** 2) / 2 + J_Gzz * qd[2] ** 2 / 2
         + sum(m_w * (vx ** 2 + vy ** 2) / 2 + J_w22 * qd[2] ** 2 / 2 + J_w33 * qd[3 + i] ** 2 / 2
               for i, (vx, vy) in enumerate(vO)))
    T = sp.expand(T)

    constraints = []
    for i in range(4):
        vQx = vO[i][0] - R * qd[3 + i] * c
        vQy = vO[i][1] - R * qd[3 + i] * s
        constraints.append(sp.expand(vQx * sp.sin(psi + dl[i]) - vQy * sp.cos(psi + dl[i])))
    A = sp.Matrix(4, 7, lambda i, k: sp.diff(constraints[i], qd[k]))
    Q = [0, 0, 0, *Ms]
    lagrange = tuple(sp.expand(ddt(sp.diff(T, qd[k])) - sp.diff(T, q[k]) - Q[k]
                               - sum(lams[i] * A[i, k] for i in range(4))) for k in range(7))

    def solve_linear(eq, unknown):
        # eq is affine in unknown: eq = k * unknown + r with k free of it (checked).
        k = sp.diff(eq, unknown)
        if k == 0 or k.has(unknown):
            raise RuntimeError(f"{unknown} does not enter linearly")
        return -eq.subs(unknown, 0) / k

    lam_sol = {lams[i]: solve_linear(lagrange[3 + i], lams[i]) for i in range(4)}
    pdd_sol = {qdd[3 + i]: solve_linear(sp.expand(ddt(constraints[i])), qdd[3 + i]) for i in range(4)}
    # The wheel rates themselves follow from the constraints (they hold along the motion).
    pd_sol = {qd[3 + i]: solve_linear(constraints[i], qd[3 + i]) for i in range(4)}
    plain = [sp.expand(lagrange[k].xreplace(lam_sol).xreplace(pdd_sol).xreplace(pd_sol)) for k in range(3)]
    wheel = set(q[3:]) | set(qd[3:]) | set(qdd[3:]) | set(lams)
    leftover = set().union(*(e.free_symbols & wheel for e in plain))
    if leftover:  # the wheel coordinates and multipliers must have been eliminated
        raise RuntimeError(f"derivation left {leftover} in the reduced equations")
    qd_s, qdd_s = qd[:3], qdd[:3]
    Dm = sp.Matrix(3, 3, lambda r, k: sp.diff(plain[r], qdd_s[k]))
    Gm = sp.Matrix(3, 4, lambda r, k: -sp.diff(plain[r], Ms[k]))
    zero = {**{v: 0 for v in qdd_s}, **{v: 0 for v in Ms}}
    bm = sp.Matrix([e.xreplace(zero) for e in plain])
    return Derivation(q=q, q_dot_all=qd, q_ddot_all=qdd, params=params, torques=Ms, multipliers=lams,
                      T=T, constraints=tuple(constraints), A=A, lagrange=lagrange,
                      lambda_solution=lam_sol, phi_ddot_solution=pdd_sol, psi=psi, q_dot=qd_s,
                      q_ddot=qdd_s, D=Dm, b=bm, G=Gm)


@dataclass(frozen=True)
class SymbolicModel:
    """Lambdified reduced model; each function takes ``(*params, psi, xd, yd, psid)`` in the
    order of ``param_names`` (``D`` and ``G`` ignore the velocities)."""

    param_names: tuple
    D: Callable
    b: Callable
    G: Callable

    def args(self, robot: Robot) -> list[float]:
        """Parameter values of ``robot`` in ``param_names`` order."""
        vals = {**{f"a{i + 1}": robot.a_m[i] for i in range(4)},
                **{f"b{i + 1}": robot.b_m[i] for i in range(4)},
                **{f"delta{i + 1}": robot.delta_rad[i] for i in range(4)},
                "R": robot.R_m, "m_G": robot.m_G_kg, "m_w": robot.m_w_kg, "J_Gzz": robot.J_Gzz_kg_m2,
                "J_w22": robot.J_w22_kg_m2, "J_w33": robot.J_w33_kg_m2}
        return [float(vals[n]) for n in self.param_names]


@functools.lru_cache(maxsize=1)
def numeric() -> SymbolicModel:
    """Lambdify ``D``, ``b`` and ``G`` of ``derive()`` (cached)."""
    dv = derive()
    names = tuple(dv.params)
    args = [dv.params[n] for n in names] + [dv.psi, *dv.q_dot]
    return SymbolicModel(param_names=names, D=sp.lambdify(args, dv.D, "numpy", cse=True),
                         b=sp.lambdify(args, dv.b, "numpy", cse=True),
                         G=sp.lambdify(args, dv.G, "numpy", cse=True))


def _eval(robot: Robot, psi: float, q_dot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nm = numeric()
    args = nm.args(robot) + [float(psi), *map(float, q_dot)]
    return (np.array(nm.D(*args), dtype=float), np.array(nm.b(*args), dtype=float).reshape(3),
            np.array(nm.G(*args), dtype=float))


def forward_dynamics_world_symbolic(robot: Robot, psi: float, q_dot, torques_n_m) -> np.ndarray:
    """``q_ddot = D^-1 (G M - b)`` from the symbolic derivation (one state; for checking)."""
    D, b, G = _eval(robot, psi, q_dot)
    return np.linalg.solve(D, G @ np.asarray(torques_n_m, dtype=float) - b)


def generalized_force_world_symbolic(robot: Robot, psi: float, q_dot, q_ddot) -> np.ndarray:
    """``D q_ddot + b``: the world-frame generalized force ``G M`` a motion needs (one state)."""
    D, b, _ = _eval(robot, psi, q_dot)
    return D @ np.asarray(q_ddot, dtype=float) + b


def symmetric_45() -> dict:
    """The derivation specialised to thesis section 2.5's robot.

    ``delta_1 = delta_4 = 45 deg``, ``delta_2 = delta_3 = -45 deg``, ``l1 = l2 = l``,
    ``d1 = d2 = d``. Returns dict with symbols ``l``, ``d`` and the simplified ``D``, ``b``,
    ``G`` and the accelerations ``q_ddot = D^-1 (G M - b)`` (3-vector).
    """
    dv = derive()
    l, dd = sp.symbols("l d", positive=True)
    p = dv.params
    sub = {p["delta1"]: sp.pi / 4, p["delta4"]: sp.pi / 4, p["delta2"]: -sp.pi / 4, p["delta3"]: -sp.pi / 4,
           p["a1"]: l, p["a2"]: l, p["a3"]: -l, p["a4"]: -l,
           p["b1"]: dd, p["b2"]: -dd, p["b3"]: dd, p["b4"]: -dd}

    def simp(mx):
        return mx.subs(sub).applyfunc(lambda e: sp.simplify(sp.expand_trig(e)))

    D, b, G = simp(dv.D), simp(dv.b), simp(dv.G)
    qdd = (D.inv() * (G * sp.Matrix(dv.torques) - b)).applyfunc(sp.simplify)
    return {"l": l, "d": dd, "D": D, "b": b, "G": G, "q_ddot": qdd}


def thesis_eq_14_16(corrected: bool) -> sp.Matrix:
    """Thesis eqs. 14-16 solved for ``(x_ddot, y_ddot, psi_ddot)`` in the symbols of ``derive()``
    and ``symmetric_45()`` (``l``, ``d``).

    ``corrected=False``: as printed (``(l^2 + d^2)`` in eq. 16's wheel-spin term and the torque
    pattern ``M2 - M1 + M3 - M4``). ``corrected=True``: ``(l + d)^2`` and ``M2 - M1 - M3 + M4``,
    which is what the general derivation gives (docs/model.md).
    """
    dv = derive()
    p = dv.params
    l, dd = sp.symbols("l d", positive=True)
    R, m_G, m_w, J_Gzz, J_w22, J_w33 = (p[k] for k in ("R", "m_G", "m_w", "J_Gzz", "J_w22", "J_w33"))
    M1, M2, M3, M4 = dv.torques
    psi = dv.psi
    xd, yd, psid = dv.q_dot
    m = m_G + 4 * m_w
    Jc = J_Gzz + 4 * J_w22 + 4 * m_w * (l ** 2 + dd ** 2)
    A = m + 4 * J_w33 / R ** 2
    c, s = sp.cos(psi), sp.sin(psi)
    xdd = (-4 * J_w33 / R ** 2 * yd * psid + (c + s) / R * (M1 + M4) + (c - s) / R * (M2 + M3)) / A
    ydd = (4 * J_w33 / R ** 2 * xd * psid - (c - s) / R * (M1 + M4) + (c + s) / R * (M2 + M3)) / A
    if corrected:
        psidd = (l + dd) / R * (M2 - M1 - M3 + M4) / (Jc + 4 * J_w33 / R ** 2 * (l + dd) ** 2)
    else:
        psidd = (l + dd) / R * (M2 - M1 + M3 - M4) / (Jc + 4 * J_w33 / R ** 2 * (l ** 2 + dd ** 2))
    return sp.Matrix([xdd, ydd, psidd])
