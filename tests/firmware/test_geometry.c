/*
 * test_geometry.c - mec_geom_compute against the double-precision model of
 * test_geometry_model.h (normal equations, cofactors), and every refusal with its code.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec_params.h"
#include "test_geometry_model.h"
/* the set-time 128-bit arithmetic, checked against the compiler's __int128 */
#include "../../firmware/core/src/mec_geom_wide.h"

static void check_close(double got, double want, double tol, const char *what, int i, int j)
{
    if (!(fabs(got - want) <= tol)) {
        print_error("%s[%d][%d]: got %.12g want %.12g (tol %.3g)\n", what, i, j, got, want, tol);
        fail();
    }
}

static void check_robot(const mec_robot_params_t *p)
{
    mec_geom_t g;
    model_t md;
    int i, j;
    assert_int_equal(mec_geom_compute(p, &g), MEC_OK);
    model_build(p, &md);
    for (i = 0; i < 4; ++i) {
        for (j = 0; j < 3; ++j) {
            /* one unit of Q20 plus the sin/cos error (3e-9) amplified by 1/(R sin^2) */
            check_close(g.k_q20[i][j] / 1048576.0, md.k[i][j], 1.5 / 1048576.0 + 1e-7 * fabs(md.k[i][j]), "K", i, j);
            check_close(g.kinv_q30[j][i] / 1073741824.0, md.kinv[j][i], 2e-9 + 1e-7 * fabs(md.kinv[j][i]), "K+", j, i);
            check_close((double)g.kinv_q48[j][i] / 281474976710656.0, md.kinv[j][i], 1e-7 * fabs(md.kinv[j][i]) + 1e-12,
                        "K+48", j, i);
        }
        check_close(g.null_q30[i] / 1073741824.0, md.n[i], 2e-8, "n", i, 0);
    }
    /* feedforward matrices: A M_rigid + J33 K, J33 K[:, :2], A (c, 0) */
    for (i = 0; i < 4; ++i) {
        const double mr[3][3] = {{md.m, 0, -md.cy}, {0, md.m, md.cx}, {-md.cy, md.cx, md.iz}};
        for (j = 0; j < 3; ++j) {
            double want = md.j33 * md.k[i][j];
            int k;
            for (k = 0; k < 3; ++k) want += md.alloc[i][k] * mr[k][j];
            check_close(g.ff_acc_q24[i][j] / 16777216.0, want, 2.0 / 16777216.0 + 1e-7 * fabs(want), "ff_acc", i, j);
            if (j < 2) {
                check_close(g.ff_cor_q24[i][j] / 16777216.0, md.j33 * md.k[i][j], 2.0 / 16777216.0 + 1e-7 * fabs(md.j33 * md.k[i][j]),
                            "ff_cor", i, j);
            }
        }
        check_close(g.ff_cen_q30[i] / 1073741824.0, md.alloc[i][0] * md.cx + md.alloc[i][1] * md.cy, 2e-9, "ff_cen", i, 0);
    }
    check_close(g.cu_q24 / 16777216.0, md.cu, 1e-7, "cu", 0, 0);
    check_close(g.cv_q24 / 16777216.0, md.cv, 1e-7, "cv", 0, 0);
    check_close(g.inv_cu_q20 / 1048576.0, 1.0 / md.cu, 1e-6, "1/cu", 0, 0);
    check_close(g.kv_q24 / 16777216.0, md.cv / md.cu, 1e-7, "kv", 0, 0);
    check_close(g.supply_q16 / 65536.0, p->supply_limit_mv * 1e-3, 1e-5, "supply", 0, 0);
    check_close(g.rate_per_count_q16 / 65536.0, 2.0 * 3.14159265358979323846 / (p->encoder_cpr * p->control_period_us * 1e-6),
                1e-5, "rate/count", 0, 0);
    check_close(g.rad_per_count_q30 / 1073741824.0, 2.0 * 3.14159265358979323846 / p->encoder_cpr, 1e-9, "rad/count", 0, 0);
    check_close(g.kp_q24 / 16777216.0, p->rate_kp_uv_per_rad_s * 1e-6, 1e-7, "kp", 0, 0);
    check_close(g.ki_dt_q30 / 1073741824.0, p->rate_ki_uv_per_rad * 1e-6 * p->control_period_us * 1e-6, 1e-9, "ki dt", 0, 0);
    assert_int_equal(g.period_us, (uint32_t)p->control_period_us);
    /* the null vector is in the left null space of the fixed-point K itself */
    for (j = 0; j < 3; ++j) {
        double s = 0;
        for (i = 0; i < 4; ++i) s += (g.null_q30[i] / 1073741824.0) * (g.k_q20[i][j] / 1048576.0);
        check_close(s, 0.0, 1e-5, "K^T n", j, 0);
    }
}

static void test_thesis_robot(void **state)
{
    mec_robot_params_t p;
    (void)state;
    robot_thesis(&p);
    check_robot(&p);
}

static void test_kit_robot(void **state)
{
    mec_robot_params_t p;
    (void)state;
    robot_kit(&p);
    check_robot(&p);
}

static void test_general_robot(void **state)
{
    mec_robot_params_t p;
    (void)state;
    robot_general(&p);
    check_robot(&p);
}

/* Random valid geometries over the documented ranges. */
static void test_random_robots(void **state)
{
    uint64_t s = 12345u;
    int t;
    (void)state;
    for (t = 0; t < 40; ++t) {
        mec_robot_params_t p;
        int i;
        robot_kit(&p);
        for (i = 0; i < 4; ++i) {
            s = s * 6364136223846793005u + 1442695040888963407u;
            p.wheel_x_um[i] = (int32_t)((s >> 33) % 300000u) * ((i < 2) ? 1 : -1) + ((i < 2) ? 50000 : -50000);
            s = s * 6364136223846793005u + 1442695040888963407u;
            p.wheel_y_um[i] = (int32_t)((s >> 33) % 200000u) * ((i % 2) ? -1 : 1) + ((i % 2) ? -40000 : 40000);
            s = s * 6364136223846793005u + 1442695040888963407u;
            p.roller_angle_mdeg[i] = (int32_t)(20000u + (s >> 33) % 50000u) * (((i == 0) || (i == 3)) ? 1 : -1);
        }
        s = s * 6364136223846793005u + 1442695040888963407u;
        p.wheel_radius_um = (int32_t)(10000u + (s >> 33) % 40001u);
        check_robot(&p);
    }
}

/* A refused parameter leaves *geom untouched and gives the documented code. */
static void expect_refused(const mec_robot_params_t *p, mec_status_t code)
{
    mec_geom_t g;
    mec_geom_t before;
    memset(&g, 0xA5, sizeof g);
    before = g;
    assert_int_equal(mec_geom_compute(p, &g), code);
    assert_memory_equal(&g, &before, sizeof g);
}

static void test_refusals(void **state)
{
    mec_robot_params_t base;
    mec_robot_params_t p;
    mec_geom_t g;
    int i;
    (void)state;
    robot_thesis(&base);
    assert_int_equal(mec_geom_compute(NULL, &g), MEC_ERR_NULL);
    assert_int_equal(mec_geom_compute(&base, NULL), MEC_ERR_NULL);

#define REFUSE(field, value, code) do { p = base; p.field = (value); expect_refused(&p, (code)); } while (0)
    REFUSE(wheel_x_um[2], MEC_GEOM_POS_MAX_UM + 1, MEC_ERR_GEOM_POSITION);
    REFUSE(wheel_y_um[3], -MEC_GEOM_POS_MAX_UM - 1, MEC_ERR_GEOM_POSITION);
    REFUSE(wheel_radius_um, 0, MEC_ERR_GEOM_WHEEL_RADIUS);
    REFUSE(wheel_radius_um, -10000, MEC_ERR_GEOM_WHEEL_RADIUS);
    REFUSE(wheel_radius_um, MEC_GEOM_RADIUS_MIN_UM - 1, MEC_ERR_GEOM_WHEEL_RADIUS);
    REFUSE(wheel_radius_um, MEC_GEOM_RADIUS_MAX_UM + 1, MEC_ERR_GEOM_WHEEL_RADIUS);
    REFUSE(roller_angle_mdeg[0], 0, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(roller_angle_mdeg[1], 180000, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(roller_angle_mdeg[1], -180000, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(roller_angle_mdeg[2], 4999, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(roller_angle_mdeg[3], -175001, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(roller_angle_mdeg[3], INT32_MIN, MEC_ERR_GEOM_ROLLER_ANGLE);
    REFUSE(mass_body_mg, 0, MEC_ERR_GEOM_MASS);
    REFUSE(mass_wheel_mg, -1, MEC_ERR_GEOM_MASS);
    REFUSE(mass_body_mg, MEC_GEOM_MASS_MAX_MG + 1, MEC_ERR_GEOM_MASS);
    REFUSE(inertia_body_gcm2, -1, MEC_ERR_GEOM_INERTIA);
    REFUSE(inertia_wheel_spin_gmm2, -1, MEC_ERR_GEOM_INERTIA);
    REFUSE(motor_voltage_nom_mv, 0, MEC_ERR_GEOM_MOTOR);
    REFUSE(motor_torque_stall_unm, 0, MEC_ERR_GEOM_MOTOR);
    REFUSE(motor_torque_nom_unm, 10500, MEC_ERR_GEOM_MOTOR);
    REFUSE(motor_torque_nom_unm, -1, MEC_ERR_GEOM_MOTOR);
    REFUSE(motor_speed_nom_mrad_s, 0, MEC_ERR_GEOM_MOTOR);
    REFUSE(gear_ratio_milli, 0, MEC_ERR_GEOM_MOTOR);
    REFUSE(gear_ratio_milli, 2000000000, MEC_ERR_GEOM_MOTOR); /* C_v overflows Q7.24 */
    REFUSE(supply_limit_mv, 0, MEC_ERR_GEOM_SUPPLY);
    REFUSE(supply_limit_mv, MEC_GEOM_SUPPLY_MAX_MV + 1, MEC_ERR_GEOM_SUPPLY);
    REFUSE(encoder_cpr, MEC_GEOM_CPR_MIN - 1, MEC_ERR_GEOM_ENCODER);
    REFUSE(encoder_cpr, MEC_GEOM_CPR_MAX + 1, MEC_ERR_GEOM_ENCODER);
    REFUSE(encoder_bits, 24, MEC_ERR_GEOM_ENCODER);
    REFUSE(control_period_us, MEC_GEOM_PERIOD_MIN_US - 1, MEC_ERR_GEOM_PERIOD);
    REFUSE(control_period_us, MEC_GEOM_PERIOD_MAX_US + 1, MEC_ERR_GEOM_PERIOD);
    REFUSE(odom_integration, 2, MEC_ERR_ARG);
    REFUSE(rate_kp_uv_per_rad_s, -1, MEC_ERR_ARG);
    REFUSE(rate_ki_uv_per_rad, -1, MEC_ERR_ARG);
    REFUSE(slip_threshold_mrad_s, -1, MEC_ERR_ARG);
    REFUSE(rate_kp_uv_per_rad_s, 200000000, MEC_ERR_ARG); /* 200 V per rad/s: outside Q7.24 */
#undef REFUSE

    /* rank < 3: all rollers at the same angle (column 1 is a multiple of column 0) */
    p = base;
    for (i = 0; i < 4; ++i) p.roller_angle_mdeg[i] = 45000;
    expect_refused(&p, MEC_ERR_GEOM_RANK);
    /* rank < 3: all wheels at G (column 2 is zero) */
    p = base;
    for (i = 0; i < 4; ++i) {
        p.wheel_x_um[i] = 0;
        p.wheel_y_um[i] = 0;
    }
    expect_refused(&p, MEC_ERR_GEOM_RANK);
    /* rank < 3: wheels on the x axis with rollers mirrored so that c_i / sin(delta_i) follows
     * cot(delta_i) */
    p = base;
    for (i = 0; i < 4; ++i) {
        p.wheel_x_um[i] = 100000;
        p.wheel_y_um[i] = 0;
    }
    expect_refused(&p, MEC_ERR_GEOM_RANK);
    /* ill-conditioned for the formats: |K| = c / (R sin(delta)) >= 512 with R = 2 mm */
    p = base;
    p.wheel_radius_um = 2000;
    for (i = 0; i < 4; ++i) {
        p.wheel_x_um[i] = (i < 2) ? 900000 : -900000;
        p.wheel_y_um[i] = (i % 2) ? -900000 : 900000;
    }
    expect_refused(&p, MEC_ERR_GEOM_CONDITION);
    /* the first failing group is reported */
    p = base;
    p.wheel_radius_um = 0;
    p.supply_limit_mv = 0;
    expect_refused(&p, MEC_ERR_GEOM_WHEEL_RADIUS);
}

/* Deterministic: the same parameters give the same bytes. */
static void test_deterministic(void **state)
{
    mec_robot_params_t p;
    mec_geom_t a;
    mec_geom_t b;
    (void)state;
    robot_general(&p);
    memset(&a, 0, sizeof a);
    memset(&b, 0xFF, sizeof b);
    assert_int_equal(mec_geom_compute(&p, &a), MEC_OK);
    assert_int_equal(mec_geom_compute(&p, &b), MEC_OK);
    assert_memory_equal(&a, &b, sizeof a);
}

__extension__ typedef __int128 i128_t;
__extension__ typedef unsigned __int128 u128_t;

static i128_t to_native(mec_geom_i128_t a)
{
    return (i128_t)(((u128_t)a.hi << 64) | a.lo);
}

static mec_geom_i128_t from_native(i128_t a)
{
    mec_geom_i128_t r;
    r.hi = (uint64_t)((u128_t)a >> 64);
    r.lo = (uint64_t)a;
    return r;
}

static uint64_t wrng = 0x0123456789ABCDEFu;
static uint64_t wnext(void)
{
    wrng ^= wrng << 13;
    wrng ^= wrng >> 7;
    wrng ^= wrng << 17;
    return wrng;
}

/* random magnitude of any bit length up to bits, random sign */
static i128_t wrand(unsigned bits)
{
    const unsigned len = (unsigned)(wnext() % (bits + 1u));
    u128_t u = ((u128_t)wnext() << 64) | wnext();
    if (len < 128u) u &= (((u128_t)1 << len) - 1u);
    return (wnext() & 1u) ? -(i128_t)u : (i128_t)u;
}

/*
 * A nearly singular robot found by the parameter fuzz target (tests/fuzz/crashes/params/): the
 * rank tests pass, but the back substitution of the QR factorisation overflowed int64 (undefined
 * behaviour, reported by UBSan). Every intermediate is now checked, so the robot is refused with
 * a stable code and nothing is written; the sanitizer builds of this test fail on any overflow.
 */
static void test_ill_conditioned_refused(void **state)
{
    static const int32_t x_um[4] = {2031616, -100000, 25, -100000};
    static const int32_t y_um[4] = {50000, -50000, 50000, -50000};
    static const int32_t roller_mdeg[4] = {45000, -45000, -45000, -44999};
    mec_robot_params_t p;
    mec_geom_t g;
    mec_geom_t before;
    mec_status_t st;
    int i;
    (void)state;
    mec_param_defaults(&p);
    for (i = 0; i < 4; ++i) {
        p.wheel_x_um[i] = x_um[i];
        p.wheel_y_um[i] = y_um[i];
        p.roller_angle_mdeg[i] = roller_mdeg[i];
    }
    memset(&g, 0x5A, sizeof g);
    before = g;
    st = mec_geom_compute(&p, &g);
    print_message("ill-conditioned robot: mec_geom_compute %d\n", (int)st);
    assert_true((st == MEC_ERR_GEOM_CONDITION) || (st == MEC_ERR_GEOM_RANK));
    assert_memory_equal(&g, &before, sizeof g);
}

static void test_wide_arithmetic(void **state)
{
    int t;
    (void)state;
    for (t = 0; t < 200000; ++t) {
        const i128_t n = wrand(126);
        i128_t d = wrand((t & 1) ? 64u : 126u);
        const int64_t a = (int64_t)wnext();
        const int64_t b = (int64_t)wnext() >> (wnext() % 64u);
        int64_t q = 0;
        mec_status_t st;
        i128_t want, rem;
        assert_true(to_native(mec_geom_i128_mul_s64(a, b)) == (i128_t)a * b);
        assert_true(to_native(mec_geom_i128_add(from_native(n), from_native(d))) == n + d);
        if (d == 0) d = 3;
        /* round half away from zero */
        want = n / d;
        rem = n % d;
        if (2 * (rem < 0 ? -rem : rem) >= (d < 0 ? -d : d)) want += ((n < 0) != (d < 0)) ? -1 : 1;
        st = mec_geom_i128_div_s64(from_native(n), from_native(d), &q);
        if ((want > (i128_t)INT64_MAX) || (want < (i128_t)INT64_MIN)) {
            assert_int_equal(st, MEC_ERR_OVERFLOW);
        } else {
            assert_int_equal(st, MEC_OK);
            assert_true((i128_t)q == want);
        }
        if (n >= 0) {
            const uint64_t r = mec_geom_i128_isqrt(from_native(n));
            assert_true((i128_t)r * r <= n);
            assert_true(((i128_t)r + 1) * ((i128_t)r + 1) > n);
        }
    }
    {
        int64_t q = 0;
        assert_int_equal(mec_geom_i128_div_s64(from_native(5), from_native(0), &q), MEC_ERR_OVERFLOW);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_thesis_robot),  cmocka_unit_test(test_kit_robot),
        cmocka_unit_test(test_general_robot), cmocka_unit_test(test_random_robots),
        cmocka_unit_test(test_refusals),      cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_wide_arithmetic), cmocka_unit_test(test_ill_conditioned_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
