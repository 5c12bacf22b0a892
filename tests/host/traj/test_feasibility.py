"""Feasibility against the profile's limits and uniform time scaling."""

import math

import numpy as np
import pytest

from mecanum.model.allocation import feedforward
from mecanum.model.trailer import Scenario, Trailer, TrailerSystem
from mecanum.profiles import load_robot
from mecanum.traj import (Limits, TrajError, check, cut, figure_eight, fit, line, ramped,
                          time_scale)
from mecanum.traj.feasibility import default_wheel_rate_limit, trailer_path

ROBOT = load_robot("kit-100mm")
FAST = ramped(figure_eight(2.0, 1.0, 4.0), 1.0)
N = 3001


def _q(rep, name):
    return next(q for q in rep.quantities if q.name == name)


def test_wheel_rate_default_is_no_load_speed_at_the_supply_limit():
    w = default_wheel_rate_limit(ROBOT)
    # at that rate the back EMF alone takes the whole supply: zero torque
    assert ROBOT.cu_n_m_per_v * ROBOT.supply_voltage_limit_v - ROBOT.cv_n_m_s_per_rad * w == \
        pytest.approx(0, abs=1e-12)


def test_check_reports_the_model_voltages():
    rep = check(FAST, ROBOT, samples=N)
    t = rep.series["t_s"]
    s = FAST(t)
    U = feedforward(ROBOT, s.pose[:, 2], s.velocity, s.acceleration).voltages_v
    q = _q(rep, "voltage")
    assert q.peak == pytest.approx(np.abs(U).max()) and q.limit == ROBOT.supply_voltage_limit_v
    assert not rep.feasible and rep.limiting.name == "voltage"
    assert "motor voltage" in rep.sentence() and "slowing down by a factor" in rep.sentence()


@pytest.mark.parametrize("limits, name", [
    (Limits(), "voltage"),
    (Limits(voltage_v=1e3, wheel_rate_rad_s=10.0), "wheel_rate"),
    (Limits(voltage_v=1e3, accel_m_s2=0.5), "acceleration"),
    (Limits(voltage_v=1e3, alpha_rad_s2=1.0), "angular_acceleration"),
])
def test_scaled_trajectory_is_feasible_with_the_limit_reached(limits, name):
    rep = check(FAST, ROBOT, limits, samples=N)
    assert not rep.feasible and rep.limiting.name == name
    k = rep.k_required
    assert k > 1
    # the same number of samples maps the scaled grid onto the original one exactly
    after = check(time_scale(FAST, k), ROBOT, limits, samples=N)
    q = _q(after, name)
    assert q.peak == pytest.approx(q.limit, rel=1e-9)
    assert all(x.peak <= x.limit * (1 + 1e-9) for x in after.quantities)
    # and a little faster is not feasible
    assert not check(time_scale(FAST, k * 0.999), ROBOT, limits, samples=N).feasible


def test_voltage_scaling_law():
    # U(k) = A / k^2 + B / k with B the back-EMF part: checked against the model directly
    t = np.linspace(0, FAST.duration_s, 501)
    s = FAST(t)
    ff = feedforward(ROBOT, s.pose[:, 2], s.velocity, s.acceleration)
    B = ROBOT.cv_n_m_s_per_rad * ff.phi_dot_rad_s / ROBOT.cu_n_m_per_v
    A = ff.voltages_v - B
    k = 1.7
    sk = time_scale(FAST, k)(t * k)
    Uk = feedforward(ROBOT, sk.pose[:, 2], sk.velocity, sk.acceleration).voltages_v
    assert np.allclose(Uk, A / k ** 2 + B / k, atol=1e-12)


def test_fit_on_segments_gives_feasible_records_at_the_limit():
    seg = cut(FAST)
    res = fit(seg, ROBOT)
    assert res.k > 1 and not res.before.feasible and res.after.feasible
    q = res.after.limiting
    assert q.name == "voltage" and q.peak == pytest.approx(q.limit, rel=2e-3)
    assert res.segmented.duration_s == pytest.approx(seg.duration_s * res.k, rel=1e-5)
    # a feasible one is left alone
    slow = cut(ramped(figure_eight(2.0, 1.0, 20.0), 2.0))
    same = fit(slow, ROBOT)
    assert same.k == 1.0 and same.segmented is slow


def test_trailer_follows_without_side_slip_and_matches_the_model_hitch_angle():
    tr = ramped(figure_eight(2.0, 1.0, 16.0), 2.0)
    t = np.linspace(0, tr.duration_s, 1601)
    rod = 0.6
    theta, hitch = trailer_path(tr, t, rod)
    s = tr(t)
    # axle centre T = G - l (cos theta, sin theta); its velocity has no component along the axle
    T = s.pose[:, :2] - rod * np.stack([np.cos(theta), np.sin(theta)], -1)
    Td = np.gradient(T, t, axis=0, edge_order=2)
    side = -np.sin(theta) * Td[:, 0] + np.cos(theta) * Td[:, 1]
    assert np.abs(side[5:-5]).max() < 1e-4
    assert np.hypot(*(s.pose[:, :2] - T).T) == pytest.approx(rod)
    sysm = TrailerSystem(Scenario.CONVENTIONAL_FIXED, Trailer(rod, 0.1, 0.03), ROBOT)
    for i in range(0, len(t), 200):
        q = np.concatenate([s.pose[i], [theta[i]], np.zeros(6)])
        assert sysm.hitch_angle_rad(q) == pytest.approx(hitch[i], abs=1e-12)


def test_hitch_angle_cannot_be_fixed_by_slowing_down():
    tr = ramped(figure_eight(2.0, 1.0, 16.0), 2.0)
    lim = Limits(trailer_rod_m=0.6, hitch_limit_rad=math.radians(30))
    rep = check(tr, ROBOT, lim, samples=801)
    h = _q(rep, "hitch_angle")
    slow = _q(check(time_scale(tr, 2.0), ROBOT, lim, samples=801), "hitch_angle")
    assert h.peak == pytest.approx(slow.peak, rel=1e-6)
    assert not rep.feasible and math.isinf(rep.k_required)
    assert rep.sentence().startswith("infeasible at any speed: the trailer hitch angle")
    with pytest.raises(TrajError, match="hitch angle"):
        fit(cut(tr), ROBOT, lim)
    straight = check(line((0, 0, 0), (2, 0, 0), 5.0), ROBOT, lim, samples=401)
    assert _q(straight, "hitch_angle").peak < 1e-9 and straight.feasible


@pytest.mark.parametrize("limits, match", [
    (Limits(voltage_v=0.0), "voltage_v"),
    (Limits(accel_m_s2=-1.0), "accel_m_s2"),
    (Limits(trailer_rod_m=0.0), "trailer_rod_m"),
])
def test_bad_limits_are_refused(limits, match):
    with pytest.raises(TrajError, match=match):
        check(FAST, ROBOT, limits)
    with pytest.raises(TrajError, match="time scale"):
        time_scale(FAST, 0.0)
