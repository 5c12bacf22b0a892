/*
 * float_tick.c - the control tick in single-precision float (contract in float_tick.h).
 *
 * Written as it would be for a Cortex-M4F: float everywhere, no double (every literal has the
 * f suffix and -Wdouble-promotion guards the rest), no libm (a polynomial sincos with exact
 * quadrant reduction costs fewer instructions than newlib's sinf/cosf and is accurate to a few
 * 1e-7), divisions only at set-up and segment switches.
 */
#include "float_tick.h"

#include <stdint.h>

/*
 * Each stage is a separate, opaque function (noipa: no inlining, cloning or interprocedural
 * summaries), as the core's stages are separate functions in separate translation units, so
 * the per-stage counts compare like with like. noipa is also a workaround: arm-none-eabi-gcc
 * 12.2 at -O2 for soft-float ARMv7-M deletes the call to ft_alloc in ft_tick (dead code
 * elimination trusting a wrong interprocedural side-effect summary), which leaves the
 * feedforward voltages unset; the bench's host cross-check (tests/cross/test_arm_float_tick.py)
 * catches such a miscompilation.
 */
#define FT_STAGE __attribute__((noipa))

#define FT_PI 3.14159265358979f
#define FT_TWO_PI 6.28318530717959f

/* ---- sin and cos ------------------------------------------------------------------------ */

/*
 * Reduction by the nearest multiple of pi/2 in two parts (Cody-Waite), so that r is accurate
 * for the few hundred radians a heading can reach; then degree-7/6 Taylor-minimax polynomials
 * on |r| <= pi/4 (error below 3e-7).
 */
static void ft_sincos(float x, float *s, float *c)
{
    const float q_f = x * 0.636619772f;
    const int32_t q = (int32_t)(q_f >= 0.0f ? q_f + 0.5f : q_f - 0.5f);
    const float qf = (float)q;
    const float r = (x - qf * 1.5703125f) - qf * 4.83826794897e-4f;
    const float r2 = r * r;
    const float sp = r + r * r2 * (-1.66666672e-1f + r2 * (8.33333377e-3f + r2 * -1.98412701e-4f));
    const float cp = 1.0f + r2 * (-0.5f + r2 * (4.16666679e-2f + r2 * -1.38888889e-3f));
    switch ((uint32_t)q & 3u) {
    case 0u: *s = sp; *c = cp; break;
    case 1u: *s = cp; *c = -sp; break;
    case 2u: *s = -sp; *c = -cp; break;
    default: *s = -cp; *c = sp; break;
    }
}

static float ft_absf(float x) { return x < 0.0f ? -x : x; }

/* ---- set-up (not timed) --------------------------------------------------------------------- */

static float ft_det3(const float m[3][3])
{
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
         - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
         + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

int32_t ft_setup(ft_ctl_t *ctl, const mec_robot_params_t *p)
{
    ft_geom_t *g = &ctl->geom;
    float a[FT_WHEELS], b[FT_WHEELS];
    const float radius = (float)p->wheel_radius_um * 1e-6f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        float s, c;
        a[i] = (float)p->wheel_x_um[i] * 1e-6f;
        b[i] = (float)p->wheel_y_um[i] * 1e-6f;
        ft_sincos((float)p->roller_angle_mdeg[i] * (FT_PI / 180000.0f), &s, &c);
        g->k[i][0] = 1.0f / radius;
        g->k[i][1] = -c / (s * radius);
        g->k[i][2] = -(a[i] * c + b[i] * s) / (s * radius);
    }
    float ktk[3][3], inv[3][3];
    for (uint32_t r = 0u; r < 3u; r++) {
        for (uint32_t col = 0u; col < 3u; col++) {
            float acc = 0.0f;
            for (uint32_t i = 0u; i < FT_WHEELS; i++) {
                acc += g->k[i][r] * g->k[i][col];
            }
            ktk[r][col] = acc;
        }
    }
    const float det = ft_det3(ktk);
    if (ft_absf(det) < 1e-12f) {
        return -1;
    }
    for (uint32_t r = 0u; r < 3u; r++) {
        for (uint32_t col = 0u; col < 3u; col++) {
            const uint32_t r1 = (col + 1u) % 3u, r2 = (col + 2u) % 3u;
            const uint32_t c1 = (r + 1u) % 3u, c2 = (r + 2u) % 3u;
            inv[r][col] = (ktk[r1][c1] * ktk[r2][c2] - ktk[r1][c2] * ktk[r2][c1]) / det;
        }
    }
    for (uint32_t r = 0u; r < 3u; r++) {
        for (uint32_t i = 0u; i < FT_WHEELS; i++) {
            g->kinv[r][i] = inv[r][0] * g->k[i][0] + inv[r][1] * g->k[i][1] + inv[r][2] * g->k[i][2];
        }
    }
    /* n: the generalized cross product of K's three columns (signed 3x3 minors), normalised. */
    float norm2 = 0.0f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        float m[3][3];
        uint32_t row = 0u;
        for (uint32_t j = 0u; j < FT_WHEELS; j++) {
            if (j != i) {
                for (uint32_t col = 0u; col < 3u; col++) {
                    m[row][col] = g->k[j][col];
                }
                row++;
            }
        }
        g->null_vec[i] = (i & 1u) ? -ft_det3(m) : ft_det3(m);
        norm2 += g->null_vec[i] * g->null_vec[i];
    }
    float norm = norm2 > 1.0f ? norm2 : 1.0f;
    for (uint32_t it = 0u; it < 60u; it++) { /* Newton's square root: no libm at set-up either */
        norm = 0.5f * (norm + norm2 / norm);
    }
    float sign = 1.0f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        if (ft_absf(g->null_vec[i]) > 1e-6f * norm) {
            sign = g->null_vec[i] < 0.0f ? -1.0f : 1.0f;
            break;
        }
    }
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        g->null_vec[i] *= sign / norm;
        g->null_abs[i] = ft_absf(g->null_vec[i]);
    }
    g->null_uniform = 1u;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        if (ft_absf(g->null_abs[i] - g->null_abs[0]) > 1e-6f * g->null_abs[0]) {
            g->null_uniform = 0u;
        }
        for (uint32_t j = 0u; j < FT_WHEELS; j++) {
            const float d = g->null_abs[i] + g->null_abs[j];
            g->sat_inv[i][j] = d > 1e-6f ? 1.0f / d : 0.0f;
        }
    }
    /* Dynamics (docs/conventions.md): M = A (M_rigid acc - omega^2 c) + J_w33 K nu_dot. */
    const float m_w = (float)p->mass_wheel_mg * 1e-6f;
    const float mass = (float)p->mass_body_mg * 1e-6f + 4.0f * m_w;
    float cx = 0.0f, cy = 0.0f, r2sum = 0.0f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        cx += a[i];
        cy += b[i];
        r2sum += a[i] * a[i] + b[i] * b[i];
    }
    cx *= m_w;
    cy *= m_w;
    const float iz = (float)p->inertia_body_gcm2 * 1e-7f
                   + 4.0f * (float)p->inertia_wheel_z_gmm2 * 1e-9f + m_w * r2sum;
    const float j33 = (float)p->inertia_wheel_spin_gmm2 * 1e-9f;
    const float rigid[3][3] = {{mass, 0.0f, -cy}, {0.0f, mass, cx}, {-cy, cx, iz}};
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        for (uint32_t col = 0u; col < 3u; col++) {
            g->ff_acc[i][col] = g->kinv[0][i] * rigid[0][col] + g->kinv[1][i] * rigid[1][col]
                              + g->kinv[2][i] * rigid[2][col] + j33 * g->k[i][col];
        }
        g->ff_cor[i][0] = j33 * g->k[i][0];
        g->ff_cor[i][1] = j33 * g->k[i][1];
        g->ff_cen[i] = g->kinv[0][i] * cx + g->kinv[1][i] * cy;
    }
    const float gear = (float)p->gear_ratio_milli * 1e-3f;
    const float stall = (float)p->motor_torque_stall_unm * 1e-6f;
    const float cu = gear * stall / ((float)p->motor_voltage_nom_mv * 1e-3f);
    const float cv = gear * gear * (stall - (float)p->motor_torque_nom_unm * 1e-6f)
                   / ((float)p->motor_speed_nom_mrad_s * 1e-3f);
    const float period_s = (float)p->control_period_us * 1e-6f;
    g->inv_cu = 1.0f / cu;
    g->kv = cv / cu;
    g->supply_v = (float)p->supply_limit_mv * 1e-3f;
    g->kp = (float)p->rate_kp_uv_per_rad_s * 1e-6f;
    g->ki_dt = (float)p->rate_ki_uv_per_rad * 1e-6f * period_s;
    const float rad_per_count = FT_TWO_PI / (float)p->encoder_cpr;
    g->rate_per_count = rad_per_count / period_s;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        for (uint32_t r = 0u; r < 3u; r++) {
            g->odo_disp[r][i] = g->kinv[r][i] * rad_per_count;
            g->odo_vel[r][i] = g->kinv[r][i] * g->rate_per_count;
        }
        g->odo_slip[i] = g->null_vec[i] * g->rate_per_count;
    }
    g->slip_threshold = (float)p->slip_threshold_mrad_s * 1e-3f;
    g->period_us = (uint32_t)p->control_period_us;
    g->encoder_bits = (uint32_t)p->encoder_bits;
    g->odom_exact = p->odom_integration == (int32_t)MEC_ODOM_EXACT ? 1u : 0u;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        ctl->integ_v[i] = 0.0f;
        ctl->enc_last[i] = 0u;
    }
    for (uint32_t r = 0u; r < 3u; r++) {
        ctl->pose[r] = 0.0f;
        ctl->vel_meas[r] = 0.0f;
    }
    ctl->ticks = 0u;
    ctl->sat_ticks = 0u;
    return 0;
}

void ft_state_from_wire(ft_state_t *out, const mec_traj_point_t *in)
{
    out->p[0] = (float)in->x_um * 1e-6f;
    out->p[1] = (float)in->y_um * 1e-6f;
    out->p[2] = (float)in->psi_urad * 1e-6f;
    out->v[0] = (float)in->vx_um_s * 1e-6f;
    out->v[1] = (float)in->vy_um_s * 1e-6f;
    out->v[2] = (float)in->omega_urad_s * 1e-6f;
    out->a[0] = (float)in->ax_um_s2 * 1e-6f;
    out->a[1] = (float)in->ay_um_s2 * 1e-6f;
    out->a[2] = (float)in->alpha_urad_s2 * 1e-6f;
}

void ft_segments_from_wire(ft_segment_t *out, const mec_traj_segment_t *in, uint32_t count)
{
    for (uint32_t k = 0u; k < count; k++) {
        out[k].duration_us = in[k].duration_us;
        out[k].duration_s = (float)in[k].duration_us * 1e-6f;
        ft_state_from_wire(&out[k].end, &in[k].end);
    }
}

/* ---- trajectory ------------------------------------------------------------------------- */

/* Quintic Hermite coefficients of the active segment, in tau = t / T (at each switch). */
static void ft_traj_prepare(ft_traj_t *tr)
{
    const ft_segment_t *seg = &tr->segs[tr->index];
    const float t = seg->duration_s;
    const float inv_t = 1.0f / t;
    tr->inv_duration_us = 1.0f / (float)seg->duration_us;
    for (uint32_t k = 0u; k < 3u; k++) {
        const float d = seg->end.p[k] - tr->start.p[k];
        const float v0 = tr->start.v[k] * t, v1 = seg->end.v[k] * t;
        const float a0 = tr->start.a[k] * t * t, a1 = seg->end.a[k] * t * t;
        float *c = tr->pos[k];
        c[0] = 0.0f;
        c[1] = v0;
        c[2] = 0.5f * a0;
        c[3] = 10.0f * d - 6.0f * v0 - 4.0f * v1 - 1.5f * a0 + 0.5f * a1;
        c[4] = -15.0f * d + 8.0f * v0 + 7.0f * v1 + 1.5f * a0 - a1;
        c[5] = 6.0f * d - 3.0f * v0 - 3.0f * v1 - 0.5f * a0 + 0.5f * a1;
        for (uint32_t j = 0u; j < 5u; j++) {
            tr->vel[k][j] = (float)(j + 1u) * c[j + 1u] * inv_t;
        }
        for (uint32_t j = 0u; j < 4u; j++) {
            tr->acc[k][j] = (float)((j + 1u) * (j + 2u)) * c[j + 2u] * inv_t * inv_t;
        }
    }
}

void ft_traj_load(ft_traj_t *tr, const ft_state_t *start, const ft_segment_t *segs, uint32_t count)
{
    tr->segs = segs;
    tr->count = count;
    tr->index = 0u;
    tr->elapsed_us = 0u;
    tr->start = *start;
    if (count > 0u) {
        ft_traj_prepare(tr);
    }
}

FT_STAGE static void ft_traj_advance(ft_traj_t *tr, uint32_t dt_us)
{
    if (tr->index >= tr->count) {
        return;
    }
    tr->elapsed_us += dt_us;
    while (tr->index < tr->count && tr->elapsed_us >= tr->segs[tr->index].duration_us) {
        tr->elapsed_us -= tr->segs[tr->index].duration_us;
        tr->start = tr->segs[tr->index].end;
        tr->index++;
        if (tr->index < tr->count) {
            ft_traj_prepare(tr);
        }
    }
    if (tr->index >= tr->count) { /* hold the final position */
        tr->elapsed_us = 0u;
        for (uint32_t k = 0u; k < 3u; k++) {
            tr->start.v[k] = 0.0f;
            tr->start.a[k] = 0.0f;
        }
    }
}

FT_STAGE static void ft_traj_eval(const ft_traj_t *tr, ft_state_t *ref)
{
    if (tr->index >= tr->count) {
        *ref = tr->start;
        return;
    }
    const float tau = (float)tr->elapsed_us * tr->inv_duration_us;
    for (uint32_t k = 0u; k < 3u; k++) {
        const float *c = tr->pos[k];
        const float *v = tr->vel[k];
        const float *a = tr->acc[k];
        ref->p[k] = tr->start.p[k]
                  + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
        ref->v[k] = v[0] + tau * (v[1] + tau * (v[2] + tau * (v[3] + tau * v[4])));
        ref->a[k] = a[0] + tau * (a[1] + tau * (a[2] + tau * a[3]));
    }
}

/* ---- kinematics, allocation, saturation -------------------------------------------------- */

FT_STAGE static void ft_kin_inverse(const ft_geom_t *g, const float nu[3],
                                                     float rate[FT_WHEELS])
{
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        rate[i] = g->k[i][0] * nu[0] + g->k[i][1] * nu[1] + g->k[i][2] * nu[2];
    }
}

FT_STAGE static void ft_alloc(const ft_geom_t *g, const float nu[3], const float acc[3],
                              const float rate[FT_WHEELS], float torque[FT_WHEELS],
                              float volt[FT_WHEELS])
{
    const float hx = -nu[2] * nu[1], hy = nu[2] * nu[0];
    const float w2 = nu[2] * nu[2];
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        torque[i] = g->ff_acc[i][0] * acc[0] + g->ff_acc[i][1] * acc[1]
                  + g->ff_acc[i][2] * acc[2] - g->ff_cor[i][0] * hx - g->ff_cor[i][1] * hy
                  - g->ff_cen[i] * w2;
        volt[i] = torque[i] * g->inv_cu + g->kv * rate[i];
    }
}

/* max_i |U_i| after the exact min-max step along n, then scaling (mec_alloc_saturate, the same
 * algorithm: the closed form for a robot whose |n_i| are equal, else the six wheel pairs). */
FT_STAGE static uint32_t ft_saturate(const ft_geom_t *g, float u[FT_WHEELS])
{
    const float limit = g->supply_v;
    float peak = 0.0f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        peak = ft_absf(u[i]) > peak ? ft_absf(u[i]) : peak;
    }
    if (peak <= limit) {
        return 0u;
    }
    /*
     * max_i |U_i + alpha n_i| is convex and piecewise linear in alpha; its minimum lies where a
     * rising piece s_p U_p + |n_p| alpha meets a falling one -s_q U_q - |n_q| alpha (s = sgn n),
     * at the value |s_p U_p |n_q| - s_q U_q |n_p|| / (|n_p| + |n_q|) largest over the pairs, and
     * alpha = -(s_p U_p + s_q U_q) / (|n_p| + |n_q|).
     */
    float su[FT_WHEELS];
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        su[i] = g->null_vec[i] < 0.0f ? -u[i] : u[i];
    }
    uint32_t bp = 0u, bq = 1u;
    if (g->null_uniform != 0u) {
        for (uint32_t i = 1u; i < FT_WHEELS; i++) {
            bp = su[i] > su[bp] ? i : bp;
            bq = su[i] < su[bq] ? i : bq;
        }
        if (bp == bq) { /* all equal: any pair */
            bq = (bp + 1u) % FT_WHEELS;
        }
    } else {
        float best = -1.0f;
        for (uint32_t p = 0u; p < FT_WHEELS; p++) {
            for (uint32_t q = p + 1u; q < FT_WHEELS; q++) {
                const float v = ft_absf(su[p] * g->null_abs[q] - su[q] * g->null_abs[p]) * g->sat_inv[p][q];
                if (v > best) {
                    best = v;
                    bp = p;
                    bq = q;
                }
            }
        }
    }
    const float alpha = -(su[bp] + su[bq]) * g->sat_inv[bp][bq];
    float w[FT_WHEELS];
    float peak2 = 0.0f;
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        w[i] = u[i] + alpha * g->null_vec[i];
        peak2 = ft_absf(w[i]) > peak2 ? ft_absf(w[i]) : peak2;
    }
    uint32_t flags = 0u;
    if (peak2 < peak) {
        for (uint32_t i = 0u; i < FT_WHEELS; i++) {
            u[i] = w[i];
        }
        peak = peak2;
        flags = 1u;
    }
    if (peak > limit) {
        const float scale = limit / peak;
        for (uint32_t i = 0u; i < FT_WHEELS; i++) {
            u[i] *= scale;
        }
        flags |= 2u;
    }
    return flags;
}

/* ---- odometry ----------------------------------------------------------------------- */

/* One step from the count deltas (mec_odom_update): pose by the midpoint rule or the exact arc,
 * body velocity and slip residual; returns the residual. */
FT_STAGE static float ft_odometry(ft_ctl_t *ctl, const int32_t delta[FT_WHEELS])
{
    const ft_geom_t *g = &ctl->geom;
    float dc[FT_WHEELS];
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        dc[i] = (float)delta[i];
    }
    float d[3];
    for (uint32_t r = 0u; r < 3u; r++) {
        d[r] = g->odo_disp[r][0] * dc[0] + g->odo_disp[r][1] * dc[1] + g->odo_disp[r][2] * dc[2]
             + g->odo_disp[r][3] * dc[3];
        ctl->vel_meas[r] = g->odo_vel[r][0] * dc[0] + g->odo_vel[r][1] * dc[1]
                         + g->odo_vel[r][2] * dc[2] + g->odo_vel[r][3] * dc[3];
    }
    const float h = 0.5f * d[2];
    float s, c;
    ft_sincos(ctl->pose[2] + h, &s, &c);
    if (g->odom_exact != 0u) {
        /* sin(h) / h for the small half-turn of one step (|h| < 0.4 rad: error < 1e-7) */
        const float h2 = h * h;
        const float k = 1.0f - h2 * (1.66666672e-1f - h2 * 8.33333377e-3f);
        s *= k;
        c *= k;
    }
    ctl->pose[0] += c * d[0] - s * d[1];
    ctl->pose[1] += s * d[0] + c * d[1];
    float psi = ctl->pose[2] + d[2];
    if (psi >= FT_PI) {
        psi -= FT_TWO_PI;
    } else if (psi < -FT_PI) {
        psi += FT_TWO_PI;
    }
    ctl->pose[2] = psi;
    return g->odo_slip[0] * dc[0] + g->odo_slip[1] * dc[1] + g->odo_slip[2] * dc[2]
         + g->odo_slip[3] * dc[3];
}

/* ---- the tick --------------------------------------------------------------------------- */

/* The stages of mec_control_tick (mec_control.h), in the same order. */
void ft_tick(ft_ctl_t *ctl, const uint32_t enc_counts[FT_WHEELS], ft_output_t *out)
{
    const ft_geom_t *g = &ctl->geom;
    uint32_t flags = 0u;

    /* 1-2: reference in body axes */
    ft_traj_eval(&ctl->traj, &out->ref);
    if (ctl->traj.index >= ctl->traj.count) {
        flags |= FT_FLAG_TRAJ_DONE;
    }
    ft_traj_advance(&ctl->traj, g->period_us);
    float s, c;
    ft_sincos(out->ref.p[2], &s, &c);
    out->nu_ref[0] = c * out->ref.v[0] + s * out->ref.v[1];
    out->nu_ref[1] = c * out->ref.v[1] - s * out->ref.v[0];
    out->nu_ref[2] = out->ref.v[2];
    out->acc_ref[0] = c * out->ref.a[0] + s * out->ref.a[1];
    out->acc_ref[1] = c * out->ref.a[1] - s * out->ref.a[0];
    out->acc_ref[2] = out->ref.a[2];

    /* 3-4: inverse kinematics and feedforward */
    ft_kin_inverse(g, out->nu_ref, out->rate_ref);
    ft_alloc(g, out->nu_ref, out->acc_ref, out->rate_ref, out->torque_ff_n_m, out->volt_ff_v);

    /* 5: measured rates from the count deltas (kept for the odometry step) */
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        const uint32_t raw = enc_counts[i] - ctl->enc_last[i];
        ctl->enc_last[i] = enc_counts[i];
        ctl->enc_delta[i] = g->encoder_bits == 16u ? (int32_t)(int16_t)(uint16_t)raw : (int32_t)raw;
        out->rate_meas[i] = (float)ctl->enc_delta[i] * g->rate_per_count;
    }

    /* 6: PI */
    float err[FT_WHEELS], unsat[FT_WHEELS];
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        err[i] = out->rate_ref[i] - out->rate_meas[i];
        unsat[i] = g->kp * err[i] + ctl->integ_v[i] + out->volt_ff_v[i];
        out->volt_v[i] = unsat[i];
    }
    /* 7: saturation */
    const uint32_t sat = ft_saturate(g, out->volt_v);
    flags |= sat;
    if (sat != 0u) {
        ctl->sat_ticks++;
    }
    /* 8: conditional integration, |integrator| <= supply limit */
    for (uint32_t i = 0u; i < FT_WHEELS; i++) {
        const int winding = sat != 0u && ((err[i] > 0.0f && unsat[i] > 0.0f)
                                          || (err[i] < 0.0f && unsat[i] < 0.0f));
        if (winding) {
            flags |= FT_FLAG_INTEG_HELD;
        } else {
            float v = ctl->integ_v[i] + g->ki_dt * err[i];
            v = v > g->supply_v ? g->supply_v : (v < -g->supply_v ? -g->supply_v : v);
            ctl->integ_v[i] = v;
        }
    }
    ctl->ticks++;
    out->flags = flags;
}

/* The odometry step of the period, after its tick (mec_control_odometry): pose and slip. */
void ft_odometry_step(ft_ctl_t *ctl, ft_output_t *out)
{
    const ft_geom_t *g = &ctl->geom;
    out->slip_rad_s = ft_odometry(ctl, ctl->enc_delta);
    if (g->slip_threshold > 0.0f && ft_absf(out->slip_rad_s) > g->slip_threshold) {
        out->flags |= FT_FLAG_SLIP;
    }
}
