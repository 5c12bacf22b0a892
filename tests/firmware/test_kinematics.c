/*
 * test_kinematics.c - inverse and forward kinematics and the slip residual against the
 * double-precision model, over the operating envelope (|v| <= 3 m/s, |omega| <= 10 rad/s) on
 * robots with R = 10 mm, 20 mm and 50 mm.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <cmocka.h>

#include "mecanum/mec_kinematics.h"
#include "test_geometry_model.h"
#include "test_motion_inputs.h"
/* the per-tick primitives, including the Cortex-M0+ form of the multiply, on this host */
#include "../../firmware/core/src/mec_ctl_fast.h"

static uint64_t rng = 0x243F6A8885A308D3u;
static double urand(double lim)
{
    return urand_from(&rng, lim);
}

static void check_ik_fk(robot_fn robot, const char *name)
{
    mec_robot_params_t p;
    mec_geom_t g;
    model_t md;
    double max_ik = 0, max_fk = 0, max_res = 0;
    int t;
    robot(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    model_build(&p, &md);
    for (t = 0; t < 20000; ++t) {
        double nu[3], rate[4], fk[3];
        mec_body_vel_t v;
        mec_body_vel_t back;
        int32_t r16[4];
        int i;
        random_nu(&rng, nu);
        if (t < 8) { /* the corners of the envelope */
            nu[0] = (t & 1) ? 3.0 : -3.0;
            nu[1] = 0.0;
            nu[2] = (t & 2) ? 10.0 : -10.0;
        }
        quantise_nu(nu, &v); /* the reference sees the same (quantised) input */
        model_ik(&md, nu, rate);
        mec_kin_inverse(&g, &v, r16);
        for (i = 0; i < 4; ++i) max_ik = fmax(max_ik, fabs(r16[i] / 65536.0 - rate[i]));
        /* forward from the fixed-point rates, against K^+ applied to the same rates */
        mec_kin_forward(&g, r16, &back);
        for (i = 0; i < 3; ++i) {
            int k;
            fk[i] = 0;
            for (k = 0; k < 4; ++k) fk[i] += md.kinv[i][k] * (r16[k] / 65536.0);
        }
        max_fk = fmax(max_fk, fabs(back.vx_q24_m_s / 16777216.0 - fk[0]));
        max_fk = fmax(max_fk, fabs(back.vy_q24_m_s / 16777216.0 - fk[1]));
        max_fk = fmax(max_fk, fabs(back.omega_q24_rad_s / 16777216.0 - fk[2]));
        /* a rigid motion has no residual (up to the rounding of the rates) */
        max_res = fmax(max_res, fabs(mec_kin_residual(&g, r16) / 65536.0));
    }
    print_message("%s: max |IK error| %.3g rad/s, max |FK error| %.3g, max |residual| %.3g rad/s\n", name, max_ik, max_fk,
                  max_res);
    assert_true(max_ik < 1e-4);   /* the requirement */
    assert_true(max_ik < 2e-5);   /* what the formats give: K in Q20, nu in Q24, one rounding */
    assert_true(max_fk < 1e-6);
    assert_true(max_res < 1e-4);
}

static void test_thesis(void **s) { (void)s; check_ik_fk(robot_thesis, "thesis R=10mm"); }
static void test_kit(void **s) { (void)s; check_ik_fk(robot_kit, "kit R=50mm"); }
static void test_general(void **s) { (void)s; check_ik_fk(robot_general, "general R=20mm"); }

/* The residual measures exactly the component of the rates along n. */
static void test_residual_of_slip(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    model_t md;
    int t;
    (void)state;
    robot_general(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    model_build(&p, &md);
    for (t = 0; t < 1000; ++t) {
        double nu[3], rate[4];
        const double slip = urand(50.0);
        int32_t r16[4];
        int i;
        random_nu(&rng, nu);
        model_ik(&md, nu, rate);
        for (i = 0; i < 4; ++i) r16[i] = q(rate[i] + slip * md.n[i], 16);
        assert_true(fabs(mec_kin_residual(&g, r16) / 65536.0 - slip) < 1e-4);
    }
}

/* Inputs at the ends of the formats saturate instead of overflowing (sanitizer build). */
static void test_extremes(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_body_vel_t v;
    int32_t r16[4];
    const int32_t big[4] = {INT32_MAX, INT32_MIN, INT32_MAX, INT32_MIN};
    (void)state;
    robot_thesis(&p);
    p.wheel_radius_um = 5000;
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    v.vx_q24_m_s = INT32_MAX;
    v.vy_q24_m_s = INT32_MIN;
    v.omega_q24_rad_s = INT32_MAX;
    mec_kin_inverse(&g, &v, r16);
    {
        /* the exact value clamped to +-2^30 in Q16, the documented range (the rates of 128 m/s on
         * a 5 mm wheel leave it) */
        model_t md;
        const double nu[3] = {INT32_MAX / 16777216.0, INT32_MIN / 16777216.0, INT32_MAX / 16777216.0};
        double rate[4];
        int i;
        int saturated = 0;
        model_build(&p, &md);
        model_ik(&md, nu, rate);
        for (i = 0; i < 4; ++i) {
            const double want = fmin(fmax(rate[i], -1073741824.0 / 65536.0), 1073741823.0 / 65536.0);
            assert_true(fabs(r16[i] / 65536.0 - want) < 1e-3);
            saturated |= (r16[i] == 1073741823) || (r16[i] == -1073741824);
        }
        assert_true(saturated);
    }
    mec_kin_forward(&g, big, &v);
    (void)mec_kin_residual(&g, big);
}

/* The tick's arithmetic primitives against plain 64-bit arithmetic (exact references). */
static void test_fast_primitives(void **state)
{
    static const int32_t edge[] = {0, 1, -1, 2, -2, 65535, -65535, 65536, -65536, 65537, -65537, 32767, -32768,
                                   INT32_MAX, INT32_MIN, INT32_MAX - 1, INT32_MIN + 1, 1 << 30, -(1 << 30)};
    const int ne = (int)(sizeof edge / sizeof edge[0]);
    int i, j;
    uint32_t n;
    (void)state;
    for (i = 0; i < ne; ++i)
        for (j = 0; j < ne; ++j) assert_true(mec_ctl_mul64_parts(edge[i], edge[j]) == (int64_t)edge[i] * edge[j]);
    /* the limb dot product (the ARMv6-M form of the per-tick sums): the exact sum, from edge
     * values and random words, for lengths 1 to 7, whenever that sum fits int64 (the words
     * wrap modulo 2^64 in between, so partial sums beyond int64 are allowed) */
    for (i = 0; i < 40000; ++i) {
        int32_t a[7], b[7];
        uint64_t want = 0u;
        const uint32_t len = 1u + (uint32_t)(i % 7);
        uint32_t k;
        for (k = 0u; k < len; ++k) {
            rng = rng * 6364136223846793005u + 1442695040888963407u;
            a[k] = (i & 1) ? edge[(rng >> 20) % (uint64_t)ne] : (int32_t)(uint32_t)(rng >> 32);
            rng = rng * 6364136223846793005u + 1442695040888963407u;
            b[k] = (i & 2) ? edge[(rng >> 20) % (uint64_t)ne] : (int32_t)(uint32_t)(rng >> 29);
            want += (uint64_t)((int64_t)a[k] * b[k]); /* modulo 2^64 */
        }
        assert_true((uint64_t)mec_ctl_dot_parts(a, b, len) == want);
    }
    {
        /* seven products of -2^31 * -2^31: 7 2^62 wraps, the same as the words */
        int32_t a[7], b[7];
        uint32_t k;
        for (k = 0u; k < 7u; ++k) a[k] = b[k] = INT32_MIN;
        assert_true((uint64_t)mec_ctl_dot_parts(a, b, 7u) == (uint64_t)7u << 62);
        a[0] = INT32_MAX;
        b[0] = INT32_MIN;
        a[1] = INT32_MIN;
        b[1] = INT32_MAX;
        assert_true(mec_ctl_dot_parts(a, b, 2u) == 2 * ((int64_t)INT32_MAX * INT32_MIN));
    }
    for (i = 0; i < 200000; ++i) {
        const int32_t a = (int32_t)(uint32_t)(rng = rng * 6364136223846793005u + 1442695040888963407u, rng >> 32);
        const int32_t b = (int32_t)(uint32_t)(rng = rng * 6364136223846793005u + 1442695040888963407u, rng >> 17);
        const int64_t p = (int64_t)a * b;
        assert_true(mec_ctl_mul64_parts(a, b) == p);
        assert_true(mec_ctl_mul64(a, b) == p);
        {
            const int64_t x = (p >> (rng % 40u)) * ((rng & 1u) ? 1 : -1);
            const uint32_t bits = 1u + (uint32_t)(rng % 30u);
            const int64_t hi = ((int64_t)1 << bits) - 1;
            assert_int_equal(mec_ctl_sat32(x), (x > INT32_MAX) ? INT32_MAX : (x < INT32_MIN) ? INT32_MIN : (int32_t)x);
            assert_int_equal(mec_ctl_clamp_bits(a, bits), (a > hi) ? (int32_t)hi : (a < -hi - 1) ? (int32_t)(-hi - 1) : a);
        }
        for (n = 1u; n < 64u; n += (n < 30u) ? 1u : 3u) {
            /* reference: floor((p + 2^(n-1)) / 2^n) by division, in 128 bits */
            __extension__ __int128 num = (__int128)p + ((__int128)1 << (n - 1u));
            __extension__ __int128 d = (__int128)1 << n;
            __extension__ __int128 q = num / d;
            if ((num % d != 0) && (num < 0)) q -= 1;
            if ((q >= INT32_MIN) && (q <= INT32_MAX)) assert_int_equal(mec_ctl_rshr32(p, n), (int32_t)q);
            assert_int_equal(mec_ctl_rshr32_sat(p, n), (q > INT32_MAX) ? INT32_MAX : (q < INT32_MIN) ? INT32_MIN : (int32_t)q);
            if ((n >= 2u) && (n < 32u)) {
                /* the rounding shift clamped to b bits, every b <= 30 with n + b >= 32 */
                uint32_t bb;
                for (bb = 32u - n; bb <= 30u; ++bb) {
                    __extension__ const __int128 lim = (__int128)1 << bb;
                    const int32_t want = (q >= lim) ? (int32_t)(lim - 1) : (q < -lim) ? (int32_t)(-lim) : (int32_t)q;
                    assert_int_equal(mec_ctl_rshr32_clamp(p, n, bb), want);
                }
            }
        }
        for (n = 1u; n < 32u; ++n) {
            /* the 32-bit rounding shift: floor((a + 2^(n-1)) / 2^n) in 64 bits, on a random a and
             * on the edges (the sum would overflow int32_t at INT32_MAX) */
            const int32_t xs[3] = {a, edge[(uint32_t)i % (uint32_t)ne], (int32_t)((uint32_t)b ^ 0x80000000u)};
            int k;
            for (k = 0; k < 3; ++k) {
                const int64_t num = (int64_t)xs[k] + ((int64_t)1 << (n - 1u));
                const int64_t d = (int64_t)1 << n;
                const int64_t q = num / d - (((num % d) != 0 && num < 0) ? 1 : 0);
                assert_int_equal(mec_ctl_rshr_s32(xs[k], n), (int32_t)q);
            }
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_thesis),           cmocka_unit_test(test_kit),
        cmocka_unit_test(test_general),          cmocka_unit_test(test_residual_of_slip),
        cmocka_unit_test(test_extremes),         cmocka_unit_test(test_fast_primitives),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
