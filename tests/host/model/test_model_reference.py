"""Reference trajectories: derivatives against finite differences, shapes, refusals."""

import math

import numpy as np
import pytest
import sympy as sp

from mecanum.model import (InputError, circle, figure_eight, from_callables, from_sympy, line, smoothstep7)
from mecanum.model.testing import finite_difference_check

TRAJS = {
    "line": line((0.1, -0.2, 0.0), (1.0, 0.5, 1.2), 4.0),
    "circle tangent": circle((0.0, 0.0), 0.7, 6.0, phase_rad=0.3),
    "circle cw free": circle((1.0, 0.0), 0.4, -5.0, heading="free", psi_rate_rad_s=0.3),
    "eight tangent": figure_eight(1.0, 0.6, 10.0, heading="tangent"),
    "eight sinusoid": figure_eight(1.0, 0.6, 10.0, heading="sinusoid", psi_amplitude_rad=0.7),
    "sympy": from_sympy(sp.Symbol("t") ** 2 / 10, sp.sin(sp.Symbol("t")), sp.cos(2 * sp.Symbol("t")),
                        sp.Symbol("t")),
}


@pytest.mark.parametrize("name", sorted(TRAJS))
def test_derivatives_match_finite_differences(name):
    traj = TRAJS[name]
    t = np.linspace(0.05, 9.5, 97)
    fields = ["pose", "velocity", "acceleration", "jerk"]
    for k in range(3):
        err = finite_difference_check(lambda tt: getattr(traj(tt), fields[k]),
                                      lambda tt: getattr(traj(tt), fields[k + 1]), t, h=1e-4)
        assert err < 1e-6, (name, fields[k + 1], err)


@pytest.mark.parametrize("name", sorted(TRAJS))
def test_shapes(name):
    s = TRAJS[name](np.zeros((2, 5)))
    assert all(a.shape == (2, 5, 3) for a in s)
    assert TRAJS[name](1.0).pose.shape == (3,)


def test_tangent_headings_point_along_the_velocity_and_are_continuous():
    for name in ("circle tangent", "eight tangent"):
        traj = TRAJS[name]
        t = np.linspace(0, 10, 2001)
        s = traj(t)
        direction = np.arctan2(s.velocity[:, 1], s.velocity[:, 0])
        assert np.abs(np.angle(np.exp(1j * (s.pose[:, 2] - direction)))).max() < 1e-12
        assert np.abs(np.diff(s.pose[:, 2])).max() < 0.05


def test_line_starts_and_ends_at_rest():
    traj = TRAJS["line"]
    for tt in (0.0, 4.0, -1.0, 5.0):
        s = traj(tt)
        assert np.abs(s.velocity).max() < 1e-15 and np.abs(s.acceleration).max() < 1e-15
    np.testing.assert_allclose(traj(4.0).pose, [1.0, 0.5, 1.2])
    np.testing.assert_allclose(traj(-1.0).pose, [0.1, -0.2, 0.0])
    s, *_ = smoothstep7(np.array([0.5]))
    assert s[0] == pytest.approx(0.5)


def test_from_callables():
    c = from_callables([np.sin, np.cos, lambda t: -np.sin(t), lambda t: -np.cos(t)],
                       [lambda t: 2.0, lambda t: 0.0, lambda t: 0.0, lambda t: 0.0],
                       [lambda t: t, lambda t: 1.0, lambda t: 0.0, lambda t: 0.0], 5.0)
    s = c(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s.pose, [[0, 2, 0], [math.sin(1), 2, 1]])
    np.testing.assert_allclose(s.velocity[:, 2], [1, 1])


def test_refusals():
    with pytest.raises(InputError, match=r"duration_s = 0.0 must be > 0"):
        line((0, 0, 0), (1, 0, 0), 0.0)
    with pytest.raises(InputError, match=r"radius_m = -1.0 must be > 0"):
        circle((0, 0), -1.0, 3.0)
    with pytest.raises(InputError, match=r"heading must be 'tangent' or 'sinusoid'"):
        figure_eight(1, 1, 1, heading="north")
    with pytest.raises(InputError, match=r"x must be four callables"):
        from_callables([np.sin], [np.sin] * 4, [np.sin] * 4, 1.0)
    with pytest.raises(InputError, match=r"trajectory time t must be finite"):
        TRAJS["line"](np.nan)
