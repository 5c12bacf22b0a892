/*
 * test_fix.c - the saturating and rounding arithmetic of mec_fix.h against exact references
 * (__int128 products, long double free integer reasoning), on edge values and on random values.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanum/mec_fix.h"

__extension__ typedef __int128 i128;

static uint64_t rng_state = 0x9E3779B97F4A7C15u;
static uint64_t rng_next(void)
{
    /* xorshift64*: deterministic, so a failure reproduces */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717u;
}

/* A random 64-bit pattern, biased towards the interesting magnitudes: any bit length. */
static int64_t rng_s64(void)
{
    const uint64_t u = rng_next();
    const unsigned len = (unsigned)(rng_next() % 65u);
    const uint64_t mag = (len == 64u) ? u : (u & (((uint64_t)1u << len) - 1u));
    return mec_s64_from_u64(mag);
}

static int32_t rng_s32(void)
{
    const uint32_t u = (uint32_t)rng_next();
    const unsigned len = (unsigned)(rng_next() % 33u);
    const uint32_t mag = (len == 32u) ? u : (u & ((1u << len) - 1u));
    return mec_s32_from_u32(mag);
}

/* floor(x / 2^n) for the reference, written with division only. */
static i128 ref_floor_div(i128 x, unsigned n)
{
    const i128 d = (i128)1 << n;
    i128 q = x / d;
    if ((x % d != 0) && (x < 0)) {
        q -= 1;
    }
    return q;
}

static i128 ref_rshr(i128 x, unsigned n)
{
    return (n == 0u) ? x : ref_floor_div(x + ((i128)1 << (n - 1u)), n);
}

static int64_t ref_sat64(i128 x)
{
    return (x > (i128)INT64_MAX) ? INT64_MAX : (x < (i128)INT64_MIN) ? INT64_MIN : (int64_t)x;
}

static int32_t ref_sat32(i128 x)
{
    return (x > (i128)INT32_MAX) ? INT32_MAX : (x < (i128)INT32_MIN) ? INT32_MIN : (int32_t)x;
}

static const int64_t edges64[] = {0, 1, -1, 2, -2, INT64_MAX, INT64_MIN, INT64_MAX - 1, INT64_MIN + 1,
                                  INT32_MAX, INT32_MIN, (int64_t)INT32_MAX + 1, (int64_t)INT32_MIN - 1,
                                  4611686018427387904, -4611686018427387904};
static const int32_t edges32[] = {0, 1, -1, 2, -2, 3, -3, INT32_MAX, INT32_MIN, INT32_MAX - 1,
                                  INT32_MIN + 1, 1073741824, -1073741824, 65536, -65536, 32767, -32768};
#define N_EDGES64 (sizeof edges64 / sizeof edges64[0])
#define N_EDGES32 (sizeof edges32 / sizeof edges32[0])

static void test_sign_conversions(void **state)
{
    (void)state;
    assert_int_equal(mec_s32_from_u32(0u), 0);
    assert_int_equal(mec_s32_from_u32(0x7FFFFFFFu), INT32_MAX);
    assert_int_equal(mec_s32_from_u32(0x80000000u), INT32_MIN);
    assert_int_equal(mec_s32_from_u32(0xFFFFFFFFu), -1);
    assert_true(mec_s64_from_u64(0x8000000000000000u) == INT64_MIN);
    assert_true(mec_s64_from_u64(0xFFFFFFFFFFFFFFFFu) == -1);
    assert_true(mec_s64_from_u64(0x7FFFFFFFFFFFFFFFu) == INT64_MAX);
    assert_int_equal(mec_s32_from_u16(0x7FFFu), 32767);
    assert_int_equal(mec_s32_from_u16(0x8000u), -32768);
    assert_int_equal(mec_s32_from_u16(0xFFFFu), -1);
    /* wrap of a 16-bit counter: 5 - 65530 = 11 counts forward */
    assert_int_equal(mec_s32_from_u16((uint16_t)(5u - 65530u)), 11);
    assert_int_equal(mec_s32_from_u32(5u - 4294967290u), 11);
}

static void test_saturation(void **state)
{
    size_t i;
    size_t j;
    int k;
    (void)state;
    assert_int_equal(mec_neg_sat_s32(INT32_MIN), INT32_MAX);
    assert_int_equal(mec_abs_sat_s32(INT32_MIN), INT32_MAX);
    assert_int_equal(mec_abs_sat_s32(-5), 5);
    assert_int_equal(mec_clamp_s32(5, -3, 3), 3);
    assert_int_equal(mec_clamp_s32(-5, -3, 3), -3);
    assert_int_equal(mec_clamp_s32(1, -3, 3), 1);
    assert_int_equal(mec_clamp_s32(1, 3, -3), 3);
    for (i = 0; i < N_EDGES32; i++) {
        for (j = 0; j < N_EDGES32; j++) {
            const int32_t a = edges32[i];
            const int32_t b = edges32[j];
            assert_int_equal(mec_add_sat_s32(a, b), ref_sat32((i128)a + b));
            assert_int_equal(mec_sub_sat_s32(a, b), ref_sat32((i128)a - b));
        }
    }
    for (i = 0; i < N_EDGES64; i++) {
        assert_int_equal(mec_sat_s32(edges64[i]), ref_sat32((i128)edges64[i]));
        for (j = 0; j < N_EDGES64; j++) {
            const int64_t a = edges64[i];
            const int64_t b = edges64[j];
            assert_true(mec_add_sat_s64(a, b) == ref_sat64((i128)a + b));
            assert_true(mec_sub_sat_s64(a, b) == ref_sat64((i128)a - b));
        }
    }
    for (k = 0; k < 200000; k++) {
        const int64_t a = rng_s64();
        const int64_t b = rng_s64();
        const int32_t c = rng_s32();
        const int32_t d = rng_s32();
        assert_true(mec_add_sat_s64(a, b) == ref_sat64((i128)a + b));
        assert_true(mec_sub_sat_s64(a, b) == ref_sat64((i128)a - b));
        assert_int_equal(mec_add_sat_s32(c, d), ref_sat32((i128)c + d));
        assert_int_equal(mec_sub_sat_s32(c, d), ref_sat32((i128)c - d));
        assert_int_equal(mec_neg_sat_s32(c), ref_sat32(-(i128)c));
    }
}

static void check_shifts64(int64_t x)
{
    unsigned n;
    for (n = 0; n <= 70u; n++) {
        const unsigned nc = (n > 63u) ? 63u : n;
        assert_true(mec_asr_s64(x, n) == (int64_t)ref_floor_div((i128)x, nc));
        if (n <= 63u) {
            assert_true(mec_rshr_s64(x, n) == (int64_t)ref_rshr((i128)x, n));
            assert_true(mec_shl_sat_s64(x, n) == ref_sat64((i128)x * ((i128)1 << n)));
        } else {
            assert_true(mec_rshr_s64(x, n) == 0);
            assert_true(mec_shl_sat_s64(x, n) == ((x > 0) ? INT64_MAX : (x < 0) ? INT64_MIN : 0));
        }
    }
}

static void check_shifts32(int32_t x)
{
    unsigned n;
    for (n = 0; n <= 40u; n++) {
        const unsigned nc = (n > 31u) ? 31u : n;
        assert_int_equal(mec_asr_s32(x, n), (int32_t)ref_floor_div((i128)x, nc));
        assert_int_equal(mec_rshr_s32(x, n), (n <= 31u) ? (int32_t)ref_rshr((i128)x, n) : 0);
        assert_int_equal(mec_shl_sat_s32(x, n),
                         (n <= 31u) ? ref_sat32((i128)x * ((i128)1 << n))
                                    : ((x > 0) ? INT32_MAX : (x < 0) ? INT32_MIN : 0));
    }
}

static void test_shifts(void **state)
{
    size_t i;
    int k;
    (void)state;
    /* ties go up: 2.5 -> 3, -2.5 -> -2, -0.5 -> 0 */
    assert_int_equal(mec_rshr_s32(5, 1), 3);
    assert_int_equal(mec_rshr_s32(-5, 1), -2);
    assert_int_equal(mec_rshr_s32(-1, 1), 0);
    assert_int_equal(mec_rshr_s32(-3, 1), -1);
    assert_int_equal(mec_rshr_s32(INT32_MAX, 1), 1073741824);
    assert_true(mec_rshr_s64(INT64_MAX, 1) == (int64_t)4611686018427387904);
    assert_true(mec_rshr_s64(INT64_MIN, 63) == -1);
    for (i = 0; i < N_EDGES64; i++) {
        check_shifts64(edges64[i]);
    }
    for (i = 0; i < N_EDGES32; i++) {
        check_shifts32(edges32[i]);
    }
    for (k = 0; k < 20000; k++) {
        check_shifts64(rng_s64());
        check_shifts32(rng_s32());
    }
}

static void test_multiply(void **state)
{
    size_t i;
    size_t j;
    int k;
    unsigned n;
    (void)state;
    assert_true(mec_mul_s32_s64(INT32_MIN, INT32_MIN) == (int64_t)4611686018427387904);
    assert_int_equal(mec_mul_q_s32(INT32_MIN, INT32_MIN, 0u), INT32_MAX);
    assert_int_equal(mec_mul_q_s32(3 << 16, -(5 << 15), 16u), -(15 << 15));
    for (i = 0; i < N_EDGES32; i++) {
        for (j = 0; j < N_EDGES32; j++) {
            for (n = 0; n < 64u; n += 7u) {
                const int32_t a = edges32[i];
                const int32_t b = edges32[j];
                assert_int_equal(mec_mul_q_s32(a, b, n), ref_sat32(ref_rshr((i128)a * b, n)));
            }
        }
    }
    for (i = 0; i < N_EDGES32; i++) {
        for (j = 0; j < N_EDGES32; j++) {
            const int32_t a = edges32[i];
            const int32_t b = edges32[j];
            assert_true(mec_mul_s32_s64(a, b) == (int64_t)((i128)a * b));
            assert_true(mec_mul_u32_u64((uint32_t)a, (uint32_t)b) == (uint64_t)((i128)(uint32_t)a * (uint32_t)b));
            assert_true(mec_mul_s32_u32_s64(a, (uint32_t)b) == (int64_t)((i128)a * (uint32_t)b));
        }
    }
    assert_true(mec_mul_u32_u64(0xFFFFFFFFu, 0xFFFFFFFFu) == 0xFFFFFFFE00000001u);
    assert_true(mec_mul_s32_u32_s64(INT32_MIN, 0xFFFFFFFFu) == -(int64_t)0x7FFFFFFF80000000);
    for (i = 0; i < N_EDGES64; i++) {
        for (j = 0; j < N_EDGES32; j++) {
            for (n = 0; n < 64u; n++) {
                const int64_t a = edges64[i];
                const int32_t b = edges32[j];
                assert_true(mec_mul_s64_s32_rshr(a, b, n) == ref_sat64(ref_rshr((i128)a * b, n)));
            }
        }
    }
    for (k = 0; k < 300000; k++) {
        const int64_t a = rng_s64();
        const int32_t b = rng_s32();
        const int32_t c = rng_s32();
        n = (unsigned)(rng_next() % 64u);
        assert_true(mec_mul_s64_s32_rshr(a, b, n) == ref_sat64(ref_rshr((i128)a * b, n)));
        assert_true(mec_mul_s32_s64(b, c) == (int64_t)((i128)b * c));
        assert_true(mec_mul_u32_u64((uint32_t)b, (uint32_t)c) == (uint64_t)((i128)(uint32_t)b * (uint32_t)c));
        assert_true(mec_mul_s32_u32_s64(b, (uint32_t)c) == (int64_t)((i128)b * (uint32_t)c));
        assert_int_equal(mec_mul_q_s32(b, c, n), ref_sat32(ref_rshr((i128)b * c, n)));
    }
}

static void test_q_convert(void **state)
{
    int k;
    (void)state;
    assert_int_equal(mec_q_convert_s32(1 << 16, 16u, 24u), 1 << 24);
    assert_int_equal(mec_q_convert_s32(1 << 24, 24u, 16u), 1 << 16);
    assert_int_equal(mec_q_convert_s32(1 << 24, 16u, 30u), INT32_MAX);
    assert_int_equal(mec_q_convert_s32(-(1 << 24), 16u, 30u), INT32_MIN);
    assert_int_equal(mec_q_convert_s32(384, 8u, 0u), 2); /* 1.5 rounds to 2 */
    for (k = 0; k < 200000; k++) {
        const unsigned from = (unsigned)(rng_next() % 63u);
        const unsigned to = (unsigned)(rng_next() % 63u);
        const int32_t x = rng_s32();
        const int64_t y = rng_s64();
        const i128 e32 = (to >= from) ? (i128)x * ((i128)1 << (to - from)) : ref_rshr((i128)x, from - to);
        const i128 e64 = (to >= from) ? (i128)y * ((i128)1 << (to - from)) : ref_rshr((i128)y, from - to);
        assert_int_equal(mec_q_convert_s32(x, from, to), ref_sat32(e32));
        /* y * 2^62 can exceed 128 bits only when |y| >= 2^65: impossible, so e64 is exact */
        assert_true(mec_q_convert_s64(y, from, to) == ref_sat64(e64));
    }
}

static void test_bangle(void **state)
{
    int k;
    const double pi = 3.14159265358979323846;
    (void)state;
    /* natural wrap */
    assert_int_equal(mec_bangle_diff(10u, 4294967290u), 16);
    assert_int_equal(mec_bangle_diff(4294967290u, 10u), -16);
    assert_int_equal(mec_bangle_diff(0x80000000u, 0u), INT32_MIN);
    assert_int_equal((uint32_t)(3u * (uint32_t)MEC_BANGLE_90_DEG + 2u * (uint32_t)MEC_BANGLE_90_DEG),
                     (uint32_t)MEC_BANGLE_90_DEG);
    /* 180 deg is -pi (the range is [-pi, pi)) */
    assert_true(mec_bangle_to_rad_q29(0x80000000u) < 0);
    for (k = 0; k < 400000; k++) {
        const uint32_t a = (k < 8) ? (uint32_t)k * 0x20000000u : (uint32_t)rng_next();
        const int32_t s = mec_s32_from_u32(a);
        const int32_t r = mec_bangle_to_rad_q29(a);
        const double r_true = (double)s * (2.0 * pi / 4294967296.0) * 536870912.0;
        const int32_t rq = (int32_t)((uint32_t)rng_next() >> 1) - (k % 2 == 0 ? 0 : INT32_MAX);
        const uint32_t b = mec_bangle_from_rad_q29(rq);
        const double b_true = (double)rq / 536870912.0 / (2.0 * pi) * 4294967296.0;
        /* b_true in (-2.74e9, 2.74e9): the binary angle is its value modulo 2^32 */
        const double b_err = (double)mec_bangle_diff(b, (uint32_t)(int64_t)0) - b_true;
        double b_err_mod = b_err;
        while (b_err_mod > 2147483648.0) {
            b_err_mod -= 4294967296.0;
        }
        while (b_err_mod < -2147483648.0) {
            b_err_mod += 4294967296.0;
        }
        /* within 0.6 (to radians) and 0.75 (from radians) units of the true value: the
         * constants pi/4 and 4/pi in Q32 carry a relative error below 1e-10 */
        assert_true(r - r_true <= 0.6 && r_true - r <= 0.6);
        assert_true(b_err_mod <= 0.75 && b_err_mod >= -0.75);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sign_conversions), cmocka_unit_test(test_saturation),
        cmocka_unit_test(test_shifts),           cmocka_unit_test(test_multiply),
        cmocka_unit_test(test_q_convert),        cmocka_unit_test(test_bangle),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
