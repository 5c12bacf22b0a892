"""Cutting into the firmware's quintic Hermite segments: reconstruction tolerance, refinement,
the wire encoding."""

import math

import numpy as np
import pytest

from mecanum.link.records import RECORD_BYTES, RECORD_FIELDS, record_from_bytes
from mecanum.model.reference import from_callables
from mecanum.traj import (SegmentError, Tolerance, circle, cut, figure_eight, lemniscate, ramped,
                          rotation, strafing_polygon)
from mecanum.traj.segments import hermite_trajectory, quintic_coefficients

SOURCES = {
    "eight": ramped(figure_eight(2.0, 1.0, 12.0), 2.0),
    "circle": circle((0, 0), 1.0, 8.0),
    "lemniscate": lemniscate(1.0, 15.0),
    "polygon": strafing_polygon(4, 1.0, 3.0),
    "rotation": rotation(4 * math.pi, 5.0),
}


def test_quintic_hermite_matches_both_end_states():
    rng = np.random.default_rng(3)
    s0, s1 = rng.normal(size=(2, 3, 3))
    T = 0.37
    c = quintic_coefficients(s0, s1, T)                    # (6, 3)
    for axis in range(3):
        p = np.polynomial.Polynomial(c[:, axis])
        for order in range(3):
            d = p.deriv(order) if order else p
            assert d(0.0) / T ** order == pytest.approx(s0[order, axis], abs=1e-12)
            assert d(1.0) / T ** order == pytest.approx(s1[order, axis], abs=1e-12)


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_reconstruction_within_tolerance_everywhere(name):
    src = SOURCES[name]
    tol = Tolerance()
    seg = cut(src, tol, knot_spacing_s=0.5)
    rec = seg.trajectory()
    assert rec.duration_s == pytest.approx(src.duration_s, abs=1e-6)
    # independent of the points the refinement looked at: a dense random grid
    t = np.sort(np.random.default_rng(1).uniform(0, src.duration_s, 4000))
    a, b = rec(t), src(t)
    lim = tol.as_array()
    # the check points of the refinement are a sample; allow 10 % between them
    for order, (x, y) in enumerate(((a.pose, b.pose), (a.velocity, b.velocity),
                                    (a.acceleration, b.acceleration))):
        err = np.abs(x - y).max(axis=0)
        assert np.all(err <= 1.1 * lim[order]), (name, order, err)
    # the states at the knots are the source's, rounded to the wire units
    knots = np.concatenate([[0], np.cumsum(seg.records[1:, 0])]) / 1e6
    s = src(knots)
    wire = np.stack([s.pose, s.velocity, s.acceleration], 1).reshape(-1, 9) * 1e6
    assert np.all(np.abs(seg.records[:, 1:] - wire) <= 0.5 + 1e-6)


def test_refinement_adds_knots_only_where_needed():
    src = SOURCES["polygon"]
    loose = cut(src, Tolerance(position_m=1e-3, heading_rad=1e-3, speed_m_s=1e-2, rate_rad_s=1e-2,
                               accel_m_s2=1.0, alpha_rad_s2=1.0), knot_spacing_s=1.5)
    tight = cut(src, Tolerance(position_m=1e-6, heading_rad=1e-6), knot_spacing_s=1.5)
    assert 8 <= loose.count < tight.count
    assert np.all(tight.max_error[0, :2] <= 1e-6)
    d = tight.records[1:, 0]
    assert d.min() < d.max()                                 # not a uniform grid


def test_a_kink_cannot_be_followed_and_says_where():
    # |t - 1| has a velocity jump at t = 1: no C2 segment chain can follow it
    z = lambda t: np.zeros_like(t)
    tr = from_callables((lambda t: np.abs(t - 1.0), lambda t: np.sign(t - 1.0), z, z),
                        (z, z, z, z), (z, z, z, z), 2.0)
    with pytest.raises(SegmentError, match=r"near t = 0\.99"):
        cut(tr)


def test_values_beyond_the_record_range_are_refused():
    z = lambda t: np.zeros_like(t)
    far = from_callables((lambda t: 3000.0 + t, lambda t: np.ones_like(t), z, z), (z, z, z, z),
                         (z, z, z, z), 1.0)
    with pytest.raises(SegmentError, match="x_um"):
        cut(far)
    with pytest.raises(SegmentError, match="duration_s"):
        cut(SOURCES["circle"], duration_s=0.0005)


def test_wire_form_uses_the_upload_encoding():
    seg = cut(SOURCES["rotation"])
    data = seg.wire_bytes()
    assert len(data) == RECORD_BYTES * (seg.count + 1)
    back = [record_from_bytes(data[i:i + RECORD_BYTES]) for i in range(0, len(data), RECORD_BYTES)]
    assert [[r[f] for f in RECORD_FIELDS] for r in back] == seg.records.tolist()
    assert back[0]["duration_us"] == 0 and all(1000 <= r["duration_us"] for r in back[1:])


def test_hermite_trajectory_holds_the_end_like_the_firmware():
    seg = cut(SOURCES["circle"])
    tr = hermite_trajectory(seg.records)
    s = tr(np.array([tr.duration_s, tr.duration_s + 5.0]))
    assert np.allclose(s.pose, seg.records[-1, 1:4] / 1e6)
    assert np.all(s.velocity == 0) and np.all(s.acceleration == 0)


def test_duration_range_is_the_firmware_header_s():
    import re
    from pathlib import Path

    from mecanum.link.limits import signal_range
    from mecanum.traj import segments

    h = (Path(__file__).resolve().parents[3] / "firmware/core/include/mecanum/mec_traj.h").read_text()
    lo = int(re.search(r"MEC_TRAJ_DURATION_MIN_US\s*=\s*(\d+)", h).group(1))
    hi = int(re.search(r"MEC_TRAJ_DURATION_MAX_US\s*=\s*(\d+)", h).group(1))
    assert (segments.DURATION_MIN_US, segments.DURATION_MAX_US) == (lo, hi)
    assert signal_range("MEC_TRAJ_SEGMENT", "duration_us")[1] == hi
