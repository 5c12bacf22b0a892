"""The robot as an immutable, validated set of parameters (docs/conventions.md).

Wheel ``i`` (thesis numbering 1 front-left, 2 front-right, 3 rear-left, 4 rear-right) sits
at ``(a_i, b_i)`` in the body frame whose origin is G, the centre of mass of the body without
the wheels. Its rollers touch the ground along the unit vector
``s_i = (sin delta_i, -cos delta_i)`` (body frame, thesis Fig. 2.2), and the no-slip condition
``v_Q . s_i = 0`` gives row ``i`` of the constant body-frame matrix

    K[i] = (1, -cot delta_i, -c_i / sin delta_i) / R,   c_i = a_i cos delta_i + b_i sin delta_i,

with ``phi_dot = K nu``. A ``Robot`` cannot be constructed with parameters that make this
matrix undefined or rank deficient, or the mass matrix singular: the constructor raises
``GeometryError`` naming the parameter.

When is ``rank(K) < 3``? A body motion ``nu`` moves no wheel iff each wheel centre's velocity
is along its own roller-axis line (direction ``s_i``). A translation does that for all four
iff all ``s_i`` are parallel (all ``delta_i`` equal modulo 180 deg); a rotation about a point P
does it iff ``a_i - P`` is parallel to ``s_i`` for every wheel, i.e. the four roller-axis lines
through the wheel centres meet in P. Those are the only two ways (column 1 and 2 of K are
dependent in the first case, column 3 is a combination of 1 and 2 in the second).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .errors import GeometryError
from .motor import Motor, motor_constants

__all__ = ["Robot", "SIN_DELTA_MIN", "RANK_RTOL"]

#: |sin(delta_i)| below this is refused: the wheel rate would be 1/sin(delta) times the motion.
SIN_DELTA_MIN = 1e-6
#: K is refused as rank deficient when its smallest singular value is below RANK_RTOL times
#: its largest.
RANK_RTOL = 1e-9


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{name} = {value!r} is not a number") from exc
    if not math.isfinite(v):
        raise GeometryError(f"{name} = {v} is not finite")
    return v


def _four(name: str, values: Sequence[float]) -> np.ndarray:
    arr = np.array(values, dtype=float).reshape(-1) if np.ndim(values) else np.array([values], float)
    if arr.shape != (4,):
        raise GeometryError(f"{name} must have 4 entries (wheels 1..4), got {np.shape(values)}")
    for i, v in enumerate(arr):
        _finite(f"{name}[wheel {i + 1}]", v)
    arr.setflags(write=False)
    return arr


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Robot:
    """Geometry, inertia and drive of one four-Mecanum-wheel robot, SI units.

    Attributes:
        a_m, b_m: body-frame positions of wheels 1..4 relative to G [m], shape (4,).
        delta_rad: roller angles delta_1..delta_4 [rad], shape (4,).
        R_m: wheel radius [m].
        m_G_kg: mass of the body without wheels, at G [kg].
        m_w_kg: mass of one wheel, at its centre [kg].
        J_Gzz_kg_m2: body inertia about the vertical through G [kg m^2].
        J_w22_kg_m2: one wheel's inertia about its vertical axis [kg m^2].
        J_w33_kg_m2: one wheel's inertia about its spin axis [kg m^2].
        motor: the motor driving each wheel, or None (then voltage functions are refused).
        gear_ratio: motor turns per wheel turn.
        supply_voltage_limit_v: largest |U| the drive can apply [V] (inf if unknown).
        encoder_counts_per_rev: encoder counts per wheel revolution (0 if none).
        control_rate_hz: firmware control rate [Hz] (0 if unspecified).
        name: identifier.

    Derived (read-only, computed once): ``K`` (4x3), ``K_pinv`` (3x4), ``min_energy_allocation``
    (4x3), ``m_total_kg``, ``first_moment_kg_m`` (c, 2-vector), ``I_z_kg_m2``,
    ``mass_matrix_body`` and its inverse (3x3), ``cu_n_m_per_v``, ``cv_n_m_s_per_rad``.

    Raises:
        GeometryError: non-finite value, ``R_m <= 0``, negative mass or inertia,
            ``sin(delta_i) = 0``, ``rank(K) < 3`` or a singular mass matrix; the message
            names the parameter.
    """

    a_m: np.ndarray
    b_m: np.ndarray
    delta_rad: np.ndarray
    R_m: float
    m_G_kg: float = 1.0
    m_w_kg: float = 1.0
    J_Gzz_kg_m2: float = 1.0
    J_w22_kg_m2: float = 1.0
    J_w33_kg_m2: float = 1.0
    motor: Motor | None = None
    gear_ratio: float = 1.0
    supply_voltage_limit_v: float = math.inf
    encoder_counts_per_rev: int = 0
    control_rate_hz: float = 0.0
    name: str = "robot"
    _K: np.ndarray = field(init=False, repr=False)

    # ---- construction ------------------------------------------------------
    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "a_m", _four("a_m (wheel x position)", self.a_m))
        set_(self, "b_m", _four("b_m (wheel y position)", self.b_m))
        set_(self, "delta_rad", _four("delta_rad (roller angle)", self.delta_rad))
        R = _finite("wheel radius R_m", self.R_m)
        if R <= 0.0:
            raise GeometryError(f"wheel radius R_m = {R} m must be > 0")
        set_(self, "R_m", R)
        for name in ("m_G_kg", "m_w_kg", "J_Gzz_kg_m2", "J_w22_kg_m2", "J_w33_kg_m2"):
            v = _finite(name, getattr(self, name))
            if v < 0.0:
                raise GeometryError(f"{name} = {v} must be >= 0 (masses and inertias cannot be negative)")
            set_(self, name, v)
        g = _finite("gear_ratio", self.gear_ratio)
        if g <= 0.0:
            raise GeometryError(f"gear_ratio = {g} must be > 0")
        set_(self, "gear_ratio", g)
        u = float(self.supply_voltage_limit_v)
        if math.isnan(u) or u <= 0.0:
            raise GeometryError(f"supply_voltage_limit_v = {u} V must be > 0")
        set_(self, "supply_voltage_limit_v", u)
        cpr = self.encoder_counts_per_rev
        if isinstance(cpr, float) and not cpr.is_integer():
            raise GeometryError(f"encoder_counts_per_rev = {cpr} must be an integer")
        if int(cpr) < 0:
            raise GeometryError(f"encoder_counts_per_rev = {cpr} must be >= 0")
        set_(self, "encoder_counts_per_rev", int(cpr))
        rate = _finite("control_rate_hz", self.control_rate_hz)
        if rate < 0.0:
            raise GeometryError(f"control_rate_hz = {rate} must be >= 0")
        set_(self, "control_rate_hz", rate)

        sin_d = np.sin(self.delta_rad)
        for i in range(4):
            if abs(sin_d[i]) < SIN_DELTA_MIN:
                raise GeometryError(
                    f"wheel {i + 1} roller angle delta_{i + 1} = {math.degrees(self.delta_rad[i]):g} deg "
                    f"makes sin(delta_{i + 1}) = 0: the roller axis is parallel to the wheel axle, so "
                    f"the wheel's rate drops out of its no-slip constraint and it cannot drive the robot")
        cos_d = np.cos(self.delta_rad)
        c = self.a_m * cos_d + self.b_m * sin_d
        K = np.column_stack([np.ones(4), -cos_d / sin_d, -c / sin_d]) / R
        set_(self, "_K", _frozen(K))
        self._check_rank(K, sin_d, cos_d)
        Mb = self.mass_matrix_body
        if np.linalg.eigvalsh(Mb)[0] <= 1e-12 * max(1.0, np.abs(Mb).max()):
            raise GeometryError(
                "mass matrix is singular: m_G_kg, m_w_kg, J_Gzz_kg_m2, J_w22_kg_m2 and J_w33_kg_m2 "
                "leave some motion without inertia (give the body a mass and an inertia)")

    def _check_rank(self, K: np.ndarray, sin_d: np.ndarray, cos_d: np.ndarray) -> None:
        sv = np.linalg.svd(K, compute_uv=False)
        if sv[-1] > RANK_RTOL * sv[0]:
            return
        deg = ", ".join(f"delta_{i + 1} = {math.degrees(d):g} deg" for i, d in enumerate(self.delta_rad))
        cot = cos_d / sin_d
        if np.ptp(cot) <= RANK_RTOL * (1.0 + np.abs(cot).max()):
            raise GeometryError(
                f"rank(K) < 3: the roller angles are all equal ({deg}), so a translation along the "
                f"common roller axis turns no wheel; give the wheels different roller angles")
        # Concurrent roller-axis lines: (a_i - Px) cos d_i + (b_i - Py) sin d_i = 0 for all i.
        A = np.column_stack([cos_d, sin_d])
        rhs = self.a_m * cos_d + self.b_m * sin_d
        P, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        pos = ", ".join(f"(a_{i + 1}, b_{i + 1}) = ({a:g}, {b:g}) m"
                        for i, (a, b) in enumerate(zip(self.a_m, self.b_m)))
        raise GeometryError(
            f"rank(K) < 3: with {deg} and wheel positions {pos}, the four roller axes pass through "
            f"the one point ({P[0]:.6g}, {P[1]:.6g}) m of the body frame, so a rotation about it turns "
            f"no wheel; move a wheel (a_i, b_i) or change a roller angle delta_i")

    @classmethod
    def from_dimensions(cls, l1_m: float, l2_m: float, d1_m: float, d2_m: float,
                        delta_rad: Sequence[float], R_m: float, **kwargs) -> "Robot":
        """Thesis Fig. 2.3 dimensions: wheels at ``(l1, d1), (l1, -d2), (-l2, d1), (-l2, -d2)``.

        ``kwargs`` are the remaining ``Robot`` attributes. Raises ``GeometryError`` as ``Robot``.
        """
        l1 = _finite("l1_m", l1_m)
        l2 = _finite("l2_m", l2_m)
        d1 = _finite("d1_m", d1_m)
        d2 = _finite("d2_m", d2_m)
        return cls(a_m=[l1, l1, -l2, -l2], b_m=[d1, -d2, d1, -d2], delta_rad=delta_rad, R_m=R_m, **kwargs)

    @classmethod
    def from_wheel_positions(cls, a_m: Sequence[float], b_m: Sequence[float],
                             delta_rad: Sequence[float], R_m: float, **kwargs) -> "Robot":
        """Four explicit wheel positions ``(a_i, b_i)`` relative to G. Raises as ``Robot``."""
        return cls(a_m=a_m, b_m=b_m, delta_rad=delta_rad, R_m=R_m, **kwargs)

    def replace(self, **changes) -> "Robot":
        """A copy with some attributes changed, validated again."""
        return dataclasses.replace(self, **changes)

    def shifted_centre_of_mass(self, dx_m: float, dy_m: float) -> "Robot":
        """The same robot with G moved by ``(dx, dy)`` in the body frame (wheels stay put)."""
        return self.replace(a_m=self.a_m - _finite("dx_m", dx_m), b_m=self.b_m - _finite("dy_m", dy_m))

    # ---- derived quantities -------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """Body-frame inverse-kinematics matrix, ``phi_dot = K nu`` [rad/m, rad/m, 1], (4, 3)."""
        return self._K

    @property
    def m_total_kg(self) -> float:
        """``m = m_G + 4 m_w`` [kg]."""
        return self.m_G_kg + 4.0 * self.m_w_kg

    @functools.cached_property
    def first_moment_kg_m(self) -> np.ndarray:
        """``c = m_w sum_i (a_i, b_i)`` [kg m], the wheels' first moment of mass about G."""
        return _frozen(self.m_w_kg * np.array([self.a_m.sum(), self.b_m.sum()]))

    @property
    def I_z_kg_m2(self) -> float:
        """``I_z = J_Gzz + 4 J_w22 + m_w sum_i (a_i^2 + b_i^2)`` [kg m^2], about G."""
        return float(self.J_Gzz_kg_m2 + 4.0 * self.J_w22_kg_m2
                     + self.m_w_kg * np.sum(self.a_m ** 2 + self.b_m ** 2))

    @functools.cached_property
    def mass_matrix_body(self) -> np.ndarray:
        """Body-frame mass matrix ``M_b`` of ``M_b nu_dot + h(nu) = K^T M`` (3, 3)."""
        c = self.first_moment_kg_m
        zc = np.array([-c[1], c[0]])
        m = self.m_total_kg
        Mb = np.array([[m, 0.0, zc[0]], [0.0, m, zc[1]], [zc[0], zc[1], self.I_z_kg_m2]])
        return _frozen(Mb + self.J_w33_kg_m2 * self._K.T @ self._K)

    @functools.cached_property
    def mass_matrix_body_inv(self) -> np.ndarray:
        """``M_b^-1`` (3, 3)."""
        return _frozen(np.linalg.inv(self.mass_matrix_body))

    @functools.cached_property
    def K_pinv(self) -> np.ndarray:
        """``K^+ = (K^T K)^-1 K^T`` (3, 4): least-squares forward kinematics."""
        return _frozen(np.linalg.solve(self._K.T @ self._K, self._K.T))

    @functools.cached_property
    def left_null_vector(self) -> np.ndarray:
        """Unit ``n`` (4,) with ``K^T n = 0``; its first component with ``|n_i| > 1e-6`` is positive."""
        u, _, _ = np.linalg.svd(self._K, full_matrices=True)
        n = u[:, 3].copy()
        if n[np.argmax(np.abs(n) > 1e-6)] < 0:
            n = -n
        return _frozen(n)

    @functools.cached_property
    def min_energy_allocation(self) -> np.ndarray:
        """``K (K^T K)^-1`` (4, 3): minimum-energy torques ``M* = K (K^T K)^-1 F_b``."""
        return _frozen(self._K @ np.linalg.inv(self._K.T @ self._K))

    @functools.cached_property
    def cu_n_m_per_v(self) -> float:
        """Wheel torque per volt ``C_u`` including the gearbox [N m/V]. Needs a motor."""
        return motor_constants(self._need_motor(), self.gear_ratio)[0]

    @functools.cached_property
    def cv_n_m_s_per_rad(self) -> float:
        """Wheel torque lost per wheel rate ``C_v`` including the gearbox [N m s/rad]. Needs a motor."""
        return motor_constants(self._need_motor(), self.gear_ratio)[1]

    def _need_motor(self) -> Motor:
        if self.motor is None:
            raise GeometryError(f"robot {self.name} has no motor: voltages need a motor (motor=None)")
        return self.motor

    @property
    def l1_l2_d1_d2_m(self) -> tuple[float, float, float, float] | None:
        """The thesis dimensions if the wheels form the Fig. 2.3 rectangle, else None."""
        a, b = self.a_m, self.b_m
        if a[0] == a[1] and a[2] == a[3] and b[0] == b[2] and b[1] == b[3]:
            return float(a[0]), float(-a[2]), float(b[0]), float(-b[1])
        return None
