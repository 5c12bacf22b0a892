/*
 * mec_odometry.c - encoder odometry (contracts in mec_odometry.h).
 *
 * Why 64-bit gains split in two halves: the metres per count of K^+ 2 pi / cpr range over seven
 * decades between robots (R from 2 mm to 1 m, cpr from 4 to 2^24), and a gain error is a
 * systematic scale error that grows with the distance driven, so a 32-bit gain in one fixed
 * Q-format would overflow on one robot or lose bits on another. In Q64 every valid robot fits
 * with at least 32 significant bits. A product count x gain is then count x hi plus count x lo
 * (two signed 32x32->64, SMLAL on Cortex-M3/M4), the lo products summed and rounded once: all
 * shifts are constants, so the step has no data-dependent shift and no branch on the gains.
 */
#define MEC_FIX_INLINE 1
#include "mecanum/mec_odometry.h"

#include <stddef.h>

#include "mec_ctl_fast.h"

/* ---- 128-bit helpers (configuration time only) ---------------------------------------- */

typedef struct mec_odom_u128 {
    uint64_t hi;
    uint64_t lo;
} mec_odom_u128_t;

static mec_odom_u128_t mec_odom_mul_u64(uint64_t a, uint64_t b)
{
    const uint64_t a0 = a & 0xFFFFFFFFu;
    const uint64_t a1 = a >> 32;
    const uint64_t b0 = b & 0xFFFFFFFFu;
    const uint64_t b1 = b >> 32;
    const uint64_t p00 = a0 * b0;
    const uint64_t p01 = a0 * b1;
    const uint64_t p10 = a1 * b0;
    const uint64_t p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
    mec_odom_u128_t r;
    r.lo = (mid << 32) | (p00 & 0xFFFFFFFFu);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
    return r;
}

/* Truncating division by a nonzero 32-bit divisor, one 32-bit digit at a time. */
static mec_odom_u128_t mec_odom_div_u32(mec_odom_u128_t x, uint32_t d)
{
    uint32_t digits[4];
    uint64_t rem = 0u;
    int k;
    digits[0] = (uint32_t)(x.hi >> 32);
    digits[1] = (uint32_t)x.hi;
    digits[2] = (uint32_t)(x.lo >> 32);
    digits[3] = (uint32_t)x.lo;
    for (k = 0; k < 4; k++) {
        const uint64_t cur = (rem << 32) | digits[k];
        digits[k] = (uint32_t)(cur / d);
        rem = cur % d;
    }
    x.hi = ((uint64_t)digits[0] << 32) | digits[1];
    x.lo = ((uint64_t)digits[2] << 32) | digits[3];
    return x;
}

/* round(x / 2^s) for 1 <= s <= 127, into *out; returns 0 if the result is 2^63 or more. */
static int mec_odom_rshr_u128(mec_odom_u128_t x, uint32_t s, uint64_t *out)
{
    uint64_t q;
    uint64_t hi_rest;
    uint64_t half_bit;
    if (s >= 64u) {
        q = (s == 64u) ? x.hi : x.hi >> (s - 64u);
        hi_rest = 0u;
        half_bit = (s == 64u) ? (x.lo >> 63) : (x.hi >> (s - 65u)) & 1u;
    } else {
        q = (x.lo >> s) | (x.hi << (64u - s));
        hi_rest = x.hi >> s;
        half_bit = (x.lo >> (s - 1u)) & 1u;
    }
    if ((hi_rest != 0u) || (q >= ((uint64_t)1u << 63) - half_bit)) {
        return 0;
    }
    *out = q + half_bit;
    return 1;
}

/*
 * row[i] = coef[i] * mult / (div1 * div2) in Q(to_frac), from coef in Q(coef_frac) and mult in
 * Q(mult_frac), coef_frac + mult_frac > to_frac. Returns 0 if an entry does not fit int64_t.
 */
static int mec_odom_make_row(const int64_t coef[MEC_WHEELS], uint32_t coef_frac, uint64_t mult,
                             uint32_t mult_frac, uint32_t div1, uint32_t div2, uint32_t to_frac,
                             mec_odom_gain_row_t *row)
{
    size_t i;
    for (i = 0; i < MEC_WHEELS; i++) {
        const uint64_t mag = (coef[i] < 0) ? (uint64_t)0u - (uint64_t)coef[i] : (uint64_t)coef[i];
        const mec_odom_u128_t q =
            mec_odom_div_u32(mec_odom_div_u32(mec_odom_mul_u64(mag, mult), div1), div2);
        uint64_t m;
        int64_t v;
        if (!mec_odom_rshr_u128(q, coef_frac + mult_frac - to_frac, &m)) {
            return 0;
        }
        v = (coef[i] < 0) ? -(int64_t)m : (int64_t)m;
        /* lo = v mod 2^32 taken in [-2^31, 2^31), hi = (v - lo) / 2^32: v = hi 2^32 + lo exactly,
         * and both products of a step are signed (SMLAL); |hi| <= 2^31 - 1 since |v| < 2^63 - 2^31 */
        {
            const int32_t lo = mec_s32_from_u32((uint32_t)((uint64_t)v & 0xFFFFFFFFu));
            const int64_t hi = mec_asr_s64(v - lo, 32u);
            if ((hi > INT32_MAX) || (hi < INT32_MIN)) {
                return 0;
            }
            row->hi[i] = (int32_t)hi;
            row->lo[i] = lo;
        }
    }
    return 1;
}

/* ---- configuration --------------------------------------------------------------------- */

/* 2 pi in Q60 and 2 pi 10^6 in Q40 (from a 60-digit evaluation of pi). */
static const uint64_t MEC_ODOM_TWO_PI_Q60 = 7244019458077122842u;
static const uint64_t MEC_ODOM_TWO_PI_E6_Q40 = 6908435304715273707u;

mec_status_t mec_odom_configure(mec_odom_t *odom, const mec_robot_params_t *params,
                                const mec_geom_t *geom)
{
    mec_odom_t next;
    int64_t coef[MEC_WHEELS];
    uint32_t cpr;
    uint32_t period;
    size_t i;
    int ok = 1;

    if ((odom == NULL) || (params == NULL) || (geom == NULL)) {
        return MEC_ERR_NULL;
    }
    if ((params->encoder_cpr < MEC_GEOM_CPR_MIN) || (params->encoder_cpr > MEC_GEOM_CPR_MAX) ||
        ((params->encoder_bits != 16) && (params->encoder_bits != 32))) {
        return MEC_ERR_GEOM_ENCODER;
    }
    if ((params->control_period_us < MEC_GEOM_PERIOD_MIN_US) ||
        (params->control_period_us > MEC_GEOM_PERIOD_MAX_US)) {
        return MEC_ERR_GEOM_PERIOD;
    }
    if ((params->odom_integration != (int32_t)MEC_ODOM_MIDPOINT) &&
        (params->odom_integration != (int32_t)MEC_ODOM_EXACT)) {
        return MEC_ERR_ODOM_MODE;
    }
    cpr = (uint32_t)params->encoder_cpr;
    period = (uint32_t)params->control_period_us;
    next = *odom;

    /* dx_b, dy_b per count = K^+[j] 2 pi / cpr (Q64 m); dpsi per count = K^+[2] / cpr (Q64 turns) */
    ok &= mec_odom_make_row(geom->kinv_q48[0], (uint32_t)MEC_FRAC_KINV_HI, MEC_ODOM_TWO_PI_Q60, 60u,
                            cpr, 1u, 64u, &next.disp[0]);
    ok &= mec_odom_make_row(geom->kinv_q48[1], (uint32_t)MEC_FRAC_KINV_HI, MEC_ODOM_TWO_PI_Q60, 60u,
                            cpr, 1u, 64u, &next.disp[1]);
    ok &= mec_odom_make_row(geom->kinv_q48[2], (uint32_t)MEC_FRAC_KINV_HI, (uint64_t)1u << 60, 60u,
                            cpr, 1u, 64u, &next.turn);
    /* slip rate per count per step = n 2 pi 10^6 / (cpr period_us), Q48 rad/s */
    for (i = 0; i < MEC_WHEELS; i++) {
        coef[i] = geom->null_q30[i];
    }
    ok &= mec_odom_make_row(coef, (uint32_t)MEC_FRAC_NULL, MEC_ODOM_TWO_PI_E6_Q40, 40u, cpr, period,
                            48u, &next.slip);
    if (!ok) {
        return MEC_ERR_GEOM_CONDITION;
    }
    /* 10^6 2^16 / period_us, rounded: at most 6.6e8 */
    next.inv_period_q16 = (int32_t)((((uint64_t)1000000u << 16) + period / 2u) / period);
    /* 2 pi 10^6 / period_us in Q15: at most 2.06e9 (period >= 100 us) */
    next.two_pi_inv_period_q15 =
        (int32_t)(((MEC_ODOM_TWO_PI_E6_Q40 >> 25) + period / 2u) / period);
    next.counter_bits = (uint32_t)params->encoder_bits;
    next.integration = params->odom_integration;
    *odom = next;
    return MEC_OK;
}

mec_status_t mec_odom_reset(mec_odom_t *odom, const mec_pose_t *pose,
                            const uint32_t counts[MEC_WHEELS])
{
    size_t i;
    if ((odom == NULL) || (pose == NULL) || (counts == NULL)) {
        return MEC_ERR_NULL;
    }
    odom->pose = *pose;
    for (i = 0; i < MEC_WHEELS; i++) {
        odom->last_counts[i] = counts[i];
    }
    odom->fault_count = 0u;
    for (i = 0; i < MEC_WHEELS; i++) {
        odom->step_delta[i] = 0;
    }
    odom->step_body_q32_m[0] = 0;
    odom->step_body_q32_m[1] = 0;
    odom->step_turn_q64 = 0;
    odom->step_q32_m[0] = 0;
    odom->step_q32_m[1] = 0;
    return MEC_OK;
}

/* ---- the step -------------------------------------------------------------------------- */

mec_status_t mec_odom_refuse(mec_odom_t *odom, const uint32_t counts[MEC_WHEELS])
{
    size_t i;
    if ((odom == NULL) || (counts == NULL)) {
        return MEC_ERR_NULL;
    }
    for (i = 0; i < MEC_WHEELS; i++) {
        odom->last_counts[i] = counts[i];
    }
    odom->fault_count++;
    return MEC_ERR_ODOM_DELTA;
}

/*
 * Sum over the wheels of d_i * gain_i, gain in Q(f): *hi_sum in Q(f - 32), *lo_sum in Q(f), so
 * the value is hi_sum 2^32 + lo_sum. |d| <= 2^24: |hi_sum|, |lo_sum| <= 2^57.
 */
static inline void mec_odom_dot(const mec_odom_gain_row_t *row, const int32_t d[MEC_WHEELS],
                                int small, int64_t *hi_sum, int64_t *lo_sum)
{
#if MEC_FIX_MUL_16X16
    /* Without a long multiply, and with every |d| < 2^13 (the usual case: thousands of counts
     * per tick are rare), split each gain into 16-bit limbs: each product is below 2^29 and a
     * sum of four below 2^31, so the whole dot product needs 16 single-cycle MULS and 32-bit
     * adds. The value is the same as below, bit for bit. */
    if (small) {
        int32_t h1 = 0;
        int32_t h0 = 0;
        int32_t l1 = 0;
        int32_t l0 = 0;
        size_t i;
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; i++) {
            const int32_t di = d[i];
            h1 += di * mec_asr_s32(row->hi[i], 16u);
            h0 += di * (int32_t)((uint32_t)row->hi[i] & 0xFFFFu);
            l1 += di * mec_asr_s32(row->lo[i], 16u);
            l0 += di * (int32_t)((uint32_t)row->lo[i] & 0xFFFFu);
        }
        *hi_sum = (int64_t)h1 * 65536 + h0;
        *lo_sum = (int64_t)l1 * 65536 + l0;
        return;
    }
#else
    (void)small;
#endif
    *hi_sum = mec_mul_s32_s64(d[0], row->hi[0]) + mec_mul_s32_s64(d[1], row->hi[1]) +
              mec_mul_s32_s64(d[2], row->hi[2]) + mec_mul_s32_s64(d[3], row->hi[3]);
    *lo_sum = mec_mul_s32_s64(d[0], row->lo[0]) + mec_mul_s32_s64(d[1], row->lo[1]) +
              mec_mul_s32_s64(d[2], row->lo[2]) + mec_mul_s32_s64(d[3], row->lo[3]);
}

/* round(value / 2^32) of mec_odom_dot's value. */
static inline int64_t mec_odom_dot_q_minus32(const mec_odom_gain_row_t *row,
                                             const int32_t d[MEC_WHEELS], int small)
{
    int64_t hi;
    int64_t lo;
    mec_odom_dot(row, d, small, &hi, &lo);
    return hi + mec_ctl_rshr32(lo, 32u); /* |lo| <= 2^57: the rounded quotient fits */
}

/*
 * round(x / 2^30) for |x| < 2^62, as mec_rshr_s64 but without its sign branch: the offset 2^63
 * makes the shifted value non-negative, and 2^33 = 2^63 / 2^30 is taken off again.
 */
static inline int64_t mec_odom_rshr30_s64(int64_t x)
{
    const uint64_t u = (uint64_t)x + ((uint64_t)1u << 29) + ((uint64_t)1u << 63);
    return (int64_t)(u >> 30) - ((int64_t)1 << 33);
}

/* 1/6 and 1/20 in Q32 for sin(u)/u = 1 - u^2/6 (1 - u^2/20) + O(u^6/5040). */
#define MEC_ODOM_INV6_Q32 ((int32_t)715827883)
#define MEC_ODOM_INV20_Q32 ((int32_t)214748365)
#define MEC_ODOM_PI_4_Q32 ((uint32_t)3373259426u)
#define MEC_ODOM_TURN_LIMIT_Q64 ((int64_t)MEC_ODOM_MAX_STEP_BANGLE * 4294967296)

mec_status_t mec_odom_update(mec_odom_t *odom, const uint32_t counts[MEC_WHEELS])
{
    int32_t d[MEC_WHEELS];
    int64_t dxb;
    int64_t dyb;
    int64_t turn_hi;
    int64_t turn_lo;
    int64_t dturn;
    int64_t dx;
    int64_t dy;
    uint64_t mid;
    int32_t dxb32;
    int32_t dyb32;
    int32_t vx_q32;
    int32_t vy_q32;
    int32_t s;
    int32_t c;
    int fault = 0;
    int small = 1;
    size_t i;

    if ((odom == NULL) || (counts == NULL)) {
        return MEC_ERR_NULL;
    }
    if (odom->counter_bits == 16u) {
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; i++) {
            /* a 16-bit delta is within +-2^15, always below the limit; the sign extension of
             * the low half as (u ^ 2^15) - 2^15, which gcc makes one SXTH */
#if defined(__ARM_ARCH_6M__)
            d[i] = mec_s32_from_u16((uint16_t)(counts[i] - odom->last_counts[i])); /* fewer spills there */
#else
            d[i] = (int32_t)(((counts[i] - odom->last_counts[i]) & 0xFFFFu) ^ 0x8000u) - 32768;
#endif
            odom->last_counts[i] = counts[i];
        }
    } else {
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; i++) {
            /* |d| <= limit  <=>  d + limit in [0, 2 limit], one unsigned compare */
            const uint32_t diff = counts[i] - odom->last_counts[i];
            if (diff + (uint32_t)MEC_ODOM_MAX_DELTA_COUNTS > 2u * (uint32_t)MEC_ODOM_MAX_DELTA_COUNTS) {
                fault = 1;
            }
            d[i] = mec_s32_from_u32(diff);
            odom->last_counts[i] = counts[i];
        }
    }
    if (fault) {
        odom->fault_count++;
        return MEC_ERR_ODOM_DELTA;
    }
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; i++) {
        /* |d| < 2^13 for all wheels (see mec_odom_dot) */
        if ((uint32_t)d[i] + 8191u > 16382u) {
            small = 0;
        }
    }

    dxb = mec_odom_dot_q_minus32(&odom->disp[0], d, small); /* Q32 m */
    dyb = mec_odom_dot_q_minus32(&odom->disp[1], d, small);
    mec_odom_dot(&odom->turn, d, small, &turn_hi, &turn_lo); /* turn_hi in Q32 turns */
    if ((dxb > MEC_ODOM_MAX_STEP_Q32_M) || (dxb < -MEC_ODOM_MAX_STEP_Q32_M) ||
        (dyb > MEC_ODOM_MAX_STEP_Q32_M) || (dyb < -MEC_ODOM_MAX_STEP_Q32_M) ||
        (turn_hi > 2 * (int64_t)MEC_ODOM_MAX_STEP_BANGLE) ||
        (turn_hi < -2 * (int64_t)MEC_ODOM_MAX_STEP_BANGLE)) {
        odom->fault_count++;
        return MEC_ERR_ODOM_STEP;
    }
    /* |turn_hi| <= 2^30, so the Q64 value fits; then the exact limit */
    dturn = turn_hi * 4294967296 + turn_lo;
    if ((dturn > MEC_ODOM_TURN_LIMIT_Q64) || (dturn < -MEC_ODOM_TURN_LIMIT_Q64)) {
        odom->fault_count++;
        return MEC_ERR_ODOM_STEP;
    }
    dxb32 = (int32_t)dxb;
    dyb32 = (int32_t)dyb;
    vx_q32 = dxb32;
    vy_q32 = dyb32;

    /* heading at the middle of the step, rounded to a 32-bit binary angle */
    mid = odom->pose.heading + (uint64_t)mec_asr_s64(dturn, 1u);
    mec_sincos((mec_bangle_t)((mid + 2147483648u) >> 32), &s, &c);

    if (odom->integration == (int32_t)MEC_ODOM_EXACT) {
        /* u = dpsi / 2 = dturn * pi (rad); |u| <= pi / 8 by the step limit */
        const int32_t turns_q32 = mec_ctl_rshr32(dturn, 32u);
        const int32_t u_q30 = mec_ctl_rshr32(mec_mul_s32_u32_s64(turns_q32, MEC_ODOM_PI_4_Q32), 32u);
        const int32_t u2_q30 = mec_ctl_mulr(u_q30, u_q30, 30u);
        const int32_t b_q30 = MEC_UNIT_ONE - mec_ctl_mulr(u2_q30, MEC_ODOM_INV20_Q32, 32u);
        const int32_t a_q30 = mec_ctl_mulr(u2_q30, MEC_ODOM_INV6_Q32, 32u);
        const int32_t sinc_q30 = MEC_UNIT_ONE - mec_ctl_mulr(a_q30, b_q30, 30u);
        /* sinc <= 1, so the scaled displacements still fit int32_t */
        dxb32 = mec_ctl_mulr(dxb32, sinc_q30, 30u);
        dyb32 = mec_ctl_mulr(dyb32, sinc_q30, 30u);
    }
    /* |dxb|, |dyb| < 2^31 and |s|, |c| <= 2^30: every product and sum fits in 63 bits */
    dx = mec_odom_rshr30_s64(mec_ctl_mul64(dxb32, c) - mec_ctl_mul64(dyb32, s));
    dy = mec_odom_rshr30_s64(mec_ctl_mul64(dxb32, s) + mec_ctl_mul64(dyb32, c));

    odom->pose.x_q32_m = mec_add_sat_s64(odom->pose.x_q32_m, dx);
    odom->pose.y_q32_m = mec_add_sat_s64(odom->pose.y_q32_m, dy);
    odom->pose.heading += (uint64_t)dturn; /* modulo 2^64: the heading wraps */
    odom->step_q32_m[0] = dx;
    odom->step_q32_m[1] = dy;

    /* what the velocity and slip outputs are computed from, on request (telemetry) */
    odom->step_body_q32_m[0] = vx_q32;
    odom->step_body_q32_m[1] = vy_q32;
    odom->step_turn_q64 = dturn;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; i++) {
        odom->step_delta[i] = d[i];
    }
    return MEC_OK;
}

void mec_odom_velocity(const mec_odom_t *odom, int32_t vel_q24[MEC_DOF])
{
    /* v = d_body / period: Q32 m times Q16 1/s gives Q48, to Q24 m/s (before the arc factor) */
    vel_q24[0] = mec_ctl_rshr32_sat(mec_ctl_mul64(odom->step_body_q32_m[0], odom->inv_period_q16), 24u);
    vel_q24[1] = mec_ctl_rshr32_sat(mec_ctl_mul64(odom->step_body_q32_m[1], odom->inv_period_q16), 24u);
    /* omega = dturn 2 pi / period: with dturn = h 2^32 + l (Q64 turns, |h| <= 2^29) and W in
     * Q15 rad/s per turn, omega_q24 = (h W + (l W) / 2^32) / 2^23, rounded once */
    {
        const int64_t dturn = odom->step_turn_q64;
        const int32_t h = (int32_t)mec_asr_s64(dturn, 32u);
        const uint32_t l = (uint32_t)((uint64_t)dturn & 0xFFFFFFFFu);
        const int32_t w = odom->two_pi_inv_period_q15;
        const int64_t acc =
            mec_ctl_mul64(h, w) + (int64_t)(mec_mul_u32_u64(l, (uint32_t)w) >> 32);
        vel_q24[2] = mec_ctl_rshr32_sat(acc, 23u);
    }
}

int32_t mec_odom_slip(const mec_odom_t *odom)
{
    int small = 1;
    size_t i;
    for (i = 0; i < MEC_WHEELS; i++) {
        if ((uint32_t)odom->step_delta[i] + 8191u > 16382u) {
            small = 0;
        }
    }
    /* Q48 to Q16 */
    return mec_ctl_sat32(mec_odom_dot_q_minus32(&odom->slip, odom->step_delta, small));
}

mec_bangle_t mec_pose_heading(const mec_pose_t *pose)
{
    return (mec_bangle_t)((pose->heading + 2147483648u) >> 32);
}
