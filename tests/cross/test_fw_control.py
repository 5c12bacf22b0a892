"""The control tick (mec_control.h) against the model, in the world frame.

A trajectory anywhere within 1 km of the origin, at any heading, runs through
``mec_control_cycle`` (the tick and its odometry step); at every tick the core's own world reference (decoded) is handed to the
model, which gives the body velocity, the wheel rates and the minimum-energy voltages:

- wheel rates within 1e-4 rad/s and feedforward voltages within 1 mV (unsaturated ticks);
- with the feedback gains at zero the applied voltages are the saturated feedforward: the
  largest |U| at the supply limit, the direction outside the null space kept, the flags set;
- parameter refusals through mec_param_set / mec_param_set_control change nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwcross import CORE, FFI, LIB, TOL_RATE_RAD_S, TOL_VOLT_V, profile_params
from mecanum.fw import params as fwp
from mecanum.fw.oracle import saturate, traj_coefficient_peak
from mecanum.fw.q import bangle_to_rad
from mecanum.model import allocation

PROPS = settings(max_examples=25, deadline=None, derandomize=True, database=None)
FIELDS = ("x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s", "omega_urad_s",
          "ax_um_s2", "ay_um_s2", "alpha_urad_s2")


def controller(params: dict, pose=(0.0, 0.0, 0.0), counts=(0, 0, 0, 0)):
    ctl = FFI.new("mec_ctl_t *")
    p = FFI.new("mec_pose_t *")
    p.x_q32_m = int(round(pose[0] * 2**32))
    p.y_q32_m = int(round(pose[1] * 2**32))
    p.heading = int(round((pose[2] / (2 * math.pi)) % 1.0 * 2**64)) % 2**64
    c = FFI.new("uint32_t[4]", list(counts))
    st_ = LIB.mec_control_init(ctl, fwp.params_struct(CORE, params), p, c)
    assert st_ == LIB.MEC_OK, fwp.error_name(CORE, st_)
    return ctl


def segments(rng, x0_um: int, y0_um: int, psi0_urad: int, n: int):
    """A start at rest and n segments within the envelope (3 m/s, 10 rad/s, 5 m/s^2)."""
    start = [x0_um, y0_um, psi0_urad, 0, 0, 0, 0, 0, 0]
    segs = []
    x, y, psi = x0_um, y0_um, psi0_urad
    prev = start
    while len(segs) < n:
        dur = int(rng.integers(400_000, 1_500_000))
        dist = rng.uniform(0.2, 0.6) * 3.0 * dur
        a = rng.uniform(-math.pi, math.pi)
        nx, ny = int(x + dist * math.cos(a)), int(y + dist * math.sin(a))
        npsi = int(psi + rng.uniform(-6.0, 6.0) * dur)
        last = len(segs) == n - 1
        sp = 0.0 if last else rng.uniform(0, 2.5)
        b = rng.uniform(-math.pi, math.pi)
        mot = [int(sp * math.cos(b) * 1e6), int(sp * math.sin(b) * 1e6),
               0 if last else int(rng.uniform(-8, 8) * 1e6),
               0 if last else int(rng.uniform(-2, 2) * 1e6), 0 if last else int(rng.uniform(-2, 2) * 1e6),
               0 if last else int(rng.uniform(-8, 8) * 1e6)]
        end = [nx, ny, npsi] + mot
        if traj_coefficient_peak(prev, end, dur, LIB) > 0.5:
            continue  # keep to segments the core can represent (tested in test_fw_traj.py)
        segs.append((dur, end))
        prev, x, y, psi = end, nx, ny, npsi
    arr = FFI.new("mec_traj_segment_t[]", len(segs))
    for i, (dur, end) in enumerate(segs):
        arr[i].duration_us = dur
        for f, v in zip(FIELDS, end):
            setattr(arr[i].end, f, int(v))
    sp_ = FFI.new("mec_traj_point_t *")
    for f, v in zip(FIELDS, start):
        setattr(sp_, f, int(v))
    return sp_, arr, len(segs), sum(d for d, _ in segs)


def run(ctl, params, start, arr, count, total_us, check):
    bad = FFI.new("uint32_t *")
    st_ = LIB.mec_control_start(ctl, start, arr, count, bad)
    assert st_ == LIB.MEC_OK, f"{fwp.error_name(CORE, st_)} at segment {bad[0]}"
    inp = FFI.new("mec_ctl_input_t *")
    out = FFI.new("mec_ctl_output_t *")
    snap = FFI.new("mec_ctl_snapshot_t *")
    n_ticks = total_us // params["control_period_us"]
    for _ in range(n_ticks):
        assert LIB.mec_control_cycle(ctl, inp, out) == LIB.MEC_OK
        # the telemetry of the tick (reference, body-frame reference) comes from the snapshot
        assert LIB.mec_control_snapshot(ctl, snap) == LIB.MEC_OK
        check(out, snap)


def decoded_ref(snap):
    r = snap.ref
    psi = bangle_to_rad(r.psi)
    qd = np.array([r.vx_q24_m_s / 2**24, r.vy_q24_m_s / 2**24, r.omega_q24_rad_s / 2**24])
    qdd = np.array([r.ax_q20_m_s2 / 2**20, r.ay_q20_m_s2 / 2**20, r.alpha_q20_rad_s2 / 2**20])
    return psi, qd, qdd, (r.x_q32_m / 2**32, r.y_q32_m / 2**32)


@pytest.mark.parametrize("seed", [1, 2])
def test_tick_rates_and_voltages_at_any_heading_and_1_km(seed):
    params = profile_params("kit-100mm", rate_kp_uv_per_rad_s=0, rate_ki_uv_per_rad=0)
    robot = fwp.params_to_robot(CORE, params, "kit")
    rng = np.random.default_rng(seed)
    ang = rng.uniform(-math.pi, math.pi)
    x0, y0 = int(990e6 * math.cos(ang)), int(990e6 * math.sin(ang))  # 990 m from the origin
    psi0 = int(rng.uniform(-1000.0, 1000.0) * 1e6)  # far-unwrapped heading
    ctl = controller(params, (x0 * 1e-6, y0 * 1e-6, psi0 * 1e-6))
    start, arr, count, total = segments(rng, x0, y0, psi0, 4)
    limit = robot.supply_voltage_limit_v
    n = np.array(list(ctl.geom.null_q30), float) / 2**30
    P = np.eye(4) - np.outer(n, n)
    stats = {"rate": 0.0, "volt": 0.0, "nu": 0.0, "unsat": 0, "sat": 0, "r": 0.0}

    def check(out, snap):
        psi, qd, qdd, pos = decoded_ref(snap)
        stats["r"] = max(stats["r"], math.hypot(*pos))
        ff = allocation.feedforward(robot, psi, qd, qdd)
        nu = np.array([snap.nu_ref.vx_q24_m_s, snap.nu_ref.vy_q24_m_s, snap.nu_ref.omega_q24_rad_s], float) / 2**24
        stats["nu"] = max(stats["nu"], np.max(np.abs(nu - ff.nu)))
        rate = np.array(list(out.rate_ref_q16), float) / 2**16
        stats["rate"] = max(stats["rate"], np.max(np.abs(rate - ff.phi_dot_rad_s)))
        u_ff = np.array(list(out.volt_ff_q16), float) / 2**16
        u = np.array(list(out.volt_q16), float) / 2**16
        assert np.max(np.abs(np.array(list(out.volt_q16)))) <= ctl.geom.supply_q16
        if np.max(np.abs(ff.voltages_v)) <= limit:
            stats["unsat"] += 1
            stats["volt"] = max(stats["volt"], np.max(np.abs(u_ff - ff.voltages_v)))
        ref = saturate(u_ff, n, limit)
        if ref.null_used and abs(ref.peak_after_null_v - limit) > 1e-3:
            stats["sat"] += 1
            assert out.flags & LIB.MEC_CTL_FLAG_SAT_NULL
            assert bool(out.flags & LIB.MEC_CTL_FLAG_SAT_SCALED) == ref.scaled
            if ref.scaled:
                assert np.max(np.abs(u)) >= limit - TOL_VOLT_V
            np.testing.assert_allclose(P @ u, P @ ref.volt_v, atol=TOL_VOLT_V)
        elif not ref.null_used:
            assert list(out.volt_q16) == list(out.volt_ff_q16)

    run(ctl, params, start, arr, count, total, check)
    print(f"\nseed {seed}: up to {stats['r']:.1f} m from the origin; worst |nu error| {stats['nu']:.3g}, "
          f"|rate error| {stats['rate']:.3g} rad/s, |U_ff error| {stats['volt'] * 1e3:.3g} mV "
          f"({stats['unsat']} unsaturated ticks, {stats['sat']} saturated)")
    assert stats["r"] > 980.0
    assert stats["unsat"] > 100
    assert stats["rate"] <= TOL_RATE_RAD_S
    assert stats["volt"] <= TOL_VOLT_V
    assert stats["nu"] <= 2e-6


# ---- parameter refusals ------------------------------------------------------------------------

def table():
    return fwp.param_table(CORE)


@PROPS
@given(st.integers(0, LIB.MEC_PARAM_COUNT - 1), st.integers(-(2**31), 2**31 - 1))
def test_param_set_refusal_changes_nothing(index, value):
    params = profile_params("kit-100mm")
    ps = fwp.params_struct(CORE, params)
    geom = fwp.compute_geometry(CORE, params)
    p_before, g_before = bytes(FFI.buffer(ps)), bytes(FFI.buffer(geom))
    row = table()[index]
    st_ = LIB.mec_param_set(ps, geom, index, value)
    if not row.min <= value <= row.max:
        assert st_ == LIB.MEC_ERR_PARAM_RANGE
        assert LIB.mec_param_check(index, value) == LIB.MEC_ERR_PARAM_RANGE
    else:
        assert LIB.mec_param_check(index, value) == LIB.MEC_OK
        # Inside the range, the set is the whole-robot validation of mec_geom_compute.
        trial = {k: (list(v) if isinstance(v, list) else v) for k, v in params.items()}
        if row.element is None:
            trial[row.field] = value
        else:
            trial[row.field][row.element] = value
        expect = LIB.mec_geom_compute(fwp.params_struct(CORE, trial), FFI.new("mec_geom_t *"))
        assert st_ == expect
    if st_ != LIB.MEC_OK:
        assert bytes(FFI.buffer(ps)) == p_before and bytes(FFI.buffer(geom)) == g_before
    else:
        got = FFI.new("int32_t *")
        assert LIB.mec_param_get(ps, index, got) == LIB.MEC_OK and got[0] == value


@PROPS
@given(st.integers(0, LIB.MEC_PARAM_COUNT - 1), st.integers(-(2**31), 2**31 - 1))
def test_param_set_control_refusal_changes_nothing(index, value):
    params = profile_params("kit-100mm")
    ctl = controller(params, (10.0, -20.0, 1.0), (5, 6, 7, 8))
    before = bytes(FFI.buffer(ctl))
    st_ = LIB.mec_param_set_control(ctl, index, value)
    row = table()[index]
    if not row.min <= value <= row.max:
        assert st_ == LIB.MEC_ERR_PARAM_RANGE
    if st_ != LIB.MEC_OK:
        assert bytes(FFI.buffer(ctl)) == before
    else:
        got = FFI.new("int32_t *")
        assert LIB.mec_param_get(FFI.addressof(ctl, "params"), index, got) == LIB.MEC_OK
        assert got[0] == value
        # The pose survives a parameter change.
        assert ctl.odom.pose.x_q32_m == 10 * 2**32


def test_param_lookup_and_table_contract():
    rows = table()
    assert [r.index for r in rows] == list(range(LIB.MEC_PARAM_COUNT))
    assert len({r.name for r in rows}) == len(rows)
    # Every field of mec_robot_params_t is in the table exactly once per element.
    cover = {(r.field, r.element) for r in rows}
    for name, fld in FFI.typeof("mec_robot_params_t").fields:
        n = fld.type.length if fld.type.kind == "array" else None
        want = {(name, i) for i in range(n)} if n else {(name, None)}
        assert want <= cover, name
    idx = FFI.new("uint32_t *", 999)
    for r in rows:
        assert len(r.name) <= LIB.MEC_PARAM_NAME_MAX and r.name == r.name.upper()
        assert LIB.mec_param_find(r.name.encode(), idx) == LIB.MEC_OK and idx[0] == r.index
        assert r.min <= r.default <= r.max
        assert r.unit in fwp.UNIT_SCALE
    idx[0] = 999
    assert LIB.mec_param_find(b"NO_SUCH_PARAM", idx) == LIB.MEC_ERR_PARAM_NAME and idx[0] == 999
    assert LIB.mec_param_find(FFI.NULL, idx) == LIB.MEC_ERR_NULL
    assert LIB.mec_param_find(rows[0].name.encode(), FFI.NULL) == LIB.MEC_ERR_NULL
    assert LIB.mec_param_info(LIB.MEC_PARAM_COUNT) == FFI.NULL
    ps = FFI.new("mec_robot_params_t *")
    v = FFI.new("int32_t *")
    assert LIB.mec_param_get(ps, LIB.MEC_PARAM_COUNT, v) == LIB.MEC_ERR_PARAM_INDEX
    assert LIB.mec_param_check(LIB.MEC_PARAM_COUNT, 0) == LIB.MEC_ERR_PARAM_INDEX
    g = FFI.new("mec_geom_t *")
    assert LIB.mec_param_set(ps, g, LIB.MEC_PARAM_COUNT, 0) == LIB.MEC_ERR_PARAM_INDEX
    assert LIB.mec_param_set(FFI.NULL, g, 0, 0) == LIB.MEC_ERR_NULL
    # The defaults form a valid robot.
    LIB.mec_param_defaults(ps)
    assert LIB.mec_geom_compute(ps, g) == LIB.MEC_OK
    assert fwp.struct_to_dict(CORE, ps) == fwp.default_params(CORE)


GEOM_REFUSALS = [
    ("wheel_radius_um", 0, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_WHEEL_RADIUS"),
    ("roller_angle_mdeg", [0, -45000, -45000, 45000], None, "MEC_ERR_GEOM_ROLLER_ANGLE"),
    ("roller_angle_mdeg", [180000, -45000, -45000, 45000], None, "MEC_ERR_GEOM_ROLLER_ANGLE"),
    ("roller_angle_mdeg", [45000, 45000, 45000, 45000], None, "MEC_ERR_GEOM_RANK"),
    ("wheel_x_um", [5000001, 120000, -100000, -100000], "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_POSITION"),
    ("mass_body_mg", 0, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_MASS"),
    ("mass_wheel_mg", -1, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_MASS"),
    ("inertia_body_gcm2", -1, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_INERTIA"),
    ("motor_torque_nom_unm", 10500, None, "MEC_ERR_GEOM_MOTOR"),
    ("motor_voltage_nom_mv", 0, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_MOTOR"),
    ("supply_limit_mv", 0, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_SUPPLY"),
    ("supply_limit_mv", 100001, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_SUPPLY"),
    ("encoder_cpr", 3, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_ENCODER"),
    ("encoder_bits", 24, None, "MEC_ERR_GEOM_ENCODER"),
    ("control_period_us", 99, "MEC_ERR_PARAM_RANGE", "MEC_ERR_GEOM_PERIOD"),
    ("odom_integration", 2, "MEC_ERR_PARAM_RANGE", "MEC_ERR_ARG"),
    ("rate_kp_uv_per_rad_s", -1, "MEC_ERR_PARAM_RANGE", "MEC_ERR_ARG"),
]


@pytest.mark.parametrize("field,value,set_code,geom_code", GEOM_REFUSALS,
                         ids=[f"{f}={v}" for f, v, _, _ in GEOM_REFUSALS])
def test_every_bad_robot_gets_its_documented_code(field, value, set_code, geom_code):
    params = profile_params("kit-100mm")
    bad = dict(params)
    bad[field] = value
    geom = FFI.new("mec_geom_t *")
    before = bytes(FFI.buffer(geom))
    assert LIB.mec_geom_compute(fwp.params_struct(CORE, bad), geom) == getattr(LIB, geom_code)
    assert bytes(FFI.buffer(geom)) == before
    # Through the table: the first differing element, set on the good robot.
    rows = [r for r in table() if r.field == field]
    for r in rows:
        old = params[field] if r.element is None else params[field][r.element]
        new = value if r.element is None else value[r.element]
        if old == new:
            continue
        ps = fwp.params_struct(CORE, params)
        g = fwp.compute_geometry(CORE, params)
        snapshot = (bytes(FFI.buffer(ps)), bytes(FFI.buffer(g)))
        st_ = LIB.mec_param_set(ps, g, r.index, new)
        if set_code is not None:
            assert st_ == getattr(LIB, set_code)
        else:
            # In range: the set gives what mec_geom_compute says of the robot with this one
            # value changed.
            one = {k: (list(v) if isinstance(v, list) else v) for k, v in params.items()}
            if r.element is None:
                one[field] = new
            else:
                one[field][r.element] = new
            assert st_ == LIB.mec_geom_compute(fwp.params_struct(CORE, one), FFI.new("mec_geom_t *"))
        if st_ != LIB.MEC_OK:
            assert (bytes(FFI.buffer(ps)), bytes(FFI.buffer(g))) == snapshot
        break


def test_null_pointers_of_the_tick_and_geometry():
    params = profile_params("kit-100mm")
    ctl = controller(params)
    inp = FFI.new("mec_ctl_input_t *")
    out = FFI.new("mec_ctl_output_t *")
    for fn in (LIB.mec_control_tick, LIB.mec_control_odometry, LIB.mec_control_cycle):
        before = bytes(FFI.buffer(ctl))
        assert fn(FFI.NULL, inp, out) == LIB.MEC_ERR_NULL
        assert fn(ctl, FFI.NULL, out) == LIB.MEC_ERR_NULL
        assert fn(ctl, inp, FFI.NULL) == LIB.MEC_ERR_NULL
        assert bytes(FFI.buffer(ctl)) == before
    assert LIB.mec_geom_compute(FFI.NULL, FFI.new("mec_geom_t *")) == LIB.MEC_ERR_NULL
    assert LIB.mec_geom_compute(fwp.params_struct(CORE, params), FFI.NULL) == LIB.MEC_ERR_NULL
    # Idle: zero voltages and the idle flag.
    assert LIB.mec_control_cycle(ctl, inp, out) == LIB.MEC_OK
    assert list(out.volt_q16) == [0, 0, 0, 0] and out.flags & LIB.MEC_CTL_FLAG_IDLE


def test_init_and_start_refusals_change_nothing():
    params = profile_params("kit-100mm")
    ctl = controller(params, (1.0, 2.0, 0.5))
    before = bytes(FFI.buffer(ctl))
    bad = dict(params, wheel_radius_um=0)
    pose = FFI.new("mec_pose_t *")
    counts = FFI.new("uint32_t[4]")
    assert LIB.mec_control_init(ctl, fwp.params_struct(CORE, bad), pose, counts) == LIB.MEC_ERR_GEOM_WHEEL_RADIUS
    assert LIB.mec_control_set_params(ctl, fwp.params_struct(CORE, bad)) == LIB.MEC_ERR_GEOM_WHEEL_RADIUS
    assert LIB.mec_control_init(ctl, FFI.NULL, pose, counts) == LIB.MEC_ERR_NULL
    assert bytes(FFI.buffer(ctl)) == before
    # A refused trajectory keeps the controller idle and unchanged, with the bad index.
    seg = FFI.new("mec_traj_segment_t[]", 2)
    seg[0].duration_us = 1_000_000
    seg[1].duration_us = 0
    start = FFI.new("mec_traj_point_t *")
    idx = FFI.new("uint32_t *", 99)
    assert LIB.mec_control_start(ctl, start, seg, 2, idx) == LIB.MEC_ERR_TRAJ_DURATION
    assert idx[0] == 1
    assert LIB.mec_control_start(ctl, start, seg, 0, idx) == LIB.MEC_ERR_TRAJ_EMPTY
    assert LIB.mec_control_start(FFI.NULL, start, seg, 1, idx) == LIB.MEC_ERR_NULL
    assert bytes(FFI.buffer(ctl)) == before


def test_saturation_with_a_limit_at_or_below_zero_gives_zero_and_both_flags():
    params = profile_params("kit-100mm")
    geom = fwp.compute_geometry(CORE, params)
    for limit in (0, -1, -(2**31)):
        u = FFI.new("int32_t[4]", [100000, -5, 7, 2**31 - 1])
        flags = LIB.mec_alloc_saturate(geom, u, limit)
        assert list(u) == [0, 0, 0, 0]
        assert flags == LIB.MEC_ALLOC_SAT_NULL | LIB.MEC_ALLOC_SAT_SCALED


def test_slip_flag_follows_the_filtered_residual_and_its_threshold():
    """The per-step residual n . phi_dot (snapshot) is exact; the tick's slip output is its
    low-pass y += (r - y) / 2^shift, and the flag follows |y| against the threshold: a wheel
    that turns on its own sets it once the filter has passed the threshold; a rigid motion
    of the same size never does."""
    thr_mrad_s = 2000
    params = profile_params("kit-100mm", slip_threshold_mrad_s=thr_mrad_s, encoder_bits=32)
    robot = fwp.params_to_robot(CORE, params)
    ctl = controller(params)
    inp = FFI.new("mec_ctl_input_t *")
    out = FFI.new("mec_ctl_output_t *")
    snap = FFI.new("mec_ctl_snapshot_t *")
    cpr, dt = params["encoder_cpr"], params["control_period_us"] * 1e-6
    n = np.array(list(ctl.geom.null_q30), float) / 2**30
    shift = LIB.MEC_CTL_SLIP_FILTER_SHIFT
    counts = np.zeros(4, np.int64)
    per_count = 2 * math.pi / cpr / dt          # rad/s per count per tick
    rigid = np.rint(robot.K @ np.array([1.5, -0.7, 4.0]) / per_count).astype(np.int64)
    filt = 0.0
    seen = []
    slip_counts = int(math.ceil(3 * thr_mrad_s * 1e-3 / (abs(n[0]) * per_count)))
    for k in range(120):
        # a rigid motion first, then wheel 1 slipping by three times the threshold, then rigid
        delta = rigid + (np.array([slip_counts, 0, 0, 0]) if 30 <= k < 70 else 0)
        counts += delta
        for i in range(4):
            inp.enc_counts[i] = int(counts[i]) % 2**32
        assert LIB.mec_control_cycle(ctl, inp, out) == LIB.MEC_OK
        assert LIB.mec_control_snapshot(ctl, snap) == LIB.MEC_OK
        residual = float(delta @ n) * per_count
        assert abs(snap.slip_step_q16_rad_s / 2**16 - residual) <= TOL_RATE_RAD_S
        filt += (residual - filt) / 2**shift
        # the filter's own rounding adds at most half a unit per step: 8 units of Q16
        assert abs(out.slip_q16_rad_s / 2**16 - filt) <= TOL_RATE_RAD_S + 8 / 2**16
        flag = bool(out.flags & LIB.MEC_CTL_FLAG_SLIP)
        if abs(filt) > thr_mrad_s * 1e-3 + 1e-3:
            assert flag, (k, filt)
        elif abs(filt) < thr_mrad_s * 1e-3 - 1e-3:
            assert not flag, (k, filt)
        seen.append(flag)
    assert not any(seen[:30]) and any(seen[30:70])
    assert not seen[-1]