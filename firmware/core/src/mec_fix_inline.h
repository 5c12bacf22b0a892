/*
 * mec_fix_inline.h - C99 inline definitions of the arithmetic declared in mec_fix.h.
 *
 * Included by mec_fix.h when MEC_FIX_INLINE is defined (the core's own build). These are C99
 * "inline definitions": a call that the compiler does not inline links to the one external
 * definition emitted by mec_fix.c, so there is one copy of the code and no duplicate symbol.
 * The contracts are in mec_fix.h.
 *
 * Why the shifts look the way they do: in C99, E1 >> E2 for a negative E1 is
 * implementation-defined and E1 << E2 for a negative E1 is undefined. For a negative x, ~x is
 * non-negative, so ~(~x >> n) is a shift of a non-negative value and equals floor(x / 2^n)
 * exactly (the exact-width types are two's complement by definition). Compilers turn it into
 * a single arithmetic shift.
 */
#ifndef MECANUM_MEC_FIX_INLINE_H
#define MECANUM_MEC_FIX_INLINE_H

#include <stdint.h>

#ifndef MEC_FIX_INLINE_SPEC
#define MEC_FIX_INLINE_SPEC inline
#endif

/* ---- signed/unsigned ---- */

MEC_FIX_INLINE_SPEC int32_t mec_s32_from_u32(uint32_t u)
{
    /* Converting an out-of-range unsigned value to a signed type is implementation-defined. */
    return (u <= (uint32_t)INT32_MAX) ? (int32_t)u : (int32_t)(u - 2147483648u) + INT32_MIN;
}

MEC_FIX_INLINE_SPEC int64_t mec_s64_from_u64(uint64_t u)
{
    return (u <= (uint64_t)INT64_MAX) ? (int64_t)u
                                      : (int64_t)(u - 9223372036854775808u) + INT64_MIN;
}

MEC_FIX_INLINE_SPEC int32_t mec_s32_from_u16(uint16_t u)
{
    return (u < 32768u) ? (int32_t)u : (int32_t)u - 65536;
}

/* ---- saturation ---- */

MEC_FIX_INLINE_SPEC int32_t mec_sat_s32(int64_t x)
{
    return (x > INT32_MAX) ? INT32_MAX : (x < INT32_MIN) ? INT32_MIN : (int32_t)x;
}

MEC_FIX_INLINE_SPEC int32_t mec_add_sat_s32(int32_t a, int32_t b)
{
    return mec_sat_s32((int64_t)a + (int64_t)b);
}

MEC_FIX_INLINE_SPEC int32_t mec_sub_sat_s32(int32_t a, int32_t b)
{
    return mec_sat_s32((int64_t)a - (int64_t)b);
}

MEC_FIX_INLINE_SPEC int32_t mec_neg_sat_s32(int32_t a)
{
    return (a == INT32_MIN) ? INT32_MAX : -a;
}

MEC_FIX_INLINE_SPEC int32_t mec_abs_sat_s32(int32_t a)
{
    return (a >= 0) ? a : mec_neg_sat_s32(a);
}

MEC_FIX_INLINE_SPEC int64_t mec_add_sat_s64(int64_t a, int64_t b)
{
    if ((b > 0) && (a > INT64_MAX - b)) {
        return INT64_MAX;
    }
    if ((b < 0) && (a < INT64_MIN - b)) {
        return INT64_MIN;
    }
    return a + b;
}

MEC_FIX_INLINE_SPEC int64_t mec_sub_sat_s64(int64_t a, int64_t b)
{
    if ((b < 0) && (a > INT64_MAX + b)) {
        return INT64_MAX;
    }
    if ((b > 0) && (a < INT64_MIN + b)) {
        return INT64_MIN;
    }
    return a - b;
}

MEC_FIX_INLINE_SPEC int32_t mec_clamp_s32(int32_t x, int32_t lo, int32_t hi)
{
    return (x < lo) ? lo : (x > hi) ? ((hi < lo) ? lo : hi) : x;
}

/* ---- shifts ---- */

MEC_FIX_INLINE_SPEC int32_t mec_asr_s32(int32_t x, uint32_t n)
{
    if (n > 31u) {
        n = 31u;
    }
    return (x >= 0) ? (int32_t)((uint32_t)x >> n) : ~(int32_t)((uint32_t)~x >> n);
}

MEC_FIX_INLINE_SPEC int64_t mec_asr_s64(int64_t x, uint32_t n)
{
    if (n > 63u) {
        n = 63u;
    }
    return (x >= 0) ? (int64_t)((uint64_t)x >> n) : ~(int64_t)((uint64_t)~x >> n);
}

MEC_FIX_INLINE_SPEC int32_t mec_rshr_s32(int32_t x, uint32_t n)
{
    if (n == 0u) {
        return x;
    }
    if (n > 31u) {
        return 0; /* x / 2^n + 1/2 lies in [0, 1) */
    }
    /* floor(x / 2^n) plus the bit just below the cut: no intermediate can overflow. */
    return mec_asr_s32(x, n) + (int32_t)(((uint32_t)x >> (n - 1u)) & 1u);
}

MEC_FIX_INLINE_SPEC int64_t mec_rshr_s64(int64_t x, uint32_t n)
{
    if (n == 0u) {
        return x;
    }
    if (n > 63u) {
        return 0; /* x / 2^n + 1/2 lies in [0, 1) */
    }
    return mec_asr_s64(x, n) + (int64_t)(((uint64_t)x >> (n - 1u)) & 1u);
}

MEC_FIX_INLINE_SPEC int32_t mec_shl_sat_s32(int32_t x, uint32_t n)
{
    if (n > 31u) {
        return (x > 0) ? INT32_MAX : (x < 0) ? INT32_MIN : 0;
    }
    /* |x| < 2^31 and n <= 31, so the exact product fits in int64_t */
    return mec_sat_s32((int64_t)x * (int64_t)((uint64_t)1u << n));
}

MEC_FIX_INLINE_SPEC int64_t mec_shl_sat_s64(int64_t x, uint32_t n)
{
    if (x == 0) {
        return 0;
    }
    if (n > 63u) {
        return (x > 0) ? INT64_MAX : INT64_MIN;
    }
    if (x > 0) {
        return (x > (INT64_MAX >> n)) ? INT64_MAX : (int64_t)((uint64_t)x << n);
    }
    /* x < 0: x * 2^n >= INT64_MIN  <=>  x >= -2^(63-n) */
    if ((n > 0u) && (x < -(int64_t)((uint64_t)1u << (63u - n)))) {
        return INT64_MIN;
    }
    return mec_s64_from_u64((uint64_t)x << n);
}

/* ---- multiplication ---- */

/*
 * Cortex-M0+ (ARMv6-M) has a 32x32->32 MULS but no long multiply, so a 64-bit product there is a
 * call to libgcc's general 64x64 multiply (about 50 instructions). Four 16x16->32 products and a
 * few adds do it in about 20. MEC_FIX_FORCE_16X16_MUL selects the same path on any target, so
 * the host tests run it too (the sanitizer build does); both paths give identical results.
 */
#if defined(__ARM_ARCH_6M__) || defined(MEC_FIX_FORCE_16X16_MUL)
#define MEC_FIX_MUL_16X16 1
#else
#define MEC_FIX_MUL_16X16 0
#endif

MEC_FIX_INLINE_SPEC uint64_t mec_mul_u32_u64(uint32_t a, uint32_t b)
{
#if MEC_FIX_MUL_16X16
    const uint32_t al = a & 0xFFFFu;
    const uint32_t ah = a >> 16;
    const uint32_t bl = b & 0xFFFFu;
    const uint32_t bh = b >> 16;
    const uint32_t ll = al * bl;
    const uint32_t lh = al * bh;
    const uint32_t hl = ah * bl;
    const uint32_t mid = lh + hl; /* may carry out of 32 bits: worth 2^48 */
    const uint32_t mid_carry = (mid < lh) ? 0x10000u : 0u;
    const uint32_t lo = ll + (mid << 16);
    const uint32_t hi = ah * bh + (mid >> 16) + mid_carry + ((lo < ll) ? 1u : 0u);
    return ((uint64_t)hi << 32) | lo;
#else
    return (uint64_t)a * (uint64_t)b;
#endif
}

MEC_FIX_INLINE_SPEC int64_t mec_mul_s32_s64(int32_t a, int32_t b)
{
#if MEC_FIX_MUL_16X16
    const uint32_t ua = (a < 0) ? 0u - (uint32_t)a : (uint32_t)a;
    const uint32_t ub = (b < 0) ? 0u - (uint32_t)b : (uint32_t)b;
    const uint64_t p = mec_mul_u32_u64(ua, ub); /* <= 2^62 */
    return ((a < 0) != (b < 0)) ? -(int64_t)p : (int64_t)p;
#else
    return (int64_t)a * (int64_t)b;
#endif
}

MEC_FIX_INLINE_SPEC int64_t mec_mul_s32_u32_s64(int32_t a, uint32_t b)
{
#if MEC_FIX_MUL_16X16
    const uint32_t ua = (a < 0) ? 0u - (uint32_t)a : (uint32_t)a;
    const uint64_t p = mec_mul_u32_u64(ua, b); /* < 2^63 */
    return (a < 0) ? -(int64_t)p : (int64_t)p;
#else
    return (int64_t)a * (int64_t)b;
#endif
}

MEC_FIX_INLINE_SPEC int32_t mec_mul_q_s32(int32_t a, int32_t b, uint32_t n)
{
    return mec_sat_s32(mec_rshr_s64(mec_mul_s32_s64(a, b), n));
}

#endif /* MECANUM_MEC_FIX_INLINE_H */
