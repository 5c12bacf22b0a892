"""Each generator against its analytic definition; derivatives against finite differences."""

import math

import numpy as np
import pytest

from mecanum.model.testing import finite_difference_check
from mecanum.traj import (TrajError, circle, figure_eight, from_expressions, from_waypoints,
                          lemniscate, line, ramped, rotation, strafing_polygon)
from mecanum.traj.generators import polygon_vertices

GENERATORS = {
    "line": line((0.1, -0.2, 0.3), (1.0, 0.5, -1.2), 4.0),
    "circle": circle((0.2, 0.1), 0.7, 6.0),
    "figure-eight": figure_eight(1.0, 0.6, 10.0),
    "lemniscate": lemniscate(0.8, 12.0, psi_rad=0.4, center_m=(0.1, -0.3)),
    "polygon": strafing_polygon(5, 0.6, 2.0, psi_rad=0.7),
    "rotation": rotation(-7.0, 3.0, pose=(0.2, 0.3, 1.0)),
    "ramped eight": ramped(figure_eight(1.0, 0.6, 10.0), 2.5),
    "waypoints stop": from_waypoints([[0, 0, 0, 0], [1, 0.5, 0.2, 1.0], [3, 0.2, 0.9, -0.5]]),
    "waypoints spline": from_waypoints([[0, 0, 0, 0], [1, 0.5, 0.2, 1.0], [3, 0.2, 0.9, -0.5]],
                                       mode="spline"),
    "expr": from_expressions("0.3*sin(t) + t^2/20", "cos(2*t)", "atan(t)", 5.0),
}


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_derivatives_match_finite_differences(name):
    tr = GENERATORS[name]
    # away from the joints of piecewise generators, where the jerk jumps
    t = np.linspace(0.013, tr.duration_s - 0.013, 97)
    for k, (f, df) in enumerate(((lambda x: tr(x).pose, lambda x: tr(x).velocity),
                                 (lambda x: tr(x).velocity, lambda x: tr(x).acceleration),
                                 (lambda x: tr(x).acceleration, lambda x: tr(x).jerk))):
        if k == 2 and name in ("polygon", "waypoints stop", "waypoints spline"):
            continue  # jerk jumps at the joints (C2 by design)
        assert finite_difference_check(f, df, t, h=1e-5) < 1e-5, (name, k)


def test_lemniscate_is_bernoulli():
    a, P = 0.8, 12.0
    tr = GENERATORS["lemniscate"]
    t = np.linspace(0, P, 301)
    th = 2 * math.pi * t / P
    den = 1 + np.sin(th) ** 2
    p = tr(t).pose
    assert np.allclose(p[:, 0], 0.1 + a * np.cos(th) / den, atol=1e-12)
    assert np.allclose(p[:, 1], -0.3 + a * np.sin(th) * np.cos(th) / den, atol=1e-12)
    assert np.allclose(p[:, 2], 0.4)
    # (x^2 + y^2)^2 = a^2 (x^2 - y^2) about the centre
    x, y = p[:, 0] - 0.1, p[:, 1] + 0.3
    assert np.allclose((x ** 2 + y ** 2) ** 2, a ** 2 * (x ** 2 - y ** 2), atol=1e-12)


def test_polygon_stops_at_vertices_with_fixed_heading():
    tr = GENERATORS["polygon"]
    v = polygon_vertices(5, 0.6, phase_rad=0.0)
    assert np.allclose(np.hypot(*v.T), 0.6)
    tv = np.arange(6) * 2.0
    s = tr(tv)
    assert np.allclose(s.pose[:, :2], np.vstack([v, v[:1]]), atol=1e-12)
    assert np.allclose(s.velocity, 0, atol=1e-12) and np.allclose(s.acceleration, 0, atol=1e-12)
    t = np.linspace(0, tr.duration_s, 1001)
    s = tr(t)
    assert np.allclose(s.pose[:, 2], 0.7) and np.allclose(s.velocity[:, 2], 0)
    # on edge i the position stays on the segment v_i -> v_{i+1}
    for i in range(5):
        m = (t > 2 * i) & (t < 2 * i + 2)
        d = v[(i + 1) % 5] - v[i]
        rel = s.pose[m, :2] - v[i]
        assert np.allclose(rel[:, 0] * d[1] - rel[:, 1] * d[0], 0, atol=1e-12)
        assert np.allclose(tr(np.array([2 * i + 1.0])).pose[0, :2], v[i] + d / 2)


def test_rotation_in_place():
    tr = GENERATORS["rotation"]
    t = np.linspace(-0.5, 3.5, 401)
    s = tr(t)
    assert np.allclose(s.pose[:, :2], (0.2, 0.3)) and np.allclose(s.velocity[:, :2], 0)
    assert np.isclose(tr(0.0).pose[2], 1.0) and np.isclose(tr(3.0).pose[2], -6.0)
    assert np.isclose(tr(1.5).pose[2], 1.0 - 3.5)
    assert np.allclose(tr(np.array([0.0, 3.0])).velocity, 0)
    assert np.all(s.velocity[:, 2] <= 1e-15)   # turns one way only


def test_ramped_starts_and_ends_at_rest_on_the_same_path():
    src = figure_eight(1.0, 0.6, 10.0)
    tr = GENERATORS["ramped eight"]
    assert tr.duration_s == pytest.approx(12.5)
    for tt in (0.0, tr.duration_s):
        s = tr(tt)
        assert np.allclose([s.velocity, s.acceleration, s.jerk], 0, atol=1e-12)
    assert np.allclose(tr(0.0).pose, src(0.0).pose) and np.allclose(tr(12.5).pose, src(10.0).pose)
    # cruise: s(t) = t - ramp / 2
    t = np.linspace(2.5, 10.0, 50)
    assert np.allclose(tr(t).pose, src(t - 1.25).pose)
    assert np.allclose(tr(t).velocity, src(t - 1.25).velocity)
    with pytest.raises(TrajError, match="ramp_s"):
        ramped(src, 11.0)
    with pytest.raises(TrajError, match="ramp_s"):
        ramped(src, -1.0)


def test_waypoints_pass_through_and_stop_mode_rests():
    w = np.array([[0, 0, 0, 0], [1, 0.5, 0.2, 1.0], [3, 0.2, 0.9, -0.5]], dtype=float)
    for mode in ("stop", "spline"):
        tr = GENERATORS[f"waypoints {mode}"]
        s = tr(w[:, 0])
        assert np.allclose(s.pose, w[:, 1:], atol=1e-12)
        assert np.allclose(s.velocity[[0, -1]], 0, atol=1e-12)
        # C2: acceleration continuous across the inner waypoint
        e = 1e-7
        assert np.allclose(tr(1 - e).acceleration, tr(1 + e).acceleration, atol=1e-4)
    s = GENERATORS["waypoints stop"](w[:, 0])
    assert np.allclose(s.velocity, 0) and np.allclose(s.acceleration, 0)
    # minimum-jerk: the middle of a leg is half way with the peak speed 15/8 * distance / time
    mid = GENERATORS["waypoints stop"](2.0)
    assert np.allclose(mid.pose, (w[1, 1:] + w[2, 1:]) / 2)
    assert np.allclose(mid.velocity, 15 / 8 * (w[2, 1:] - w[1, 1:]) / 2)


@pytest.mark.parametrize("call, match", [
    (lambda: lemniscate(0.0, 10), "size_m"),
    (lambda: lemniscate(1.0, float("nan")), "period_s"),
    (lambda: strafing_polygon(2, 1.0, 1.0), "sides"),
    (lambda: strafing_polygon(4, -1.0, 1.0), "radius_m"),
    (lambda: strafing_polygon(4, 1.0, 0.0), "edge_time_s"),
    (lambda: rotation(1.0, 0.0), "duration_s"),
    (lambda: rotation(float("inf"), 1.0), "angle_rad"),
])
def test_generators_refuse_bad_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call()
