/*
 * mec_traj.c - quintic Hermite segments (contracts and representation in mec_traj.h).
 *
 * Per segment, with T the duration and Delta = p1 - p0, the polynomial in tau = t / T is
 *   p(tau) = p0 + c1 tau + ... + c5 tau^5,
 *   c1 = v0 T, c2 = a0 T^2 / 2,
 *   c3 = 10 Delta - (6 v0 + 4 v1) T - (3 a0 - a1) T^2 / 2,
 *   c4 = -15 Delta + (8 v0 + 7 v1) T + (3 a0 - 2 a1) T^2 / 2,
 *   c5 = 6 Delta - 3 (v0 + v1) T - (a0 - a1) T^2 / 2,
 * the unique quintic matching position, velocity and acceleration at both ends. The
 * coefficients are formed exactly in 128-bit integers as C_j = 2 c_j in units of 1e-6 of the
 * wire unit (um or urad), re-expanded about the middle of the segment (u = 2 tau - 1, which
 * keeps the coefficients near the size of the values themselves), and each output coefficient
 * is one rounded division.
 * Offsets are relative to the segment's start so that 32-bit coefficients keep micrometre
 * resolution 1 km from the origin.
 */
#include "mecanum/mec_traj.h"

#include <stddef.h>

#include "mec_geom_wide.h"
#include "mec_ctl_fast.h"

typedef mec_geom_i128_t wide_t;

/* ---- segment coefficients ------------------------------------------------------------------- */

MEC_SETUP_FN static int point_in_range(const mec_traj_point_t *p)
{
    const int64_t lim[9] = {MEC_TRAJ_POS_MAX_UM, MEC_TRAJ_POS_MAX_UM, INT64_MAX,
                            MEC_TRAJ_VEL_MAX_UM_S, MEC_TRAJ_VEL_MAX_UM_S, MEC_TRAJ_OMEGA_MAX_URAD_S,
                            MEC_TRAJ_ACC_MAX_UM_S2, MEC_TRAJ_ACC_MAX_UM_S2, MEC_TRAJ_ALPHA_MAX_URAD_S2};
    const int32_t v[9] = {p->x_um, p->y_um, p->psi_urad, p->vx_um_s, p->vy_um_s, p->omega_urad_s,
                          p->ax_um_s2, p->ay_um_s2, p->alpha_urad_s2};
    int i;
    for (i = 0; i < 9; ++i) {
        if (((int64_t)v[i] > lim[i]) || ((int64_t)v[i] < -lim[i])) {
            return 0;
        }
    }
    return 1;
}

static wide_t w64(int64_t a)
{
    return mec_geom_i128_from_s64(a);
}

static wide_t wmac(wide_t acc, wide_t x, int64_t k)
{
    return mec_geom_i128_add(acc, mec_geom_i128_mul(x, k));
}

/*
 * n coefficients round(num_j k_j 2^sh / den) computed at fmax fractional bits, then rounded
 * to the largest f <= fmax (and >= fmin) whose sum of |c_j| (each rounding adds at most one)
 * stays below 2^31. Returns 0 if impossible.
 */
MEC_SETUP_FN static int poly_out(const wide_t *num, const int64_t *k, int n, uint32_t sh, wide_t den, uint32_t fmax,
                    uint32_t fmin, int32_t *out, uint32_t *frac)
{
    int64_t c[6];
    uint64_t sum = 0u;
    uint32_t drop;
    int j;
    for (j = 0; j < n; ++j) {
        if (mec_geom_i128_div_s64(mec_geom_i128_shl(mec_geom_i128_mul(num[j], k[j]), sh), den, &c[j]) != MEC_OK) {
            return 0;
        }
        if ((c[j] > (INT64_C(1) << 58)) || (c[j] < -(INT64_C(1) << 58))) {
            return 0;
        }
        sum += (uint64_t)((c[j] < 0) ? -c[j] : c[j]);
    }
    drop = 0u;
    while ((sum >> drop) + (uint64_t)n + 1u > (uint64_t)INT32_MAX) {
        ++drop;
    }
    if ((drop > fmax) || (fmax - drop < fmin)) {
        return 0;
    }
    for (j = 0; j < n; ++j) {
        /* the rounded magnitudes sum below 2^31 */
        out[j] = (int32_t)mec_rshr_s64(c[j], drop);
    }
    *frac = fmax - drop;
    return 1;
}

/*
 * In place: the coefficients of q(u) = 2^(n-1) p((u + 1) / 2), u = 2 tau - 1 in [-1, 1]:
 * D_k = sum_{j >= k} c_j binom(j, k) 2^(n-1-j). Exact in integers.
 */
MEC_SETUP_FN static void centre_poly(wide_t *c, int n)
{
    static const int64_t binom[6][6] = {{1, 0, 0, 0, 0, 0}, {1, 1, 0, 0, 0, 0}, {1, 2, 1, 0, 0, 0},
                                        {1, 3, 3, 1, 0, 0}, {1, 4, 6, 4, 1, 0}, {1, 5, 10, 10, 5, 1}};
    wide_t d[6];
    int k;
    int j;
    for (k = 0; k < n; ++k) {
        d[k] = w64(0);
        for (j = k; j < n; ++j) {
            d[k] = mec_geom_i128_add(d[k], mec_geom_i128_mul(c[j], binom[j][k] * ((int64_t)1 << (n - 1 - j))));
        }
    }
    for (k = 0; k < n; ++k) {
        c[k] = d[k];
    }
}

/*
 * One axis: from (p0, v0, a0) to (p1, v1, a1) over T us, in wire units u (um or urad).
 * The position unit is m or turns: pos = C * pos_k * 2^(pos_sh + f - 32) / pos_den gives Q(f)
 * at pos_sh chosen for f = 32. Velocity and acceleration are per second and second^2.
 */
MEC_SETUP_FN static int axis_coef(int64_t p0, int64_t v0, int64_t a0, int64_t p1, int64_t v1, int64_t a1, int64_t t_us,
                     int64_t pos_k, uint32_t pos_sh, wide_t pos_den, uint32_t pos_fmin, mec_traj_coef_t *co, int ax)
{
    const int64_t e6 = 1000000;
    const wide_t dl = mec_geom_i128_mul_s64(p1 - p0, e6);
    const wide_t V0 = mec_geom_i128_mul_s64(v0, t_us);
    const wide_t V1 = mec_geom_i128_mul_s64(v1, t_us);
    const int64_t kpos[6] = {pos_k, pos_k, pos_k, pos_k, pos_k, pos_k};
    const int64_t kone[6] = {1, 1, 1, 1, 1, 1};
    int j;
    int64_t a0q = 0;
    int64_t a1q = 0;
    wide_t c[6];
    /* a T^2 in units of 1e-6 u: a [u/s^2] T_us^2 1e-12 / 1e-6 */
    if ((mec_geom_i128_div_s64(mec_geom_i128_mul(mec_geom_i128_mul_s64(a0, t_us), t_us), w64(e6), &a0q) != MEC_OK) ||
        (mec_geom_i128_div_s64(mec_geom_i128_mul(mec_geom_i128_mul_s64(a1, t_us), t_us), w64(e6), &a1q) != MEC_OK)) {
        return 0;
    }
    c[0] = w64(0);
    c[1] = mec_geom_i128_mul(V0, 2);
    c[2] = w64(a0q);
    c[3] = wmac(wmac(wmac(mec_geom_i128_mul(dl, 20), V0, -12), V1, -8), w64(a0q), -3);
    c[3] = mec_geom_i128_add(c[3], w64(a1q));
    c[4] = wmac(wmac(wmac(mec_geom_i128_mul(dl, -30), V0, 16), V1, 14), w64(a0q), 3);
    c[4] = wmac(c[4], w64(a1q), -2);
    c[5] = wmac(wmac(wmac(mec_geom_i128_mul(dl, 12), V0, -6), V1, -6), w64(a0q), -1);
    c[5] = mec_geom_i128_add(c[5], w64(a1q));

    /* C_j = 2 c_j in 1e-6 u. velocity j c_j / T = j C_j 1e-6 / (2 T_us) per second, so in
     * Q30: j C_j 2^29 / (1e6 T_us); acceleration j (j-1) c_j / T^2 = j (j-1) C_j / (2 T_us^2),
     * in Q28: j (j-1) C_j 2^27 / T_us^2. Each polynomial is re-expanded about the middle of
     * the segment (centre_poly), which shrinks its coefficients by up to 2^degree; that factor
     * is taken out of the shift. */
    {
        wide_t pv[5];
        wide_t pa[4];
        for (j = 0; j < 5; ++j) {
            pv[j] = mec_geom_i128_mul(c[j + 1], j + 1);
        }
        for (j = 0; j < 4; ++j) {
            pa[j] = mec_geom_i128_mul(c[j + 2], (int64_t)(j + 2) * (j + 1));
        }
        centre_poly(c, 6);
        centre_poly(pv, 5);
        centre_poly(pa, 4);
        /* from powers of u = 2 tau - 1 to powers of v = tau - 1/2, the evaluation's variable */
        for (j = 1; j < 6; ++j) {
            c[j] = mec_geom_i128_shl(c[j], (uint32_t)j);
            if (j < 5) {
                pv[j] = mec_geom_i128_shl(pv[j], (uint32_t)j);
            }
            if (j < 4) {
                pa[j] = mec_geom_i128_shl(pa[j], (uint32_t)j);
            }
        }
        {
            uint32_t pos_frac = 0u;
            uint32_t vel_frac = 0u;
            uint32_t acc_frac = 0u;
            if (!poly_out(c, kpos, 6, pos_sh - 5u, pos_den, 32u, pos_fmin, co->pos[ax], &pos_frac) ||
                !poly_out(pv, kone, 5, 29u - 4u, mec_geom_i128_mul_s64(e6, t_us), MEC_TRAJ_FRAC_VEL_MAX,
                          MEC_TRAJ_FRAC_VEL_MIN, co->vel[ax], &vel_frac) ||
                !poly_out(pa, kone, 4, 27u - 3u, mec_geom_i128_mul_s64(t_us, t_us), MEC_TRAJ_FRAC_ACC_MAX,
                          MEC_TRAJ_FRAC_ACC_MIN, co->acc[ax], &acc_frac)) {
                return 0;
            }
            /* poly_out keeps each within its [_MIN, _MAX], so the shifts are in range */
            co->pos_shl[ax] = 32u - pos_frac;
            co->vel_shr[ax] = vel_frac - 24u;
            co->acc_shr[ax] = acc_frac - 20u;
            return 1;
        }
    }
}

/*
 * Whether the rounding half R = 2^(n-1) of an output shift n (R = 0 for n = 0) can be added to
 * the constant term e[0] of a polynomial e[0 .. len-1] without changing its output: Horner's
 * rule with |v| <= 1/2 gives |h_k| <= |e_k| + |h_(k+1)| / 2 + 1/2 per step, so the value x
 * has |x| < |e_0| + (|e_1| + ... + |e_(len-1)|) / 2 + 1, and x + R stays below 2^31 when
 * 2 |e_0| + |e_1| + ... + |e_(len-1)| + 2 + 2R <= 2^32. The step with e_0 + R in place of e_0
 * is then exactly x + R, and floor((x + R) / 2^n) is round(x / 2^n) with ties up.
 */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
MEC_SETUP_FN static int fold_fits(const int32_t *e, int len, uint32_t n)
{
    uint64_t b = 2u + ((n > 0u) ? ((uint64_t)1u << n) : 0u);
    int j;
    for (j = 0; j < len; ++j) {
        const uint64_t m = (e[j] < 0) ? (uint64_t)(-(int64_t)e[j]) : (uint64_t)e[j];
        b += (j == 0) ? 2u * m : m;
    }
    return b <= ((uint64_t)1u << 32);
}

/* Folds the rounding halves into the constant terms when every polynomial allows it. */
MEC_SETUP_FN static void fold_rounding(mec_traj_coef_t *c)
{
    int a;
    c->rounded = 0u;
    for (a = 0; a < 3; ++a) {
        if (!fold_fits(c->vel[a], 5, c->vel_shr[a]) || !fold_fits(c->acc[a], 4, c->acc_shr[a])) {
            return;
        }
    }
    for (a = 0; a < 3; ++a) {
        /* |e_0| + R < 2^31 by the test above */
        c->vel[a][0] += (c->vel_shr[a] > 0u) ? (int32_t)(1u << (c->vel_shr[a] - 1u)) : 0;
        c->acc[a][0] += (c->acc_shr[a] > 0u) ? (int32_t)(1u << (c->acc_shr[a] - 1u)) : 0;
    }
    c->rounded = 1u;
}

MEC_SETUP_FN static uint32_t bit_length(uint32_t v)
{
    uint32_t n = 0u;
    while (v != 0u) {
        ++n;
        v >>= 1;
    }
    return n;
}

static void coef_hold(const mec_traj_point_t *p, mec_traj_coef_t *c);

MEC_SETUP_FN mec_status_t mec_traj_segment_check(const mec_traj_point_t *from, const mec_traj_segment_t *seg,
                                    mec_traj_coef_t *coef)
{
    const mec_traj_point_t *to;
    mec_traj_coef_t c;
    int64_t t;
    int ok;
    if ((from == NULL) || (seg == NULL)) {
        return MEC_ERR_NULL;
    }
    if ((seg->duration_us < (uint32_t)MEC_TRAJ_DURATION_MIN_US) || (seg->duration_us > (uint32_t)MEC_TRAJ_DURATION_MAX_US)) {
        return MEC_ERR_TRAJ_DURATION;
    }
    to = &seg->end;
    if (!point_in_range(from) || !point_in_range(to)) {
        return MEC_ERR_TRAJ_VALUE;
    }
    t = (int64_t)seg->duration_us;
    coef_hold(from, &c);
    /* x, y: Q32 m = C 2^31 / 1e12 */
    ok = axis_coef(from->x_um, from->vx_um_s, from->ax_um_s2, to->x_um, to->vx_um_s, to->ax_um_s2, t, 1, 31u,
                   w64(INT64_C(1000000000000)), MEC_TRAJ_FRAC_POS_MIN, &c, 0);
    ok = ok && axis_coef(from->y_um, from->vy_um_s, from->ay_um_s2, to->y_um, to->vy_um_s, to->ay_um_s2, t, 1, 31u,
                         w64(INT64_C(1000000000000)), MEC_TRAJ_FRAC_POS_MIN, &c, 1);
    /* psi: Q32 turns = C 2^31 / (2 pi 1e12) = C 1e6 2^31 / (2 pi 1e18) */
    ok = ok && axis_coef(from->psi_urad, from->omega_urad_s, from->alpha_urad_s2, to->psi_urad, to->omega_urad_s,
                         to->alpha_urad_s2, t, 1000000, 31u, w64(MEC_GEOM_TWO_PI_E18), MEC_TRAJ_FRAC_PSI_MIN, &c, 2);
    if (!ok) {
        return MEC_ERR_TRAJ_VALUE;
    }
    /* tau_q30 = round(elapsed 2^(30 + b) / T / 2^b) with 2^(b-1) <= T < 2^b: the multiplier
     * lies in (2^30, 2^31]; the evaluation shifts the time left by 32 - b (b in [10, 27]) so
     * that the division by 2^b is the high word of a 64-bit product */
    {
        const uint32_t b = bit_length(seg->duration_us);
        c.tau_mul = (uint32_t)((((uint64_t)1u << (30u + b)) + (uint64_t)seg->duration_us / 2u) /
                               (uint64_t)seg->duration_us);
        c.tau_shl = (uint16_t)(32u - b);
    }
    c.duration_us = seg->duration_us;
    fold_rounding(&c);
    if (coef != NULL) {
        *coef = c;
    }
    return MEC_OK;
}

/* The coefficients of "stay at p": start position p, zero offsets, zero velocity. */
MEC_SETUP_FN static void coef_hold(const mec_traj_point_t *p, mec_traj_coef_t *c)
{
    int64_t q = 0;
    int j;
    int a;
    (void)mec_geom_muldiv(p->x_um, INT64_C(4294967296), 1000000, &q);
    c->x0_q32_m = q;
    (void)mec_geom_muldiv(p->y_um, INT64_C(4294967296), 1000000, &q);
    c->y0_q32_m = q;
    /* binary angle: psi_urad 2^32 / (2 pi 1e6) = psi_urad 2^32 1e12 / (2 pi 1e18), modulo 2^32 */
    (void)mec_geom_i128_div_s64(mec_geom_i128_shl(mec_geom_i128_mul_s64(p->psi_urad, INT64_C(1000000000000)), 32u),
                                w64(MEC_GEOM_TWO_PI_E18), &q);
    c->psi0 = (mec_bangle_t)(uint64_t)q;
    for (a = 0; a < 3; ++a) {
        for (j = 0; j < 6; ++j) {
            c->pos[a][j] = 0;
        }
        for (j = 0; j < 5; ++j) {
            c->vel[a][j] = 0;
        }
        for (j = 0; j < 4; ++j) {
            c->acc[a][j] = 0;
        }
        c->pos_shl[a] = 0u;
        c->vel_shr[a] = 0u;
        c->acc_shr[a] = 0u;
    }
    c->tau_mul = 0u;
    c->tau_shl = 0u;
    c->duration_us = 0u;
    c->rounded = 1u; /* zero shifts: nothing to fold */
}

/* ---- loading and time --------------------------------------------------------------------- */

MEC_SETUP_FN static mec_status_t load(mec_traj_t *traj, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                         uint32_t count, mec_traj_coef_t *cache, uint32_t *bad_index)
{
    mec_traj_t t;
    const mec_traj_point_t *from = start;
    uint32_t i;
    if ((traj == NULL) || (start == NULL) || ((segs == NULL) && (count > 0u))) {
        return MEC_ERR_NULL;
    }
    if (count == 0u) {
        return MEC_ERR_TRAJ_EMPTY;
    }
    if (!point_in_range(start)) {
        if (bad_index != NULL) {
            *bad_index = count;
        }
        return MEC_ERR_TRAJ_VALUE;
    }
    for (i = 0u; i < count; ++i) {
        mec_traj_coef_t *dst = (cache != NULL) ? &cache[i] : ((i == 0u) ? &t.coef : NULL);
        const mec_status_t st = mec_traj_segment_check(from, &segs[i], dst);
        if (st != MEC_OK) {
            if (bad_index != NULL) {
                *bad_index = i;
            }
            return st;
        }
        from = &segs[i].end;
    }
    if (cache != NULL) {
        t.coef = cache[0];
    }
    t.segs = segs;
    t.count = count;
    t.index = 0u;
    t.elapsed_us = 0u;
    t.time_us = 0u;
    t.first = *start;
    t.start = *start;
    t.cache = cache;
    t.seg_duration_us = segs[0].duration_us;
    *traj = t;
    return MEC_OK;
}

MEC_SETUP_FN mec_status_t mec_traj_load(mec_traj_t *traj, const mec_traj_point_t *start,
                           const mec_traj_segment_t *segs, uint32_t count, uint32_t *bad_index)
{
    return load(traj, start, segs, count, NULL, bad_index);
}

MEC_SETUP_FN mec_status_t mec_traj_load_cached(mec_traj_t *traj, const mec_traj_point_t *start,
                                  const mec_traj_segment_t *segs, uint32_t count,
                                  mec_traj_coef_t *cache, uint32_t *bad_index)
{
    if (cache == NULL) {
        return MEC_ERR_NULL;
    }
    return load(traj, start, segs, count, cache, bad_index);
}

/* The coefficients in use: the cache entry of the active segment, else the computed copy. */
static const mec_traj_coef_t *active(const mec_traj_t *traj)
{
    return ((traj->cache != NULL) && (traj->index < traj->count)) ? &traj->cache[traj->index] : &traj->coef;
}

uint32_t mec_traj_finished(const mec_traj_t *traj)
{
    return (traj->index >= traj->count) ? 1u : 0u;
}

/*
 * The rest of mec_traj_advance: the finished state, and the segment switches from
 * e = elapsed + dt at or past the end of the active segment. Out of line (MEC_RARE_FN), so
 * that the common step (no switch) keeps a short prologue.
 */
static MEC_RARE_FN uint32_t advance_switch(mec_traj_t *traj, uint64_t e)
{
    if (traj->index >= traj->count) {
        return 1u;
    }
    while (e >= active(traj)->duration_us) {
        e -= active(traj)->duration_us;
        traj->start = traj->segs[traj->index].end;
        traj->index += 1u;
        /* every segment was checked at load, so a failure of the check means the buffer
         * changed: hold */
        if ((traj->index >= traj->count) ||
            ((traj->cache == NULL) &&
             (mec_traj_segment_check(&traj->start, &traj->segs[traj->index], &traj->coef) != MEC_OK))) {
            traj->index = traj->count;
            coef_hold(&traj->start, &traj->coef);
            traj->elapsed_us = 0u;
            traj->seg_duration_us = 0u;
            return 1u;
        }
    }
    traj->elapsed_us = (uint32_t)e;
    traj->seg_duration_us = active(traj)->duration_us;
    return 0u;
}

uint32_t mec_traj_advance(mec_traj_t *traj, uint32_t dt_us)
{
    const uint32_t elapsed_us = traj->elapsed_us;
    traj->time_us += dt_us;
    /* elapsed_us < seg_duration_us while a segment is active (load starts at 0, and every step
     * leaves less than the duration), so the time left is positive and exact; when finished
     * both are 0 and the test fails */
    if (dt_us < traj->seg_duration_us - elapsed_us) {
        traj->elapsed_us = elapsed_us + dt_us;
        return 0u;
    }
    return advance_switch(traj, (uint64_t)elapsed_us + dt_us);
}

MEC_SETUP_FN void mec_traj_seek(mec_traj_t *traj, uint64_t time_us)
{
    traj->index = 0u;
    traj->elapsed_us = 0u;
    traj->time_us = 0u;
    traj->start = traj->first;
    if ((traj->count == 0u) ||
        ((traj->cache == NULL) && (mec_traj_segment_check(&traj->first, &traj->segs[0], &traj->coef) != MEC_OK))) {
        traj->index = traj->count;
        coef_hold(&traj->first, &traj->coef);
        traj->seg_duration_us = 0u;
        return;
    }
    traj->seg_duration_us = active(traj)->duration_us;
    while (time_us > 0u) {
        const uint32_t step = (time_us > 0x40000000u) ? 0x40000000u : (uint32_t)time_us;
        (void)mec_traj_advance(traj, step);
        time_us -= step;
    }
}

/* ---- evaluation --------------------------------------------------------------------------- */

/* The form of one Horner step: SMMLAR (ARMv7E-M), SMLAL (ARMv7-M), 16-bit limbs (ARMv6-M, or
 * MEC_FIX_FORCE_16X16_MUL on any target), else the portable 64-bit form. */
#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
#define TRAJ_STEP_SMMLAR 1
#define TRAJ_STEP_SMLAL 0
#define TRAJ_STEP_LIMBS 0
#elif MEC_FIX_MUL_16X16
#define TRAJ_STEP_SMMLAR 0
#define TRAJ_STEP_SMLAL 0
#define TRAJ_STEP_LIMBS 1
#elif defined(__GNUC__) && defined(__thumb2__)
#define TRAJ_STEP_SMMLAR 0
#define TRAJ_STEP_SMLAL 1
#define TRAJ_STEP_LIMBS 0
#else
#define TRAJ_STEP_SMMLAR 0
#define TRAJ_STEP_SMLAL 0
#define TRAJ_STEP_LIMBS 0
#endif

#if defined(__GNUC__)
#define TRAJ_ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define TRAJ_ALWAYS_INLINE inline
#endif

/*
 * The point of evaluation: v = tau - 1/2 in Q32, v = 4 tau_q30 - 2^31, so |v| <= 1/2 and v is a
 * multiple of 4. The 16-bit-limb step multiplies by w = v / 4 = tau_q30 - 2^29 instead, split
 * once per evaluation as w = wh 2^16 + wl with wl the low 16 bits of w taken as signed, in
 * [-2^15, 2^15), and wh = (w - wl) / 2^16 in [-2^13, 2^13] (|w| <= 2^29).
 */
typedef struct tpoint {
    int32_t v;
#if TRAJ_STEP_LIMBS
    int32_t wl;
    int32_t wh;
    int32_t k13; /* 2^13, the rounding constant of the step, kept in a register */
#endif
} tpoint_t;

/* ARMv6-M with gcc: the limb step and the output rounding as inline assembly */
#if TRAJ_STEP_LIMBS && defined(__GNUC__) && !defined(__clang__) && defined(__ARM_ARCH_6M__)
#define TRAJ_LIMBS_ASM 1
#else
#define TRAJ_LIMBS_ASM 0
#endif

#if TRAJ_STEP_LIMBS
/* floor(x / 2^14): one ASRS on ARMv6-M (as mec_ctl_asr16) */
static inline int32_t asr14(int32_t x)
{
#if defined(__GNUC__) && defined(__ARM_ARCH_6M__)
    int32_t r;
    __asm__("asr %0, %1, #14" : "=l"(r) : "l"(x) : "cc");
    return r;
#else
    return mec_asr_s32(x, 14u);
#endif
}
#endif

/*
 * One Horner step e + acc v with v in Q32 (|v| <= 1/2): the high word of
 * e 2^32 + 2^31 + acc v, which a Cortex-M3 forms with one SMLAL. The sum of |e| is below
 * 2^31 (checked when the segment is loaded) and |v| <= 1/2, so the result fits int32_t.
 */
static TRAJ_ALWAYS_INLINE int32_t hstep(int32_t e, int32_t acc, const tpoint_t *t)
{
#if TRAJ_STEP_SMMLAR
    /* Cortex-M4 (DSP extension): SMMLAR is exactly this step, (e 2^32 + acc v + 2^31) >> 32,
     * in one instruction, where the C form needs the rounding constant set again before each
     * SMLAL; the same bits (test_arm_bitexact replays the M4 build against the host) */
    int32_t r;
    __asm__("smmlar %0, %1, %2, %3" : "=r"(r) : "r"(acc), "r"(t->v), "r"(e));
    return r;
#elif TRAJ_STEP_SMLAL
    /* Cortex-M3: one SMLAL on (low, high) = (2^31, e); the C form below makes gcc add the
     * rounding constant after the product in some steps (two more instructions); the same bits */
    uint32_t lo = 0x80000000u;
    int32_t hi = e;
    __asm__("smlal %0, %1, %2, %3" : "+r"(lo), "+r"(hi) : "r"(acc), "r"(t->v));
    return hi;
#elif TRAJ_STEP_LIMBS
    /* Without a long multiply (ARMv6-M): acc = ah 2^16 + al (ah = floor(acc / 2^16) in
     * [-2^15, 2^15), al in [0, 2^16)), so acc v = 4 acc w = 2^34 ah wh + 2^18 s + 4 al wl with
     * s = ah wl + al wh. The bounds: |ah wh| <= 2^28, |ah wl| <= 2^30, |al wh| < 2^29, so
     * |s| < 2^30 + 2^29, and |al wl| < 2^31: every product and s fit int32_t. Then
     * floor((2^31 + 2^18 s + 4 al wl) / 2^32) = floor((2^29 + 2^16 s + al wl) / 2^30)
     * = floor((2^13 + s + floor(al wl / 2^16)) / 2^14) (the dropped low 16 bits of al wl cannot
     * carry past an integer), and 2^13 + s + floor(al wl / 2^16) is below 2^31 in magnitude.
     * The same value as the 64-bit form below, modulo 2^32. */
#if TRAJ_LIMBS_ASM
    /* the C form below in 16 instructions, where gcc makes about 20 of it (register moves and
     * a UXTH as two shifts); unified syntax inside, gcc's divided syntax restored after */
    int32_t al = acc;
    int32_t hi = e;
    int32_t ah;
    int32_t ll;
    int32_t sm;
    __asm__(".syntax unified\n\t"
            "asrs %[ah], %[al], #16\n\t"
            "uxth %[al], %[al]\n\t"
            "movs %[ll], %[wl]\n\t"
            "muls %[ll], %[al], %[ll]\n\t"
            "muls %[al], %[wh], %[al]\n\t"
            "movs %[sm], %[wl]\n\t"
            "muls %[sm], %[ah], %[sm]\n\t"
            "muls %[ah], %[wh], %[ah]\n\t"
            "lsls %[ah], %[ah], #2\n\t"
            "adds %[hi], %[hi], %[ah]\n\t"
            "adds %[sm], %[sm], %[al]\n\t"
            "asrs %[ll], %[ll], #16\n\t"
            "adds %[sm], %[sm], %[ll]\n\t"
            "add %[sm], %[sm], %[k]\n\t"
            "asrs %[sm], %[sm], #14\n\t"
            "adds %[hi], %[hi], %[sm]\n\t"
            ".syntax divided"
            : [hi] "+l"(hi), [al] "+l"(al), [ah] "=&l"(ah), [ll] "=&l"(ll), [sm] "=&l"(sm)
            : [wl] "l"(t->wl), [wh] "l"(t->wh), [k] "h"(t->k13)
            : "cc");
    return hi;
#else
    const int32_t ah = mec_ctl_asr16(acc);
    const int32_t al = (int32_t)((uint32_t)acc & 0xFFFFu);
    const int32_t ll = al * t->wl;
    const int32_t sm = (ah * t->wl) + (al * t->wh);
    const uint32_t hi = (uint32_t)e + ((uint32_t)(ah * t->wh) << 2) +
                        (uint32_t)asr14(0x2000 + sm + mec_ctl_asr16(ll));
    return mec_s32_from_u32(hi);
#endif
#else
    const uint64_t r = ((uint64_t)(uint32_t)e << 32) + 0x80000000u + (uint64_t)mec_ctl_mul64(acc, t->v);
    return mec_s32_from_u32((uint32_t)(r >> 32));
#endif
}

static TRAJ_ALWAYS_INLINE int32_t horner6(const int32_t *e, const tpoint_t *t)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], hstep(e[3], hstep(e[4], e[5], t), t), t), t), t);
}

static TRAJ_ALWAYS_INLINE int32_t horner5(const int32_t *e, const tpoint_t *t)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], hstep(e[3], e[4], t), t), t), t);
}

static TRAJ_ALWAYS_INLINE int32_t horner4(const int32_t *e, const tpoint_t *t)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], e[3], t), t), t);
}

/* round(x / 2^n) (ties up), n in [0, 31] */
static inline int32_t rshr_var(int32_t x, uint32_t n)
{
#if defined(__GNUC__) && defined(__thumb2__)
    /* ARMv7-M: floor(x / 2^n) is one ASRS by a register, which leaves the last bit shifted
     * out, bit n - 1 of x, in the carry flag, and ADC adds it; for n = 0 ASRS leaves the carry
     * as it was, so CMN x, #0 (x + 0 never carries) clears it first. The same value as the
     * portable form. */
    int32_t r;
    __asm__("cmn %1, #0\n\tasrs %0, %1, %2\n\tadc %0, %0, #0" : "=&r"(r) : "r"(x), "r"(n) : "cc");
    return r;
#elif TRAJ_LIMBS_ASM
    /* ARMv6-M: the same with two-operand forms; MOVS #0 leaves the carry alone, ADDS #0
     * clears it */
    int32_t r;
    int32_t z;
    __asm__(".syntax unified\n\t"
            "movs %[z], #0\n\t"
            "adds %[r], %[x], #0\n\t"
            "asrs %[r], %[r], %[n]\n\t"
            "adcs %[r], %[r], %[z]\n\t"
            ".syntax divided"
            : [r] "=&l"(r), [z] "=&l"(z)
            : [x] "l"(x), [n] "l"(n)
            : "cc");
    return r;
#else
    /* floor(x / 2^n) plus the bit below the cut, bit n - 1 of x (none for n = 0: bit n of
     * 2x is bit n - 1 of x, and bit 0 of 2x is zero). The floor shifts only a non-negative
     * value, ~x for negative x. */
    const int32_t fl = (x >= 0) ? (int32_t)((uint32_t)x >> n) : ~(int32_t)((uint32_t)~x >> n);
    return fl + (int32_t)((((uint32_t)x << 1) >> n) & 1u);
#endif
}

#if TRAJ_STEP_LIMBS
/*
 * floor((a b + 2^31) / 2^32) for a b + 2^31 < 2^64, from 16-bit limbs (ARMv6-M has no long
 * multiply; the generic 64x64 helper costs a call and about 40 instructions):
 * a b + 2^31 = 2^32 (ah bh + (m1 >> 16) + (m2 >> 16)) + 2^16 q + (al bl mod 2^16) with
 * m1 = ah bl, m2 = al bh and q = (m1 mod 2^16) + (m2 mod 2^16) + (al bl >> 16) + 2^15 < 2^18,
 * so the low 16 bits cannot carry past 2^16 q, and the quotient is the first term plus
 * q >> 16 (taken modulo 2^32, exact when the quotient fits, as here).
 */
static inline uint32_t mulhi_round_u32(uint32_t a, uint32_t b)
{
    const uint32_t ah = a >> 16;
    const uint32_t al = a & 0xFFFFu;
    const uint32_t bh = b >> 16;
    const uint32_t bl = b & 0xFFFFu;
    const uint32_t m1 = ah * bl;
    const uint32_t m2 = al * bh;
    const uint32_t q = (m1 & 0xFFFFu) + (m2 & 0xFFFFu) + ((al * bl) >> 16) + 0x8000u;
    return (ah * bh) + (m1 >> 16) + (m2 >> 16) + (q >> 16);
}
#endif

/* floor(x / 2^n), n in [0, 31]: the output of a polynomial with its rounding folded in */
static inline int32_t asr_var(int32_t x, uint32_t n)
{
#if defined(__GNUC__) && defined(__thumb2__)
    int32_t r;
    __asm__("asr %0, %1, %2" : "=r"(r) : "r"(x), "r"(n));
    return r;
#elif TRAJ_LIMBS_ASM
    int32_t r = x;
    __asm__(".syntax unified\n\tasrs %[r], %[r], %[n]\n\t.syntax divided" : [r] "+l"(r) : [n] "l"(n) : "cc");
    return r;
#else
    return (x >= 0) ? (int32_t)((uint32_t)x >> n) : ~(int32_t)((uint32_t)~x >> n);
#endif
}

/* The point of evaluation at elapsed_us into the segment of coefficients c. */
static TRAJ_ALWAYS_INLINE void eval_point(const mec_traj_coef_t *c, uint32_t elapsed_us, tpoint_t *t)
{
    /* elapsed_us <= duration_us < 2^(32 - tau_shl) (the hold state: tau_shl = tau_mul = 0), so
     * the shift keeps every bit, and the product is below 2^63 */
    const uint32_t e_sh = elapsed_us << c->tau_shl;
#if TRAJ_STEP_LIMBS
    uint32_t tau = mulhi_round_u32(e_sh, c->tau_mul);
#else
    uint32_t tau = (uint32_t)(((uint64_t)e_sh * c->tau_mul + 0x80000000u) >> 32);
#endif
    /* tau <= 2^30 + 1 (tau_mul <= (2^(30+b) + T/2) / T), so it is non-negative as int32_t */
#if defined(__GNUC__) && defined(__thumb2__)
    /* ARMv7-M: the clamp below is one USAT */
    __asm__("usat %0, #30, %1" : "=r"(tau) : "r"(tau));
#else
    if (tau >= (1u << 30)) {
        tau = (1u << 30) - 1u; /* v = 1/2 - 2^-32 at the very end: below the resolution */
    }
#endif
#if defined(__GNUC__) && defined(__thumb2__) && TRAJ_STEP_SMLAL
    /* Cortex-M3: one ADD with the shifted operand, on the register that holds 2^31 for the
     * Horner steps anyway; the same value */
    {
        int32_t v;
        __asm__("add %0, %1, %2, lsl #2" : "=r"(v) : "r"(0x80000000u), "r"(tau));
        t->v = v;
    }
#else
    t->v = mec_s32_from_u32(tau * 4u + 0x80000000u);
#endif
#if TRAJ_STEP_LIMBS
    {
        /* w = tau - 2^29 in [-2^29, 2^29); wl its low 16 bits as a signed value */
        const int32_t w = (int32_t)tau - 0x20000000;
        const int32_t wl = (int32_t)(((uint32_t)w & 0xFFFFu) ^ 0x8000u) - 0x8000;
        t->wl = wl;
        t->wh = mec_ctl_asr16(w - wl);
        t->k13 = 0x2000;
    }
#endif
}

/*
 * ARMv7-M with gcc: each polynomial of the per-tick part as one block of assembly that loads
 * its coefficients with one LDM and runs its Horner steps on them, SMMLAR (Cortex-M4) or
 * MOV + SMLAL (Cortex-M3), exactly the steps of hstep, then the output rounding of rshr_var.
 * The heading, velocity and acceleration polynomials follow each other in mec_traj_coef_t
 * (pos[2], vel[0..2], acc[0..2], checked below), so one pointer walks them with write-back.
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__thumb2__) && (TRAJ_STEP_SMMLAR || TRAJ_STEP_SMLAL)
#define TRAJ_MOTION_ASM 1
#include <stddef.h>
typedef char traj_vel_follows_pos[(offsetof(mec_traj_coef_t, vel) == offsetof(mec_traj_coef_t, pos) + 18u * 4u) ? 1 : -1];
typedef char traj_acc_follows_vel[(offsetof(mec_traj_coef_t, acc) == offsetof(mec_traj_coef_t, vel) + 15u * 4u) ? 1 : -1];

#if TRAJ_STEP_SMMLAR
#define TRAJ_STEP_ASM(hi, acc) "smmlar " hi ", " acc ", %[v], " hi "\n\t"
#else
#define TRAJ_STEP_ASM(hi, acc) "mov %[lo], %[half]\n\tsmlal %[lo], " hi ", " acc ", %[v]\n\t"
#endif
/* x rounded by the shift in memory operand n, loaded into r5 (free after the last step) */
#define TRAJ_ROUND_ASM(x) "ldr r5, %[n]\n\tcmn " x ", #0\n\tasrs %[out], " x ", r5\n\tadc %[out], %[out], #0"
/* the same when the rounding half is folded into the constant term: a floor */
#define TRAJ_FLOOR_ASM(x) "ldr r5, %[n]\n\tasr %[out], " x ", r5"
/* The operands every polynomial block shares: the coefficient pointer (written back), the
 * output, on Cortex-M3 the scratch low word and the rounding half of its SMLAL steps, the
 * point v, and the memory the block reads (extra: its own memory operands). */
#if TRAJ_STEP_SMLAL
#define TRAJ_POLY_SCRATCH uint32_t lo
#define TRAJ_POLY_OUT(p, out) [p] "+r"(*(p)), [out] "=&r"(out), [lo] "=&r"(lo)
#define TRAJ_POLY_IN(t, c, ...) [v] "r"((t)->v), [half] "r"(0x80000000u), __VA_ARGS__, "m"(*(c))
#else
#define TRAJ_POLY_SCRATCH (void)0
#define TRAJ_POLY_OUT(p, out) [p] "+r"(*(p)), [out] "=&r"(out)
#define TRAJ_POLY_IN(t, c, ...) [v] "r"((t)->v), __VA_ARGS__, "m"(*(c))
#endif

/* the heading, psi0 plus the offset polynomial (six coefficients at *p) shifted left by
 * pos_shl[2] (modulo a turn); *p moves past the coefficients */
static TRAJ_ALWAYS_INLINE int32_t poly6_asm(const int32_t **p, const mec_traj_coef_t *c, const tpoint_t *t)
{
    int32_t out;
    TRAJ_POLY_SCRATCH;
    __asm__("ldmia %[p]!, {r4, r5, r6, r7, r8, r9}\n\t"
            TRAJ_STEP_ASM("r8", "r9") TRAJ_STEP_ASM("r7", "r8") TRAJ_STEP_ASM("r6", "r7")
            TRAJ_STEP_ASM("r5", "r6") TRAJ_STEP_ASM("r4", "r5")
            "ldr r5, %[sh]\n\t"
            "lsl r4, r4, r5\n\t"
            "ldr r5, %[psi0]\n\t"
            "add %[out], r4, r5"
            : TRAJ_POLY_OUT(p, out)
            : TRAJ_POLY_IN(t, c, [sh] "m"(c->pos_shl[2]), [psi0] "m"(c->psi0))
            : "r4", "r5", "r6", "r7", "r8", "r9");
    return out;
}

/* a velocity polynomial (five coefficients) at *p, rounded by 2^n; *p moves past it */
static TRAJ_ALWAYS_INLINE int32_t poly5_asm(const int32_t **p, const mec_traj_coef_t *c, const tpoint_t *t,
                                             const uint32_t *n)
{
    int32_t out;
    TRAJ_POLY_SCRATCH;
    __asm__("ldmia %[p]!, {r4, r5, r6, r7, r8}\n\t"
            TRAJ_STEP_ASM("r7", "r8") TRAJ_STEP_ASM("r6", "r7") TRAJ_STEP_ASM("r5", "r6")
            TRAJ_STEP_ASM("r4", "r5") TRAJ_ROUND_ASM("r4")
            : TRAJ_POLY_OUT(p, out)
            : TRAJ_POLY_IN(t, c, [n] "m"(*n))
            : "r4", "r5", "r6", "r7", "r8", "cc");
    return out;
}

/* a velocity polynomial (five coefficients) at *p, shifted right by n (rounding folded in); *p moves past it */
static TRAJ_ALWAYS_INLINE int32_t poly5_floor_asm(const int32_t **p, const mec_traj_coef_t *c, const tpoint_t *t,
                                             const uint32_t *n)
{
    int32_t out;
    TRAJ_POLY_SCRATCH;
    __asm__("ldmia %[p]!, {r4, r5, r6, r7, r8}\n\t"
            TRAJ_STEP_ASM("r7", "r8") TRAJ_STEP_ASM("r6", "r7") TRAJ_STEP_ASM("r5", "r6")
            TRAJ_STEP_ASM("r4", "r5") TRAJ_FLOOR_ASM("r4")
            : TRAJ_POLY_OUT(p, out)
            : TRAJ_POLY_IN(t, c, [n] "m"(*n))
            : "r4", "r5", "r6", "r7", "r8", "cc");
    return out;
}

/* an acceleration polynomial (four coefficients) at *p, rounded by 2^n; *p moves past it */
static TRAJ_ALWAYS_INLINE int32_t poly4_asm(const int32_t **p, const mec_traj_coef_t *c, const tpoint_t *t,
                                             const uint32_t *n)
{
    int32_t out;
    TRAJ_POLY_SCRATCH;
    __asm__("ldmia %[p]!, {r4, r5, r6, r7}\n\t"
            TRAJ_STEP_ASM("r6", "r7") TRAJ_STEP_ASM("r5", "r6") TRAJ_STEP_ASM("r4", "r5")
            TRAJ_ROUND_ASM("r4")
            : TRAJ_POLY_OUT(p, out)
            : TRAJ_POLY_IN(t, c, [n] "m"(*n))
            : "r4", "r5", "r6", "r7", "cc");
    return out;
}

/* an acceleration polynomial (four coefficients) at *p, shifted right by n (rounding folded in); *p moves past it */
static TRAJ_ALWAYS_INLINE int32_t poly4_floor_asm(const int32_t **p, const mec_traj_coef_t *c, const tpoint_t *t,
                                             const uint32_t *n)
{
    int32_t out;
    TRAJ_POLY_SCRATCH;
    __asm__("ldmia %[p]!, {r4, r5, r6, r7}\n\t"
            TRAJ_STEP_ASM("r6", "r7") TRAJ_STEP_ASM("r5", "r6") TRAJ_STEP_ASM("r4", "r5")
            TRAJ_FLOOR_ASM("r4")
            : TRAJ_POLY_OUT(p, out)
            : TRAJ_POLY_IN(t, c, [n] "m"(*n))
            : "r4", "r5", "r6", "r7", "cc");
    return out;
}
#else
#define TRAJ_MOTION_ASM 0
#endif

/* heading, velocities and accelerations at t (the per-tick part of the reference); inlined
 * into its callers so that the point of evaluation stays in registers */
static TRAJ_ALWAYS_INLINE void eval_motion_as(const mec_traj_coef_t *c, const tpoint_t *t, mec_traj_motion_t *m,
                                              int folded)
{
#if TRAJ_MOTION_ASM
    const int32_t *p = c->pos[2];
    m->psi = (mec_bangle_t)poly6_asm(&p, c, t);
    if (folded) {
        m->vx_q24_m_s = poly5_floor_asm(&p, c, t, &c->vel_shr[0]);
        m->vy_q24_m_s = poly5_floor_asm(&p, c, t, &c->vel_shr[1]);
        m->omega_q24_rad_s = poly5_floor_asm(&p, c, t, &c->vel_shr[2]);
        m->ax_q20_m_s2 = poly4_floor_asm(&p, c, t, &c->acc_shr[0]);
        m->ay_q20_m_s2 = poly4_floor_asm(&p, c, t, &c->acc_shr[1]);
        m->alpha_q20_rad_s2 = poly4_floor_asm(&p, c, t, &c->acc_shr[2]);
    } else {
        m->vx_q24_m_s = poly5_asm(&p, c, t, &c->vel_shr[0]);
        m->vy_q24_m_s = poly5_asm(&p, c, t, &c->vel_shr[1]);
        m->omega_q24_rad_s = poly5_asm(&p, c, t, &c->vel_shr[2]);
        m->ax_q20_m_s2 = poly4_asm(&p, c, t, &c->acc_shr[0]);
        m->ay_q20_m_s2 = poly4_asm(&p, c, t, &c->acc_shr[1]);
        m->alpha_q20_rad_s2 = poly4_asm(&p, c, t, &c->acc_shr[2]);
    }
#else
    /* pos_shl <= 12: the heading offset scales up to 2^32 per turn, modulo a turn */
    m->psi = c->psi0 + ((uint32_t)horner6(c->pos[2], t) << c->pos_shl[2]);
    if (folded) {
        m->vx_q24_m_s = asr_var(horner5(c->vel[0], t), c->vel_shr[0]);
        m->vy_q24_m_s = asr_var(horner5(c->vel[1], t), c->vel_shr[1]);
        m->omega_q24_rad_s = asr_var(horner5(c->vel[2], t), c->vel_shr[2]);
        m->ax_q20_m_s2 = asr_var(horner4(c->acc[0], t), c->acc_shr[0]);
        m->ay_q20_m_s2 = asr_var(horner4(c->acc[1], t), c->acc_shr[1]);
        m->alpha_q20_rad_s2 = asr_var(horner4(c->acc[2], t), c->acc_shr[2]);
    } else {
        m->vx_q24_m_s = rshr_var(horner5(c->vel[0], t), c->vel_shr[0]);
        m->vy_q24_m_s = rshr_var(horner5(c->vel[1], t), c->vel_shr[1]);
        m->omega_q24_rad_s = rshr_var(horner5(c->vel[2], t), c->vel_shr[2]);
        m->ax_q20_m_s2 = rshr_var(horner4(c->acc[0], t), c->acc_shr[0]);
        m->ay_q20_m_s2 = rshr_var(horner4(c->acc[1], t), c->acc_shr[1]);
        m->alpha_q20_rad_s2 = rshr_var(horner4(c->acc[2], t), c->acc_shr[2]);
    }
#endif
}

/* the per-tick part with the segment's form of the output rounding (mec_traj_coef_t.rounded) */
static TRAJ_ALWAYS_INLINE void eval_motion(const mec_traj_coef_t *c, const tpoint_t *t, mec_traj_motion_t *m)
{
    if (c->rounded != 0u) {
        eval_motion_as(c, t, m, 1);
    } else {
        eval_motion_as(c, t, m, 0);
    }
}

/* the whole reference at t: positions (Q32 m) and the motion part */
MEC_SETUP_FN static void eval_full(const mec_traj_coef_t *c, const tpoint_t *t, mec_traj_ref_t *ref)
{
    mec_traj_motion_t m;
    eval_motion(c, t, &m);
    /* pos_shl <= 16: the offsets scale up to Q32 (m) */
    ref->x_q32_m = c->x0_q32_m + (int64_t)horner6(c->pos[0], t) * ((int64_t)1 << c->pos_shl[0]);
    ref->y_q32_m = c->y0_q32_m + (int64_t)horner6(c->pos[1], t) * ((int64_t)1 << c->pos_shl[1]);
    ref->psi = m.psi;
    ref->vx_q24_m_s = m.vx_q24_m_s;
    ref->vy_q24_m_s = m.vy_q24_m_s;
    ref->omega_q24_rad_s = m.omega_q24_rad_s;
    ref->ax_q20_m_s2 = m.ax_q20_m_s2;
    ref->ay_q20_m_s2 = m.ay_q20_m_s2;
    ref->alpha_q20_rad_s2 = m.alpha_q20_rad_s2;
}

MEC_SETUP_FN void mec_traj_eval(const mec_traj_t *traj, mec_traj_ref_t *ref)
{
    const mec_traj_coef_t *c = active(traj);
    tpoint_t t;
    eval_point(c, traj->elapsed_us, &t);
    eval_full(c, &t, ref);
}

void mec_traj_eval_motion(const mec_traj_t *traj, mec_traj_motion_t *motion)
{
    const mec_traj_coef_t *c = active(traj);
    tpoint_t t;
    eval_point(c, traj->elapsed_us, &t);
    eval_motion(c, &t, motion);
}

MEC_SETUP_FN mec_status_t mec_traj_eval_at(const mec_traj_t *traj, uint32_t index, uint32_t elapsed_us, mec_traj_ref_t *ref)
{
    const mec_traj_coef_t *c;
    mec_traj_coef_t tmp;
    if ((traj == NULL) || (ref == NULL)) {
        return MEC_ERR_NULL;
    }
    if ((index > traj->index) || (index > traj->count)) {
        return MEC_ERR_ARG;
    }
    if (index == traj->index) {
        c = active(traj);
    } else if (traj->cache != NULL) {
        c = &traj->cache[index];
    } else {
        /* a segment already left: its coefficients are recomputed from the (unchanged) buffer,
         * exactly as when it became active */
        const mec_traj_point_t *from = (index == 0u) ? &traj->first : &traj->segs[index - 1u].end;
        if (mec_traj_segment_check(from, &traj->segs[index], &tmp) != MEC_OK) {
            return MEC_ERR_STATE;
        }
        c = &tmp;
    }
    if ((c->duration_us != 0u) && (elapsed_us > c->duration_us)) {
        return MEC_ERR_ARG;
    }
    {
        tpoint_t t;
        eval_point(c, elapsed_us, &t);
        eval_full(c, &t, ref);
    }
    return MEC_OK;
}
