"""The C plant (firmware/sim/plant.c, shared build) against the Python reference model."""

from __future__ import annotations

import math
import re
from pathlib import Path

import cffi
import numpy as np
import pytest

from mecanum.model.dynamics import forward_dynamics_body
from mecanum.model.kinematics import body_to_world
from mecanum.model.motor import wheel_torque
from mecanum.model.simulate import rk4
from mecanum.model.testing import random_robot

ROOT = Path(__file__).resolve().parents[2]
HEADER = ROOT / "firmware" / "sim" / "plant.h"
LIB = ROOT / "build" / "sitl" / "libmecplant.so"


def _cdef() -> str:
    """The declarations of plant.h itself (comments, preprocessor lines and the C++ guard
    removed), so that the test cannot drift from the header."""
    text = HEADER.read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


@pytest.fixture(scope="module")
def plant():
    assert LIB.is_file(), f"{LIB} is missing: build it with 'make sitl-plant'"
    ffi = cffi.FFI()
    ffi.cdef(_cdef())
    return ffi, ffi.dlopen(str(LIB))


def _config(ffi, robot, dt_s=1e-3, cpr=2048.0, bits=16, noise=0.0, seed=1):
    c = ffi.new("plant_config_t *")
    for i in range(4):
        c.a_m[i], c.b_m[i], c.delta_rad[i] = robot.a_m[i], robot.b_m[i], robot.delta_rad[i]
    c.R_m = robot.R_m
    c.m_G_kg, c.m_w_kg = robot.m_G_kg, robot.m_w_kg
    c.J_Gzz_kg_m2, c.J_w22_kg_m2, c.J_w33_kg_m2 = robot.J_Gzz_kg_m2, robot.J_w22_kg_m2, robot.J_w33_kg_m2
    c.cu_n_m_per_v, c.cv_n_m_s_per_rad = robot.cu_n_m_per_v, robot.cv_n_m_s_per_rad
    c.supply_v = robot.supply_voltage_limit_v
    c.counts_per_rev, c.encoder_gear, c.counter_bits = cpr, 1.0, bits
    c.count_noise, c.seed = noise, seed
    c.dt_s, c.substeps = dt_s, 1
    return c


def _new(ffi, lib, cfg):
    p = ffi.new("plant_t *")
    assert lib.plant_init(p, cfg) == lib.PLANT_OK
    return p


@pytest.mark.parametrize("seed", [3, 17])
def test_agrees_with_reference_model_over_10_s(plant, seed):
    ffi, lib = plant
    rng = np.random.default_rng(seed)
    robot = random_robot(rng)
    dt = 1e-3
    p = _new(ffi, lib, _config(ffi, robot, dt))
    supply = robot.supply_voltage_limit_v
    amp = rng.uniform(0.3, 1.3, 4) * supply   # above 1: the supply limit clamps part of the time
    freq = rng.uniform(0.1, 1.0, 4)
    phase = rng.uniform(0, 2 * np.pi, 4)
    K, cu, cv = robot.K, robot.cu_n_m_per_v, robot.cv_n_m_s_per_rad

    def f(u):
        def rhs(_t, y):
            nu = y[3:6]
            torque = wheel_torque(cu, cv, u, K @ nu)
            return np.concatenate([body_to_world(y[2], nu), forward_dynamics_body(robot, nu, torque), K @ nu])
        return rhs

    y = np.zeros(10)
    volt = ffi.new("double[4]")
    worst = 0.0
    for k in range(10000):
        u = amp * np.sin(2 * np.pi * freq * k * dt + phase)
        for i in range(4):
            volt[i] = u[i]
        assert lib.plant_step(p, volt) == lib.PLANT_OK
        y = rk4(f(np.clip(u, -supply, supply)), [k * dt, (k + 1) * dt], y)[-1]
        c_state = np.array([p.state[i] for i in range(10)])
        worst = max(worst, float(np.max(np.abs(c_state - y) / np.maximum(1.0, np.abs(y)))))
    assert np.max(np.abs(y[3:6])) > 0.05, "the run must actually move"
    assert worst <= 1e-9, worst


def test_encoder_counts_wrap_and_gearing(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(5))
    for bits, gear in ((16, 1.0), (32, 3.5)):
        cfg = _config(ffi, robot, cpr=1000.0, bits=bits)
        cfg.encoder_gear = gear
        p = _new(ffi, lib, cfg)
        # a quarter of a count away from every boundary, so rounding cannot decide
        phi = [2 * math.pi * t / (1000.0 * gear) for t in (70123.25, -0.75, 1e9 + 0.25, -65500.5)]
        assert lib.plant_set_state(p, ffi.NULL, ffi.NULL, phi) == lib.PLANT_OK
        counts = ffi.new("uint32_t[4]")
        lib.plant_counts(p, counts)
        for i in range(4):
            expected = math.floor(phi[i] * 1000.0 * gear / (2 * math.pi)) % (1 << bits)
            assert counts[i] == expected


def test_count_noise_is_seeded(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(6))
    draws = []
    for seed in (11, 11, 12):
        p = _new(ffi, lib, _config(ffi, robot, bits=32, noise=2.0, seed=seed))
        lib.plant_set_state(p, ffi.NULL, ffi.NULL, [2 * math.pi * 10.0] * 4)  # 20480 counts exactly
        counts = ffi.new("uint32_t[4]")
        seq = []
        for _ in range(500):
            lib.plant_counts(p, counts)
            seq.extend(int(counts[i]) - 20480 for i in range(4))
        draws.append(np.array(seq))
    assert np.array_equal(draws[0], draws[1])
    assert not np.array_equal(draws[0], draws[2])
    assert abs(draws[0].mean()) < 0.3 and 1.7 < draws[0].std() < 2.3


def test_refusals(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(8))
    p = ffi.new("plant_t *")
    assert lib.plant_init(ffi.NULL, _config(ffi, robot)) == lib.PLANT_ERR_NULL
    cases = [
        ("R_m", 0.0, lib.PLANT_ERR_GEOMETRY),
        ("m_G_kg", -1.0, lib.PLANT_ERR_MASS),
        ("J_w33_kg_m2", float("nan"), lib.PLANT_ERR_MASS),
        ("cu_n_m_per_v", 0.0, lib.PLANT_ERR_MOTOR),
        ("supply_v", 0.0, lib.PLANT_ERR_MOTOR),
        ("counts_per_rev", 0.0, lib.PLANT_ERR_ENCODER),
        ("counter_bits", 24, lib.PLANT_ERR_ENCODER),
        ("dt_s", 0.0, lib.PLANT_ERR_STEP),
        ("substeps", 0, lib.PLANT_ERR_STEP),
        ("count_noise", -1.0, lib.PLANT_ERR_STEP),
    ]
    for field, value, code in cases:
        cfg = _config(ffi, robot)
        setattr(cfg, field, value)
        assert lib.plant_init(p, cfg) == code, field
    cfg = _config(ffi, robot)
    for i in range(4):
        cfg.delta_rad[i] = math.radians(45.0)   # equal roller angles: rank(K) < 3
    assert lib.plant_init(p, cfg) == lib.PLANT_ERR_GEOMETRY
    cfg = _config(ffi, robot)
    cfg.delta_rad[2] = 0.0                      # roller parallel to the wheel's motion
    assert lib.plant_init(p, cfg) == lib.PLANT_ERR_GEOMETRY
    p = _new(ffi, lib, _config(ffi, robot))
    before = [p.state[i] for i in range(10)]
    assert lib.plant_step(p, [1.0, float("nan"), 0.0, 0.0]) == lib.PLANT_ERR_INPUT
    assert lib.plant_step(p, [1.0, float("inf"), 0.0, 0.0]) == lib.PLANT_ERR_INPUT
    assert [p.state[i] for i in range(10)] == before and p.steps == 0


def test_traction_limit_never_reached_changes_nothing(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(21))
    free = _new(ffi, lib, _config(ffi, robot))
    cfg = _config(ffi, robot)
    cfg.traction_n = 1e9
    held = _new(ffi, lib, cfg)
    for k in range(2000):
        u = [robot.supply_voltage_limit_v * math.sin(0.003 * k + i) for i in range(4)]
        lib.plant_step(free, u)
        lib.plant_step(held, u)
    assert [free.state[i] for i in range(14)] == [held.state[i] for i in range(14)]
    assert held.slip_steps == 0


def test_slipping_wheels_transmit_the_traction_limit(plant):
    """Symmetric robot (c = 0), all four wheels driven forward at full voltage from rest with a
    traction limit far below the stall force: every wheel slips, and the body accelerates at
    exactly 4 F |sin delta| / m (the friction force of each contact along its roller
    constraint), straight ahead; the wheels spin up faster than the body explains."""
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(4), symmetric=True)
    supply = robot.supply_voltage_limit_v
    stall_force = robot.cu_n_m_per_v * supply / (robot.R_m * math.sin(math.radians(45)))
    cfg = _config(ffi, robot)
    cfg.traction_n = 0.05 * stall_force
    p = _new(ffi, lib, cfg)
    steps = 200
    for _ in range(steps):
        assert lib.plant_step(p, [supply] * 4) == lib.PLANT_OK
    # the friction force's sign along w_i = (sin delta_i, ...) is that of sin delta_i: forward
    assert [p.slipping[i] for i in range(4)] == [int(np.sign(math.sin(d))) for d in robot.delta_rad]
    assert p.slip_steps == 4 * steps
    m = robot.m_G_kg + 4 * robot.m_w_kg
    expected_vx = 4 * cfg.traction_n * math.sin(math.radians(45)) / m * steps * cfg.dt_s
    assert abs(p.state[3] - expected_vx) <= 1e-9 * max(1.0, expected_vx)
    assert abs(p.state[4]) < 1e-12 and abs(p.state[5]) < 1e-12
    rates = ffi.new("double[4]")
    lib.plant_wheel_rates(p, rates)
    assert all(rates[i] > 2 * p.state[3] / robot.R_m for i in range(4))
    # voltage off: the wheels slow down until they roll with the body again, then stick
    for _ in range(3000):
        lib.plant_step(p, [0.0] * 4)
    assert all(p.slipping[i] == 0 for i in range(4))
    lib.plant_wheel_rates(p, rates)
    knu = [sum(robot.K[i][j] * p.state[3 + j] for j in range(3)) for i in range(4)]
    assert max(abs(rates[i] - knu[i]) for i in range(4)) < 1e-12


def test_traction_needs_wheel_inertia(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(9))
    cfg = _config(ffi, robot)
    cfg.traction_n = 5.0
    cfg.J_w33_kg_m2 = 0.0
    assert lib.plant_init(ffi.new("plant_t *"), cfg) == lib.PLANT_ERR_MASS
    cfg = _config(ffi, robot)
    cfg.traction_n = -1.0
    assert lib.plant_init(ffi.new("plant_t *"), cfg) == lib.PLANT_ERR_STEP


# ---- trailer ----------------------------------------------------------------------------------

def _trailer_config(ffi, robot, dt_s, length_m, hitch_m=(0.0, 0.0)):
    c = _config(ffi, robot, dt_s)
    c.trailer_enable, c.trailer_length_m = 1, length_m
    c.hitch_x_m, c.hitch_y_m = hitch_m
    return c


def _steady_voltages(robot, nu):
    """Voltages under which body velocity nu is an equilibrium of M_b nu_dot = K^T M - h(nu):
    the robot then moves on an exact circle (or line), so both sides see the same robot motion."""
    K, cu, cv = robot.K, robot.cu_n_m_per_v, robot.cv_n_m_s_per_rad
    m = robot.m_G_kg + 4 * robot.m_w_kg
    cx, cy = robot.m_w_kg * np.sum(robot.a_m), robot.m_w_kg * np.sum(robot.b_m)
    vx, vy, w = nu
    h = np.array([-m * w * vy - w * w * cx, m * w * vx - w * w * cy, w * (cx * vx + cy * vy)])
    u, *_ = np.linalg.lstsq(cu * K.T, h + cv * K.T @ K @ nu, rcond=None)
    return u


@pytest.mark.parametrize("nu, hitch0_deg", [((0.4, 0.0, 0.0), 50.0), ((0.3, 0.1, 0.5), -20.0)],
                         ids=["straight-pull", "turn"])
def test_trailer_agrees_with_reference_model_over_10_s(plant, nu, hitch0_deg):
    """Scenario 2 of mecanum.model.trailer (conventional trailer, fixed rod, alpha = 0, rod to G)
    driven by the robot's wheels 1-3 at the rates of the C plant's (exactly steady) motion: both
    integrate the same ODE with RK4 at the same step, so pose, trailer heading and trailer centre
    agree to rounding (1e-9 over 10 s)."""
    from mecanum.model.trailer import Scenario, Trailer, TrailerSystem

    ffi, lib = plant
    robot = random_robot(np.random.default_rng(5))
    dt, length = 1e-2, 0.6
    nu = np.asarray(nu)
    volt = _steady_voltages(robot, nu)
    assert np.all(np.abs(volt) < robot.supply_voltage_limit_v)
    p = _new(ffi, lib, _trailer_config(ffi, robot, dt, length))
    psi0, theta0 = 0.3, 0.3 + math.radians(hitch0_deg)
    assert lib.plant_set_state(p, [0.1, -0.2, psi0], list(nu), ffi.NULL) == lib.PLANT_OK
    assert lib.plant_set_trailer(p, theta0) == lib.PLANT_OK
    dy = ffi.new("double[14]")
    assert lib.plant_derivative(p, p.state, list(volt), dy) == lib.PLANT_OK
    assert np.max(np.abs(list(dy)[3:6])) < 1e-12      # the motion is an equilibrium
    n = int(round(10.0 / dt))
    theta, hitch, centre = ffi.new("double *"), ffi.new("double *"), ffi.new("double[2]")
    c_rows = []
    for _ in range(n):
        assert lib.plant_step(p, list(volt)) == lib.PLANT_OK
        assert lib.plant_trailer_state(p, theta, hitch, centre) == lib.PLANT_OK
        c_rows.append([p.state[0], p.state[1], p.state[2], theta[0], centre[0], centre[1]])
    c_rows = np.array(c_rows)

    system = TrailerSystem(Scenario.CONVENTIONAL_FIXED, Trailer(length, 0.25, 0.08), robot)
    rates = robot.K @ nu
    q0 = np.zeros(len(system.coordinates))
    q0[:4] = (0.1, -0.2, psi0, theta0)
    traj = system.simulate(q0, {w: (lambda _t, r=rates[w - 1]: r) for w in (1, 2, 3)}, 10.0, dt)
    ref = np.column_stack([traj.q[1:, :4], traj.trailer_xy_m[1:]])
    assert np.max(np.abs(c_rows - ref)) < 1e-9
    # the reference's hitch angle, and a motion that really swings the trailer
    hitch_ref = traj.hitch_angle_rad()[-1]
    assert abs(hitch[0] - hitch_ref) < 1e-9
    assert np.ptp(c_rows[:, 3] - c_rows[:, 2]) > 0.3


def test_trailer_changes_nothing_on_the_robot_and_keeps_its_axle_constraint(plant):
    """No force feedback: the robot's state is bit for bit that of a plant without a trailer.
    With the hitch off G, the trailer centre's finite-difference velocity stays along the trailer
    (no side slip) to the central difference's O(h^2) and the rod keeps its length."""
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(11))
    dt, length, hitch = 1e-3, 0.5, (-0.3, 0.05)
    bare = _new(ffi, lib, _config(ffi, robot, dt))
    towed = _new(ffi, lib, _trailer_config(ffi, robot, dt, length, hitch))
    supply = robot.supply_voltage_limit_v
    centre = ffi.new("double[2]")
    theta = ffi.new("double *")
    ts, thetas, robot_states = [], [], []
    for k in range(3000):
        t = k * dt
        u = [supply * 0.8 * math.sin(2 * math.pi * (0.3 + 0.2 * i) * t + i) for i in range(4)]
        lib.plant_step(bare, u)
        lib.plant_step(towed, u)
        assert list(bare.state) == list(towed.state)
        lib.plant_trailer_state(towed, theta, ffi.NULL, centre)
        ts.append([centre[0], centre[1]])
        thetas.append(theta[0])
        robot_states.append(list(towed.state)[:3])
    T, th, g = np.array(ts), np.array(thetas), np.array(robot_states)
    v = (T[2:] - T[:-2]) / (2 * dt)
    side = -np.sin(th[1:-1]) * v[:, 0] + np.cos(th[1:-1]) * v[:, 1]
    speed = np.hypot(v[:, 0], v[:, 1])
    assert speed.max() > 0.1 and np.ptp(th) > 0.1
    assert np.max(np.abs(side)) < 1e-4
    hx = g[:, 0] + np.cos(g[:, 2]) * hitch[0] - np.sin(g[:, 2]) * hitch[1]
    hy = g[:, 1] + np.sin(g[:, 2]) * hitch[0] + np.cos(g[:, 2]) * hitch[1]
    assert np.max(np.abs(np.hypot(hx - T[:, 0], hy - T[:, 1]) - length)) < 1e-12


def test_trailer_refusals(plant):
    ffi, lib = plant
    robot = random_robot(np.random.default_rng(2))
    p = ffi.new("plant_t *")
    for field, value in [("trailer_length_m", 0.0), ("trailer_length_m", -1.0),
                         ("trailer_length_m", float("nan")), ("hitch_x_m", float("inf")),
                         ("hitch_y_m", float("nan"))]:
        cfg = _trailer_config(ffi, robot, 1e-3, 0.5)
        setattr(cfg, field, value)
        assert lib.plant_init(p, cfg) == lib.PLANT_ERR_TRAILER, field
    cfg = _config(ffi, robot)
    cfg.trailer_length_m = -1.0           # ignored while the trailer is off
    bare = _new(ffi, lib, cfg)
    out = ffi.new("double *")
    assert lib.plant_trailer_state(bare, out, out, ffi.NULL) == lib.PLANT_ERR_TRAILER
    assert lib.plant_set_trailer(bare, 0.0) == lib.PLANT_ERR_TRAILER
    assert lib.plant_trailer_rate(bare, bare.state, 0.0, out) == lib.PLANT_ERR_TRAILER
    towed = _new(ffi, lib, _trailer_config(ffi, robot, 1e-3, 0.5))
    assert lib.plant_set_trailer(towed, float("nan")) == lib.PLANT_ERR_TRAILER
    assert lib.plant_set_trailer(ffi.NULL, 0.0) == lib.PLANT_ERR_NULL
    assert lib.plant_trailer_state(ffi.NULL, out, out, ffi.NULL) == lib.PLANT_ERR_NULL


def test_trailer_refusals_at_the_host_and_sitl_entries():
    """The trailer's length at the two entries that take it: the QEMU target's host-side plant
    (mecanum.hil.plant) and mecanum-sitl's --trailer."""
    import subprocess

    from mecanum.hil import HilError
    from mecanum.hil.plant import Plant
    from mecanum.sitl import binary_path

    for bad in (0.0, -0.5, float("nan"), float("inf")):
        with pytest.raises(HilError, match="trailer_length_m"):
            Plant(trailer_length_m=bad)
    with pytest.raises(HilError, match="hitch_m"):
        Plant(trailer_length_m=0.5, hitch_m=(float("nan"), 0.0))
    with pytest.raises(HilError, match="no trailer"):
        Plant().trailer_state()
    assert Plant(trailer_length_m=0.5, hitch_m=(-0.2, 0.0)).trailer_state() == (0.0, 0.0, -0.7, 0.0)
    for bad in ("0", "-1", "nan", "x"):
        out = subprocess.run([str(binary_path()), "--tcp", "0", "--udp", "0", "--trailer", bad],
                             capture_output=True, text=True, timeout=10)
        assert out.returncode == 2 and "--trailer" in out.stderr, (bad, out.stderr)
