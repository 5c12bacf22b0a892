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

#include "mec_ctl_dot.h"

/* ---- 128-bit helpers (configuration time only) ---------------------------------------- */

typedef struct mec_odom_u128 {
    uint64_t hi;
    uint64_t lo;
} mec_odom_u128_t;

MEC_SETUP_FN static mec_odom_u128_t mec_odom_mul_u64(uint64_t a, uint64_t b)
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
MEC_SETUP_FN static mec_odom_u128_t mec_odom_div_u32(mec_odom_u128_t x, uint32_t d)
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
MEC_SETUP_FN static int mec_odom_rshr_u128(mec_odom_u128_t x, uint32_t s, uint64_t *out)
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
MEC_SETUP_FN static int mec_odom_make_row(const int64_t coef[MEC_WHEELS], uint32_t coef_frac, uint64_t mult,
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

MEC_SETUP_FN mec_status_t mec_odom_configure(mec_odom_t *odom, const mec_robot_params_t *params,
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

MEC_SETUP_FN mec_status_t mec_odom_reset(mec_odom_t *odom, const mec_pose_t *pose,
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

#if MEC_FIX_MUL_16X16
/*
 * mec_odom_row for every |d| < 2^13 without a long multiply: each gain split into 16-bit limbs,
 * each product below 2^29 and a sum of four below 2^31 (below 2^31 - 2^15 for the unsigned low
 * limbs: 4 8191 65535), so 16 single-cycle MULS and 32-bit adds give the four limb sums
 * h1, h0, l1, l0 with value = (h1 2^16 + h0) 2^32 + l1 2^16 + l0. The bias (a multiple of
 * 2^16) joins l0's upper limb: l0 + bias = q 2^16 + (l0 mod 2^16), |q| <= 2^16, so with
 * s1 = l1 + q (|l1| <= 2^30) the low sum plus bias is s1 2^16 + (l0 mod 2^16), its high word
 * floor(s1 / 2^16), and everything but the final h1 2^16 stays in 32 bits. The same value as
 * the 64-bit products, bit for bit.
 */
#if MEC_CTL_DOT_ASM
/* the assembly below takes hi[] at offsets 0..12 and lo[] at 16..28 */
typedef char mec_odom_row_lo_follows_hi[(offsetof(mec_odom_gain_row_t, lo) == 16u) ? 1 : -1];
#endif
static MEC_CTL_NOINLINE int64_t mec_odom_row_small(const mec_odom_gain_row_t *row,
                                                   const int32_t d[MEC_WHEELS], uint32_t bias,
                                                   uint32_t *low)
{
    int32_t h1 = 0;
    int32_t h0 = 0;
    int32_t l1 = 0;
    int32_t l0 = 0;
    int32_t s1;
#if MEC_CTL_DOT_ASM
    /* the same sums in assembly: each gain word loaded once per limb, each delta once, 17
     * instructions a wheel where gcc's code for the loop takes about 25 (all eight low
     * registers in use) */
    uint32_t t0;
    uint32_t t1;
#define MEC_ODOM_ROW_SMALL_WHEEL(first, doff, hoff, loff)                                                   \
    "ldr %[t1], [%[d], #" doff "]\n\t"                                                                     \
    "ldr %[t0], [%[row], #" hoff "]\n\t"                                                                   \
    "asrs %[t0], %[t0], #16\n\t"                                                                          \
    "muls %[t0], %[t1], %[t0]\n\t" first("h1")                                                           \
    "ldr %[t0], [%[row], #" hoff "]\n\t"                                                                   \
    "uxth %[t0], %[t0]\n\t"                                                                               \
    "muls %[t0], %[t1], %[t0]\n\t" first("h0")                                                           \
    "ldr %[t0], [%[row], #" loff "]\n\t"                                                                   \
    "asrs %[t0], %[t0], #16\n\t"                                                                          \
    "muls %[t0], %[t1], %[t0]\n\t" first("l1")                                                           \
    "ldr %[t0], [%[row], #" loff "]\n\t"                                                                   \
    "uxth %[t0], %[t0]\n\t"                                                                               \
    "muls %[t0], %[t1], %[t0]\n\t" first("l0")
#define MEC_ODOM_ROW_SMALL_SET(acc) "movs %[" acc "], %[t0]\n\t"
#define MEC_ODOM_ROW_SMALL_ADD(acc) "adds %[" acc "], %[" acc "], %[t0]\n\t"
    __asm__(".syntax unified\n\t"
            MEC_ODOM_ROW_SMALL_WHEEL(MEC_ODOM_ROW_SMALL_SET, "0", "0", "16")
            MEC_ODOM_ROW_SMALL_WHEEL(MEC_ODOM_ROW_SMALL_ADD, "4", "4", "20")
            MEC_ODOM_ROW_SMALL_WHEEL(MEC_ODOM_ROW_SMALL_ADD, "8", "8", "24")
            MEC_ODOM_ROW_SMALL_WHEEL(MEC_ODOM_ROW_SMALL_ADD, "12", "12", "28")
            ".syntax divided"
            : [h1] "=&l"(h1), [h0] "=&l"(h0), [l1] "=&l"(l1), [l0] "=&l"(l0), [t0] "=&l"(t0), [t1] "=&l"(t1)
            : [row] "l"(row), [d] "l"(d), "m"(*row), "m"(*(const int32_t(*)[MEC_WHEELS])d)
            : "cc");
#undef MEC_ODOM_ROW_SMALL_WHEEL
#undef MEC_ODOM_ROW_SMALL_SET
#undef MEC_ODOM_ROW_SMALL_ADD
#else
    size_t i;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; i++) {
        const int32_t di = d[i];
        h1 += di * mec_ctl_asr16(row->hi[i]);
        h0 += di * (int32_t)((uint32_t)row->hi[i] & 0xFFFFu);
        l1 += di * mec_ctl_asr16(row->lo[i]);
        l0 += di * (int32_t)((uint32_t)row->lo[i] & 0xFFFFu);
    }
#endif
    s1 = l1 + mec_ctl_asr16(l0) + (int32_t)(bias >> 16);
    *low = ((uint32_t)s1 << 16) | ((uint32_t)l0 & 0xFFFFu);
    return (int64_t)h1 * 65536 + (h0 + mec_ctl_asr16(s1));
}
#endif

/*
 * mec_odom_row for any |d| <= 2^24. On ARMv7-M two SMLAL chains: the lo chain starts from the
 * bias, the hi chain from the lo chain's high word, so neither the rounding nor the
 * combination costs an instruction. Without a long multiply (rare there: large deltas) out of
 * line.
 */
#if MEC_FIX_MUL_16X16
static MEC_CTL_NOINLINE int64_t mec_odom_row_wide(const mec_odom_gain_row_t *row,
                                                  const int32_t d[MEC_WHEELS], uint32_t bias,
                                                  uint32_t *low)
#else
static inline int64_t mec_odom_row_wide(const mec_odom_gain_row_t *row,
                                        const int32_t d[MEC_WHEELS], uint32_t bias,
                                        uint32_t *low)
#endif
{
    uint64_t l = bias;
    int64_t m;
    l += (uint64_t)mec_mul_s32_s64(d[0], row->lo[0]);
    l += (uint64_t)mec_mul_s32_s64(d[1], row->lo[1]);
    l += (uint64_t)mec_mul_s32_s64(d[2], row->lo[2]);
    l += (uint64_t)mec_mul_s32_s64(d[3], row->lo[3]);
    *low = (uint32_t)l;
    m = mec_s32_from_u32((uint32_t)(l >> 32));
    m += mec_mul_s32_s64(d[0], row->hi[0]);
    m += mec_mul_s32_s64(d[1], row->hi[1]);
    m += mec_mul_s32_s64(d[2], row->hi[2]);
    m += mec_mul_s32_s64(d[3], row->hi[3]);
    return m;
}

/*
 * The row's value for the deltas d, S = sum d_i (hi_i 2^32 + lo_i), plus bias (0 or 2^31), in
 * two parts: the return value is floor((S + bias) / 2^32) and *low the low word of S + bias.
 * With bias 2^31 the return value is round(S / 2^32), the Q32 output of a Q64 row. Exact for
 * |d| <= 2^24: the lo products sum to at most 2^57 in magnitude, so their sum plus the bias
 * fits int64_t and its high word is the floor; the hi products add at most 2^57 more.
 * small: every |d| < 2^13 (mec_odom_row_small's path where it exists).
 */
static inline int64_t mec_odom_row(const mec_odom_gain_row_t *row, const int32_t d[MEC_WHEELS],
                                   int small, uint32_t bias, uint32_t *low)
{
#if MEC_FIX_MUL_16X16
    if (small) {
        return mec_odom_row_small(row, d, bias, low);
    }
#else
    (void)small;
#endif
    return mec_odom_row_wide(row, d, bias, low);
}

/* round(S / 2^32) of the row: its Q32 output. */
static inline int64_t mec_odom_dot_q_minus32(const mec_odom_gain_row_t *row,
                                             const int32_t d[MEC_WHEELS], int small)
{
    uint32_t low;
    return mec_odom_row(row, d, small, 2147483648u, &low);
}

/* Between the three rows of the step: an empty statement to the compiler that keeps each row's
 * loads and products together. Interleaved (gcc's default schedule), the 24 gains and six
 * accumulators need more registers than there are, and the spills cost more than they save
 * (measured: M3 243 -> 234, M4 221 -> 215, M0+ 1480 -> 1472 per step). No code of its own. */
#if defined(__GNUC__)
#define MEC_ODOM_ROW_BARRIER() __asm__("" ::: "memory") /* no outputs: never removed */
#else
#define MEC_ODOM_ROW_BARRIER() ((void)0)
#endif

/* 2^61 = MEC_ODOM_MAX_STEP_BANGLE 2^32, the heading limit of one step in 2^-64 turn */
#define MEC_ODOM_TURN_LIMIT_Q64 ((uint64_t)MEC_ODOM_MAX_STEP_BANGLE << 32)

/* 1 if v does not fit int32_t: its high word is not the sign of its low word. */
static inline int mec_odom_outside_s32(int64_t v)
{
    const uint64_t u = (uint64_t)v;
    return ((uint32_t)(u >> 32) + ((uint32_t)u >> 31)) != 0u;
}

/* 1 if v is outside [-MEC_ODOM_MAX_STEP_Q32_M, MEC_ODOM_MAX_STEP_Q32_M] = [-(2^31 - 1),
 * 2^31 - 1]: v fits int32_t exactly when its high word is the sign of its low word, that is
 * when hi + (lo >> 31) is 0 modulo 2^32, and of int32_t only -2^31 is outside. */
static inline int mec_odom_step_outside(int64_t v)
{
    const uint64_t u = (uint64_t)v;
    const uint32_t lo = (uint32_t)u;
    const uint32_t hi = (uint32_t)(u >> 32);
    return ((hi + (lo >> 31)) != 0u) | (lo == 2147483648u);
}

/*
 * 1 if the step is refused (MEC_ERR_ODOM_STEP): a body displacement outside +-(2^31 - 1) Q32 m,
 * or a heading change D = turn_m 2^32 + low word of dturn_u with |D| > 2^61. If turn_m fits
 * int32_t, D is in [-2^63, 2^63) and dturn_u is its exact 64-bit form; if not, |D| >= 2^63:
 * refused either way. On ARMv7-M the four tests are combined without branches (one branch in
 * all); on ARMv6-M, where each flag costs several instructions, they branch.
 */
static inline int mec_odom_step_refused(int64_t dxb, int64_t dyb, int64_t turn_m, uint64_t dturn_u)
{
#if defined(__ARM_ARCH_6M__)
    return (dxb > MEC_ODOM_MAX_STEP_Q32_M) || (dxb < -MEC_ODOM_MAX_STEP_Q32_M) ||
           (dyb > MEC_ODOM_MAX_STEP_Q32_M) || (dyb < -MEC_ODOM_MAX_STEP_Q32_M) ||
           (turn_m > INT32_MAX) || (turn_m < INT32_MIN) ||
           (dturn_u + MEC_ODOM_TURN_LIMIT_Q64 > 2u * MEC_ODOM_TURN_LIMIT_Q64);
#else
    return mec_odom_step_outside(dxb) | mec_odom_step_outside(dyb) | mec_odom_outside_s32(turn_m) |
           (dturn_u + MEC_ODOM_TURN_LIMIT_Q64 > 2u * MEC_ODOM_TURN_LIMIT_Q64);
#endif
}

/* floor(D / 2) modulo 2^64 for D in two's complement: an arithmetic shift, written on the
 * unsigned form with the sign bit kept (two instructions on ARMv7-M); on ARMv6-M the sign
 * branch of mec_asr_s64 is cheaper than rebuilding the top bit. */
static inline uint64_t mec_odom_half(uint64_t d)
{
#if defined(__ARM_ARCH_6M__)
    return (uint64_t)mec_asr_s64(mec_s64_from_u64(d), 1u);
#else
    return (d >> 1) | (d & ((uint64_t)1u << 63));
#endif
}

/* a + b saturated to int64_t, the value of mec_add_sat_s64: the wrapped sum overflowed exactly
 * when it has the opposite sign of both a and b, and then the result is the bound of their
 * (common) sign. */
static inline int64_t mec_odom_add_sat(int64_t a, int64_t b)
{
    const uint64_t r = (uint64_t)a + (uint64_t)b;
    if (((((uint64_t)a ^ r) & ((uint64_t)b ^ r)) >> 63) != 0u) {
        return (a < 0) ? INT64_MIN : INT64_MAX;
    }
    return mec_s64_from_u64(r);
}


/* acc + floor((x y + 2^31) / 2^32) for a result that fits int32_t: one SMMLAR on Cortex-M4 */
static inline int32_t mec_odom_mlar(int32_t acc, int32_t x, int32_t y)
{
#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
    int32_t r;
    __asm__("smmlar %0, %1, %2, %3" : "=r"(r) : "r"(x), "r"(y), "r"(acc));
    return r;
#else
    const uint64_t t = mec_ctl_mac(((uint64_t)(uint32_t)acc << 32) + 2147483648u, x, y);
    return mec_s32_from_u32((uint32_t)(t >> 32));
#endif
}

#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
/* acc + floor((2^31 - x y) / 2^32) for a result that fits int32_t: one SMMLSR */
static inline int32_t mec_odom_mlsr(int32_t acc, int32_t x, int32_t y)
{
    int32_t r;
    __asm__("smmlsr %0, %1, %2, %3" : "=r"(r) : "r"(x), "r"(y), "r"(acc));
    return r;
}
#endif

/* 1/6 and 1/20 in Q32 for sin(u)/u = 1 - u^2/6 (1 - u^2/20) + O(u^6/5040). */
#define MEC_ODOM_INV6_Q32 ((int32_t)715827883)
#define MEC_ODOM_INV20_Q32 ((int32_t)214748365)
/* pi/4 in Q32 is 3373259426 = 2^32 - 921707870: turns x pi/4 = turns 2^32 - turns 921707870,
 * one signed product */
#define MEC_ODOM_PI_4_MINUS_ONE_Q32 ((int32_t)-921707870)

/*
 * The exact-arc factor sin(u)/u in Q30 for the heading change turns_q32 (Q32 turns, |turns|
 * <= 2^29 by the step limit), u = pi turns. The value is that of the plain evaluation
 *   u = rshr(turns pi/4_Q32, 32), u2 = rshr(u u, 30), m = rshr(u2 inv20, 32),
 *   a = rshr(u2 inv6, 32), sinc = 2^30 - rshr(a (2^30 - m), 30),
 * each rounding written as one multiply-accumulate of the high word (mec_odom_mlar/mlsr):
 *   rshr(t pi/4_Q32, 32) = t + floor((t (pi/4_Q32 - 2^32) + 2^31) / 2^32);
 *   rshr(x y, 30) = floor((x (4 y) + 2^31) / 2^32) when 4 y fits int32_t (|u| < 2^29);
 *   rshr(a (2^30 - m), 30) = a + floor((2^31 - a (4 m)) / 2^32);
 * 0 <= u2 < 2^28, 0 <= m < 2^24 and 0 <= a < 2^25, so 4 m fits and every result fits int32_t.
 */
static inline int32_t mec_odom_sinc_q30(int32_t turns_q32)
{
    const int32_t u_q30 = mec_odom_mlar(turns_q32, turns_q32, MEC_ODOM_PI_4_MINUS_ONE_Q32);
    const int32_t u2_q30 = mec_odom_mlar(0, u_q30, u_q30 * 4);
    const int32_t m_q30 = mec_odom_mlar(0, u2_q30, MEC_ODOM_INV20_Q32);
    const int32_t a_q30 = mec_odom_mlar(0, u2_q30, MEC_ODOM_INV6_Q32);
#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
    return MEC_UNIT_ONE - mec_odom_mlsr(a_q30, a_q30, m_q30 * 4);
#else
    {
        /* the same value, 2^30 - a + floor((a (4 m) + 2^31 - 1) / 2^32) from floor(-z) =
         * -ceil(z): one SMLAL without the negation */
        const uint64_t t =
            mec_ctl_mac(((uint64_t)(uint32_t)(MEC_UNIT_ONE - a_q30) << 32) + 2147483647u, a_q30, m_q30 * 4);
        return mec_s32_from_u32((uint32_t)(t >> 32));
    }
#endif
}

/* rshr(x sinc, 30) for sinc in (2^29, 2^30] in Q30: x + floor((x (4 sinc - 2^32) + 2^31) /
 * 2^32), where 4 sinc - 2^32 is 4 sinc modulo 2^32 read as int32_t (one shift); the result
 * fits since sinc <= 1. */
static inline int32_t mec_odom_scale_q30(int32_t x, int32_t sinc_q30)
{
    return mec_odom_mlar(x, x, mec_s32_from_u32((uint32_t)sinc_q30 << 2));
}

/*
 * round((a c + b s) / 2^30) for |a|, |b| < 2^31, |c|, |s| <= 2^30 (|sum| < 2^62), as
 * mec_rshr_s64 but without its sign branch: the offset 2^63 makes the shifted value
 * non-negative, and 2^33 = 2^63 / 2^30 is taken off again; the offset and the rounding half
 * are the accumulator's start.
 */
static inline int64_t mec_odom_rot_q30(int32_t a, int32_t c, int32_t b, int32_t s)
{
#if defined(__GNUC__) && defined(__thumb2__)
    /* the same floor division with the high word shifted by one ASR (no offset to remove) */
    const uint64_t u = ((uint64_t)1u << 29) + (uint64_t)mec_ctl_mul64(a, c) + (uint64_t)mec_ctl_mul64(b, s);
    const uint32_t hi = (uint32_t)(u >> 32);
    int32_t q_hi;
    __asm__("asr %0, %1, #30" : "=r"(q_hi) : "r"(hi));
    return (int64_t)q_hi * 4294967296 + (int64_t)(((uint32_t)u >> 30) | (hi << 2));
#else
    const uint64_t u = mec_ctl_mac(mec_ctl_mac(((uint64_t)1u << 63) + ((uint64_t)1u << 29), a, c), b, s);
    return (int64_t)(u >> 30) - ((int64_t)1 << 33);
#endif
}

mec_status_t mec_odom_update(mec_odom_t *odom, const uint32_t counts[MEC_WHEELS])
{
    int32_t d[MEC_WHEELS];
    int64_t dxb;
    int64_t dyb;
    uint64_t dturn_u;
    uint64_t heading;
    int32_t turns_q32;
    int64_t dx;
    int64_t dy;
    uint64_t mid;
    int32_t dxb32;
    int32_t dyb32;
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
        /* |d| < 2^13 for all wheels (see mec_odom_row_small) */
        if ((uint32_t)d[i] + 8191u > 16382u) {
            small = 0;
        }
    }

    {
        /* the heading change D = turn_m 2^32 + turn_low in 2^-64 turn, turn_low in [0, 2^32) */
        uint32_t turn_low;
        int64_t turn_m;
        dxb = mec_odom_dot_q_minus32(&odom->disp[0], d, small); /* Q32 m */
        MEC_ODOM_ROW_BARRIER();
        dyb = mec_odom_dot_q_minus32(&odom->disp[1], d, small);
        MEC_ODOM_ROW_BARRIER();
        turn_m = mec_odom_row(&odom->turn, d, small, 0u, &turn_low);
        dturn_u = ((uint64_t)(uint32_t)((uint64_t)turn_m & 0xFFFFFFFFu) << 32) | turn_low;
        if (mec_odom_step_refused(dxb, dyb, turn_m, dturn_u)) {
            odom->fault_count++;
            return MEC_ERR_ODOM_STEP;
        }
    }
    /* From here the step is accepted: the deltas and the heading are written before the
     * sin/cos call, so that fewer values stay live across it. */
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; i++) {
        odom->step_delta[i] = d[i];
    }
    dxb32 = (int32_t)dxb;
    dyb32 = (int32_t)dyb;
    /* the Q32 turns, round(D / 2^32): the upper word plus the top bit of the lower */
    turns_q32 = mec_s32_from_u32((uint32_t)(dturn_u >> 32) + ((uint32_t)dturn_u >> 31));
    heading = odom->pose.heading;
    odom->pose.heading = heading + dturn_u; /* modulo 2^64: the heading wraps */

    /* heading at the middle of the step, rounded to a 32-bit binary angle */
    mid = heading + mec_odom_half(dturn_u);
    mec_sincos((mec_bangle_t)((mid + 2147483648u) >> 32), &s, &c);

    if (odom->integration == (int32_t)MEC_ODOM_EXACT) {
        /* sinc <= 1, so the scaled displacements still fit int32_t */
        const int32_t sinc_q30 = mec_odom_sinc_q30(turns_q32);
        dxb32 = mec_odom_scale_q30(dxb32, sinc_q30);
        dyb32 = mec_odom_scale_q30(dyb32, sinc_q30);
    }
    /* |dxb|, |dyb| < 2^31 and |s|, |c| <= 2^30: every product and sum fits in 63 bits */
    dx = mec_odom_rot_q30(dxb32, c, dyb32, -s);
    dy = mec_odom_rot_q30(dxb32, s, dyb32, c);

    odom->pose.x_q32_m = mec_odom_add_sat(odom->pose.x_q32_m, dx);
    odom->pose.y_q32_m = mec_odom_add_sat(odom->pose.y_q32_m, dy);
    return MEC_OK;
}

/* 1 if every |d| < 2^13 (see mec_odom_row_small) */
static int mec_odom_small(const int32_t d[MEC_WHEELS])
{
    int small = 1;
    size_t i;
    for (i = 0; i < MEC_WHEELS; i++) {
        if ((uint32_t)d[i] + 8191u > 16382u) {
            small = 0;
        }
    }
    return small;
}

MEC_SETUP_FN void mec_odom_velocity(const mec_odom_t *odom, int32_t vel_q24[MEC_DOF])
{
    /* the step's body displacement and heading change, recomputed from its deltas: the same
     * values as in the step (saturated only if the gains changed since, mec_odom_configure) */
    const int small = mec_odom_small(odom->step_delta);
    const int32_t dxb = mec_ctl_sat32(mec_odom_dot_q_minus32(&odom->disp[0], odom->step_delta, small));
    const int32_t dyb = mec_ctl_sat32(mec_odom_dot_q_minus32(&odom->disp[1], odom->step_delta, small));
    uint32_t l;
    const int32_t h = mec_ctl_sat32(mec_odom_row(&odom->turn, odom->step_delta, small, 0u, &l));
    /* v = d_body / period: Q32 m times Q16 1/s gives Q48, to Q24 m/s (before the arc factor) */
    vel_q24[0] = mec_ctl_rshr32_sat(mec_ctl_mul64(dxb, odom->inv_period_q16), 24u);
    vel_q24[1] = mec_ctl_rshr32_sat(mec_ctl_mul64(dyb, odom->inv_period_q16), 24u);
    /* omega = dturn 2 pi / period: with dturn = h 2^32 + l (Q64 turns, |h| <= 2^29) and W in
     * Q15 rad/s per turn, omega_q24 = (h W + (l W) / 2^32) / 2^23, rounded once */
    {
        const int32_t w = odom->two_pi_inv_period_q15;
        const int64_t acc =
            mec_ctl_mul64(h, w) + (int64_t)(mec_mul_u32_u64(l, (uint32_t)w) >> 32);
        vel_q24[2] = mec_ctl_rshr32_sat(acc, 23u);
    }
}

MEC_SETUP_FN int32_t mec_odom_slip(const mec_odom_t *odom)
{
    /* Q48 to Q16 */
    return mec_ctl_sat32(mec_odom_dot_q_minus32(&odom->slip, odom->step_delta,
                                                mec_odom_small(odom->step_delta)));
}

mec_bangle_t mec_pose_heading(const mec_pose_t *pose)
{
    return (mec_bangle_t)((pose->heading + 2147483648u) >> 32);
}
