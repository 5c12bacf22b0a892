"""Kinematics and allocation of the core (mec_kinematics.h, mec_alloc.h) against the model.

Inputs are drawn over the operating envelope, encoded in the core's formats, and the model
(mecanum.model) is evaluated on the *decoded* inputs and on the robot with exactly the
core's parameters, so every difference is the core's own arithmetic:

- wheel rates within 1e-4 rad/s (inverse kinematics),
- voltages within 1 mV (inverse dynamics + minimum-energy allocation, unsaturated cases),
- forward kinematics and the slip residual consistent with the model,
- supply saturation against an exact double-precision min-max (mecanum.fw.oracle).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from fwcross import (CORE, FFI, LIB, PROFILES, ROBOTS, TOL_RATE_RAD_S, TOL_VOLT_V, accepted_fixture,
                     body_states, decode_acc, decode_vel, encode_acc, encode_vel, fixture_from_params,
                     profile_params, random_params)
from mecanum.fw import params as fwp
from mecanum.fw.oracle import minmax_null_step, saturate
from mecanum.model import allocation, dynamics, kinematics

PROPS = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
N_STATES = 3000

# Measured worst errors, printed by the envelope tests (pytest -s) for docs/verification.md.
_fixtures: dict[str, object] = {}


def profile_fixture(name: str):
    if name not in _fixtures:
        _fixtures[name] = fixture_from_params(name, profile_params(name))
    return _fixtures[name]


def core_null(fx) -> np.ndarray:
    return np.array(list(fx.geom.null_q30), dtype=float) / 2**30


def model_null_in_core_sign(fx) -> np.ndarray:
    """The model's n with the core's sign convention (first nonzero entry positive)."""
    n = kinematics.left_null_vector(fx.robot)
    first = n[np.argmax(np.abs(n) > 1e-12)]
    return n if first > 0 else -n


def core_ik(fx, nu_q: object) -> np.ndarray:
    out = FFI.new("int32_t[4]")
    LIB.mec_kin_inverse(fx.geom, nu_q, out)
    return np.array(list(out), dtype=float) / 2**16


def core_rates(fx, nus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Core IK of many states: (decoded inputs, rates)."""
    dec = np.empty_like(nus)
    rates = np.empty((len(nus), 4))
    for k, nu in enumerate(nus):
        q = encode_vel(nu)
        dec[k] = decode_vel(q)
        rates[k] = core_ik(fx, q)
    return dec, rates


def core_voltages(fx, nu, acc):
    """(decoded nu, decoded acc, torques, rates, voltages) of the core's feedforward."""
    qv, qa = encode_vel(nu), encode_acc(acc)
    rate = FFI.new("int32_t[4]")
    torque = FFI.new("int32_t[4]")
    volt = FFI.new("int32_t[4]")
    LIB.mec_kin_inverse(fx.geom, qv, rate)
    LIB.mec_alloc_torques(fx.geom, qv, qa, torque)
    LIB.mec_alloc_voltages(fx.geom, torque, rate, volt)
    return (decode_vel(qv), decode_acc(qa), np.array(list(torque), float) / 2**LIB.MEC_FRAC_TORQUE_FF,
            np.array(list(rate), float) / 2**16, np.array(list(volt), float) / 2**16)


def model_feedforward(robot, nu, acc):
    """Model torques and voltages for body velocity nu and body acceleration a_b (world
    acceleration in body axes): nu_dot = (a_x + omega v_y, a_y - omega v_x, omega_dot)."""
    nu = np.asarray(nu, float)
    acc = np.asarray(acc, float)
    w = nu[..., 2]
    nu_dot = np.stack([acc[..., 0] + w * nu[..., 1], acc[..., 1] - w * nu[..., 0], acc[..., 2]], -1)
    F = dynamics.generalized_force_body(robot, nu, nu_dot)
    return allocation.min_energy_torques(robot, F), allocation.min_energy_voltages(robot, nu, F)


def unsaturated_feedforward(fx, nus, accs):
    """For each state whose model voltages are all within the supply: (nu, acc, core torques,
    core rates, core voltages, model torques, model voltages), the core's outputs decoded and
    the model evaluated on the decoded inputs."""
    for nu, acc in zip(nus, accs):
        dnu, dacc, torque, rate, volt = core_voltages(fx, nu, acc)
        m_t, m_u = model_feedforward(fx.robot, dnu, dacc)
        if np.max(np.abs(m_u)) > fx.robot.supply_voltage_limit_v:
            continue
        yield nu, acc, torque, rate, volt, m_t, m_u


def unsaturated_feedforward_errors(fx, nus, accs) -> tuple[int, float, float]:
    """Over the unsaturated states (unsaturated_feedforward): (how many, worst
    |U_core - U_model| in V, worst |M_core - M_model| in N m) of the core's feedforward."""
    n_checked = 0
    worst_v = worst_t = 0.0
    for _nu, _acc, torque, _rate, volt, m_t, m_u in unsaturated_feedforward(fx, nus, accs):
        n_checked += 1
        worst_v = max(worst_v, np.max(np.abs(volt - m_u)))
        worst_t = max(worst_t, np.max(np.abs(torque - m_t)))
    return n_checked, worst_v, worst_t


def seeded_states(seed: int, n: int = N_STATES):
    """(a Generator seeded with ``seed``, n body velocities, n body accelerations drawn from it
    by body_states); the test may draw on from the Generator."""
    rng = np.random.default_rng(seed)
    nus, accs = body_states(rng, n)
    return rng, nus, accs


# ---- the two profiles over the whole envelope -----------------------------------------------

@pytest.mark.parametrize("name", PROFILES + ROBOTS[:1])
def test_profile_geometry_is_accepted_or_refused_as_documented(name):
    params = profile_params(name)
    geom = FFI.new("mec_geom_t *")
    st_ = LIB.mec_geom_compute(fwp.params_struct(CORE, params), geom)
    if name == "thesis-sim":
        # Unit wheel inertias on a 10 mm wheel: a feedforward entry of 100 N m per m/s^2,
        # beyond the documented 16; refused with the documented code, for that reason.
        assert st_ == LIB.MEC_ERR_GEOM_CONDITION
        robot = fwp.params_to_robot(CORE, params)
        assert robot.J_w33_kg_m2 * np.abs(robot.K).max() >= 16
    else:
        assert st_ == LIB.MEC_OK, f"{name}: {fwp.error_name(CORE, st_)}"


@pytest.mark.parametrize("name", ROBOTS)
def test_inverse_kinematics_within_1e_4_rad_s(name):
    fx = profile_fixture(name)
    _, nus, _ = seeded_states(11)
    dec, rates = core_rates(fx, nus)
    ref = kinematics.inverse_kinematics_body(fx.robot, dec)
    err = np.max(np.abs(rates - ref))
    print(f"\n{name}: inverse kinematics worst |error| {err:.3g} rad/s over {N_STATES} states")
    assert err <= TOL_RATE_RAD_S


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_kinematics_and_residual_match_the_model(name):
    fx = profile_fixture(name)
    rng, nus, _ = seeded_states(12)
    rigid = kinematics.inverse_kinematics_body(fx.robot, nus)
    # Measured rates: a rigid motion plus slip on the wheels.
    rates = rigid + rng.normal(0, 0.5, rigid.shape)
    q = np.rint(rates * 2**16)
    n_model = model_null_in_core_sign(fx)
    np.testing.assert_allclose(core_null(fx), n_model, atol=2e-8)
    worst_v = worst_r = 0.0
    out = FFI.new("mec_body_vel_t *")
    for k in range(len(q)):
        buf = FFI.new("int32_t[4]", [int(x) for x in q[k]])
        LIB.mec_kin_forward(fx.geom, buf, out)
        phi = q[k] / 2**16
        fk = kinematics.forward_kinematics(fx.robot, phi)
        worst_v = max(worst_v, np.max(np.abs(decode_vel(out) - fk.nu)))
        res = LIB.mec_kin_residual(fx.geom, buf) / 2**16
        worst_r = max(worst_r, abs(res - phi @ n_model))
    print(f"\n{name}: forward kinematics worst |error| {worst_v:.3g}, residual {worst_r:.3g}")
    assert worst_v <= 2e-6
    assert worst_r <= TOL_RATE_RAD_S


@pytest.mark.parametrize("name", ROBOTS)
def test_feedforward_voltages_within_1_mv(name):
    fx = profile_fixture(name)
    _, nus, accs = seeded_states(13)
    # A third of the states slow and gentle, so the thesis robot (whose direct-drive motors
    # need about 7 V per m/s^2) has unsaturated cases too.
    nus[: N_STATES // 3] *= 0.2
    accs[: N_STATES // 3] *= 1e-2
    n_checked, worst, worst_t = unsaturated_feedforward_errors(fx, nus, accs)
    print(f"\n{name}: {n_checked} unsaturated states, worst |U error| {worst * 1e3:.3g} mV, "
          f"worst |M error| {worst_t:.3g} N m")
    assert n_checked >= N_STATES // 20
    assert worst <= TOL_VOLT_V


# ---- random geometries: properties ----------------------------------------------------------

@PROPS
@given(random_params(), st.integers(0, 2**32 - 1))
def test_random_geometry_kinematics(params, seed):
    fx = accepted_fixture("random", params)
    _, nus, _ = seeded_states(seed, 50)
    dec, rates = core_rates(fx, nus)
    ref = kinematics.inverse_kinematics_body(fx.robot, dec)
    assert np.max(np.abs(rates - ref)) <= TOL_RATE_RAD_S
    # IK then FK returns the motion (the rates' rounding to Q16 is all that is lost), and a
    # rigid motion has no slip residual.
    out = FFI.new("mec_body_vel_t *")
    pinv = np.linalg.pinv(fx.robot.K)
    bound = np.abs(pinv).sum(axis=1) * 2**-16 + 2e-6
    for k in range(len(nus)):
        buf = FFI.new("int32_t[4]", [int(round(x * 2**16)) for x in rates[k]])
        LIB.mec_kin_forward(fx.geom, buf, out)
        assert np.all(np.abs(decode_vel(out) - dec[k]) <= bound + np.abs(pinv) @ np.abs(rates[k] - ref[k]))
        assert abs(LIB.mec_kin_residual(fx.geom, buf)) / 2**16 <= TOL_RATE_RAD_S


@PROPS
@given(random_params(), st.integers(0, 2**32 - 1))
def test_random_geometry_feedforward_is_the_model_optimum(params, seed):
    fx = accepted_fixture("random", params)
    _, nus, accs = seeded_states(seed, 30)
    # Half of them slow and gentle, so every drive (some need volts per mm/s) has unsaturated
    # states to compare.
    nus[:10] *= 0.05
    nus[10:15] *= 1e-3
    accs[:15] *= 1e-3
    n = model_null_in_core_sign(fx)
    # The two-stage path rounds each torque to Q20 before the motor law divides it by C_u: on a
    # drive with a small C_u (a few mN m per volt) that rounding alone is a fraction of a mV, so
    # its bound adds half a torque unit over C_u to the 1 mV. The tick uses the fused pass
    # whenever the geometry has one (ffv_fused), with no intermediate torque: 1 mV flat.
    two_stage_tol_v = TOL_VOLT_V + 0.5 * 2.0**-LIB.MEC_FRAC_TORQUE_FF / fx.robot.cu_n_m_per_v
    fused = fx.geom.ffv_fused != 0
    checked = 0
    for nu, acc, torque, rate, volt, _m_t, m_u in unsaturated_feedforward(fx, nus, accs):
        checked += 1
        assert np.max(np.abs(volt - m_u)) <= two_stage_tol_v
        if fused:
            vf = FFI.new("int32_t[4]")
            LIB.mec_alloc_ff_voltages(fx.geom, encode_vel(nu), encode_acc(acc),
                                      FFI.new("int32_t[4]", [int(round(r * 2**16)) for r in rate]), vf)
            assert np.max(np.abs(np.array(list(vf), float) / 2**16 - m_u)) <= TOL_VOLT_V
        # Optimality: no null-space step lowers the energy, i.e. the torques carry no
        # component along n beyond rounding.
        assert abs(torque @ n) <= 4 * 2.0**-LIB.MEC_FRAC_TORQUE_FF + 1e-6 * np.abs(torque).sum()
    # a drive too weak for even the gentle states (every one above the supply) has nothing to
    # compare: that example is discarded, not passed
    assume(checked > 0)


# ---- supply saturation ---------------------------------------------------------------------

volts = st.lists(st.integers(-40 * 2**16, 40 * 2**16), min_size=4, max_size=4)


@PROPS
@given(st.sampled_from(ROBOTS + ("random",)), volts, st.integers(2**16 // 10, 30 * 2**16),
       random_params())
def test_saturation_invariants(which, u_q16, limit_q16, rparams):
    if which == "random":
        fx = accepted_fixture("random", rparams)
    else:
        fx = profile_fixture(which)
    u = FFI.new("int32_t[4]", u_q16)
    flags = LIB.mec_alloc_saturate(fx.geom, u, limit_q16)
    got = np.array(list(u), dtype=np.int64)
    U0 = np.array(u_q16, dtype=float) / 2**16
    limit = limit_q16 / 2**16
    n = core_null(fx)
    ref = saturate(U0, n, limit)
    # Never above the limit, exactly.
    assert np.max(np.abs(got)) <= limit_q16
    if not ref.null_used:
        assert flags == 0 and list(got) == list(u_q16)
        return
    lsb = 2**-16
    if ref.peak_after_null_v < np.max(np.abs(U0)) - 4 * lsb:
        # The null step lowers the peak by more than rounding: the core must have used it.
        assert flags & LIB.MEC_ALLOC_SAT_NULL
    if ref.peak_after_null_v > limit + 4 * lsb:
        assert flags & LIB.MEC_ALLOC_SAT_SCALED
    elif ref.peak_after_null_v < limit - 4 * lsb:
        assert not flags & LIB.MEC_ALLOC_SAT_SCALED
    assert flags != 0 and flags & ~(LIB.MEC_ALLOC_SAT_NULL | LIB.MEC_ALLOC_SAT_SCALED) == 0
    U = got / 2**16
    P = np.eye(4) - np.outer(n, n)
    if flags & LIB.MEC_ALLOC_SAT_SCALED:
        # Largest |U| at the limit, and the direction kept: the part outside the null space
        # is the input's, scaled by limit / (min-max peak).
        assert np.max(np.abs(U)) >= limit - TOL_VOLT_V
        np.testing.assert_allclose(P @ U, (limit / ref.peak_after_null_v) * (P @ U0), atol=TOL_VOLT_V)
    else:
        # Only the null space was used: body forces unchanged, the peak is the min-max one.
        np.testing.assert_allclose(P @ U, P @ U0, atol=TOL_VOLT_V)
        assert abs(np.max(np.abs(U)) - ref.peak_after_null_v) <= TOL_VOLT_V


@pytest.mark.parametrize("name", ROBOTS)
def test_saturated_feedforward_keeps_the_motion(name):
    """Feedforward beyond the supply: after saturation the body force direction is kept."""
    fx = profile_fixture(name)
    _, nus, accs = seeded_states(14, 500)
    limit_q16 = fx.geom.supply_q16
    n = core_null(fx)
    hit = 0
    for nu, acc in zip(nus, accs):
        *_, volt = core_voltages(fx, nu, acc)
        if np.max(np.abs(volt)) <= limit_q16 / 2**16:
            continue
        hit += 1
        u = FFI.new("int32_t[4]", [int(round(v * 2**16)) for v in volt])
        flags = LIB.mec_alloc_saturate(fx.geom, u, limit_q16)
        got = np.array(list(u), float) / 2**16
        ref = saturate(volt, n, limit_q16 / 2**16)
        assert flags & LIB.MEC_ALLOC_SAT_NULL
        assert np.max(np.abs(got)) <= limit_q16 / 2**16
        P = np.eye(4) - np.outer(n, n)
        np.testing.assert_allclose(P @ got, P @ ref.volt_v, atol=TOL_VOLT_V)
    assert hit > 50


def test_minmax_reference_is_optimal():
    """The oracle's null step against a dense scan (guards the reference itself)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        U = rng.normal(0, 10, 4)
        n = rng.normal(0, 1, 4)
        n /= np.linalg.norm(n)
        alpha, peak = minmax_null_step(U, n)
        scan = np.linspace(alpha - 50, alpha + 50, 20001)
        f = np.max(np.abs(U[None] + scan[:, None] * n[None]), axis=1)
        assert peak <= f.min() + 1e-9


def test_weak_motor_voltage_error():
    """The thesis's drive (no gearbox, C_u = 1.75e-3 N m/V) on the kit's geometry.

    U = M / C_u amplifies the torque's rounding 571 times for this motor: the feedforward
    torque's format (MEC_FRAC_TORQUE_FF) must be fine enough for 1 mV (Q15.16 would give
    4.4 mV).
    """
    params = profile_params("kit-100mm", gear_ratio_milli=1000)
    fx = fixture_from_params("kit-direct-drive", params)
    _, nus, accs = seeded_states(15, 400)
    checked, worst, _ = unsaturated_feedforward_errors(fx, nus * 0.2, accs * 0.05)
    print(f"\nkit geometry, direct drive: {checked} states, worst |U error| {worst * 1e3:.3g} mV")
    assert checked > 100
    assert worst <= TOL_VOLT_V
