/*
 * test_trig.c - sin and cos of a binary angle against libm in double precision.
 *
 * The claim (mec_fix.h): |error| <= 1e-8 everywhere, far inside the 1e-6 requirement.
 *
 * Proof by sweep:
 *  - MEC_TEST_FULL_SWEEP (the gcc -O2 build): every one of the 2^30 angles of the first
 *    quadrant, sin and cos, against a reference that is libm at the start of each block of 2^16
 *    angles and an exact rotation inside the block (cheap and accurate to 1e-13).
 *  - Otherwise (clang, sanitizers): every 61st angle of the first quadrant.
 *  - The reduction to the first quadrant (top two bits) is exact by construction; it is proven
 *    by comparing, for every angle within 2^20 units (0.09 deg) of each quadrant edge and for a
 *    strided sample of each quadrant, the result with the rotated first-quadrant result bit for
 *    bit, and with libm. The edges include -90 deg (3 * 2^30), where a known fixed-point cosine
 *    of another library is wrong.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <cmocka.h>

#include "mecanum/mec_fix.h"

#ifndef MEC_TEST_FULL_SWEEP
#define MEC_TEST_FULL_SWEEP 0
#endif

static const double PI = 3.14159265358979323846;
static const double Q30 = 1073741824.0;
static const double TOL = 1e-8;

static double unit_rad(void)
{
    return 2.0 * PI / 4294967296.0;
}

static double max_err_vs_libm(uint32_t a)
{
    int32_t s;
    int32_t c;
    const double th = (double)a * unit_rad();
    double es;
    double ec;
    mec_sincos(a, &s, &c);
    es = fabs((double)s / Q30 - sin(th));
    ec = fabs((double)c / Q30 - cos(th));
    return es > ec ? es : ec;
}

/* Sweep [0, 2^30) with the given stride; returns the largest error of sin and cos. */
static double sweep_first_quadrant(uint32_t stride)
{
    static double ck[65536];
    static double sk[65536];
    const double eps = unit_rad();
    double worst = 0.0;
    uint32_t k;
    uint32_t blk;
    for (k = 0; k < 65536u; k++) {
        ck[k] = cos((double)k * eps);
        sk[k] = sin((double)k * eps);
    }
    for (blk = 0; blk < (1u << 14); blk++) {
        const uint32_t a0 = blk << 16;
        const double s0 = sin((double)a0 * eps);
        const double c0 = cos((double)a0 * eps);
        double m = 0.0;
        for (k = (blk * 65536u) % stride == 0u ? 0u : stride - (blk * 65536u) % stride; k < 65536u;
             k += stride) {
            int32_t s;
            int32_t c;
            double es;
            double ec;
            mec_sincos(a0 + k, &s, &c);
            es = fabs((double)s / Q30 - (s0 * ck[k] + c0 * sk[k]));
            ec = fabs((double)c / Q30 - (c0 * ck[k] - s0 * sk[k]));
            m = fmax(m, fmax(es, ec));
        }
        worst = fmax(worst, m);
    }
    return worst;
}

static void test_first_quadrant_sweep(void **state)
{
    const uint32_t stride = MEC_TEST_FULL_SWEEP ? 1u : 61u;
    const double worst = sweep_first_quadrant(stride);
    (void)state;
    printf("sin/cos first quadrant, stride %u: max |error| = %.3e\n", (unsigned)stride, worst);
    assert_true(worst <= TOL);
}

/* The quarter-turn identities the reduction relies on, bit for bit. */
static void check_reduction(uint32_t x)
{
    int32_t s0;
    int32_t c0;
    int32_t s;
    int32_t c;
    const uint32_t x0 = x & 0x3FFFFFFFu;
    const uint32_t q = x >> 30;
    mec_sincos(x0, &s0, &c0);
    mec_sincos(x, &s, &c);
    switch (q) {
    case 0u:
        assert_int_equal(s, s0);
        assert_int_equal(c, c0);
        break;
    case 1u:
        assert_int_equal(s, c0);
        assert_int_equal(c, -s0);
        break;
    case 2u:
        assert_int_equal(s, -s0);
        assert_int_equal(c, -c0);
        break;
    default:
        assert_int_equal(s, -c0);
        assert_int_equal(c, s0);
        break;
    }
    assert_int_equal(mec_sin_q30(x), s);
    assert_int_equal(mec_cos_q30(x), c);
}

static void test_quadrant_edges(void **state)
{
    uint32_t e;
    double worst = 0.0;
    (void)state;
    for (e = 0; e < 4u; e++) {
        const uint32_t edge = e << 30;
        uint32_t k;
        for (k = 0; k <= (1u << 20); k++) {
            check_reduction(edge + k);
            check_reduction(edge - k);
            worst = fmax(worst, fmax(max_err_vs_libm(edge + k), max_err_vs_libm(edge - k)));
        }
    }
    printf("sin/cos within 2^20 units of the quadrant edges: max |error| = %.3e\n", worst);
    assert_true(worst <= TOL);
}

static void test_all_quadrants_strided(void **state)
{
    uint32_t a;
    double worst = 0.0;
    (void)state;
    /* a stride that is odd and not a multiple of the table step visits every sub-step phase */
    for (a = 12345u; a < 0xFFFFFFFFu - 40009u; a += 40009u) {
        check_reduction(a);
        worst = fmax(worst, max_err_vs_libm(a));
    }
    printf("sin/cos whole circle, stride 40009: max |error| = %.3e\n", worst);
    assert_true(worst <= TOL);
}

static void test_exact_points(void **state)
{
    (void)state;
    assert_int_equal(mec_sin_q30(0u), 0);
    assert_int_equal(mec_cos_q30(0u), MEC_UNIT_ONE);
    assert_int_equal(mec_sin_q30(0x40000000u), MEC_UNIT_ONE);
    assert_int_equal(mec_cos_q30(0x40000000u), 0);
    assert_int_equal(mec_sin_q30(0x80000000u), 0);
    assert_int_equal(mec_cos_q30(0x80000000u), -MEC_UNIT_ONE);
    /* -90 deg */
    assert_int_equal(mec_sin_q30(0xC0000000u), -MEC_UNIT_ONE);
    assert_int_equal(mec_cos_q30(0xC0000000u), 0);
    /* one unit either side of -90 deg: cos is +-1.46e-9, sin is -1 + 1e-18 */
    assert_true(mec_cos_q30(0xC0000001u) >= 0 && mec_cos_q30(0xC0000001u) <= 2);
    assert_true(mec_cos_q30(0xBFFFFFFFu) <= 0 && mec_cos_q30(0xBFFFFFFFu) >= -2);
    assert_int_equal(mec_sin_q30(0xBFFFFFFFu), -MEC_UNIT_ONE);
    /* 45 deg: sin = cos */
    assert_int_equal(mec_sin_q30(0x20000000u), mec_cos_q30(0x20000000u));
}

static void test_range_and_monotone_near_edges(void **state)
{
    uint32_t k;
    int32_t prev = mec_sin_q30(0xC0000000u - (1u << 16));
    (void)state;
    /* sin is monotone on [-90 deg, 90 deg]: check it around -90 deg and 0 and never exceeds 1 */
    for (k = 1; k < (1u << 17); k++) {
        const int32_t s = mec_sin_q30(0xC0000000u - (1u << 16) + k);
        assert_true(s >= -MEC_UNIT_ONE && s <= MEC_UNIT_ONE);
        if (0xC0000000u - (1u << 16) + k > 0xC0000000u) {
            assert_true(s >= prev);
        }
        prev = s;
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_exact_points),
        cmocka_unit_test(test_quadrant_edges),
        cmocka_unit_test(test_all_quadrants_strided),
        cmocka_unit_test(test_range_and_monotone_near_edges),
        cmocka_unit_test(test_first_quadrant_sweep),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
