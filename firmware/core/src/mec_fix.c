/*
 * mec_fix.c - the external definitions of the fixed-point arithmetic (contracts in mec_fix.h).
 *
 * The small helpers are C99 inline definitions in mec_fix_inline.h; the extern declarations
 * below make this translation unit emit the one external copy of each, which tests, cffi and
 * any call the compiler chose not to inline link to.
 */
#ifndef MEC_FIX_INLINE
#define MEC_FIX_INLINE 1
#endif
#include "mecanum/mec_fix.h"

extern int32_t mec_s32_from_u32(uint32_t u);
extern int64_t mec_s64_from_u64(uint64_t u);
extern int32_t mec_s32_from_u16(uint16_t u);
extern int32_t mec_sat_s32(int64_t x);
extern int32_t mec_add_sat_s32(int32_t a, int32_t b);
extern int32_t mec_sub_sat_s32(int32_t a, int32_t b);
extern int32_t mec_neg_sat_s32(int32_t a);
extern int32_t mec_abs_sat_s32(int32_t a);
extern int64_t mec_add_sat_s64(int64_t a, int64_t b);
extern int64_t mec_sub_sat_s64(int64_t a, int64_t b);
extern int32_t mec_clamp_s32(int32_t x, int32_t lo, int32_t hi);
extern int32_t mec_asr_s32(int32_t x, uint32_t n);
extern int64_t mec_asr_s64(int64_t x, uint32_t n);
extern int32_t mec_rshr_s32(int32_t x, uint32_t n);
extern int64_t mec_rshr_s64(int64_t x, uint32_t n);
extern int32_t mec_shl_sat_s32(int32_t x, uint32_t n);
extern int64_t mec_shl_sat_s64(int64_t x, uint32_t n);
extern int64_t mec_mul_s32_s64(int32_t a, int32_t b);
extern uint64_t mec_mul_u32_u64(uint32_t a, uint32_t b);
extern int64_t mec_mul_s32_u32_s64(int32_t a, uint32_t b);
extern int32_t mec_mul_q_s32(int32_t a, int32_t b, uint32_t n);

/* ---- 64 x 32 multiply ---- */

int64_t mec_mul_s64_s32_rshr(int64_t a, int32_t b, uint32_t n)
{
    const int negative = (a < 0) != (b < 0);
    /* Magnitudes in unsigned arithmetic: |INT64_MIN| and |INT32_MIN| are representable there. */
    const uint64_t ua = (a < 0) ? (uint64_t)0u - (uint64_t)a : (uint64_t)a;
    const uint64_t ub = (b < 0) ? (uint64_t)0u - (uint64_t)(int64_t)b : (uint64_t)b;
    uint64_t lo_part;
    uint64_t mid;
    uint64_t lo64;
    uint64_t top; /* bits 64..95 of the 96-bit magnitude */
    uint64_t round_add;
    uint64_t q;

    if (n > 63u) {
        n = 63u;
    }
    lo_part = (ua & 0xFFFFFFFFu) * ub;      /* < 2^63 */
    mid = (ua >> 32) * ub + (lo_part >> 32); /* < 2^63 + 2^31 */
    lo64 = (mid << 32) | (lo_part & 0xFFFFFFFFu);
    top = mid >> 32;

    /* Ties toward +infinity: add 2^(n-1) to a positive magnitude, 2^(n-1) - 1 to a negative one. */
    round_add = (n == 0u) ? 0u : ((uint64_t)1u << (n - 1u)) - (negative ? 1u : 0u);
    lo64 += round_add;
    if (lo64 < round_add) {
        top += 1u;
    }
    if (n == 0u) {
        if (top != 0u) {
            return negative ? INT64_MIN : INT64_MAX;
        }
        q = lo64;
    } else {
        if ((top >> n) != 0u) {
            return negative ? INT64_MIN : INT64_MAX;
        }
        q = (top << (64u - n)) | (lo64 >> n);
    }
    if (negative) {
        return (q > (uint64_t)INT64_MAX) ? INT64_MIN : -(int64_t)q;
    }
    return (q > (uint64_t)INT64_MAX) ? INT64_MAX : (int64_t)q;
}

/* ---- Q-format conversion ---- */

int32_t mec_q_convert_s32(int32_t x, uint32_t from, uint32_t to)
{
    if (to >= from) {
        return mec_shl_sat_s32(x, to - from);
    }
    return mec_rshr_s32(x, from - to);
}

int64_t mec_q_convert_s64(int64_t x, uint32_t from, uint32_t to)
{
    if (to >= from) {
        return mec_shl_sat_s64(x, to - from);
    }
    return mec_rshr_s64(x, from - to);
}

/* ---- binary angles ---- */

int32_t mec_bangle_diff(mec_bangle_t a, mec_bangle_t b)
{
    return mec_s32_from_u32(a - b);
}

mec_bangle_t mec_bangle_from_rad_q29(int32_t rad_q29)
{
    /* units = rad_q29 * 2^32 / (2 pi 2^29) = rad_q29 * 4 / pi; 4/pi in Q32 needs 33 bits, and
     * |rad_q29| <= 2^31, so the magnitude product stays below 2^64 in unsigned arithmetic. */
    const uint64_t four_over_pi_q32 = 5468522205u;
    const uint64_t mag = (rad_q29 < 0) ? (uint64_t)0u - (uint64_t)(int64_t)rad_q29 : (uint64_t)rad_q29;
    const uint32_t units = (uint32_t)((mag * four_over_pi_q32 + 2147483648u) >> 32);
    return (rad_q29 < 0) ? (mec_bangle_t)(0u - units) : (mec_bangle_t)units;
}

int32_t mec_bangle_to_rad_q29(mec_bangle_t angle)
{
    /* rad_q29 = s * 2 pi 2^29 / 2^32 = s * pi / 4 with s in [-2^31, 2^31): fits Q2.29. */
    const int64_t pi_over_4_q32 = 3373259426;
    return (int32_t)mec_rshr_s64((int64_t)mec_s32_from_u32(angle) * pi_over_4_q32, 32u);
}
