"""Shared pieces of the firmware-against-model tests: robots, the envelope, encodings."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from mecanum.fw import core as fwcore
from mecanum.fw import params as fwp
from mecanum.model.geometry import Robot
from mecanum.fw.vectors import thesis_solid_wheels
from mecanum.profiles import load_robot

CORE = fwcore.load()
FFI, LIB = CORE.ffi, CORE.lib

# ---- the operating envelope (issue: body speed 3 m/s, yaw rate 10 rad/s, any heading,
# positions up to 1 km; accelerations are not bounded there, these are generous for a robot)
SPEED_MAX_M_S = 3.0
YAW_RATE_MAX_RAD_S = 10.0
POS_MAX_M = 1000.0
ACC_MAX_M_S2 = 5.0
YAW_ACC_MAX_RAD_S2 = 20.0

# ---- tolerances of the issue
TOL_RATE_RAD_S = 1e-4
TOL_VOLT_V = 1e-3

PROFILES = ("thesis-sim", "kit-100mm")
#: The robots of the accuracy tests: the kit profile, and the thesis robot with physical wheel
#: inertias (see thesis_solid_wheels); the thesis-sim profile itself is refused by the core.
ROBOTS = ("thesis-solid-wheels", "kit-100mm")


@dataclass(frozen=True)
class Fixture:
    """A robot as the core sees it (params, geom) and as the model sees it (robot)."""

    name: str
    params: dict
    geom: object
    robot: Robot


def fixture_from_params(name: str, params: dict) -> Fixture:
    geom = fwp.compute_geometry(CORE, params)
    return Fixture(name, params, geom, fwp.params_to_robot(CORE, params, name))


def profile_params(name: str, **overrides) -> dict:
    """Core parameters of a profile, or of one of the derived robots of ROBOTS."""
    if name == "thesis-solid-wheels":
        return fwp.robot_to_params(CORE, thesis_solid_wheels(), **overrides)
    return fwp.robot_to_params(CORE, load_robot(name), **overrides)


# ---- random geometries -------------------------------------------------------------------

def general_geometry(integer: Callable[[int, int], int], coin: Callable[[], bool]) -> dict:
    """Wheel positions and roller angles of a plausible robot with a general geometry.

    Wheels near the corners of a rectangle (each moved independently), the centre of mass
    anywhere inside; roller angles near the X pattern (when ``coin()``) or anywhere the core
    allows. ``integer(lo, hi)`` draws an int in [lo, hi] (a hypothesis draw or a numpy
    Generator), so the hypothesis strategy and the seeded robots of other tests share the
    ranges.
    """
    half_l = integer(60_000, 400_000)
    half_d = integer(60_000, 400_000)
    gx, gy = integer(-half_l // 2, half_l // 2), integer(-half_d // 2, half_d // 2)

    def jitter() -> int:
        return integer(-30_000, 30_000)

    xs = [half_l + jitter() - gx, half_l + jitter() - gx, -half_l + jitter() - gx, -half_l + jitter() - gx]
    ys = [half_d + jitter() - gy, -half_d + jitter() - gy, half_d + jitter() - gy, -half_d + jitter() - gy]
    if coin():
        base = integer(20_000, 70_000)

        def dev() -> int:
            return integer(-10_000, 10_000)

        deltas = [base + dev(), -base + dev(), -base + dev(), base + dev()]
    else:
        # |delta| in [5, 175] degrees, either sign
        deltas = [d + 5_000 if d >= 0 else d - 5_000 for d in (integer(-170_000, 170_000) for _ in range(4))]
    return {"wheel_x_um": xs, "wheel_y_um": ys, "roller_angle_mdeg": deltas}


def body_and_wheels(integer: Callable[[int, int], int]) -> dict:
    """Wheel radius, masses and inertias of a small or medium robot; ``integer`` as in
    general_geometry."""
    return {
        "wheel_radius_um": integer(20_000, 150_000),
        "mass_body_mg": integer(500_000, 60_000_000),
        "mass_wheel_mg": integer(0, 2_000_000),
        "inertia_body_gcm2": integer(1_000, 50_000_000),
        "inertia_wheel_z_gmm2": integer(0, 5_000_000),
        "inertia_wheel_spin_gmm2": integer(0, 10_000_000),
    }


@st.composite
def random_params(draw) -> dict:
    """Parameters of a plausible robot with a general geometry (general_geometry,
    body_and_wheels) and a motor in the range of small and medium robots."""

    def integer(lo: int, hi: int) -> int:
        return draw(st.integers(lo, hi))

    geometry = general_geometry(integer, lambda: draw(st.booleans()))
    # The motor is drawn through C_u = N M_stall / U_n at the wheel, from 0.0015 N m/V (about
    # the thesis's direct drive) up: U = M / C_u amplifies the torque's rounding by 1 / C_u.
    u_n = draw(st.integers(3_000, 48_000))
    gear = draw(st.integers(1_000, 100_000))
    cu = draw(st.floats(0.0015, 1.0))
    stall = max(2, min(2_000_000_000, round(cu * (u_n / 1000) / (gear / 1000) * 1e6)))
    return {
        **geometry, **body_and_wheels(integer),
        "motor_voltage_nom_mv": u_n,
        "motor_torque_stall_unm": stall,
        "motor_torque_nom_unm": draw(st.integers(1, stall - 1)),
        # Nominal speed from a wheel speed of 10..200 rad/s through the gearbox, so the drive
        # can move the robot at all.
        "motor_speed_nom_mrad_s": round(gear * draw(st.floats(10.0, 200.0))),
        "gear_ratio_milli": gear,
        "supply_limit_mv": draw(st.integers(3_000, 48_000)),
        "encoder_cpr": draw(st.integers(64, 200_000)),
        "encoder_bits": 32, "odom_integration": LIB.MEC_ODOM_MIDPOINT, "control_period_us": 1000,
        "rate_kp_uv_per_rad_s": 20000, "rate_ki_uv_per_rad": 400000, "slip_threshold_mrad_s": 0,
    }


def refusal_is_justified(code: int, params: dict) -> bool:
    """Whether a refusal of ``params`` by mec_geom_compute is one its header allows.

    MEC_ERR_GEOM_RANK needs K near rank 3 deficiency (the core inverts K^T K in fixed point,
    so "near" is allowed: condition number above 1e4); MEC_ERR_GEOM_MOTOR and
    MEC_ERR_GEOM_CONDITION need a derived quantity within a factor 2 of its documented limit
    (the core rounds its intermediates differently from the model).
    """
    try:
        robot = fwp.params_to_robot(CORE, params)
    except ValueError:
        return code != LIB.MEC_OK
    K = robot.K
    sv = np.linalg.svd(K, compute_uv=False)
    if code == LIB.MEC_ERR_GEOM_RANK:
        return sv[-1] < 1e-4 * sv[0]
    if code == LIB.MEC_ERR_GEOM_MOTOR:
        cu, cv = robot.cu_n_m_per_v, robot.cv_n_m_s_per_rad
        return max((1 / cu) / 2048, (cv / cu) / 128, cu / 128, cv / 128) > 0.5
    if code == LIB.MEC_ERR_GEOM_CONDITION:
        A = K @ np.linalg.inv(K.T @ K)
        c = robot.first_moment_kg_m
        m = robot.m_total_kg
        Mr = np.array([[m, 0, -c[1]], [0, m, c[0]], [-c[1], c[0], robot.I_z_kg_m2]])
        ff_acc = A @ Mr + robot.J_w33_kg_m2 * K
        ff_cen = A[:, :2] @ c
        # The documented limits of mec_geometry.h: |K| < 512 rad/m, |K^+| < 1, feedforward
        # entries < 16 N m per m/s^2 (ff_acc, ff_cor) and < 1 N m per (rad/s)^2 (ff_cen).
        ratios = [np.abs(K).max() / 512, np.abs(np.linalg.pinv(K)).max() / 1,
                  np.abs(ff_acc).max() / 16, robot.J_w33_kg_m2 * np.abs(K[:, :2]).max() / 16,
                  np.abs(ff_cen).max() / 1]
        return max(ratios) > 0.5
    return False


def accepted_fixture(name: str, params: dict) -> Fixture:
    """The fixture of ``params`` inside a hypothesis test, when mec_geom_compute accepts them.

    A refusal must be one the header allows (refusal_is_justified; AssertionError naming the
    code otherwise); the example is then discarded (hypothesis.assume), not passed.
    """
    code = LIB.mec_geom_compute(fwp.params_struct(CORE, params), FFI.new("mec_geom_t *"))
    if code != LIB.MEC_OK:
        assert refusal_is_justified(code, params), fwp.error_name(CORE, code)
        assume(False)
    return fixture_from_params(name, params)


def encode_vel(nu) -> object:
    p = FFI.new("mec_body_vel_t *")
    p.vx_q24_m_s, p.vy_q24_m_s, p.omega_q24_rad_s = (int(round(v * 2**24)) for v in nu)
    return p


def decode_vel(p) -> np.ndarray:
    return np.array([p.vx_q24_m_s, p.vy_q24_m_s, p.omega_q24_rad_s], dtype=float) / 2**24


def encode_acc(acc) -> object:
    p = FFI.new("mec_body_acc_t *")
    p.ax_q20_m_s2, p.ay_q20_m_s2, p.alpha_q20_rad_s2 = (int(round(v * 2**20)) for v in acc)
    return p


def decode_acc(p) -> np.ndarray:
    return np.array([p.ax_q20_m_s2, p.ay_q20_m_s2, p.alpha_q20_rad_s2], dtype=float) / 2**20


def body_states(draw_or_rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n body velocities and accelerations spread over the envelope (numpy Generator)."""
    rng = draw_or_rng
    speed = SPEED_MAX_M_S * np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(-math.pi, math.pi, n)
    w = rng.uniform(-YAW_RATE_MAX_RAD_S, YAW_RATE_MAX_RAD_S, n)
    nu = np.column_stack([speed * np.cos(ang), speed * np.sin(ang), w])
    amag = ACC_MAX_M_S2 * np.sqrt(rng.uniform(0, 1, n))
    aang = rng.uniform(-math.pi, math.pi, n)
    alpha = rng.uniform(-YAW_ACC_MAX_RAD_S2, YAW_ACC_MAX_RAD_S2, n)
    acc = np.column_stack([amag * np.cos(aang), amag * np.sin(aang), alpha])
    return nu, acc
