/*
 * test_alloc.c - feedforward torques and voltages against the double-precision model of the
 * conventions (inverse dynamics plus minimum-energy allocation, DC motor law), and the supply
 * saturation against a brute-force double min-max over the null direction.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanum/mec_alloc.h"
#include "mecanum/mec_control.h"
#include "test_geometry_model.h"
#include "test_motion_inputs.h"

static uint64_t rng = 0x13198A2E03707344u;
static double urand(double lim)
{
    return urand_from(&rng, lim);
}

static void check_feedforward(robot_fn robot, const char *name)
{
    mec_robot_params_t p;
    mec_geom_t g;
    model_t md;
    double max_m = 0, max_u = 0, max_f = 0;
    int t;
    robot(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    assert_int_equal(g.ffv_fused, 1);
    model_build(&p, &md);
    for (t = 0; t < 20000; ++t) {
        double nu[3];
        double acc[3];
        double torque[4], volt[4];
        mec_body_vel_t v;
        mec_body_acc_t a;
        int32_t rate[4], m16[4], u16[4], f16[4];
        int i;
        random_nu(&rng, nu);
        acc[0] = urand(5.0);
        acc[1] = urand(5.0);
        acc[2] = urand(30.0);
        quantise_nu(nu, &v);
        a.ax_q20_m_s2 = q(acc[0], 20);
        a.ay_q20_m_s2 = q(acc[1], 20);
        a.alpha_q20_rad_s2 = q(acc[2], 20);
        acc[0] = a.ax_q20_m_s2 / 1048576.0;
        acc[1] = a.ay_q20_m_s2 / 1048576.0;
        acc[2] = a.alpha_q20_rad_s2 / 1048576.0;
        model_alloc(&md, nu, acc, torque, volt);
        mec_kin_inverse(&g, &v, rate);
        mec_alloc_torques(&g, &v, &a, m16);
        mec_alloc_voltages(&g, m16, rate, u16);
        mec_alloc_ff_voltages(&g, &v, &a, rate, f16);
        for (i = 0; i < 4; ++i) {
            max_m = fmax(max_m, fabs(m16[i] / 1048576.0 - torque[i]));
            max_u = fmax(max_u, fabs(u16[i] / 65536.0 - volt[i]));
            max_f = fmax(max_f, fabs(f16[i] / 65536.0 - volt[i]));
        }
    }
    print_message("%s: max |torque error| %.3g N m, max |voltage error| %.3g V, fused %.3g V\n", name, max_m, max_u,
                  max_f);
    assert_true(max_u < 1e-3); /* the requirement: 1 mV */
    assert_true(max_f < 1e-3);
    assert_true(max_m < 2e-6);
}

static void test_ff_thesis(void **s) { (void)s; check_feedforward(robot_thesis, "thesis"); }
static void test_ff_kit(void **s) { (void)s; check_feedforward(robot_kit, "kit"); }
static void test_ff_general(void **s) { (void)s; check_feedforward(robot_general, "general"); }

/*
 * A heavy robot on weak motors: 1 / C_u times the feedforward no longer fits the fused
 * matrices' bounds, so the geometry leaves them zero (ffv_fused = 0) and the tick takes the
 * torque-then-voltage path; the robot itself stays valid.
 */
static void test_ff_not_fused(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    int i, j;
    (void)state;
    robot_kit(&p);
    p.mass_body_mg = 100000000;      /* 100 kg: about 10 N m per m/s^2 at the 0.4 m wheels */
    p.wheel_radius_um = 400000;
    p.motor_torque_stall_unm = 1000; /* 1 mN m stall, 12 V, N = 30: C_u = 2.5e-3 N m/V */
    p.motor_torque_nom_unm = 250;
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    assert_int_equal(g.ffv_fused, 0);
    for (i = 0; i < 4; ++i) {
        for (j = 0; j < MEC_FFV_COLS; ++j) assert_int_equal(g.ffv_q[i][j], 0);
    }
    /* the tick of such a robot: its feedforward is the torques then the motor law, of the
     * body-frame reference the snapshot reports */
    {
        mec_ctl_t ctl;
        mec_pose_t pose = {0, 0, 0};
        uint32_t counts[4] = {0, 0, 0, 0};
        mec_traj_point_t start;
        mec_traj_segment_t seg;
        mec_ctl_input_t in;
        mec_ctl_output_t out;
        mec_ctl_snapshot_t snap;
        int32_t torque[4], volt[4];
        int t;
        memset(&start, 0, sizeof start);
        memset(&seg, 0, sizeof seg);
        seg.duration_us = 100000;
        seg.end.x_um = 1000;
        seg.end.vx_um_s = 20000;
        seg.end.omega_urad_s = 200000;
        seg.end.psi_urad = 10000;
        assert_int_equal(mec_control_init(&ctl, &p, &pose, counts), MEC_OK);
        assert_int_equal(mec_control_start(&ctl, &start, &seg, 1u, NULL), MEC_OK);
        memset(&in, 0, sizeof in);
        for (t = 0; t < 60; ++t) {
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_OK);
            mec_alloc_torques(&ctl.geom, &snap.nu_ref, &snap.acc_ref, torque);
            mec_alloc_voltages(&ctl.geom, torque, out.rate_ref_q16, volt);
            assert_memory_equal(out.volt_ff_q16, volt, sizeof volt);
        }
        assert_true(volt[0] != 0);
    }
}

/* Independent of the model's allocation formula: the torques for a pure forward acceleration,
 * mapped back through K^T, give the rigid-body generalized force of the conventions. */
static void test_generalized_force(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    model_t md;
    mec_body_vel_t v = {0, 0, 0};
    mec_body_acc_t a = {0, 0, 0};
    int32_t m16[4];
    double f[3] = {0, 0, 0};
    int i, j;
    (void)state;
    robot_kit(&p);
    p.inertia_wheel_spin_gmm2 = 0; /* no wheel spin: K^T M is the rigid-body force alone */
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    model_build(&p, &md);
    a.ax_q20_m_s2 = q(2.0, 20);
    mec_alloc_torques(&g, &v, &a, m16);
    for (j = 0; j < 3; ++j)
        for (i = 0; i < 4; ++i) f[j] += md.k[i][j] * (m16[i] / 1048576.0);
    /* F_x = m a, F_y = 0, tau = -c_y a (the wheel masses sit off G) */
    assert_true(fabs(f[0] - md.m * 2.0) < 1e-3);
    assert_true(fabs(f[1]) < 1e-3);
    assert_true(fabs(f[2] + md.cy * 2.0) < 1e-3);
}

/* ---- saturation ---- */

static double maxabs(const double u[4])
{
    return fmax(fmax(fabs(u[0]), fabs(u[1])), fmax(fabs(u[2]), fabs(u[3])));
}

/* min over alpha of max |u + alpha n|: the optimum is at a crossing of two of the lines
 * +-(u_i + alpha n_i); try every crossing (and alpha = 0). */
static double ref_minmax(const double u[4], const double n[4], double *alpha_out)
{
    double best = maxabs(u);
    double best_a = 0;
    int i, j, si, sj;
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j)
            for (si = -1; si <= 1; si += 2)
                for (sj = -1; sj <= 1; sj += 2) {
                    const double den = si * n[i] - sj * n[j];
                    double a, w[4];
                    int k;
                    if (fabs(den) < 1e-12) continue;
                    a = (sj * u[j] - si * u[i]) / den;
                    for (k = 0; k < 4; ++k) w[k] = u[k] + a * n[k];
                    if (maxabs(w) < best) {
                        best = maxabs(w);
                        best_a = a;
                    }
                }
    *alpha_out = best_a;
    return best;
}

static void check_saturation(robot_fn robot, int uniform)
{
    mec_robot_params_t p;
    mec_geom_t g;
    model_t md;
    int t;
    int seen_null = 0, seen_scaled = 0, seen_none = 0;
    robot(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    /* the symmetric robot takes the closed form of the null step, the general one the pairs */
    assert_int_equal(g.null_uniform, uniform);
    model_build(&p, &md);
    for (t = 0; t < 20000; ++t) {
        const double limit = 12.0;
        const int32_t lim16 = q(limit, 16);
        double u[4], out[4], alpha, opt;
        int32_t u16[4], before[4];
        uint32_t flags;
        int i;
        for (i = 0; i < 4; ++i) {
            u16[i] = q(urand((t % 3 == 0) ? 11.0 : 25.0), 16);
            before[i] = u16[i];
            u[i] = u16[i] / 65536.0;
        }
        flags = mec_alloc_saturate(&g, u16, lim16);
        for (i = 0; i < 4; ++i) out[i] = u16[i] / 65536.0;
        for (i = 0; i < 4; ++i) assert_true(abs(u16[i]) <= lim16); /* exactly within the limit */
        if (maxabs(u) <= limit) {
            assert_int_equal(flags, 0u);
            assert_memory_equal(u16, before, sizeof u16);
            ++seen_none;
            continue;
        }
        opt = ref_minmax(u, md.n, &alpha);
        if (flags & MEC_ALLOC_SAT_NULL) {
            ++seen_null;
        }
        if (!(flags & MEC_ALLOC_SAT_SCALED)) {
            /* the null step alone sufficed: the change lies along n and reaches the optimum */
            double d[4], along = 0;
            assert_true(flags == MEC_ALLOC_SAT_NULL);
            for (i = 0; i < 4; ++i) {
                d[i] = out[i] - u[i];
                along += d[i] * md.n[i];
            }
            for (i = 0; i < 4; ++i) assert_true(fabs(d[i] - along * md.n[i]) < 1e-4);
            assert_true(opt <= limit + 1e-4);
            assert_true(fabs(maxabs(out) - opt) < 1e-3);
        } else {
            /* optimal null step, then one common scale: out = s (u + alpha n), max |out| = limit */
            double w[4], s;
            ++seen_scaled;
            assert_true(opt > limit - 1e-3);
            for (i = 0; i < 4; ++i) w[i] = u[i] + alpha * md.n[i];
            s = limit / maxabs(w);
            for (i = 0; i < 4; ++i) assert_true(fabs(out[i] - s * w[i]) < 2e-3);
            assert_true(maxabs(out) > limit - 1e-3);
        }
    }
    assert_true(seen_null > 100);
    assert_true(seen_scaled > 100);
    assert_true(seen_none > 100);
}

static void test_sat_thesis(void **s) { (void)s; check_saturation(robot_thesis, 1); }
static void test_sat_general(void **s) { (void)s; check_saturation(robot_general, 0); }

static void test_sat_edges(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    int32_t u16[4] = {100, -200, 300, -400};
    int32_t big[4] = {INT32_MAX, INT32_MIN, INT32_MIN, INT32_MAX};
    int i;
    (void)state;
    robot_thesis(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    assert_int_equal(mec_alloc_saturate(&g, u16, 0), MEC_ALLOC_SAT_NULL | MEC_ALLOC_SAT_SCALED);
    for (i = 0; i < 4; ++i) assert_int_equal(u16[i], 0);
    /* the extremes of the format: in the null direction of the thesis robot, so alpha cancels it */
    assert_true(mec_alloc_saturate(&g, big, 65536) != 0u);
    for (i = 0; i < 4; ++i) assert_true(abs(big[i]) <= 65536);
}

/* The closed form of the null step for a symmetric robot against the search over the wheel
 * pairs on the same geometry (null_uniform cleared): the same command within the rounding of
 * the step (one rounding for all wheels against one per wheel), the same scaling, the limit
 * kept; over the whole int32 range, where commands from 2^30 on (16384 V) take the pair search
 * on the symmetric robot as well. */
static void test_sat_uniform_matches_pairs(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g, pairs;
    int t, i, wide = 0;
    (void)state;
    robot_thesis(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    assert_int_equal(g.null_uniform, 1);
    pairs = g;
    pairs.null_uniform = 0;
    for (t = 0; t < 40000; ++t) {
        /* magnitudes from a few volts to the extremes of Q15.16 */
        const double span = (t % 4 == 0) ? 32767.0 : (t % 4 == 1) ? 16384.0 : (t % 4 == 2) ? 200.0 : 30.0;
        const int32_t lim = q((t % 3 == 0) ? 12.0 : 48.0, 16);
        int32_t a[4], b[4];
        uint32_t fa, fb;
        for (i = 0; i < 4; ++i) {
            const double v = urand(span);
            a[i] = (v >= 32767.99) ? INT32_MAX : (v <= -32767.99) ? INT32_MIN : q(v, 16);
            b[i] = a[i];
            wide |= (abs(a[i] / 2) >= (1 << 29));
        }
        fa = mec_alloc_saturate(&g, a, lim);
        fb = mec_alloc_saturate(&pairs, b, lim);
        for (i = 0; i < 4; ++i) {
            assert_true(abs(a[i]) <= lim);
            assert_true(llabs((long long)a[i] - b[i]) <= 2);
        }
        /* the null step alone suffices for both, or both scale */
        assert_int_equal(fa & MEC_ALLOC_SAT_SCALED, fb & MEC_ALLOC_SAT_SCALED);
    }
    assert_true(wide);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ff_thesis),   cmocka_unit_test(test_ff_kit),     cmocka_unit_test(test_ff_general),
        cmocka_unit_test(test_ff_not_fused),
        cmocka_unit_test(test_generalized_force), cmocka_unit_test(test_sat_thesis), cmocka_unit_test(test_sat_general),
        cmocka_unit_test(test_sat_edges), cmocka_unit_test(test_sat_uniform_matches_pairs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
