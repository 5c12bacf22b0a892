"""Simulation: the open-loop check, kinematic simulation, the integrators, refusals."""

import math

import numpy as np
import pytest

from mecanum.model import (InputError, circle, figure_eight, initial_state, inverse_kinematics_world, line,
                           open_loop_torques, open_loop_voltages, rk4, simulate_dynamic, simulate_kinematic,
                           wheel_angles_along, world_to_body)
from mecanum.model.testing import random_robot
from mecanum.profiles import load_robot

T_END = 10.0
POS_TOL_M = 1e-6
ANG_TOL_RAD = 1e-6


def open_loop_error(robot, traj, method, **kw):
    t = np.linspace(0.0, T_END, 1001)
    res = simulate_dynamic(robot, t, initial_state(traj), voltages=open_loop_voltages(robot, traj),
                           method=method, **kw)
    ref = traj(t)
    pos = float(np.abs(res.pose[:, :2] - ref.pose[:, :2]).max())
    ang = float(np.abs(res.pose[:, 2] - ref.pose[:, 2]).max())
    return pos, ang, res, ref


def robots():
    kit = load_robot("kit-100mm")                       # G 10 mm behind the wheel rectangle's centre
    thesis = load_robot("thesis-sim").shifted_centre_of_mass(0.02, -0.01)
    return {"kit-100mm": kit, "thesis-sim off-centre": thesis}


@pytest.mark.parametrize("name", ["kit-100mm", "thesis-sim off-centre"])
def test_open_loop_voltages_reproduce_figure_eight_solve_ivp(name):
    robot = robots()[name]
    assert np.abs(robot.first_moment_kg_m).max() > 0       # G really is off-centre
    traj = figure_eight(1.0, 0.6, T_END, heading="tangent")
    pos, ang, res, ref = open_loop_error(robot, traj, "DOP853", rtol=1e-12, atol=1e-12)
    assert pos < POS_TOL_M and ang < ANG_TOL_RAD, (pos, ang)
    # the wheels turned exactly as inverse kinematics says
    phi_ref = wheel_angles_along(robot, traj, res.t_s, method="DOP853")
    assert np.abs(res.phi_rad - phi_ref).max() < 1e-6


def test_open_loop_voltages_reproduce_trajectory_rk4():
    robot = robots()["kit-100mm"]
    traj = figure_eight(1.2, 0.8, T_END, heading="sinusoid", psi_amplitude_rad=1.0)
    pos, ang, *_ = open_loop_error(robot, traj, "rk4", substeps=2)
    assert pos < POS_TOL_M and ang < ANG_TOL_RAD, (pos, ang)


def test_open_loop_fails_with_the_wrong_physics():
    """The check is sensitive: voltages computed for a robot whose G is centred do not
    reproduce the trajectory on the real (off-centre) robot."""
    robot = robots()["thesis-sim off-centre"]
    wrong = load_robot("thesis-sim")
    traj = figure_eight(1.0, 0.6, T_END, heading="tangent")
    t = np.linspace(0.0, T_END, 201)
    res = simulate_dynamic(robot, t, initial_state(traj), voltages=open_loop_voltages(wrong, traj),
                           method="DOP853", rtol=1e-10, atol=1e-12)
    assert np.abs(res.pose[:, :2] - traj(t).pose[:, :2]).max() > 1e3 * POS_TOL_M


def test_open_loop_torques_on_random_geometry():
    rng = np.random.default_rng(31)
    robot = random_robot(rng)
    traj = circle((0.2, -0.1), 0.5, 5.0, heading="free", psi0_rad=0.3, psi_rate_rad_s=0.4)
    t = np.linspace(0, 5.0, 501)
    res = simulate_dynamic(robot, t, initial_state(traj), torques=open_loop_torques(robot, traj),
                           method="DOP853", rtol=1e-12, atol=1e-12)
    ref = traj(t)
    assert np.abs(res.pose - ref.pose).max() < 1e-7
    np.testing.assert_allclose(res.nu, world_to_body(ref.pose[:, 2], ref.velocity), atol=1e-7)


def test_kinematic_simulation_of_constant_wheel_rates_is_an_arc():
    r = load_robot("kit-100mm")
    nu = np.array([0.3, -0.2, 0.7])
    rates = r.K @ nu
    t = np.linspace(0, 4.0, 401)
    pose0 = np.array([1.0, 2.0, 0.5])
    w = nu[2]
    # closed form: body velocity constant, heading psi0 + w t
    psi = pose0[2] + w * t
    vx, vy = nu[0], nu[1]
    x = pose0[0] + (vx * (np.sin(psi) - np.sin(pose0[2])) + vy * (np.cos(psi) - np.cos(pose0[2]))) / w
    y = pose0[1] + (-vx * (np.cos(psi) - np.cos(pose0[2])) + vy * (np.sin(psi) - np.sin(pose0[2]))) / w
    for method, kw, tol in (("rk4", {}, 1e-9), ("RK45", dict(rtol=1e-12, atol=1e-13), 1e-10)):
        res = simulate_kinematic(r, lambda _t: rates, t, pose0, method=method, **kw)
        assert np.abs(res.pose[:, 0] - x).max() < tol
        assert np.abs(res.pose[:, 1] - y).max() < tol
        assert np.abs(res.pose[:, 2] - psi).max() < tol
        np.testing.assert_allclose(res.phi_rad, np.outer(t, rates), atol=tol * 100)
        assert np.abs(res.residual_rad_s).max() < 1e-12


def test_kinematic_simulation_from_three_wheels_follows_a_trajectory():
    """Thesis 2.2 style: the rates of wheels 1-3 from inverse kinematics drive the robot
    along the trajectory; wheel 4's implied rate is the inverse-kinematics one."""
    r = load_robot("thesis-sim")
    traj = figure_eight(0.5, 0.4, 8.0, heading="sinusoid", psi_amplitude_rad=0.8)

    def rates(t):
        s = traj(t)
        return inverse_kinematics_world(r, s.pose[2], s.velocity)[:3]

    t = np.linspace(0, 8.0, 801)
    res = simulate_kinematic(r, rates, t, traj(0.0).pose, known_wheels=(1, 2, 3), method="rk4", substeps=2)
    ref = traj(t)
    assert np.abs(res.pose - ref.pose).max() < 1e-8
    phi4 = np.array([inverse_kinematics_world(r, p[2], v)[3] for p, v in zip(ref.pose, ref.velocity)])
    assert np.abs(res.phi_dot_rad_s[:, 3] - phi4).max() < 1e-6


def test_wheel_angles_of_a_straight_line():
    r = load_robot("kit-100mm")
    traj = line((0, 0, 0.4), (1.0, 0.5, 0.4), 3.0)    # pure translation at fixed heading
    t = np.linspace(0, 3.0, 301)
    phi = wheel_angles_along(r, traj, t, method="rk4")
    disp = traj(t).pose - traj(0.0).pose
    expected = inverse_kinematics_world(r, 0.4, disp)  # linear in the displacement
    assert np.abs(phi - expected).max() < 1e-8


def test_rk4_is_fourth_order():
    def f(t, y):
        return np.array([y[1], -y[0]])

    errs = []
    for n in (50, 100):
        t = np.linspace(0, 5, n + 1)
        y = rk4(f, t, [1.0, 0.0])
        errs.append(abs(y[-1, 0] - math.cos(5.0)))
    assert 14.0 < errs[0] / errs[1] < 18.0


def test_rk4_batch_equals_single_runs():
    r = load_robot("kit-100mm")
    rng = np.random.default_rng(32)
    y0 = np.concatenate([rng.normal(0, 1, (3, 6)), np.zeros((3, 4))], axis=1)
    t = np.linspace(0, 1, 51)
    batch = simulate_dynamic(r, t, y0, voltages=lambda _t: np.array([1.0, -2.0, 3.0, 0.5]))
    for k in range(3):
        one = simulate_dynamic(r, t, y0[k], voltages=lambda _t: np.array([1.0, -2.0, 3.0, 0.5]))
        np.testing.assert_allclose(batch.pose[:, k], one.pose, atol=1e-13)


def test_simulation_refusals():
    r = load_robot("kit-100mm")
    t = np.linspace(0, 1, 11)
    y0 = np.zeros(10)
    with pytest.raises(InputError, match=r"give exactly one of torques\(t\) or voltages\(t\)"):
        simulate_dynamic(r, t, y0)
    with pytest.raises(InputError, match=r"give exactly one of torques\(t\) or voltages\(t\)"):
        simulate_dynamic(r, t, y0, torques=lambda _t: np.zeros(4), voltages=lambda _t: np.zeros(4))
    with pytest.raises(InputError, match=r"state0 must have 10 entries"):
        simulate_dynamic(r, t, np.zeros(6), torques=lambda _t: np.zeros(4))
    with pytest.raises(InputError, match=r"torques\(t\) must return 4 torques"):
        simulate_dynamic(r, t, y0, torques=lambda _t: np.zeros(3))
    with pytest.raises(InputError, match=r"t_s must be finite and strictly increasing"):
        simulate_dynamic(r, t[::-1], y0, torques=lambda _t: np.zeros(4))
    with pytest.raises(InputError, match=r"t_s must be a 1-D array of at least 2 times"):
        simulate_dynamic(r, [0.0], y0, torques=lambda _t: np.zeros(4))
    with pytest.raises(InputError, match=r"substeps = 0 must be an integer >= 1"):
        rk4(lambda t, y: y, t, [1.0], substeps=0)
    with pytest.raises(InputError, match=r"solve_ivp integrates one state at a time"):
        simulate_dynamic(r, t, np.zeros((2, 10)), torques=lambda _t: np.zeros(4), method="RK45")
    with pytest.raises(InputError, match=r"wheel_rates\(t\) must return 3 rates \(wheels \(1, 2, 4\)\)"):
        simulate_kinematic(r, lambda _t: np.zeros(4), t, known_wheels=(1, 2, 4))
    with pytest.raises(InputError, match=r"wheel_rates\(t\) must return 4 rates"):
        simulate_kinematic(r, lambda _t: np.zeros(3), t)
    nomotor = r.replace(motor=None)
    from mecanum.model import GeometryError
    with pytest.raises(GeometryError, match=r"has no motor"):
        simulate_dynamic(nomotor, t, y0, voltages=lambda _t: np.zeros(4))
