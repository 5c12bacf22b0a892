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

void mec_kin_inverse(const mec_geom_t *geom, const mec_body_vel_t *nu, int32_t rate_q16[MEC_WHEELS])
{
    const int32_t vx = nu->vx_q24_m_s;
    const int32_t vy = nu->vy_q24_m_s;
    const int32_t w = nu->omega_q24_rad_s;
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
