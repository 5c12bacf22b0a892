"""DC motor law at the wheel: ``M = C_u U - C_v phi_dot``.

A permanent-magnet DC motor with armature resistance ``R_a``, torque constant
``k_t`` and back-EMF constant ``k_e`` gives ``M_motor = (k_t/R_a) U - (k_t k_e/R_a) omega``:
a straight line in the (speed, torque) plane at fixed voltage. Two datasheet points
at the nominal voltage ``U_n`` fix it: the stall torque ``M_stall`` at ``omega = 0`` and the
nominal torque ``M_n`` at the nominal speed ``omega_n``:

    C_u,motor = M_stall / U_n                    [N m / V]
    C_v,motor = (M_stall - M_n) / omega_n        [N m s / rad]

Through a gearbox of ratio ``N`` (motor turns per wheel turn) and efficiency 1 the wheel
sees ``M = N M_motor`` and ``omega = N phi_dot``, hence

    C_u = N M_stall / U_n,    C_v = N^2 (M_stall - M_n) / omega_n.

For the Maxon DC-Max 16 S of thesis section 2.5 this gives ``C_u = 1.75e-3 N m/V`` and
``C_v = 1.2747e-5 N m s/rad``; the thesis prints ``1.75 N/V`` and ``0.013 N s``, which are the
same digits in mN m and with the wrong units (see docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import MotorError

__all__ = ["Motor", "motor_constants"]


def _positive(name: str, value: float, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise MotorError(f"motor parameter {name} = {value!r} is not a number") from exc
    if not math.isfinite(v):
        raise MotorError(f"motor parameter {name} = {v} is not finite")
    if v <= 0.0:
        raise MotorError(f"motor parameter {name} = {v} {unit} must be > 0")
    return v


@dataclass(frozen=True)
class Motor:
    """Datasheet values of one DC motor, in SI units at the motor shaft.

    Attributes:
        name: identifier (the profile file's ``name``).
        U_n_v: nominal voltage [V].
        M_n_n_m: nominal (rated continuous) torque [N m].
        omega_n_rad_s: speed at the nominal torque and voltage [rad/s].
        M_stall_n_m: stall (starting) torque at the nominal voltage [N m].

    Raises:
        MotorError: a value is not finite or not positive, or ``M_stall <= M_n``
            (the speed-torque line would not fall with speed).
    """

    name: str
    U_n_v: float
    M_n_n_m: float
    omega_n_rad_s: float
    M_stall_n_m: float

    def __post_init__(self) -> None:
        for field, unit in (("U_n_v", "V"), ("M_n_n_m", "N m"),
                            ("omega_n_rad_s", "rad/s"), ("M_stall_n_m", "N m")):
            object.__setattr__(self, field, _positive(field, getattr(self, field), unit))
        if self.M_stall_n_m <= self.M_n_n_m:
            raise MotorError(
                f"motor {self.name}: stall torque M_stall_n_m = {self.M_stall_n_m} N m must exceed "
                f"the nominal torque M_n_n_m = {self.M_n_n_m} N m (otherwise C_v <= 0)")

    @property
    def cu_motor_n_m_per_v(self) -> float:
        """Torque per volt at the motor shaft, ``M_stall / U_n`` [N m/V]."""
        return self.M_stall_n_m / self.U_n_v

    @property
    def cv_motor_n_m_s_per_rad(self) -> float:
        """Torque lost per unit shaft speed, ``(M_stall - M_n) / omega_n`` [N m s/rad]."""
        return (self.M_stall_n_m - self.M_n_n_m) / self.omega_n_rad_s

    @property
    def no_load_speed_rad_s(self) -> float:
        """Shaft speed at ``U_n`` with no load, ``C_u U_n / C_v`` [rad/s]."""
        return self.cu_motor_n_m_per_v * self.U_n_v / self.cv_motor_n_m_s_per_rad


def motor_constants(motor: Motor, gear_ratio: float) -> tuple[float, float]:
    """Return ``(C_u [N m/V], C_v [N m s/rad])`` at the wheel through a gearbox of ``gear_ratio``.

    Raises:
        MotorError: ``gear_ratio`` is not finite and positive.
    """
    n = _positive("gear_ratio", gear_ratio, "(motor turns per wheel turn)")
    return n * motor.cu_motor_n_m_per_v, n * n * motor.cv_motor_n_m_s_per_rad


def wheel_torque(cu_n_m_per_v: np.ndarray | float, cv_n_m_s_per_rad: np.ndarray | float,
                 voltage_v: np.ndarray, rate_rad_s: np.ndarray) -> np.ndarray:
    """Motor law at the wheel, ``M = C_u U - C_v phi_dot``, broadcast over arrays [N m]."""
    return np.asarray(cu_n_m_per_v) * np.asarray(voltage_v) - np.asarray(cv_n_m_s_per_rad) * np.asarray(rate_rad_s)


def voltage_for_torque(cu_n_m_per_v: np.ndarray | float, cv_n_m_s_per_rad: np.ndarray | float,
                       torque_n_m: np.ndarray, rate_rad_s: np.ndarray) -> np.ndarray:
    """Inverse motor law, ``U = (M + C_v phi_dot) / C_u``, broadcast over arrays [V]."""
    return (np.asarray(torque_n_m) + np.asarray(cv_n_m_s_per_rad) * np.asarray(rate_rad_s)) / np.asarray(cu_n_m_per_v)


__all__ += ["wheel_torque", "voltage_for_torque"]
