"""Odometry of the core (mec_odometry.h) against the double integration of the same counts.

The hour: a smooth random drive at 1 kHz for 3.6 million steps (world speed up to 3 m/s, yaw
rate up to 10 rad/s, within 1 km of the origin) is turned into quantised encoder counts; the
core integrates them through its public API, numpy integrates the same counts in double
precision (model K^+ of the same parameters, the core's integration rule). After the hour the
two poses agree within 1 mm and 1e-4 rad.

Hypothesis then draws counter wrap-arounds (16 and 32 bits), deltas and refusals.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwcross import CORE, FFI, LIB, fixture_from_params, profile_params
from mecanum.fw import params as fwp
from mecanum.fw.oracle import counter_delta, encoder_counts, reference_poses, smooth_drive

PROPS = settings(max_examples=60, deadline=None, derandomize=True, database=None)
TOL_POS_M = 1e-3
TOL_PSI_RAD = 1e-4
STEPS_HOUR = 3_600_000


def encode_pose(pose0) -> object:
    p = FFI.new("mec_pose_t *")
    p.x_q32_m = int(round(pose0[0] * 2**32))
    p.y_q32_m = int(round(pose0[1] * 2**32))
    p.heading = int(round((pose0[2] / (2 * math.pi)) % 1.0 * 2**64)) % 2**64
    return p


def decode_pose(p) -> tuple[float, float, float]:
    h = p.heading / 2**64 * 2 * math.pi
    return p.x_q32_m / 2**32, p.y_q32_m / 2**32, h


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def make_odometer(params: dict):
    fx = fixture_from_params("odom", params)
    odom = FFI.new("mec_odom_t *")
    assert LIB.mec_odom_configure(odom, fwp.params_struct(CORE, params), fx.geom) == LIB.MEC_OK
    return fx, odom


def raw(cum: np.ndarray, offset: int, bits: int) -> np.ndarray:
    return ((cum + offset) % (1 << bits)).astype(np.uint32)


@pytest.mark.parametrize("mode,bits,seed", [("MEC_ODOM_MIDPOINT", 32, 1), ("MEC_ODOM_EXACT", 16, 2)])
def test_one_hour_at_1_khz_within_1_mm_and_1e_4_rad(mode, bits, seed):
    method = "midpoint" if mode == "MEC_ODOM_MIDPOINT" else "exact"
    params = profile_params("kit-100mm", encoder_bits=bits, odom_integration=getattr(LIB, mode))
    fx, odom = make_odometer(params)
    dt = params["control_period_us"] * 1e-6
    cpr = params["encoder_cpr"]
    rng = np.random.default_rng(seed)
    nu, pose0 = smooth_drive(rng, STEPS_HOUR, dt)
    assert np.max(np.hypot(nu[:, 0], nu[:, 1])) <= 3.0 and np.max(np.abs(nu[:, 2])) <= 10.0
    cum = encoder_counts(fx.robot, nu, dt, cpr)
    offset = (1 << bits) - 12345  # the counters wrap soon after the start
    counts = np.ascontiguousarray(raw(cum, offset, bits))
    ref = reference_poses(fx.robot, cum, cpr, pose0, method)
    assert np.max(np.hypot(ref[:, 0], ref[:, 1])) <= 1000.0

    p0 = encode_pose(pose0)
    start = FFI.new("uint32_t[4]", [int(c) for c in counts[0]])
    assert LIB.mec_odom_reset(odom, p0, start) == LIB.MEC_OK
    # The reference starts from the encoded pose, so only the integration is compared.
    pose0 = decode_pose(p0)
    ref = reference_poses(fx.robot, cum, cpr, pose0, method)

    base = FFI.cast("uint32_t *", FFI.from_buffer(counts))
    upd = LIB.mec_odom_update
    checkpoints = range(36_000, STEPS_HOUR + 1, 36_000)
    worst_pos = worst_psi = 0.0
    t0 = time.perf_counter()
    k = 1
    for cp in checkpoints:
        while k <= cp:
            st_ = upd(odom, base + 4 * k)
            if st_:
                raise AssertionError(f"step {k}: {fwp.error_name(CORE, st_)}")
            k += 1
        x, y, h = decode_pose(odom.pose)
        rx, ry, rpsi = ref[cp - 1]
        worst_pos = max(worst_pos, math.hypot(x - rx, y - ry))
        worst_psi = max(worst_psi, abs(float(wrap(h - rpsi))))
    elapsed = time.perf_counter() - t0
    travelled = np.sum(np.hypot(np.diff(ref[:, 0]), np.diff(ref[:, 1])))
    print(f"\n{method}, {bits}-bit counters: {STEPS_HOUR} steps in {elapsed:.1f} s, "
          f"{travelled / 1000:.2f} km driven, worst |pos error| {worst_pos * 1e3:.4f} mm, "
          f"worst |heading error| {worst_psi:.3g} rad, faults {odom.fault_count}")
    assert odom.fault_count == 0
    assert worst_pos <= TOL_POS_M
    assert worst_psi <= TOL_PSI_RAD


# ---- wrap-around and refusals ----------------------------------------------------------------

deltas = st.lists(st.lists(st.integers(-30_000, 30_000), min_size=4, max_size=4),
                  min_size=1, max_size=40)


@PROPS
@given(deltas, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1), st.sampled_from([16, 32]))
def test_counter_wrap_does_not_change_the_pose(steps, off_a, off_b, bits):
    """The same motion read through counters that start anywhere (wrapping at 16 or 32 bits)
    gives bit-identical poses, equal to 32-bit counters that never wrap."""
    params = profile_params("kit-100mm", encoder_bits=bits)
    params32 = profile_params("kit-100mm", encoder_bits=32)
    _, oa = make_odometer(params)
    _, ob = make_odometer(params)
    _, oc = make_odometer(params32)
    cum = np.vstack([np.zeros((1, 4), np.int64), np.cumsum(np.array(steps, np.int64), axis=0)])
    ra, rb = raw(cum, off_a, bits), raw(cum, off_b, bits)
    rc = raw(cum, 1 << 30, 32)
    assert np.all(counter_delta(ra[1:], ra[:-1], bits) == np.diff(cum, axis=0))
    pose = encode_pose((123.456, -654.321, 2.5))
    for o, r in ((oa, ra), (ob, rb), (oc, rc)):
        assert LIB.mec_odom_reset(o, pose, FFI.new("uint32_t[4]", [int(v) for v in r[0]])) == LIB.MEC_OK
    for k in range(1, len(cum)):
        sts = [LIB.mec_odom_update(o, FFI.new("uint32_t[4]", [int(v) for v in r[k]]))
               for o, r in ((oa, ra), (ob, rb), (oc, rc))]
        assert sts[0] == sts[1] == sts[2]
        assert bytes(FFI.buffer(FFI.addressof(oa, "pose"), FFI.sizeof("mec_pose_t"))) == \
            bytes(FFI.buffer(FFI.addressof(ob, "pose"), FFI.sizeof("mec_pose_t"))) == \
            bytes(FFI.buffer(FFI.addressof(oc, "pose"), FFI.sizeof("mec_pose_t")))


@PROPS
@given(st.integers(0, 3), st.integers(1, 2**31), st.sampled_from([-1, 1]))
def test_delta_beyond_the_limit_is_refused_and_resynchronised(wheel, excess, sign):
    limit = LIB.MEC_ODOM_MAX_DELTA_COUNTS
    delta = sign * min(limit + excess, 2**31 - 1)
    params = profile_params("kit-100mm", encoder_bits=32)
    _, odom = make_odometer(params)
    zero = FFI.new("uint32_t[4]", [7, 7, 7, 7])
    assert LIB.mec_odom_reset(odom, encode_pose((1.0, 2.0, 0.5)), zero) == LIB.MEC_OK
    before = bytes(FFI.buffer(FFI.addressof(odom, "pose"), FFI.sizeof("mec_pose_t")))
    new = [7, 7, 7, 7]
    new[wheel] = (7 + delta) % 2**32
    st_ = LIB.mec_odom_update(odom, FFI.new("uint32_t[4]", new))
    assert st_ == LIB.MEC_ERR_ODOM_DELTA
    assert bytes(FFI.buffer(FFI.addressof(odom, "pose"), FFI.sizeof("mec_pose_t"))) == before
    assert odom.fault_count == 1
    assert list(odom.last_counts) == new
    # The next step measures from the new reading: a zero motion step is accepted.
    assert LIB.mec_odom_update(odom, FFI.new("uint32_t[4]", new)) == LIB.MEC_OK
    assert bytes(FFI.buffer(FFI.addressof(odom, "pose"), FFI.sizeof("mec_pose_t"))) == before


def test_step_beyond_the_limit_is_refused():
    params = profile_params("kit-100mm", encoder_bits=32)
    fx, odom = make_odometer(params)
    cpr = params["encoder_cpr"]
    # Wheel turns for a 0.6 m straight step (limit 0.5 m), each delta within the count limit.
    turns = fx.robot.K @ np.array([0.6, 0.0, 0.0])
    d = np.round(turns * cpr / (2 * math.pi)).astype(np.int64)
    assert np.all(np.abs(d) <= LIB.MEC_ODOM_MAX_DELTA_COUNTS)
    zero = FFI.new("uint32_t[4]", [0, 0, 0, 0])
    assert LIB.mec_odom_reset(odom, encode_pose((0.0, 0.0, 0.0)), zero) == LIB.MEC_OK
    new = FFI.new("uint32_t[4]", [int(v) % 2**32 for v in d])
    assert LIB.mec_odom_update(odom, new) == LIB.MEC_ERR_ODOM_STEP
    assert odom.fault_count == 1
    assert odom.pose.x_q32_m == 0 and odom.pose.y_q32_m == 0 and odom.pose.heading == 0


@pytest.mark.parametrize("field,value,code", [
    ("encoder_bits", 8, "MEC_ERR_GEOM_ENCODER"),
    ("encoder_bits", 24, "MEC_ERR_GEOM_ENCODER"),
    ("encoder_cpr", 3, "MEC_ERR_GEOM_ENCODER"),
    ("encoder_cpr", 16777217, "MEC_ERR_GEOM_ENCODER"),
    ("control_period_us", 99, "MEC_ERR_GEOM_PERIOD"),
    ("control_period_us", 100001, "MEC_ERR_GEOM_PERIOD"),
    ("odom_integration", 2, "MEC_ERR_ODOM_MODE"),
    ("odom_integration", -1, "MEC_ERR_ODOM_MODE"),
])
def test_configure_refusals_change_nothing(field, value, code):
    params = profile_params("kit-100mm")
    fx, odom = make_odometer(params)
    LIB.mec_odom_reset(odom, encode_pose((5.0, 6.0, 1.0)), FFI.new("uint32_t[4]", [1, 2, 3, 4]))
    before = bytes(FFI.buffer(odom))
    bad = dict(params)
    bad[field] = value
    assert LIB.mec_odom_configure(odom, fwp.params_struct(CORE, bad), fx.geom) == getattr(LIB, code)
    assert bytes(FFI.buffer(odom)) == before


def test_null_pointers_are_refused():
    params = profile_params("kit-100mm")
    fx, odom = make_odometer(params)
    ps = fwp.params_struct(CORE, params)
    counts = FFI.new("uint32_t[4]")
    pose = encode_pose((0.0, 0.0, 0.0))
    assert LIB.mec_odom_configure(FFI.NULL, ps, fx.geom) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_configure(odom, FFI.NULL, fx.geom) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_configure(odom, ps, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_reset(FFI.NULL, pose, counts) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_reset(odom, FFI.NULL, counts) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_reset(odom, pose, FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_update(FFI.NULL, counts) == LIB.MEC_ERR_NULL
    assert LIB.mec_odom_update(odom, FFI.NULL) == LIB.MEC_ERR_NULL


@PROPS
@given(st.lists(st.integers(-3000, 3000), min_size=4, max_size=4))
def test_one_step_velocity_and_slip_outputs(delta):
    """The last-step outputs: body velocity = K^+ dphi / period, slip = n . dphi / period."""
    params = profile_params("kit-100mm", encoder_bits=32)
    fx, odom = make_odometer(params)
    LIB.mec_odom_reset(odom, encode_pose((0.0, 0.0, 0.0)), FFI.new("uint32_t[4]", [0] * 4))
    assert LIB.mec_odom_update(odom, FFI.new("uint32_t[4]", [d % 2**32 for d in delta])) == LIB.MEC_OK
    dt = params["control_period_us"] * 1e-6
    rate = np.array(delta, float) * (2 * math.pi / params["encoder_cpr"]) / dt
    nu = np.linalg.pinv(fx.robot.K) @ rate
    vel = FFI.new("int32_t[3]")
    LIB.mec_odom_velocity(odom, vel)
    got = np.array(list(vel), float) / 2**24
    assert np.max(np.abs(got - nu)) <= 1e-6
    n = np.array(list(fx.geom.null_q30), float) / 2**30
    assert abs(LIB.mec_odom_slip(odom) / 2**16 - rate @ n) <= 1e-4
