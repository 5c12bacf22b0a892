/*
 * mec_kinematics.c - inverse and forward kinematics (contracts in mec_kinematics.h).
 *
 * Each output is a 64-bit sum of exact 32x32 products rounded once. The bounds that keep the
 * sums inside int64 are enforced by mec_geom_compute: |K| < 2^29 in Q20, |K^+| < 2^30 in Q30,
 * |n| <= 1.
 */
#include "mecanum/mec_kinematics.h"

#include "mec_ctl_dot.h"

/* mec_ctl_dot3 takes one row of K */
typedef char mec_kin_dof_is_3[(MEC_DOF == 3) ? 1 : -1];

/*
 * ARMv7-M with gcc: the four rows of K in one block of assembly, the body velocity in registers.
 * Each row is one LDM of its three gains and SMLALs from the rounding half 2^27; the result is
 * the rounded shift by 28, replaced by the clamp when the high word is outside [-2^26, 2^26)
 * (the sum outside [-2^58, 2^58)): mec_ctl_rshr32_clamp(acc, 28, 30) bit for bit, 12
 * instructions a row. The rows are contiguous (k_q20[4][3]).
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__thumb2__)
#define MEC_KIN_INVERSE_ASM 1
#define MEC_KIN_INVERSE_ROW                                                                                  \
    "mov %[lo], #0x8000000\n\t"                                                                              \
    "mov %[hi], #0\n\t"                                                                                      \
    "ldmia %[p]!, {%[g0], %[g1], %[g2]}\n\t"                                                                 \
    "smlal %[lo], %[hi], %[g0], %[vx]\n\t"                                                                   \
    "smlal %[lo], %[hi], %[g1], %[vy]\n\t"                                                                   \
    "smlal %[lo], %[hi], %[g2], %[w]\n\t"                                                                    \
    "lsr %[lo], %[lo], #28\n\t"                                                                              \
    "orr %[lo], %[lo], %[hi], lsl #4\n\t"                                                                    \
    "add %[g0], %[hi], #0x4000000\n\t"                                                                       \
    "cmp %[g0], #0x8000000\n\t"                                                                              \
    "itt hs\n\t"                                                                                             \
    "mvnhs %[lo], #0xC0000000\n\t"                                                                           \
    "eorhs %[lo], %[lo], %[hi], asr #31\n\t"                                                                 \
    "str %[lo], [%[out]], #4\n\t"
#else
#define MEC_KIN_INVERSE_ASM 0
#endif

void mec_kin_inverse(const mec_geom_t *geom, const mec_body_vel_t *nu, int32_t rate_q16[MEC_WHEELS])
{
    const int32_t vx = nu->vx_q24_m_s;
    const int32_t vy = nu->vy_q24_m_s;
    const int32_t w = nu->omega_q24_rad_s;
#if MEC_KIN_INVERSE_ASM
    /* Q20 * Q24 = Q44 -> Q16 */
    const int32_t *p = geom->k_q20[0];
    int32_t *out = rate_q16;
    uint32_t lo;
    uint32_t hi;
    /* an LDM list must name its registers in ascending order (the assembler would reorder
     * them, and the gains with them): fixed ones */
    register uint32_t g0 __asm__("r8");
    register uint32_t g1 __asm__("r9");
    register uint32_t g2 __asm__("r10");
    __asm__(MEC_KIN_INVERSE_ROW MEC_KIN_INVERSE_ROW MEC_KIN_INVERSE_ROW MEC_KIN_INVERSE_ROW
            : [p] "+r"(p), [out] "+r"(out), [lo] "=&r"(lo), [hi] "=&r"(hi), [g0] "=&r"(g0), [g1] "=&r"(g1),
              [g2] "=&r"(g2), "=m"(*(int32_t(*)[MEC_WHEELS])rate_q16)
            : [vx] "r"(vx), [vy] "r"(vy), [w] "r"(w), "m"(geom->k_q20)
            : "cc");
#else
    int i;
#if MEC_FIX_MUL_16X16
    const int32_t x[MEC_DOF] = {vx, vy, w};
#endif
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        /* Q20 * Q24 = Q44 -> Q16 */
#if MEC_FIX_MUL_16X16
        const int64_t acc = mec_ctl_dot3(geom->k_q20[i], x);
#else
        const int64_t acc = mec_ctl_mul64(geom->k_q20[i][0], vx) + mec_ctl_mul64(geom->k_q20[i][1], vy) +
                            mec_ctl_mul64(geom->k_q20[i][2], w);
#endif
        rate_q16[i] = mec_ctl_rshr32_clamp(acc, 28u, 30u);
    }
#endif
}

void mec_kin_forward(const mec_geom_t *geom, const int32_t rate_q16[MEC_WHEELS], mec_body_vel_t *nu)
{
    int32_t out[MEC_DOF];
    int j;
    for (j = 0; j < MEC_DOF; ++j) {
        /* Q30 * Q16 = Q46 -> Q24 */
        const int64_t acc = mec_ctl_mul64(geom->kinv_q30[j][0], rate_q16[0]) +
                            mec_ctl_mul64(geom->kinv_q30[j][1], rate_q16[1]) +
                            mec_ctl_mul64(geom->kinv_q30[j][2], rate_q16[2]) +
                            mec_ctl_mul64(geom->kinv_q30[j][3], rate_q16[3]);
        out[j] = mec_ctl_rshr32_sat(acc, 22u);
    }
    nu->vx_q24_m_s = out[0];
    nu->vy_q24_m_s = out[1];
    nu->omega_q24_rad_s = out[2];
}

int32_t mec_kin_residual(const mec_geom_t *geom, const int32_t rate_q16[MEC_WHEELS])
{
    const int64_t acc = mec_ctl_mul64(geom->null_q30[0], rate_q16[0]) + mec_ctl_mul64(geom->null_q30[1], rate_q16[1]) +
                        mec_ctl_mul64(geom->null_q30[2], rate_q16[2]) + mec_ctl_mul64(geom->null_q30[3], rate_q16[3]);
    return mec_ctl_rshr32_sat(acc, 30u);
}
