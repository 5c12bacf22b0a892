"""Robot-trailer kinematics (thesis section 2.6) against an independent symbolic derivation.

The reference here differentiates the wheel-centre positions with sympy and projects the
velocities on the roller / rolling / axle directions; the module under test builds its rows
from hand-written Jacobians.  Every claim the thesis makes about degrees of freedom and
singular choices of known wheel rates is checked, not assumed.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest
import sympy as sp

from mecanum.model.geometry import Robot
from mecanum.model.trailer import (
    RobotWheels,
    Scenario,
    Trailer,
    TrailerError,
    TrailerSystem,
    robot_wheels,
)

D45 = math.pi / 4
THESIS_DELTAS = (D45, -D45, -D45, D45)


def thesis_robot() -> RobotWheels:
    return RobotWheels.thesis(0.1, 0.1, 0.05, 0.05, THESIS_DELTAS, 0.01)


def trailer(**kw) -> Trailer:
    args = dict(rod_length_m=0.3, half_track_m=0.12, wheel_radius_m=0.02)
    args.update(kw)
    return Trailer(**args)


# ---- the independent derivation ------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def symbolic_constraints(scenario: Scenario):
    """Rows of C(q) from positions: (q symbols, parameter symbols, sympy Matrix)."""
    x, y, psi, beta, theta, alpha = sp.symbols("x y psi beta theta alpha", real=True)
    l, p, R, Rt, d5, d6 = sp.symbols("l p R R_t delta_5 delta_6", real=True)
    a = sp.symbols("a1:5", real=True)
    b = sp.symbols("b1:5", real=True)
    dl = sp.symbols("delta1:5", real=True)
    phis = sp.symbols("phi1:7", real=True)
    fixed = scenario.fixed_joint
    q = [x, y, psi] + ([theta] if fixed else [beta, theta]) + list(phis)
    qd = sp.symbols(f"qd0:{len(q)}", real=True)
    bet = theta + alpha if fixed else beta

    def vel(pos):
        j = sp.Matrix(pos).jacobian(q)
        return j * sp.Matrix(qd)

    G = sp.Matrix([x, y])
    rot = sp.Matrix([[sp.cos(psi), -sp.sin(psi)], [sp.sin(psi), sp.cos(psi)]])
    rows = []
    for i in range(4):
        o = G + rot * sp.Matrix([a[i], b[i]])
        s = sp.Matrix([sp.sin(psi + dl[i]), -sp.cos(psi + dl[i])])
        rows.append((vel(o).T * s)[0] - R * sp.sin(dl[i]) * qd[q.index(phis[i])])
    T = G - l * sp.Matrix([sp.cos(bet), sp.sin(bet)])
    axle = sp.Matrix([-sp.sin(theta), sp.cos(theta)])
    o5, o6 = T + p * axle, T - p * axle
    e1 = sp.Matrix([sp.cos(theta), sp.sin(theta)])
    if scenario.mecanum_trailer:
        for o, d, ph in ((o5, d5, phis[4]), (o6, d6, phis[5])):
            s = sp.Matrix([sp.sin(theta + d), -sp.cos(theta + d)])
            rows.append((vel(o).T * s)[0] - Rt * sp.sin(d) * qd[q.index(ph)])
    else:
        for o, ph in ((o5, phis[4]), (o6, phis[5])):
            rows.append((vel(o).T * e1)[0] - Rt * qd[q.index(ph)])
        rows.append((vel(o5).T * axle)[0])
    C = sp.Matrix(rows).jacobian(qd)
    params = (l, p, R, Rt, d5, d6, alpha) + a + b + dl
    return q, params, C, (vel(o5), vel(o6))


@pytest.fixture(scope="module")
def symbolic():
    out = {}
    for sc in Scenario:
        q, params, C, _ = symbolic_constraints(sc)
        out[sc] = (q, params, C, sp.lambdify((q, params), C, "numpy"))
    return out


def random_case(rng, scenario):
    a = rng.uniform(-0.2, 0.2, 4)
    b = rng.uniform(-0.2, 0.2, 4)
    deltas = rng.uniform(0.3, 1.2, 4) * rng.choice([-1, 1], 4)
    robot = RobotWheels(tuple(zip(a, b)), tuple(deltas), rng.uniform(0.01, 0.05))
    tr = Trailer(
        rng.uniform(0.1, 1.0), rng.uniform(0.05, 0.3), rng.uniform(0.01, 0.05),
        rng.uniform(0.3, 1.2), -rng.uniform(0.3, 1.2), rng.uniform(-0.5, 0.5),
    )
    system = TrailerSystem(scenario, tr, robot)
    q = rng.normal(size=len(system.coordinates))
    params = (tr.rod_length_m, tr.half_track_m, robot.wheel_radius_m, tr.wheel_radius_m,
              tr.roller_angle_5_rad, tr.roller_angle_6_rad, tr.fixed_angle_rad,
              *a, *b, *deltas)
    return system, q, params


# ---- coordinates and degrees of freedom ------------------------------------------------------
@pytest.mark.parametrize(
    "scenario, n_coords, n_constraints, dof",
    [
        (Scenario.CONVENTIONAL_FREE, 11, 7, 4),  # thesis: 11 coordinates, 7 equations, 4 DOF
        (Scenario.CONVENTIONAL_FIXED, 10, 7, 3),  # thesis: 10, 7, 3
        (Scenario.MECANUM_FREE, 11, 6, 5),  # thesis: 11, 6, 5
        (Scenario.MECANUM_FIXED, 10, 6, 4),  # thesis: 10, 6, 4
    ],
)
def test_degrees_of_freedom(scenario, n_coords, n_constraints, dof):
    s = TrailerSystem(scenario, trailer(), thesis_robot())
    assert len(s.coordinates) == n_coords
    assert s.n_constraints == n_constraints
    assert s.dof == dof
    # The counts are honest only if the constraints are independent: full row rank.
    rng = np.random.default_rng(1)
    c = s.constraint_matrix(rng.normal(size=n_coords))
    assert np.linalg.matrix_rank(c) == n_constraints


@pytest.mark.parametrize("scenario", list(Scenario))
def test_constraint_matrix_matches_symbolic_derivation(symbolic, scenario):
    rng = np.random.default_rng(scenario.value)
    _, _, _, fn = symbolic[scenario]
    for _ in range(10):
        system, q, params = random_case(rng, scenario)
        expected = np.array(fn(list(q), params), dtype=float)
        np.testing.assert_allclose(system.constraint_matrix(q), expected, rtol=0, atol=1e-12)


def test_conventional_side_slip_rows_of_both_wheels_coincide():
    _, _, _, (v5, v6) = symbolic_constraints(Scenario.CONVENTIONAL_FREE)
    theta = sp.Symbol("theta", real=True)
    axle = sp.Matrix([-sp.sin(theta), sp.cos(theta)])
    assert sp.simplify((v5.T * axle)[0] - (v6.T * axle)[0]) == 0


def test_robot_from_reference_model_is_accepted():
    robot = Robot.from_dimensions(0.1, 0.1, 0.05, 0.05, THESIS_DELTAS, 0.01)
    a = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), robot)
    b = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    q = np.random.default_rng(3).normal(size=11)
    np.testing.assert_allclose(a.constraint_matrix(q), b.constraint_matrix(q), atol=1e-15)
    # Robot wheel rows agree with the reference model's kinematics: a rigid motion from
    # K nu satisfies them.
    from mecanum.model.kinematics import inverse_kinematics_world

    qd_robot = np.array([0.3, -0.2, 0.7])
    phi = inverse_kinematics_world(robot, q[2], qd_robot)
    qd = np.zeros(11)
    qd[:3] = qd_robot
    qd[5:9] = phi
    np.testing.assert_allclose(a.constraint_matrix(q)[:4] @ qd, 0.0, atol=1e-12)


# ---- singular choices: the thesis's claims -------------------------------------------------
def everywhere_singular(system):
    return [c.known for c in system.choices() if c.singular_everywhere]


def test_scenario1_four_robot_wheels_is_the_only_structurally_singular_choice():
    s = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    assert everywhere_singular(s) == [(1, 2, 3, 4)]
    with pytest.raises(TrailerError) as exc:
        s.solve(np.zeros(11), {1: 1.0, 2: 1.0, 3: 1.0, 4: 1.0})
    msg = str(exc.value)
    assert "(phi_1, phi_2, phi_3, phi_4)" in msg
    assert "scenario 1 singular" in msg
    assert "at every state" in msg
    assert "robot wheel 1, robot wheel 2, robot wheel 3, robot wheel 4" in msg


def test_scenario2_has_no_singular_choice_and_accepts_wheels_1_2_3():
    s = TrailerSystem(Scenario.CONVENTIONAL_FIXED, trailer(), thesis_robot())
    assert everywhere_singular(s) == []
    qd = s.solve(np.zeros(10), {1: 1.0, 2: 1.0, 3: 1.0})
    assert np.all(np.isfinite(qd))


def test_scenario3_needs_one_robot_wheel_unknown():
    s = TrailerSystem(Scenario.MECANUM_FREE, trailer(), thesis_robot())
    assert everywhere_singular(s) == [(1, 2, 3, 4, 5), (1, 2, 3, 4, 6)]


def test_scenario4_wheels_1_2_3_6_regular_and_1_2_3_4_singular():
    s = TrailerSystem(Scenario.MECANUM_FIXED, trailer(), thesis_robot())
    assert everywhere_singular(s) == [(1, 2, 3, 4)]
    assert np.all(np.isfinite(s.solve(np.zeros(10), {1: 1.0, 2: 0.5, 3: 0.2, 6: 0.1})))


def test_scenario4_choice_1_2_3_6_singular_when_wheel6_rollers_point_at_the_hitch():
    # The theta_dot coefficient of wheel 6's row is l cos(delta_6) + p sin(delta_6).
    l, p = 0.3, 0.12
    d6 = math.atan2(-l, p)
    s = TrailerSystem(Scenario.MECANUM_FIXED, trailer(roller_angle_6_rad=d6), thesis_robot())
    assert s.singular_everywhere((1, 2, 3, 6))
    assert not s.singular_everywhere((1, 2, 3, 5))
    with pytest.raises(TrailerError, match=r"\(phi_1, phi_2, phi_3, phi_6\) make scenario 4 singular"):
        s.solve(np.zeros(10), {1: 1.0, 2: 1.0, 3: 1.0, 6: 1.0})


@pytest.mark.parametrize("d5, d6", [(D45, -D45), (D45, D45), (0.4, -1.1)])
def test_scenario3_state_singularity_of_choice_1_2_3_5_6(d5, d6):
    # Derived: with the robot fixed, the trailer rows in (beta_dot, theta_dot) have the
    # determinant l p [cos(A) sin(d5 + d6) + 2 sin(A) sin(d5) sin(d6)], A = beta - theta.
    s = TrailerSystem(Scenario.MECANUM_FREE, trailer(roller_angle_5_rad=d5, roller_angle_6_rad=d6),
                      thesis_robot())
    a_star = math.atan2(-math.sin(d5 + d6), 2 * math.sin(d5) * math.sin(d6))
    theta = 0.4
    q = np.zeros(11)
    q[3], q[4] = theta + a_star, theta
    known = {1: 1.0, 2: 0.5, 3: -0.3, 5: 0.2, 6: 0.1}
    with pytest.raises(TrailerError, match="at this state") as exc:
        s.solve(q, known)
    assert "not determined" in str(exc.value) and "beta_dot" in str(exc.value)
    assert not s.singular_everywhere(tuple(known))
    q[3] += 0.05
    assert np.all(np.isfinite(s.solve(q, known)))
    report = {c.known: c for c in s.choices(q - np.eye(11)[3] * 0.05)}
    assert report[(1, 2, 3, 5, 6)].singular_here and not report[(1, 2, 3, 5, 6)].singular_everywhere


def test_scenario1_three_robot_wheels_and_one_trailer_wheel_singular_with_rod_across_the_trailer():
    s = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    q = np.zeros(11)
    q[3], q[4] = 0.2 + math.pi / 2, 0.2
    with pytest.raises(TrailerError, match=r"\(phi_1, phi_2, phi_3, phi_5\).*at this state"):
        s.solve(q, {1: 1.0, 2: 1.0, 3: 1.0, 5: 1.0})
    q[3] -= 0.1
    s.solve(q, {1: 1.0, 2: 1.0, 3: 1.0, 5: 1.0})


# ---- the solver -------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", list(Scenario))
def test_solver_satisfies_every_constraint_for_every_regular_choice(scenario):
    rng = np.random.default_rng(10 + scenario.value)
    system, q, _ = random_case(rng, scenario)
    solved = 0
    for combo in itertools.combinations(range(1, 7), system.dof):
        known = {w: float(v) for w, v in zip(combo, rng.normal(size=len(combo)))}
        if system.singular_everywhere(combo):
            with pytest.raises(TrailerError, match="singular"):
                system.solve(q, known)
            continue
        qd = system.solve(q, known)
        np.testing.assert_allclose(system.constraint_matrix(q) @ qd, 0.0, atol=1e-10)
        for w, v in known.items():
            assert qd[system.wheel_column(w)] == v
        solved += 1
    assert solved > 0


def test_solver_refuses_wrong_number_and_bad_wheels():
    s = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    with pytest.raises(TrailerError, match="4 degrees of freedom: give exactly 4 known wheel rates, got 3"):
        s.solve(np.zeros(11), {1: 1.0, 2: 1.0, 3: 1.0})
    with pytest.raises(TrailerError, match="distinct wheel numbers 1..6"):
        s.solve(np.zeros(11), {1: 1.0, 2: 1.0, 3: 1.0, 7: 1.0})
    with pytest.raises(TrailerError, match="state q must be 11 finite values"):
        s.solve(np.zeros(10), {1: 1.0, 2: 1.0, 3: 1.0, 5: 1.0})
    with pytest.raises(TrailerError, match="phi_5_dot must be finite"):
        s.solve(np.zeros(11), {1: 1.0, 2: 1.0, 3: 1.0, 5: math.nan})


# ---- parameters ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(rod_length_m=0.0), "rod_length_m must be > 0"),
        (dict(half_track_m=-0.1), "half_track_m must be > 0"),
        (dict(wheel_radius_m=math.inf), "wheel_radius_m must be finite"),
        (dict(roller_angle_5_rad="x"), "roller_angle_5_rad must be a number"),
        (dict(fixed_angle_rad=math.nan), "fixed_angle_rad must be finite"),
    ],
)
def test_trailer_parameters_are_validated(kw, message):
    with pytest.raises(TrailerError, match=message):
        trailer(**kw)


def test_mecanum_trailer_refuses_roller_parallel_to_rolling_direction():
    t = trailer(roller_angle_6_rad=0.0)
    TrailerSystem(Scenario.CONVENTIONAL_FREE, t, thesis_robot())  # unused by conventional wheels
    with pytest.raises(TrailerError, match=r"roller_angle_6_rad = 0.0: sin\(delta\) = 0"):
        TrailerSystem(Scenario.MECANUM_FIXED, t, thesis_robot())


def test_bad_scenario_and_robot_are_refused():
    with pytest.raises(TrailerError, match="scenario must be 1..4"):
        TrailerSystem(5, trailer(), thesis_robot())
    with pytest.raises(TrailerError, match="neither a RobotWheels nor a Robot"):
        robot_wheels(object())
    with pytest.raises(TrailerError, match=r"delta_2 = 0.0: sin\(delta_2\) = 0"):
        RobotWheels.thesis(0.1, 0.1, 0.05, 0.05, (D45, 0.0, -D45, D45), 0.01)
    with pytest.raises(TrailerError, match="wheel_radius_m must be > 0"):
        RobotWheels.thesis(0.1, 0.1, 0.05, 0.05, THESIS_DELTAS, 0.0)
    assert issubclass(TrailerError, ValueError)


# ---- simulation: rigid-body checks -----------------------------------------------------------
def _finite_difference_no_slip(traj, k):
    """Wheel-centre velocities from positions along the trajectory, against the wheel rates."""
    s = traj.system
    h = traj.t_s[1] - traj.t_s[0]
    centres = np.array([s.wheel_centres_m(q) for q in traj.q])
    v = (centres[2:] - centres[:-2]) / (2 * h)
    th = traj.column("theta")[1:-1]
    e1 = np.stack([np.cos(th), np.sin(th)], -1)
    e2 = np.stack([-np.sin(th), np.cos(th)], -1)
    roll = np.einsum("ij,ij->i", v[:, k], e1)
    side = np.einsum("ij,ij->i", v[:, k], e2)
    return roll, side


def test_scenario2_thesis_inputs_pull_the_trailer_straight():
    # Thesis Fig. 2.16-2.18: phi_1 = phi_2 = phi_3 = 0.5 t.  For the symmetric robot these make
    # v_y = omega = 0, so the robot drives straight ahead and the trailer aligns behind it.
    s = TrailerSystem(Scenario.CONVENTIONAL_FIXED, trailer(), thesis_robot())
    q0 = np.zeros(10)
    q0[3] = 0.6
    rates = {w: (lambda t: 0.5 * t) for w in (1, 2, 3)}
    traj = s.simulate(q0, rates, duration_s=10.0, step_s=0.01)
    np.testing.assert_allclose(traj.column("psi"), 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.column("y_G"), 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.column("x_G"), 0.01 * 0.5 * traj.t_s**2 / 2, rtol=1e-9)
    np.testing.assert_allclose(traj.rod_length_m(), 0.3, atol=1e-9)
    assert abs(traj.column("theta")[-1]) < abs(q0[3])
    np.testing.assert_allclose(traj.rate("phi_4"), 0.5 * traj.t_s, atol=1e-9)
    roll, side = _finite_difference_no_slip(traj, 4)
    np.testing.assert_allclose(side, 0.0, atol=1e-5)
    np.testing.assert_allclose(roll, 0.02 * traj.rate("phi_5")[1:-1], atol=1e-5)


@pytest.mark.parametrize("scenario, known", [
    (Scenario.CONVENTIONAL_FREE, (1, 2, 3, 5)),
    (Scenario.MECANUM_FREE, (1, 2, 4, 5, 6)),
    (Scenario.MECANUM_FIXED, (1, 2, 3, 6)),
])
def test_simulation_keeps_rod_length_and_wheel_constraints(scenario, known):
    s = TrailerSystem(scenario, trailer(), thesis_robot())
    q0 = np.zeros(len(s.coordinates))
    q0[s.index("theta")] = 0.3
    if not scenario.fixed_joint:
        # Away from the state singularity of scenario 3 at beta = theta (mirrored rollers).
        q0[s.index("beta")] = 1.3
    funcs = {w: (lambda t, w=w: math.sin(0.3 * w * t) + 0.2 * w) for w in known}
    traj = s.simulate(q0, funcs, duration_s=4.0, step_s=0.005)
    np.testing.assert_allclose(traj.rod_length_m(), 0.3, atol=1e-9)
    np.testing.assert_allclose(
        traj.trailer_xy_m, np.array([s.trailer_centre_m(q) for q in traj.q]), atol=1e-9)
    for qi, qdi in zip(traj.q[::50], traj.q_dot[::50]):
        np.testing.assert_allclose(s.constraint_matrix(qi) @ qdi, 0.0, atol=1e-10)
    if not scenario.mecanum_trailer:
        roll, side = _finite_difference_no_slip(traj, 5)
        np.testing.assert_allclose(side, 0.0, atol=1e-4)
        np.testing.assert_allclose(roll, 0.02 * traj.rate("phi_6")[1:-1], atol=1e-4)
    assert np.all(np.abs(traj.hitch_angle_rad()) <= math.pi)


def test_simulation_refuses_bad_arguments_and_reports_singular_time():
    s = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    rates = {w: (lambda t: 1.0) for w in (1, 2, 3, 5)}
    with pytest.raises(TrailerError, match="duration_s must be > 0"):
        s.simulate(np.zeros(11), rates, 0.0, 0.1)
    with pytest.raises(TrailerError, match=r"step_s must be in \(0, duration_s\]"):
        s.simulate(np.zeros(11), rates, 1.0, 2.0)
    with pytest.raises(TrailerError, match=r"known_rates\[5\] must be a function of time"):
        s.simulate(np.zeros(11), {1: math.sin, 2: math.sin, 3: math.sin, 5: 1.0}, 1.0, 0.1)
    q0 = np.zeros(11)
    q0[3] = math.pi / 2
    with pytest.raises(TrailerError, match=r"at t = 0 s: known wheel rates \(phi_1, phi_2, phi_3, phi_5\)"):
        s.simulate(q0, rates, 1.0, 0.1)


def test_hitch_angle_is_rod_relative_to_robot():
    s = TrailerSystem(Scenario.CONVENTIONAL_FREE, trailer(), thesis_robot())
    q = np.zeros(11)
    q[2], q[3], q[4] = 0.5, 0.5 + 0.25, 1.0
    assert s.hitch_angle_rad(q) == pytest.approx(0.25)
    assert s.rod_trailer_angle_rad(q) == pytest.approx(0.25 - 0.5)
    q[3] = 0.5 + 2 * math.pi - 0.1
    assert s.hitch_angle_rad(q) == pytest.approx(-0.1)
