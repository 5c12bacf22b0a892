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

static int point_in_range(const mec_traj_point_t *p)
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
static int poly_out(const wide_t *num, const int64_t *k, int n, uint32_t sh, wide_t den, uint32_t fmax,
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
static void centre_poly(wide_t *c, int n)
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
static int axis_coef(int64_t p0, int64_t v0, int64_t a0, int64_t p1, int64_t v1, int64_t a1, int64_t t_us,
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
        return poly_out(c, kpos, 6, pos_sh - 5u, pos_den, 32u, pos_fmin, co->pos[ax], &co->pos_frac[ax]) &&
               poly_out(pv, kone, 5, 29u - 4u, mec_geom_i128_mul_s64(e6, t_us), MEC_TRAJ_FRAC_VEL_MAX,
                        MEC_TRAJ_FRAC_VEL_MIN, co->vel[ax], &co->vel_frac[ax]) &&
               poly_out(pa, kone, 4, 27u - 3u, mec_geom_i128_mul_s64(t_us, t_us), MEC_TRAJ_FRAC_ACC_MAX,
                        MEC_TRAJ_FRAC_ACC_MIN, co->acc[ax], &co->acc_frac[ax]);
    }
}

static uint32_t bit_length(uint32_t v)
{
    uint32_t n = 0u;
    while (v != 0u) {
        ++n;
        v >>= 1;
    }
    return n;
}

static void coef_hold(const mec_traj_point_t *p, mec_traj_coef_t *c);

mec_status_t mec_traj_segment_check(const mec_traj_point_t *from, const mec_traj_segment_t *seg,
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
    /* tau_q30 = elapsed * 2^(30 + b) / T >> b with T < 2^b: the multiplier lies in (2^30, 2^31] */
    c.tau_shift = bit_length(seg->duration_us);
    c.tau_mul = (uint32_t)((((uint64_t)1u << (30u + c.tau_shift)) + (uint64_t)seg->duration_us / 2u) /
                           (uint64_t)seg->duration_us);
    c.duration_us = seg->duration_us;
    if (coef != NULL) {
        *coef = c;
    }
    return MEC_OK;
}

/* The coefficients of "stay at p": start position p, zero offsets, zero velocity. */
static void coef_hold(const mec_traj_point_t *p, mec_traj_coef_t *c)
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
        c->pos_frac[a] = 32u;
        c->vel_frac[a] = MEC_TRAJ_FRAC_VEL_MIN;
        c->acc_frac[a] = MEC_TRAJ_FRAC_ACC_MIN;
    }
    c->tau_mul = 0u;
    c->tau_shift = 0u;
    c->duration_us = 0u;
}

/* ---- loading and time --------------------------------------------------------------------- */

static mec_status_t load(mec_traj_t *traj, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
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
    *traj = t;
    return MEC_OK;
}

mec_status_t mec_traj_load(mec_traj_t *traj, const mec_traj_point_t *start,
                           const mec_traj_segment_t *segs, uint32_t count, uint32_t *bad_index)
{
    return load(traj, start, segs, count, NULL, bad_index);
}

mec_status_t mec_traj_load_cached(mec_traj_t *traj, const mec_traj_point_t *start,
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

uint32_t mec_traj_advance(mec_traj_t *traj, uint32_t dt_us)
{
    uint64_t e;
    if (traj->index >= traj->count) {
        traj->time_us += dt_us;
        return 1u;
    }
    traj->time_us += dt_us;
    e = (uint64_t)traj->elapsed_us + dt_us;
    while (e >= active(traj)->duration_us) {
        e -= active(traj)->duration_us;
        traj->start = traj->segs[traj->index].end;
        traj->index += 1u;
        if (traj->index >= traj->count) {
            traj->index = traj->count;
            coef_hold(&traj->start, &traj->coef);
            traj->elapsed_us = 0u;
            return 1u;
        }
        /* every segment was checked at load, so a failure means the buffer changed: hold */
        if ((traj->cache == NULL) &&
            (mec_traj_segment_check(&traj->start, &traj->segs[traj->index], &traj->coef) != MEC_OK)) {
            traj->index = traj->count;
            coef_hold(&traj->start, &traj->coef);
            traj->elapsed_us = 0u;
            return 1u;
        }
    }
    traj->elapsed_us = (uint32_t)e;
    return 0u;
}

void mec_traj_seek(mec_traj_t *traj, uint64_t time_us)
{
    traj->index = 0u;
    traj->elapsed_us = 0u;
    traj->time_us = 0u;
    traj->start = traj->first;
    if ((traj->count == 0u) ||
        ((traj->cache == NULL) && (mec_traj_segment_check(&traj->first, &traj->segs[0], &traj->coef) != MEC_OK))) {
        traj->index = traj->count;
        coef_hold(&traj->first, &traj->coef);
        return;
    }
    while (time_us > 0u) {
        const uint32_t step = (time_us > 0x40000000u) ? 0x40000000u : (uint32_t)time_us;
        (void)mec_traj_advance(traj, step);
        time_us -= step;
    }
}

/* ---- evaluation --------------------------------------------------------------------------- */

/*
 * One Horner step e + acc v with v in Q32 (|v| <= 1/2): the high word of
 * e 2^32 + 2^31 + acc v, which a Cortex-M3/M4 forms with one SMLAL. The sum of |e| is below
 * 2^31 (checked when the segment is loaded) and |v| <= 1/2, so the result fits int32_t.
 */
static inline int32_t hstep(int32_t e, int32_t acc, int32_t v)
{
#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
    /* Cortex-M4 (DSP extension): SMMLAR is exactly this step, (e 2^32 + acc v + 2^31) >> 32,
     * in one instruction, where the C form needs the rounding constant set again before each
     * SMLAL; the same bits (test_arm_bitexact replays the M4 build against the host) */
    int32_t r;
    __asm__("smmlar %0, %1, %2, %3" : "=r"(r) : "r"(acc), "r"(v), "r"(e));
    return r;
#elif MEC_FIX_MUL_16X16
    /* Without a long multiply (ARMv6-M): only the high word is needed, so the 16-bit limb
     * products are summed into it directly, with the carries out of the low word kept by hand:
     * acc v = ah vh 2^32 + (ah vl + al vh) 2^16 + al vl, and m 2^16 = (m >> 16) 2^32 +
     * (m mod 2^16) 2^16. The same value as below, modulo 2^32. */
    const int32_t ah = mec_ctl_asr16(acc);
    const int32_t vh = mec_ctl_asr16(v);
    const uint32_t al = (uint32_t)acc & 0xFFFFu;
    const uint32_t vl = (uint32_t)v & 0xFFFFu;
    const uint32_t p0 = al * vl;
    const int32_t m1 = ah * (int32_t)vl;
    const int32_t m2 = (int32_t)al * vh;
    const uint32_t lo0 = p0 + 0x80000000u;
    const uint32_t lo1 = lo0 + ((uint32_t)m1 << 16);
    const uint32_t lo2 = lo1 + ((uint32_t)m2 << 16);
    const uint32_t hi = (uint32_t)e + (uint32_t)(ah * vh) + (uint32_t)mec_ctl_asr16(m1) + (uint32_t)mec_ctl_asr16(m2) +
                        ((lo0 < p0) ? 1u : 0u) + ((lo1 < lo0) ? 1u : 0u) + ((lo2 < lo1) ? 1u : 0u);
    return mec_s32_from_u32(hi);
#else
    const uint64_t t = ((uint64_t)(uint32_t)e << 32) + 0x80000000u + (uint64_t)mec_ctl_mul64(acc, v);
    return mec_s32_from_u32((uint32_t)(t >> 32));
#endif
}

static inline int32_t horner6(const int32_t *e, int32_t v)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], hstep(e[3], hstep(e[4], e[5], v), v), v), v), v);
}

static inline int32_t horner5(const int32_t *e, int32_t v)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], hstep(e[3], e[4], v), v), v), v);
}

static inline int32_t horner4(const int32_t *e, int32_t v)
{
    return hstep(e[0], hstep(e[1], hstep(e[2], e[3], v), v), v);
}

/* round(x / 2^n) (ties up), n in [0, 31] */
static inline int32_t rshr_var(int32_t x, uint32_t n)
{
    /* floor(x / 2^n) plus the bit below the cut, bit n - 1 of x (none for n = 0: bit n of
     * 2x is bit n - 1 of x, and bit 0 of 2x is zero). The portable floor shifts only a
     * non-negative value, ~x for negative x. */
#if defined(__GNUC__) && defined(__thumb2__)
    /* ARMv7-M: the floor is one ASR by a register (compilers do not form it from the
     * portable expression below when n is a variable); the same value */
    int32_t fl;
    __asm__("asr %0, %1, %2" : "=r"(fl) : "r"(x), "r"(n));
#else
    const int32_t fl = (x >= 0) ? (int32_t)((uint32_t)x >> n) : ~(int32_t)((uint32_t)~x >> n);
#endif
    return fl + (int32_t)((((uint32_t)x << 1) >> n) & 1u);
}

/* v = tau - 1/2 in Q32 for elapsed_us into the segment of coefficients c */
static int32_t eval_v(const mec_traj_coef_t *c, uint32_t elapsed_us)
{
    uint32_t tau = (uint32_t)(((uint64_t)elapsed_us * c->tau_mul + (((uint64_t)1u << c->tau_shift) >> 1)) >>
                              c->tau_shift);
    if (tau >= (1u << 30)) {
        tau = (1u << 30) - 1u; /* v = 1/2 - 2^-32 at the very end: below the resolution */
    }
    return mec_s32_from_u32(tau * 4u + 0x80000000u);
}

/* heading, velocities and accelerations at v (the per-tick part of the reference) */
static void eval_motion(const mec_traj_coef_t *c, int32_t t, mec_traj_motion_t *m)
{
    /* pos_frac <= 32: the heading offset scales up to 2^32 per turn */
    m->psi = c->psi0 + (mec_bangle_t)(uint64_t)((int64_t)horner6(c->pos[2], t) *
                                                (int64_t)((uint64_t)1u << (32u - c->pos_frac[2])));
    m->vx_q24_m_s = rshr_var(horner5(c->vel[0], t), c->vel_frac[0] - 24u);
    m->vy_q24_m_s = rshr_var(horner5(c->vel[1], t), c->vel_frac[1] - 24u);
    m->omega_q24_rad_s = rshr_var(horner5(c->vel[2], t), c->vel_frac[2] - 24u);
    m->ax_q20_m_s2 = rshr_var(horner4(c->acc[0], t), c->acc_frac[0] - 20u);
    m->ay_q20_m_s2 = rshr_var(horner4(c->acc[1], t), c->acc_frac[1] - 20u);
    m->alpha_q20_rad_s2 = rshr_var(horner4(c->acc[2], t), c->acc_frac[2] - 20u);
}

/* the whole reference at v: positions (Q32 m) and the motion part */
static void eval_full(const mec_traj_coef_t *c, int32_t t, mec_traj_ref_t *ref)
{
    mec_traj_motion_t m;
    eval_motion(c, t, &m);
    /* pos_frac <= 32: the offsets scale up to Q32 (m) */
    ref->x_q32_m = c->x0_q32_m + (int64_t)horner6(c->pos[0], t) * (int64_t)((uint64_t)1u << (32u - c->pos_frac[0]));
    ref->y_q32_m = c->y0_q32_m + (int64_t)horner6(c->pos[1], t) * (int64_t)((uint64_t)1u << (32u - c->pos_frac[1]));
    ref->psi = m.psi;
    ref->vx_q24_m_s = m.vx_q24_m_s;
    ref->vy_q24_m_s = m.vy_q24_m_s;
    ref->omega_q24_rad_s = m.omega_q24_rad_s;
    ref->ax_q20_m_s2 = m.ax_q20_m_s2;
    ref->ay_q20_m_s2 = m.ay_q20_m_s2;
    ref->alpha_q20_rad_s2 = m.alpha_q20_rad_s2;
}

void mec_traj_eval(const mec_traj_t *traj, mec_traj_ref_t *ref)
{
    const mec_traj_coef_t *c = active(traj);
    eval_full(c, eval_v(c, traj->elapsed_us), ref);
}

void mec_traj_eval_motion(const mec_traj_t *traj, mec_traj_motion_t *motion)
{
    const mec_traj_coef_t *c = active(traj);
    eval_motion(c, eval_v(c, traj->elapsed_us), motion);
}

mec_status_t mec_traj_eval_at(const mec_traj_t *traj, uint32_t index, uint32_t elapsed_us, mec_traj_ref_t *ref)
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
    eval_full(c, eval_v(c, elapsed_us), ref);
    return MEC_OK;
}
