/*
 * mec_control.c - the control tick (contract and stages in mec_control.h).
 *
 * Written for the per-tick budget: no division except the saturation scale, no loop longer
 * than the four wheels (the segment switch aside), every matrix precomputed in mec_geom_t.
 */
#include "mecanum/mec_control.h"

#include <stddef.h>

#include "mec_ctl_fast.h"

/* ---- set-up ------------------------------------------------------------------------------- */

mec_status_t mec_control_init(mec_ctl_t *ctl, const mec_robot_params_t *params, const mec_pose_t *pose,
                              const uint32_t counts[MEC_WHEELS])
{
    mec_ctl_t c = {0};
    mec_status_t st;
    if ((ctl == NULL) || (params == NULL) || (pose == NULL) || (counts == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_geom_compute(params, &c.geom);
    if (st != MEC_OK) {
        return st;
    }
    st = mec_odom_configure(&c.odom, params, &c.geom);
    if (st != MEC_OK) {
        return st;
    }
    st = mec_odom_reset(&c.odom, pose, counts);
    if (st != MEC_OK) {
        return st;
    }
    c.params = *params;
    c.mode = MEC_CTL_IDLE; /* everything else starts at zero: no trajectory, integrators clear */
    *ctl = c;
    return MEC_OK;
}

mec_status_t mec_control_set_params(mec_ctl_t *ctl, const mec_robot_params_t *params)
{
    mec_geom_t g;
    mec_odom_t o;
    mec_status_t st;
    if ((ctl == NULL) || (params == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_geom_compute(params, &g);
    if (st != MEC_OK) {
        return st;
    }
    o = ctl->odom; /* configure keeps the pose and counters */
    st = mec_odom_configure(&o, params, &g);
    if (st != MEC_OK) {
        return st;
    }
    ctl->params = *params;
    ctl->geom = g;
    ctl->odom = o;
    return MEC_OK;
}

mec_status_t mec_control_start(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index)
{
    mec_status_t st;
    int i;
    if (ctl == NULL) {
        return MEC_ERR_NULL;
    }
    st = mec_traj_load(&ctl->traj, start, segs, count, bad_index);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_RUN;
    return MEC_OK;
}

mec_status_t mec_control_start_cached(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                      uint32_t count, mec_traj_coef_t *cache, uint32_t *bad_index)
{
    mec_status_t st;
    int i;
    if (ctl == NULL) {
        return MEC_ERR_NULL;
    }
    st = mec_traj_load_cached(&ctl->traj, start, segs, count, cache, bad_index);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_RUN;
    return MEC_OK;
}

void mec_control_stop(mec_ctl_t *ctl)
{
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_IDLE;
}

/* ---- the tick ----------------------------------------------------------------------------- */

/* PI gains below which the per-term limits cannot act (see the tick) */
#define MEC_CTL_FAST_KP_Q24 ((int32_t)1 << 22)
#define MEC_CTL_FAST_KI_Q30 ((int32_t)1 << 19)

/* (c x + s y, -s x + c y): the world vector (x, y) in body axes, Q30 unit vector. */
static inline void rot_minus(int32_t c, int32_t s, int32_t x, int32_t y, int32_t *bx, int32_t *by)
{
    *bx = mec_ctl_rshr32_sat(mec_ctl_mul64(c, x) + mec_ctl_mul64(s, y), 30u);
    *by = mec_ctl_rshr32_sat(mec_ctl_mul64(c, y) - mec_ctl_mul64(s, x), 30u);
}

mec_status_t mec_control_tick(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out)
{
    const mec_geom_t *g;
    mec_status_t st;
    uint32_t flags = 0u;
    int32_t s30;
    int32_t c30;
    int32_t err[MEC_WHEELS];
    int32_t unsat[MEC_WHEELS];
    int i;

    if ((ctl == NULL) || (in == NULL) || (out == NULL)) {
        return MEC_ERR_NULL;
    }
    g = &ctl->geom;

    /* 1-2: reference in body axes */
    if (ctl->mode == MEC_CTL_RUN) {
        mec_traj_eval(&ctl->traj, &out->ref);
        if (mec_traj_finished(&ctl->traj)) {
            flags |= MEC_CTL_FLAG_TRAJ_DONE;
        }
        (void)mec_traj_advance(&ctl->traj, g->period_us);
        mec_sincos(out->ref.psi, &s30, &c30);
        rot_minus(c30, s30, out->ref.vx_q24_m_s, out->ref.vy_q24_m_s, &out->nu_ref.vx_q24_m_s, &out->nu_ref.vy_q24_m_s);
        out->nu_ref.omega_q24_rad_s = out->ref.omega_q24_rad_s;
        rot_minus(c30, s30, out->ref.ax_q20_m_s2, out->ref.ay_q20_m_s2, &out->acc_ref.ax_q20_m_s2, &out->acc_ref.ay_q20_m_s2);
        out->acc_ref.alpha_q20_rad_s2 = out->ref.alpha_q20_rad_s2;
        /* 3-4: inverse kinematics and feedforward */
        mec_kin_inverse(g, &out->nu_ref, out->rate_ref_q16);
        mec_alloc_torques(g, &out->nu_ref, &out->acc_ref, out->torque_ff_q20);
        mec_alloc_voltages(g, out->torque_ff_q20, out->rate_ref_q16, out->volt_ff_q16);
    } else {
        const mec_pose_t *p = &ctl->odom.pose;
        out->ref.x_q32_m = p->x_q32_m;
        out->ref.y_q32_m = p->y_q32_m;
        out->ref.psi = mec_pose_heading(p);
        out->ref.vx_q24_m_s = 0;
        out->ref.vy_q24_m_s = 0;
        out->ref.omega_q24_rad_s = 0;
        out->ref.ax_q20_m_s2 = 0;
        out->ref.ay_q20_m_s2 = 0;
        out->ref.alpha_q20_rad_s2 = 0;
        out->nu_ref.vx_q24_m_s = 0;
        out->nu_ref.vy_q24_m_s = 0;
        out->nu_ref.omega_q24_rad_s = 0;
        out->acc_ref.ax_q20_m_s2 = 0;
        out->acc_ref.ay_q20_m_s2 = 0;
        out->acc_ref.alpha_q20_rad_s2 = 0;
        for (i = 0; i < MEC_WHEELS; ++i) {
            out->rate_ref_q16[i] = 0;
            out->torque_ff_q20[i] = 0;
            out->volt_ff_q16[i] = 0;
        }
        flags |= MEC_CTL_FLAG_IDLE;
    }

    /* 5: measured rates, from the deltas against the odometry's reference counts; like the
     * references they are limited to +-2^14 rad/s (Q16 +-2^30), so that differences fit */
    if (ctl->odom.counter_bits == 16u) {
        for (i = 0; i < MEC_WHEELS; ++i) {
            const int32_t d = mec_s32_from_u16((uint16_t)((in->enc_counts[i] - ctl->odom.last_counts[i]) & 0xFFFFu));
            out->rate_meas_q16[i] = mec_ctl_clamp_bits(mec_ctl_sat32(mec_ctl_mul64(d, g->rate_per_count_q16)), 30u);
        }
    } else {
        for (i = 0; i < MEC_WHEELS; ++i) {
            const int32_t d = mec_s32_from_u32(in->enc_counts[i] - ctl->odom.last_counts[i]);
            out->rate_meas_q16[i] = mec_ctl_clamp_bits(mec_ctl_sat32(mec_ctl_mul64(d, g->rate_per_count_q16)), 30u);
        }
    }

    /* 9 (first, so that a refused step can zero this tick's command): odometry */
    st = mec_odom_update(&ctl->odom, in->enc_counts);
    out->slip_q16_rad_s = (st == MEC_OK) ? ctl->odom.slip_q16_rad_s : 0;
    if ((g->slip_threshold_q16 > 0) && (mec_abs_sat_s32(out->slip_q16_rad_s) > g->slip_threshold_q16)) {
        flags |= MEC_CTL_FLAG_SLIP;
    }

    if ((ctl->mode != MEC_CTL_RUN) || (st != MEC_OK)) {
        for (i = 0; i < MEC_WHEELS; ++i) {
            out->volt_q16[i] = 0;
        }
        if (st != MEC_OK) {
            flags |= MEC_CTL_FLAG_ODOM_FAULT;
            ctl->odom_faults += 1u;
        }
    } else {
        uint32_t sat;
        /* Gains below these bounds make the per-term limits of the general path unreachable
         * (|e| < 2^31: |kp e| / 2^24 < 2^29 - 2^7 and |ki_dt e| / 2^22 < 2^28 - 2^8), so the
         * fast path drops them and gives the same bits; mec_geom_compute accepts larger gains,
         * which take the general path. Checked here, two compares, so that the geometry layout
         * stays as it is. */
        const int fast = (g->kp_q24 < MEC_CTL_FAST_KP_Q24) && (g->ki_dt_q30 < MEC_CTL_FAST_KI_Q30);
        /* 6: PI. Every term is limited so that the 32-bit sums cannot overflow: the error to
         * +-2^31 (both rates within +-2^30), kp e and the feedforward to +-2^29 (8192 V), the
         * integrator to the supply limit (<= 100 V, below 2^31 in Q24) */
        if (fast) {
            for (i = 0; i < MEC_WHEELS; ++i) {
                const int32_t e = mec_ctl_clamp_bits(out->rate_ref_q16[i], 30u) - out->rate_meas_q16[i];
                const int32_t p = mec_ctl_mulr(g->kp_q24, e, 24u);
                err[i] = e;
                unsat[i] = p + mec_ctl_rshr_s32(ctl->integ_q24[i], 8u) + mec_ctl_clamp_bits(out->volt_ff_q16[i], 29u);
                out->volt_q16[i] = unsat[i];
            }
        } else {
            for (i = 0; i < MEC_WHEELS; ++i) {
                const int32_t e = mec_ctl_clamp_bits(out->rate_ref_q16[i], 30u) - out->rate_meas_q16[i];
                const int32_t p = mec_ctl_clamp_bits(mec_ctl_rshr32_sat(mec_ctl_mul64(g->kp_q24, e), 24u), 29u);
                err[i] = e;
                unsat[i] = p + mec_ctl_rshr_s32(ctl->integ_q24[i], 8u) + mec_ctl_clamp_bits(out->volt_ff_q16[i], 29u);
                out->volt_q16[i] = unsat[i];
            }
        }
        /* 7: saturation */
        sat = mec_alloc_saturate(g, out->volt_q16, g->supply_q16);
        flags |= sat;
        if (sat != 0u) {
            ctl->sat_ticks += 1u;
        }
        /* 8: conditional integration; |integrator| <= supply limit, one step <= 16 V */
        {
            const int32_t lim = g->supply_q16 * 256; /* supply <= 100 V: fits */
            for (i = 0; i < MEC_WHEELS; ++i) {
                const int winding = (sat != 0u) && (((err[i] > 0) && (unsat[i] > 0)) || ((err[i] < 0) && (unsat[i] < 0)));
                if (winding) {
                    flags |= MEC_CTL_FLAG_INTEG_HELD;
                } else {
                    const int32_t inc =
                        fast ? mec_ctl_mulr(g->ki_dt_q30, err[i], 22u)
                             : mec_ctl_clamp_bits(mec_ctl_rshr32_sat(mec_ctl_mul64(g->ki_dt_q30, err[i]), 22u), 28u);
                    const int32_t v = ctl->integ_q24[i] + inc;
                    ctl->integ_q24[i] = (v > lim) ? lim : (v < -lim) ? -lim : v;
                }
            }
        }
    }

    ctl->ticks += 1u;
    out->flags = flags;
    out->status = st;
    return st;
}
