/*
 * mec_alloc.c - feedforward torques, motor voltages and supply saturation (contracts in
 * mec_alloc.h).
 *
 * Overflow: every product is below 2^59 (|ff_acc|, |ff_cor| < 2^28 in Q24 and |ff_cen| < 2^30
 * in Q30 are enforced by mec_geom_compute; the inputs are int32), so the sums stay inside
 * int64 for any input.
 */
#include "mecanum/mec_alloc.h"

#include "mec_alloc_null.h"
#include "mec_ctl_dot.h"

/* mec_ctl_dot7 takes one row of the fused feedforward */
typedef char mec_alloc_ffv_cols_is_7[(MEC_FFV_COLS == 7) ? 1 : -1];
/* null_alpha_q16 evaluates the six pairs of four wheels */
typedef char mec_alloc_wheels_is_4[(MEC_WHEELS == 4) ? 1 : -1];

/* ---- torques and voltages ----------------------------------------------------------------- */

void mec_alloc_torques(const mec_geom_t *geom, const mec_body_vel_t *nu, const mec_body_acc_t *acc,
                       int32_t torque_q20[MEC_WHEELS])
{
    const int32_t w = nu->omega_q24_rad_s;
    /* -h = -(omega z x v) = (omega v_y, -omega v_x) in Q20 m/s^2 and -omega^2 in Q14 (rad/s)^2,
     * so that every term is a multiply-accumulate (ff_cen is Q30, so its term is Q44 too) */
    const int32_t nhx = mec_ctl_rshr32_sat(mec_ctl_mul64(w, nu->vy_q24_m_s), 28u);
    const int32_t nhy = mec_ctl_rshr32_sat(-mec_ctl_mul64(w, nu->vx_q24_m_s), 28u); /* |w v_x| < 2^62 */
    const int32_t nw2 = -mec_ctl_rshr32_sat(mec_ctl_mul64(w, w), 34u); /* w^2 / 2^34 < 2^28 */
    /* the six multipliers in one array, so that each wheel is a plain chain of SMLALs */
    int32_t x[6];
    int i;
    x[0] = acc->ax_q20_m_s2;
    x[1] = acc->ay_q20_m_s2;
    x[2] = acc->alpha_q20_rad_s2;
    x[3] = nhx;
    x[4] = nhy;
    x[5] = nw2;
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int64_t s = mec_ctl_mul64(geom->ff_acc_q24[i][0], x[0]) + mec_ctl_mul64(geom->ff_acc_q24[i][1], x[1]) +
                          mec_ctl_mul64(geom->ff_acc_q24[i][2], x[2]) + mec_ctl_mul64(geom->ff_cor_q24[i][0], x[3]) +
                          mec_ctl_mul64(geom->ff_cor_q24[i][1], x[4]) + mec_ctl_mul64(geom->ff_cen_q30[i], x[5]);
        torque_q20[i] = mec_ctl_rshr32_sat(s, 24u);
    }
}

void mec_alloc_voltages(const mec_geom_t *geom, const int32_t torque_q20[MEC_WHEELS],
                        const int32_t rate_q16[MEC_WHEELS], int32_t volt_q16[MEC_WHEELS])
{
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        /* M / C_u: Q20 * Q20 = Q40; C_v/C_u phi_dot: Q24 * Q16 = Q40; both below 2^62 */
        const int64_t s = mec_ctl_mul64(torque_q20[i], geom->inv_cu_q20) + mec_ctl_mul64(rate_q16[i], geom->kv_q24);
        volt_q16[i] = mec_ctl_rshr32_sat(s, 24u);
    }
}

/*
 * ARMv7-M with gcc: the four rows in one block of assembly, the multipliers in registers
 * throughout. Each row is loaded two coefficients per LDRD (any two registers, where an LDM
 * list would have to name them in ascending order) and summed by SMLALs from the rounding half
 * 2^23; the result is the rounded shift by 24, replaced by the clamp when the
 * high word is outside [-2^21, 2^21) (the sum outside [-2^53, 2^53)), which is
 * mec_ctl_rshr32_clamp(s, 24, 29) bit for bit. 20 instructions a row where gcc's code for the
 * C form takes 26. The rows are contiguous (ffv_q[4][7]).
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__thumb2__)
#define MEC_ALLOC_FFV_ASM 1
#define MEC_ALLOC_FFV_ROW                                                                                    \
    "mov %[lo], #0x800000\n\t"                                                                               \
    "mov %[hi], #0\n\t"                                                                                      \
    "ldrd %[g0], %[g1], [%[p]], #8\n\t"                                                                     \
    "smlal %[lo], %[hi], %[g0], %[x0]\n\t"                                                                   \
    "smlal %[lo], %[hi], %[g1], %[x1]\n\t"                                                                   \
    "ldrd %[g0], %[g1], [%[p]], #8\n\t"                                                                     \
    "smlal %[lo], %[hi], %[g0], %[x2]\n\t"                                                                   \
    "smlal %[lo], %[hi], %[g1], %[x3]\n\t"                                                                   \
    "ldrd %[g0], %[g1], [%[p]], #8\n\t"                                                                     \
    "smlal %[lo], %[hi], %[g0], %[x4]\n\t"                                                                   \
    "smlal %[lo], %[hi], %[g1], %[x5]\n\t"                                                                   \
    "ldr %[g0], [%[p]], #4\n\t"                                                                              \
    "ldr %[g1], [%[r]], #4\n\t"                                                                              \
    "smlal %[lo], %[hi], %[g0], %[g1]\n\t"                                                                   \
    "lsr %[lo], %[lo], #24\n\t"                                                                              \
    "orr %[lo], %[lo], %[hi], lsl #8\n\t"                                                                    \
    "add %[g0], %[hi], #0x200000\n\t"                                                                        \
    "cmp %[g0], #0x400000\n\t"                                                                               \
    "itt hs\n\t"                                                                                             \
    "mvnhs %[lo], #0xE0000000\n\t"                                                                           \
    "eorhs %[lo], %[lo], %[hi], asr #31\n\t"                                                                 \
    "str %[lo], [%[v]], #4\n\t"
#else
#define MEC_ALLOC_FFV_ASM 0
#endif

void mec_alloc_ff_voltages(const mec_geom_t *geom, const mec_body_vel_t *nu, const mec_body_acc_t *acc,
                           const int32_t rate_q16[MEC_WHEELS], int32_t volt_q16[MEC_WHEELS])
{
    const int32_t w = nu->omega_q24_rad_s;
    /* q(nu) = (omega v_y, -omega v_x) in Q20 m/s^2 and -omega^2 in Q14 (rad/s)^2, as in
     * mec_alloc_torques; written out again because a shared inline helper measured 4
     * instructions more per Cortex-M4 tick (make bench-firmware) */
    const int32_t nhx = mec_ctl_rshr32_sat(mec_ctl_mul64_tick(w, nu->vy_q24_m_s), 28u);
    const int32_t nhy = mec_ctl_rshr32_sat(-mec_ctl_mul64_tick(w, nu->vx_q24_m_s), 28u);
    const int32_t nw2 = -mec_ctl_rshr32_sat(mec_ctl_mul64_tick(w, w), 34u);
    /* every term in Q40 V: Q20 * Q20, Q26 * Q14, Q24 * Q16. Bounds (mec_geom_compute):
     * |V_a|, |V_q[:, 0:2]| < 2^28 and |V_q[:, 2]| < 2^30 give five terms below 2^59 and one
     * below 2^58, and kv rate below 2^62: the sum stays inside int64 */
#if MEC_ALLOC_FFV_ASM
    const int32_t *p = geom->ffv_q[0];
    const int32_t *r = rate_q16;
    int32_t *v = volt_q16;
    uint32_t lo;
    uint32_t hi;
    uint32_t g0;
    uint32_t g1;
    __asm__(MEC_ALLOC_FFV_ROW MEC_ALLOC_FFV_ROW MEC_ALLOC_FFV_ROW MEC_ALLOC_FFV_ROW
            : [p] "+r"(p), [r] "+r"(r), [v] "+r"(v), [lo] "=&r"(lo), [hi] "=&r"(hi), [g0] "=&r"(g0),
              [g1] "=&r"(g1), "=m"(*(int32_t(*)[MEC_WHEELS])volt_q16)
            : [x0] "r"(acc->ax_q20_m_s2), [x1] "r"(acc->ay_q20_m_s2), [x2] "r"(acc->alpha_q20_rad_s2),
              [x3] "r"(nhx), [x4] "r"(nhy), [x5] "r"(nw2), "m"(geom->ffv_q), "m"(*(const int32_t(*)[MEC_WHEELS])rate_q16)
            : "cc");
#else
    int32_t x[MEC_FFV_COLS];
    int i;
    x[0] = acc->ax_q20_m_s2;
    x[1] = acc->ay_q20_m_s2;
    x[2] = acc->alpha_q20_rad_s2;
    x[3] = nhx;
    x[4] = nhy;
    x[5] = nw2;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t *row = geom->ffv_q[i];
        int64_t s;
        x[6] = rate_q16[i];
#if MEC_FIX_MUL_16X16
        s = mec_ctl_dot7(row, x);
#else
        s = mec_ctl_mul64(row[0], x[0]) + mec_ctl_mul64(row[1], x[1]) + mec_ctl_mul64(row[2], x[2]) +
            mec_ctl_mul64(row[3], x[3]) + mec_ctl_mul64(row[4], x[4]) + mec_ctl_mul64(row[5], x[5]) +
            mec_ctl_mul64(row[6], x[6]);
#endif
        volt_q16[i] = mec_ctl_rshr32_clamp(s, 24u, 29u);
    }
#endif
}

/* ---- saturation ----------------------------------------------------------------------------- */

/* max_i |u_i|, saturated to INT32_MAX: the magnitudes as unsigned values (|INT32_MIN| = 2^31
 * is exact there), so that no wheel needs a branch of its own */
static MEC_CTL_NOINLINE int32_t max_abs4(const int32_t u[MEC_WHEELS])
{
    uint32_t m = 0u;
    int i;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        const uint32_t a = (u[i] < 0) ? (uint32_t)0u - (uint32_t)u[i] : (uint32_t)u[i];
        m = (a > m) ? a : m;
    }
    return (m > (uint32_t)INT32_MAX) ? INT32_MAX : (int32_t)m;
}

/*
 * min over alpha of max_i |U_i + alpha n_i|. Each wheel gives two lines in alpha,
 * f_p = s_p U_p + |n_p| alpha (rising) and g_q = -s_q U_q - |n_q| alpha (falling), s = sign(n).
 * Any rising line and any falling line cross at the value
 *   v_pq = (s_p U_p |n_q| - s_q U_q |n_p|) / (|n_p| + |n_q|),
 * a lower bound of the maximum for every alpha; by LP duality in one dimension the best pair
 * attains it, at alpha_pq = -(s_p U_p + s_q U_q) / (|n_p| + |n_q|).
 * v_qp = -v_pq and alpha_qp = alpha_pq, so of the 12 ordered pairs only the six unordered ones
 * are evaluated, each by |v_pq|: the larger of v_pq and v_qp. The pair is chosen on that value
 * with the numerator's magnitude truncated to Q16 (the first of equal values wins); alpha is
 * then computed from the pair in full.
 */

/* |v_pq| of one pair in Q40, up to the common positive factor 2^-30: the magnitude of the
 * numerator, truncated to Q16, times 1 / (|n_p| + |n_q|) in Q24 */
static inline uint64_t null_pair_value(const mec_geom_t *geom, const int32_t su[MEC_WHEELS], int p, int q)
{
    /* Q16 * Q30 = Q46, |num| < 2^62: its magnitude in Q16, below 2^32, fits uint32_t */
    const int64_t num = mec_ctl_mul64(su[p], geom->null_abs_q30[q]) - mec_ctl_mul64(su[q], geom->null_abs_q30[p]);
    const uint64_t mag = (num < 0) ? (uint64_t)0u - (uint64_t)num : (uint64_t)num;
    return mec_mul_u32_u64((uint32_t)(mag >> 30), (uint32_t)geom->sat_inv_q24[p][q]);
}

/* the six pairs p < q of the four wheels, as (p, q) */
static const uint8_t mec_alloc_null_pairs[6][2] = {{0u, 1u}, {0u, 2u}, {0u, 3u}, {1u, 2u}, {1u, 3u}, {2u, 3u}};

/* Out of line and a loop: the general geometry's path (the symmetric robots take the closed
 * form below), kept small for the board images. */
static MEC_RARE_FN int32_t null_alpha_q16(const mec_geom_t *geom, const int32_t u[MEC_WHEELS])
{
    int32_t su[MEC_WHEELS];
    uint64_t best_v = 0u;
    int best_p = 0;
    int best_q = 1;
    int k;
    for (k = 0; k < MEC_WHEELS; ++k) {
        su[k] = (geom->null_sign[k] < 0) ? mec_neg_sat_s32(u[k]) : u[k];
    }
    for (k = 0; k < 6; ++k) {
        const int p = mec_alloc_null_pairs[k][0];
        const int q = mec_alloc_null_pairs[k][1];
        const uint64_t v = null_pair_value(geom, su, p, q);
        if ((k == 0) || (v > best_v)) {
            best_v = v;
            best_p = p;
            best_q = q;
        }
    }
    /* Q16 * Q24 -> Q16 */
    return mec_neg_sat_s32(mec_ctl_rshr32_sat(
        mec_ctl_mul64(mec_add_sat_s32(su[best_p], su[best_q]), geom->sat_inv_q24[best_p][best_q]), 24u));
}

/* the extremes of w_i = sign(n_i) U_i (mec_alloc_null.h) */
static inline void null_extremes_uniform(const mec_geom_t *geom, const int32_t u[MEC_WHEELS], int32_t *hi,
                                         int32_t *lo)
{
    int32_t h = INT32_MIN;
    int32_t l = INT32_MAX;
    int i;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t w = u[i] * geom->null_sign[i];
        h = (w > h) ? w : h;
        l = (w < l) ? w : l;
    }
    *hi = h;
    *lo = l;
}

void mec_alloc_scale_to_limit(int32_t volt_q16[MEC_WHEELS], int32_t m, int32_t limit_q16)
{
    const uint32_t scale_q31 = (uint32_t)(((uint64_t)(uint32_t)limit_q16 << 31) / (uint32_t)m);
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t v = volt_q16[i];
        const uint32_t mag = (v < 0) ? (uint32_t)0u - (uint32_t)v : (uint32_t)v;
        const uint32_t out = (uint32_t)(((uint64_t)mag * scale_q31) >> 31);
        volt_q16[i] = (v < 0) ? -(int32_t)out : (int32_t)out;
    }
}

uint32_t mec_alloc_saturate(const mec_geom_t *geom, int32_t volt_q16[MEC_WHEELS], int32_t limit_q16)
{
    uint32_t flags = 0u;
    int32_t m;
    int i;
    /* |U_i| < 2^30  <=>  U_i + 2^30 in [0, 2^31): bit 31 clear in all four */
    const uint32_t wide = ((uint32_t)volt_q16[0] + 0x40000000u) | ((uint32_t)volt_q16[1] + 0x40000000u) |
                          ((uint32_t)volt_q16[2] + 0x40000000u) | ((uint32_t)volt_q16[3] + 0x40000000u);

    if (limit_q16 <= 0) {
        for (i = 0; i < MEC_WHEELS; ++i) {
            volt_q16[i] = 0;
        }
        return MEC_ALLOC_SAT_NULL | MEC_ALLOC_SAT_SCALED;
    }
    if ((geom->null_uniform != 0) && ((wide & 0x80000000u) == 0u)) {
        int32_t hi;
        int32_t lo;
        int32_t t;
        null_extremes_uniform(geom, volt_q16, &hi, &lo);
        m = (hi > -lo) ? hi : -lo; /* max |U_i| = max |w_i| */
        if (m <= limit_q16) {
            return 0u;
        }
        t = mec_alloc_null_uniform_step(hi, lo, &m);
        if (t != 0) {
            MEC_CTL_UNROLL_WHEELS
            for (i = 0; i < MEC_WHEELS; ++i) {
                volt_q16[i] += t * geom->null_sign[i];
            }
            flags |= MEC_ALLOC_SAT_NULL;
        }
    } else {
        int32_t shifted[MEC_WHEELS];
        int32_t m2;
        int32_t alpha;
        m = max_abs4(volt_q16);
        if (m <= limit_q16) {
            return 0u;
        }
        alpha = null_alpha_q16(geom, volt_q16);
        for (i = 0; i < MEC_WHEELS; ++i) {
            shifted[i] = mec_add_sat_s32(volt_q16[i], mec_ctl_rshr32_sat(mec_ctl_mul64(alpha, geom->null_q30[i]), 30u));
        }
        m2 = max_abs4(shifted);
        /* rounding can make a tiny alpha useless; keep the command unless it really helps */
        if (m2 < m) {
            for (i = 0; i < MEC_WHEELS; ++i) {
                volt_q16[i] = shifted[i];
            }
            m = m2;
            flags |= MEC_ALLOC_SAT_NULL;
        }
    }
    if (m > limit_q16) {
        mec_alloc_scale_to_limit(volt_q16, m, limit_q16);
        flags |= MEC_ALLOC_SAT_SCALED;
    }
    return flags;
}
