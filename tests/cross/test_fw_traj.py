"""Trajectory segments (mec_traj.h) through cffi against the double-precision quintic.

The reference (:func:`mecanum.fw.oracle.quintic_segment`) solves each segment's 6x6
boundary-value system in numpy; hypothesis draws whole trajectories inside the operating
envelope (positions up to 1 km from the origin, speeds up to 3 m/s, yaw rates up to
10 rad/s, any heading) and random evaluation times.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanum.fw import core as fwcore
from mecanum.fw.oracle import quintic_segment, traj_coefficient_peak
from mecanum.fw.q import bangle_to_rad

CORE = fwcore.load()
FFI, LIB = CORE.ffi, CORE.lib
PROPS = settings(max_examples=60, deadline=None, derandomize=True, database=None)

# Tolerances on the evaluated reference. Each is a few units of the format the core evaluates
# in (Q11.20 m offsets, Q5.26 turns, Q7.24 velocity, Q11.20 acceleration), and small against
# what the downstream tests need: a velocity error of 1e-6 m/s moves a wheel rate of a 10 mm
# wheel by 1e-4 rad/s only when multiplied by the full 1/R = 100.
TOL_POS_M = 1e-5
TOL_PSI_RAD = 1e-6
TOL_VEL = 2e-6          # m/s and rad/s
TOL_ACC = 2e-4          # m/s^2 and rad/s^2

FIELDS = ("x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s", "omega_urad_s",
          "ax_um_s2", "ay_um_s2", "alpha_urad_s2")


def point(values) -> object:
    p = FFI.new("mec_traj_point_t *")
    for f, v in zip(FIELDS, values):
        setattr(p, f, int(v))
    return p


def states_um(values) -> np.ndarray:
    """(3, 3) of (pos, vel, acc) x (x, y, psi) in SI from the 9 wire integers."""
    v = np.asarray(values, dtype=float).reshape(3, 3) * 1e-6  # rows: pos, vel, acc
    return v


@st.composite
def trajectories(draw, max_segments: int = 5):
    """A start state and segments that move as a robot in the envelope can.

    Each end state is reached from the previous one at no more than 3 m/s and 10 rad/s on
    average, with velocities up to 3 m/s and 10 rad/s and accelerations up to 5 m/s^2 and
    20 rad/s^2; the whole run stays within about 1 km of the origin.
    """
    def motion():
        speed = draw(st.floats(0.0, 3.0))
        ang = draw(st.floats(-math.pi, math.pi))
        om = draw(st.integers(-10_000_000, 10_000_000))
        ax, ay = draw(st.integers(-5_000_000, 5_000_000)), draw(st.integers(-5_000_000, 5_000_000))
        al = draw(st.integers(-20_000_000, 20_000_000))
        return [round(speed * math.cos(ang) * 1e6), round(speed * math.sin(ang) * 1e6), om, ax, ay, al]

    r = draw(st.floats(0.0, 999_000_000.0))
    th = draw(st.floats(-math.pi, math.pi))
    x, y = round(r * math.cos(th)), round(r * math.sin(th))
    psi = draw(st.integers(-2_000_000_000, 2_000_000_000))
    start = [x, y, psi] + motion()
    n = draw(st.integers(1, max_segments))
    segs = []
    for _ in range(n):
        dur = draw(st.integers(300_000, 3_000_000))
        reach = 3.0 * dur  # um at 3 m/s
        dist = draw(st.floats(0.0, reach))
        ang = draw(st.floats(-math.pi, math.pi))
        x = max(-999_900_000, min(999_900_000, x + round(dist * math.cos(ang))))
        y = max(-999_900_000, min(999_900_000, y + round(dist * math.sin(ang))))
        psi = max(-2_100_000_000, min(2_100_000_000,
                                      psi + draw(st.integers(-10 * dur, 10 * dur))))
        segs.append((dur, [x, y, psi] + motion()))
    return start, segs


def load(start, segs):
    arr = FFI.new("mec_traj_segment_t[]", len(segs))
    for i, (dur, end) in enumerate(segs):
        arr[i].duration_us = dur
        for f, v in zip(FIELDS, end):
            setattr(arr[i].end, f, int(v))
    traj = FFI.new("mec_traj_t *")
    bad = FFI.new("uint32_t *")
    st_ = LIB.mec_traj_load(traj, point(start), arr, len(segs), bad)
    return st_, traj, arr, bad[0]


def eval_at(traj, t_us: int) -> dict[str, float]:
    LIB.mec_traj_seek(traj, t_us)
    ref = FFI.new("mec_traj_ref_t *")
    LIB.mec_traj_eval(traj, ref)
    return {
        "x": ref.x_q32_m / 2**32, "y": ref.y_q32_m / 2**32, "psi": bangle_to_rad(ref.psi),
        "vx": ref.vx_q24_m_s / 2**24, "vy": ref.vy_q24_m_s / 2**24, "om": ref.omega_q24_rad_s / 2**24,
        "ax": ref.ax_q20_m_s2 / 2**20, "ay": ref.ay_q20_m_s2 / 2**20, "al": ref.alpha_q20_rad_s2 / 2**20,
    }


def expected_at(start, segs, t_us: int) -> np.ndarray:
    """(3, 3) reference (pos, vel, acc) x (x, y, psi) at t_us; holds the end after the last."""
    t0 = 0
    prev = start
    for dur, end in segs:
        if t_us < t0 + dur:
            return quintic_segment(states_um(prev), states_um(end), dur * 1e-6, (t_us - t0) * 1e-6)
        t0 += dur
        prev = end
    hold = states_um(prev)
    hold[1:] = 0.0
    return hold


def coefficient_peak(prev, end, dur_us: int) -> float:
    return traj_coefficient_peak(prev, end, dur_us, LIB)


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def assert_matches(got: dict[str, float], want: np.ndarray, where: str) -> None:
    assert abs(got["x"] - want[0, 0]) <= TOL_POS_M, where
    assert abs(got["y"] - want[0, 1]) <= TOL_POS_M, where
    assert abs(wrap(got["psi"] - want[0, 2])) <= TOL_PSI_RAD, where
    for k, (i, j) in {"vx": (1, 0), "vy": (1, 1), "om": (1, 2)}.items():
        assert abs(got[k] - want[i, j]) <= TOL_VEL, f"{where}: {k} {got[k]} vs {want[i, j]}"
    for k, (i, j) in {"ax": (2, 0), "ay": (2, 1), "al": (2, 2)}.items():
        assert abs(got[k] - want[i, j]) <= TOL_ACC, f"{where}: {k} {got[k]} vs {want[i, j]}"


@PROPS
@given(trajectories(), st.lists(st.floats(0.0, 1.05), min_size=5, max_size=12))
def test_evaluation_matches_the_quintic_at_random_times(traj_def, fractions):
    start, segs = traj_def
    status, traj, _arr, bad = load(start, segs)
    peaks = [coefficient_peak(p, e, d) for p, (d, e) in zip([start] + [e for _, e in segs], segs)]
    first_big = next((i for i, pk in enumerate(peaks) if pk > 1.0), None)
    if first_big is not None and max(peaks[: first_big + 1]) > 1.01:
        # The segment cannot be represented: refused with the documented code and index.
        assert status == LIB.MEC_ERR_TRAJ_VALUE
        assert bad == first_big
        return
    if max(peaks) > 0.99:
        return  # too close to a format edge to call; the reference rounds differently
    assert status == LIB.MEC_OK
    total = sum(d for d, _ in segs)
    for f in fractions:
        t_us = min(int(f * total), total + 1_000_000)
        assert_matches(eval_at(traj, t_us), expected_at(start, segs, t_us), f"t = {t_us} us")


@PROPS
@given(trajectories(max_segments=3), st.integers(1, 20_000))
def test_advance_equals_seek_bit_for_bit(traj_def, dt_us):
    start, segs = traj_def
    status, traj, _arr, _bad = load(start, segs)
    if status == LIB.MEC_ERR_TRAJ_VALUE:
        return  # covered by the test above
    assert status == LIB.MEC_OK
    total = sum(d for d, _ in segs)
    other = FFI.new("mec_traj_t *")
    FFI.memmove(other, traj, FFI.sizeof("mec_traj_t"))
    t = 0
    ra, rb = FFI.new("mec_traj_ref_t *"), FFI.new("mec_traj_ref_t *")
    steps = 0
    while t <= total + dt_us and steps < 400:
        done = LIB.mec_traj_advance(traj, dt_us)
        t += dt_us
        steps += 1
        LIB.mec_traj_seek(other, t)
        LIB.mec_traj_eval(traj, ra)
        LIB.mec_traj_eval(other, rb)
        assert bytes(FFI.buffer(ra)) == bytes(FFI.buffer(rb)), f"t = {t} us"
        assert done == (1 if t >= total else 0)
        assert LIB.mec_traj_finished(traj) == done


def test_finished_trajectory_holds_the_end_at_rest():
    start = [1000, -2000, 0, 0, 0, 0, 0, 0, 0]
    end = [501_000, 250_000, 3_000_000, 0, 0, 0, 0, 0, 0]
    status, traj, _arr, _bad = load(start, [(2_000_000, end)])
    assert status == LIB.MEC_OK
    for t in (2_000_000, 2_000_001, 90_000_000):
        got = eval_at(traj, t)
        assert abs(got["x"] - 0.501) <= TOL_POS_M and abs(got["y"] - 0.25) <= TOL_POS_M
        assert abs(wrap(got["psi"] - 3.0)) <= TOL_PSI_RAD
        assert all(got[k] == 0.0 for k in ("vx", "vy", "om", "ax", "ay", "al"))


# ---- refusals: each bad input gives its documented code and leaves the trajectory alone ----

GOOD_START = [0] * 9
GOOD_END = [100_000, 0, 0, 0, 0, 0, 0, 0, 0]
LIMITS = {
    "x_um": "MEC_TRAJ_POS_MAX_UM", "y_um": "MEC_TRAJ_POS_MAX_UM",
    "vx_um_s": "MEC_TRAJ_VEL_MAX_UM_S", "vy_um_s": "MEC_TRAJ_VEL_MAX_UM_S",
    "omega_urad_s": "MEC_TRAJ_OMEGA_MAX_URAD_S",
    "ax_um_s2": "MEC_TRAJ_ACC_MAX_UM_S2", "ay_um_s2": "MEC_TRAJ_ACC_MAX_UM_S2",
    "alpha_urad_s2": "MEC_TRAJ_ALPHA_MAX_URAD_S2",
}


def assert_refused(start, segs, code: str, bad_index: int) -> None:
    arr = FFI.new("mec_traj_segment_t[]", max(1, len(segs)))
    for i, (dur, end) in enumerate(segs):
        arr[i].duration_us = dur
        for f, v in zip(FIELDS, end):
            setattr(arr[i].end, f, int(v))
    traj = FFI.new("mec_traj_t *")
    # A trajectory already loaded must survive a refused load unchanged.
    assert LIB.mec_traj_load(traj, point(GOOD_START), FFI.new("mec_traj_segment_t[]", [
        (1_000_000, tuple(GOOD_END))]), 1, FFI.NULL) == LIB.MEC_OK
    before = bytes(FFI.buffer(traj))
    bad = FFI.new("uint32_t *", 12345)
    got = LIB.mec_traj_load(traj, point(start), arr, len(segs), bad)
    assert got == getattr(LIB, code)
    assert bad[0] == bad_index
    assert bytes(FFI.buffer(traj)) == before


@pytest.mark.parametrize("dur", [0, 1, "MIN-1", "MAX+1", 2**32 - 1])
def test_bad_duration_is_refused(dur):
    if dur == "MIN-1":
        dur = LIB.MEC_TRAJ_DURATION_MIN_US - 1
    elif dur == "MAX+1":
        dur = LIB.MEC_TRAJ_DURATION_MAX_US + 1
    segs = [(1_000_000, GOOD_END), (dur, GOOD_END)]
    assert_refused(GOOD_START, segs, "MEC_ERR_TRAJ_DURATION", 1)


@pytest.mark.parametrize("field", sorted(LIMITS))
def test_value_beyond_its_limit_is_refused(field):
    limit = getattr(LIB, LIMITS[field])
    end = list(GOOD_END)
    end[FIELDS.index(field)] = limit + 1
    assert_refused(GOOD_START, [(50_000_000, GOOD_END), (50_000_000, end)], "MEC_ERR_TRAJ_VALUE", 1)
    end[FIELDS.index(field)] = -limit - 1
    assert_refused(GOOD_START, [(50_000_000, end)], "MEC_ERR_TRAJ_VALUE", 0)
    # A bad start state is reported as index == count.
    start = list(GOOD_START)
    start[FIELDS.index(field)] = limit + 1
    assert_refused(start, [(50_000_000, GOOD_END)], "MEC_ERR_TRAJ_VALUE", 1)


def test_segment_moving_too_far_for_its_duration_is_refused():
    # 2 km in 1 ms: the offset polynomial cannot be represented (and no robot does it).
    end = [2_000_000_000, 0, 0, 0, 0, 0, 0, 0, 0]
    start = [-2_000_000_000, 0, 0, 0, 0, 0, 0, 0, 0]
    assert_refused(start, [(1000, end)], "MEC_ERR_TRAJ_VALUE", 0)


def test_empty_and_null_are_refused():
    traj = FFI.new("mec_traj_t *")
    segs = FFI.new("mec_traj_segment_t[]", 1)
    segs[0].duration_us = 1_000_000
    assert LIB.mec_traj_load(traj, point(GOOD_START), segs, 0, FFI.NULL) == LIB.MEC_ERR_TRAJ_EMPTY
    assert LIB.mec_traj_load(FFI.NULL, point(GOOD_START), segs, 1, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_traj_load(traj, FFI.NULL, segs, 1, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_traj_load(traj, point(GOOD_START), FFI.NULL, 1, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_traj_segment_check(FFI.NULL, segs, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_traj_segment_check(point(GOOD_START), FFI.NULL, FFI.NULL) == LIB.MEC_ERR_NULL


@PROPS
@given(st.floats(-700.0, 700.0), st.floats(-700.0, 700.0), st.floats(4.0, 12.0),
       st.lists(st.floats(0.0, 0.999), min_size=10, max_size=30))
def test_model_trajectory_cut_into_segments_is_reproduced(cx, cy, period, fractions):
    """A model reference (figure-eight with a swinging heading, mecanum.model.reference) cut
    into 50 ms segments whose ends are its own states: the core's evaluation between the
    joints matches the model's smooth trajectory."""
    from mecanum.model import reference

    traj = reference.figure_eight(4.0, 2.0, period, heading="sinusoid", psi0_rad=100.0,
                                  psi_amplitude_rad=2.0, center_m=(cx, cy))
    seg_us = 50_000
    n = int(round(period * 1e6 / seg_us))
    t = np.arange(n + 1) * seg_us * 1e-6
    s = traj(t)

    def wire(i):
        p, v, a = s.pose[i], s.velocity[i], s.acceleration[i]
        return [round(x * 1e6) for x in (*p, *v, *a)]

    start = wire(0)
    segs = [(seg_us, wire(i)) for i in range(1, n + 1)]
    status, ctraj, _arr, _bad = load(start, segs)
    assert status == LIB.MEC_OK
    for f in fractions:
        t_us = int(f * n * seg_us)
        got = eval_at(ctraj, t_us)
        want = traj(np.array(t_us * 1e-6))
        # Wire rounding (1 um, 1 urad) and the interpolation between joints dominate.
        assert abs(got["x"] - want.pose[0]) <= 2e-6 and abs(got["y"] - want.pose[1]) <= 2e-6
        assert abs(wrap(got["psi"] - want.pose[2])) <= 2e-6
        assert abs(got["vx"] - want.velocity[0]) <= 1e-4 and abs(got["om"] - want.velocity[2]) <= 1e-4
        assert abs(got["ax"] - want.acceleration[0]) <= 1e-2
