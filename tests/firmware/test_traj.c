/*
 * test_traj.c - trajectory segments against a double-precision reference that solves the
 * 6x6 boundary-value system of each quintic by Gaussian elimination (not the closed form the
 * core uses), plus continuity, time keeping, the end hold and every refusal.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec_traj.h"

static const double PI = 3.14159265358979323846;

/* Quintic p(t) = sum c_j t^j on [0, T] with p, p', p'' given at both ends. */
static void ref_quintic(double T, const double b[6], double c[6])
{
    double m[6][7];
    int i, j, k;
    for (i = 0; i < 6; ++i)
        for (j = 0; j < 7; ++j) m[i][j] = 0;
    for (j = 0; j < 6; ++j) {
        m[0][j] = (j == 0) ? 1 : 0;
        m[1][j] = (j == 1) ? 1 : 0;
        m[2][j] = (j == 2) ? 2 : 0;
        m[3][j] = pow(T, j);
        m[4][j] = (j >= 1) ? j * pow(T, j - 1) : 0;
        m[5][j] = (j >= 2) ? j * (j - 1) * pow(T, j - 2) : 0;
    }
    for (i = 0; i < 6; ++i) m[i][6] = b[i];
    for (k = 0; k < 6; ++k) {
        int piv = k;
        for (i = k + 1; i < 6; ++i)
            if (fabs(m[i][k]) > fabs(m[piv][k])) piv = i;
        for (j = 0; j < 7; ++j) {
            const double tmp = m[k][j];
            m[k][j] = m[piv][j];
            m[piv][j] = tmp;
        }
        for (i = 0; i < 6; ++i) {
            if (i == k) continue;
            {
                const double f = m[i][k] / m[k][k];
                for (j = k; j < 7; ++j) m[i][j] -= f * m[k][j];
            }
        }
    }
    for (i = 0; i < 6; ++i) c[i] = m[i][6] / m[i][i];
}

static void ref_eval(const double c[6], double t, double out[3])
{
    int j;
    out[0] = out[1] = out[2] = 0;
    for (j = 0; j < 6; ++j) {
        out[0] += c[j] * pow(t, j);
        if (j >= 1) out[1] += j * c[j] * pow(t, j - 1);
        if (j >= 2) out[2] += j * (j - 1) * c[j] * pow(t, j - 2);
    }
}

static void axis_of(const mec_traj_point_t *p, int axis, double v[3])
{
    const double s = 1e-6;
    if (axis == 0) {
        v[0] = p->x_um * s; v[1] = p->vx_um_s * s; v[2] = p->ax_um_s2 * s;
    } else if (axis == 1) {
        v[0] = p->y_um * s; v[1] = p->vy_um_s * s; v[2] = p->ay_um_s2 * s;
    } else {
        v[0] = p->psi_urad * s; v[1] = p->omega_urad_s * s; v[2] = p->alpha_urad_s2 * s;
    }
}

static uint64_t rng = 88172645463325252u;
static int32_t rnd(int32_t lim)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (int32_t)((int64_t)(rng % (2u * (uint64_t)lim + 1u)) - lim);
}

/* psi difference in radians between a binary angle and an unwrapped reference */
static double psi_err(mec_bangle_t got, double want)
{
    const double g = (double)got * (2.0 * PI / 4294967296.0);
    double d = fmod(g - want, 2.0 * PI);
    if (d > PI) d -= 2.0 * PI;
    if (d < -PI) d += 2.0 * PI;
    return fabs(d);
}

static void check_ref_against(const mec_traj_ref_t *r, double ref[3][3], const char *where)
{
    const double ex = fabs((double)r->x_q32_m / 4294967296.0 - ref[0][0]);
    const double ey = fabs((double)r->y_q32_m / 4294967296.0 - ref[1][0]);
    const double ep = psi_err(r->psi, ref[2][0]);
    const double ev = fmax(fabs(r->vx_q24_m_s / 16777216.0 - ref[0][1]), fabs(r->vy_q24_m_s / 16777216.0 - ref[1][1]));
    const double ew = fabs(r->omega_q24_rad_s / 16777216.0 - ref[2][1]);
    const double ea = fmax(fabs(r->ax_q20_m_s2 / 1048576.0 - ref[0][2]), fabs(r->ay_q20_m_s2 / 1048576.0 - ref[1][2]));
    const double eal = fabs(r->alpha_q20_rad_s2 / 1048576.0 - ref[2][2]);
    /* position 2 um, heading 1e-7 rad, velocity 1e-6, acceleration 1e-5 */
    if (!(ex < 2e-6 && ey < 2e-6 && ep < 1e-7 && ev < 1e-6 && ew < 1e-6 && ea < 1e-5 && eal < 1e-5)) {
        print_error("%s: ex %g ey %g epsi %g ev %g ew %g ea %g ealpha %g\n", where, ex, ey, ep, ev, ew, ea, eal);
        fail();
    }
}

/* a and b give the same reference now, byte for byte (padding zeroed on both sides). */
static void assert_same_ref(const mec_traj_t *a, const mec_traj_t *b)
{
    mec_traj_ref_t ra;
    mec_traj_ref_t rb;
    memset(&ra, 0, sizeof ra);
    memset(&rb, 0, sizeof rb);
    mec_traj_eval(a, &ra);
    mec_traj_eval(b, &rb);
    assert_memory_equal(&ra, &rb, sizeof ra);
}

/* Random multi-segment trajectories, evaluated tick by tick against the reference. */
static void test_against_reference(void **state)
{
    enum { NSEG = 6 };
    mec_traj_segment_t segs[NSEG];
    mec_traj_point_t start;
    mec_traj_t tr;
    int trial;
    (void)state;
    for (trial = 0; trial < 20; ++trial) {
        double coef[NSEG][3][6];
        uint64_t t_start[NSEG + 1];
        int s, a;
        uint64_t t;
        const mec_traj_point_t *from = &start;
        /* smooth random motion per axis, p(t) = p0 + v t + A sin(w t + ph), sampled at the
         * segment boundaries: body speed up to 3 m/s and yaw rate up to 10 rad/s */
        double p0[3], vv[3], amp[3], w[3], ph[3];
        double tb = 0;
        for (a = 0; a < 3; ++a) {
            p0[a] = (a < 2) ? rnd(1000000000) * 1e-6 : rnd(1000000000) * 1e-6;
            vv[a] = (a < 2) ? rnd(1000000) * 1e-6 : rnd(4000000) * 1e-6;
            w[a] = 0.5 + (rnd(1000) + 1000) * 1e-3;
            amp[a] = ((a < 2) ? 1.0 : 3.0) / w[a];
            ph[a] = rnd(3141) * 1e-3;
        }
#define SAMPLE(pt, tt) do { \
            double st[3][3]; int ax_; \
            for (ax_ = 0; ax_ < 3; ++ax_) { \
                st[ax_][0] = p0[ax_] + vv[ax_] * (tt) + amp[ax_] * sin(w[ax_] * (tt) + ph[ax_]); \
                st[ax_][1] = vv[ax_] + amp[ax_] * w[ax_] * cos(w[ax_] * (tt) + ph[ax_]); \
                st[ax_][2] = -amp[ax_] * w[ax_] * w[ax_] * sin(w[ax_] * (tt) + ph[ax_]); } \
            (pt)->x_um = (int32_t)lround(st[0][0] * 1e6); (pt)->vx_um_s = (int32_t)lround(st[0][1] * 1e6); \
            (pt)->ax_um_s2 = (int32_t)lround(st[0][2] * 1e6); \
            (pt)->y_um = (int32_t)lround(st[1][0] * 1e6); (pt)->vy_um_s = (int32_t)lround(st[1][1] * 1e6); \
            (pt)->ay_um_s2 = (int32_t)lround(st[1][2] * 1e6); \
            (pt)->psi_urad = (int32_t)lround(st[2][0] * 1e6); (pt)->omega_urad_s = (int32_t)lround(st[2][1] * 1e6); \
            (pt)->alpha_urad_s2 = (int32_t)lround(st[2][2] * 1e6); } while (0)
        SAMPLE(&start, 0.0);
        t_start[0] = 0;
        for (s = 0; s < NSEG; ++s) {
            mec_traj_point_t *e = &segs[s].end;
            segs[s].duration_us = (uint32_t)(1000 + (rnd(1000000) + 1000000) % 1500000);
            tb += segs[s].duration_us * 1e-6;
            SAMPLE(e, tb);
            for (a = 0; a < 3; ++a) {
                double b0[3], b1[3], b[6];
                axis_of(from, a, b0);
                axis_of(e, a, b1);
                b[0] = b0[0]; b[1] = b0[1]; b[2] = b0[2]; b[3] = b1[0]; b[4] = b1[1]; b[5] = b1[2];
                ref_quintic(segs[s].duration_us * 1e-6, b, coef[s][a]);
            }
            t_start[s + 1] = t_start[s] + segs[s].duration_us;
            from = e;
        }
#undef SAMPLE
        assert_int_equal(mec_traj_load(&tr, &start, segs, NSEG, NULL), MEC_OK);
        s = 0;
        for (t = 0; t <= t_start[NSEG] + 5000u; t += 997u) {
            mec_traj_ref_t r;
            double ref[3][3];
            mec_traj_eval(&tr, &r);
            if (t >= t_start[NSEG]) {
                /* hold: final position, no motion */
                double fin[3];
                assert_int_equal(mec_traj_finished(&tr), 1);
                for (a = 0; a < 3; ++a) {
                    axis_of(&segs[NSEG - 1].end, a, fin);
                    ref[a][0] = fin[0];
                    ref[a][1] = 0;
                    ref[a][2] = 0;
                }
            } else {
                while (t >= t_start[s + 1]) ++s;
                for (a = 0; a < 3; ++a) ref_eval(coef[s][a], (double)(t - t_start[s]) * 1e-6, ref[a]);
            }
            check_ref_against(&r, ref, "tick");
            (void)mec_traj_advance(&tr, 997u);
        }
    }
}

/* Segment ends: the state at the end of each segment is its end state, to the resolution. */
static void test_end_states_and_seek(void **state)
{
    mec_traj_segment_t segs[3];
    mec_traj_point_t start;
    mec_traj_t a;
    mec_traj_t b;
    uint64_t t = 0;
    int s;
    (void)state;
    memset(&start, 0, sizeof start);
    memset(segs, 0, sizeof segs);
    start.psi_urad = -3000000;
    segs[0].duration_us = 2000000;
    segs[0].end.x_um = 1500000;
    segs[0].end.vx_um_s = 1000000;
    start.omega_urad_s = 6000000;
    segs[0].end.psi_urad = 15000000; /* almost three turns in one segment */
    segs[0].end.omega_urad_s = 9000000;
    segs[1].duration_us = 1000;      /* the shortest segment */
    segs[1].end.x_um = 1501000;
    segs[1].end.vx_um_s = 1000000;
    segs[1].end.psi_urad = 15009000;
    segs[1].end.omega_urad_s = 9000000;
    segs[2].duration_us = 3000000;
    segs[2].end.x_um = 2000000;
    segs[2].end.y_um = -400000;
    segs[2].end.psi_urad = 15009000 + 13500000;
    assert_int_equal(mec_traj_load(&a, &start, segs, 3, NULL), MEC_OK);
    for (s = 0; s < 3; ++s) {
        mec_traj_ref_t r;
        double ref[3][3];
        int ax;
        t += segs[s].duration_us;
        b = a;
        mec_traj_seek(&b, t - 1u);
        (void)mec_traj_advance(&b, 1u);
        mec_traj_eval(&b, &r);
        for (ax = 0; ax < 3; ++ax) axis_of(&segs[s].end, ax, ref[ax]);
        if (s == 2) {
            ref[0][1] = ref[1][1] = ref[2][1] = 0;
        }
        check_ref_against(&r, ref, "segment end");
    }
    /* seek and tick-by-tick advance reach bit-identical states */
    b = a;
    mec_traj_seek(&b, 1234567u);
    for (t = 0; t < 1234567u; t += 1000u) {
        (void)mec_traj_advance(&a, (t + 1000u <= 1234567u) ? 1000u : (uint32_t)(1234567u - t));
    }
    assert_same_ref(&a, &b);
    assert_int_equal(a.time_us, 1234567u);
    assert_int_equal(a.index, 0u);
    assert_int_equal(b.index, 0u);
    assert_int_equal(b.elapsed_us, 1234567u);
    /* one advance longer than several segments carries over */
    mec_traj_seek(&b, 0);
    assert_int_equal(mec_traj_advance(&b, 2001500u), 0u);
    assert_int_equal(b.index, 2u);
    assert_int_equal(b.elapsed_us, 500u);
    assert_int_equal(mec_traj_advance(&b, 4000000u), 1u);
    assert_int_equal(mec_traj_finished(&b), 1u);
}

/* ---- the evaluation arithmetic against a plain 64-bit reference -------------------------- */

static uint32_t ref_bit_length(uint32_t v)
{
    uint32_t n = 0;
    while (v != 0u) {
        ++n;
        v >>= 1;
    }
    return n;
}

/* tau in Q30 as round(elapsed 2^(30 + b) / T / 2^b), b = bit length of T, clamped below 1:
 * the closed form with the multiplier rounded once, independent of how the core forms it */
static uint32_t ref_tau(uint32_t duration_us, uint32_t elapsed_us)
{
    const uint32_t b = ref_bit_length(duration_us);
    const uint64_t mul = (((uint64_t)1 << (30u + b)) + duration_us / 2u) / duration_us;
    uint64_t tau = ((uint64_t)elapsed_us * mul + ((uint64_t)1 << (b - 1u))) >> b;
    if (tau >= ((uint64_t)1 << 30)) tau = ((uint64_t)1 << 30) - 1u;
    return (uint32_t)tau;
}

/* the high word of e 2^32 + 2^31 + acc v, modulo 2^64 */
static int32_t ref_step(int32_t e, int32_t acc, int32_t v)
{
    const uint64_t t = ((uint64_t)(uint32_t)e << 32) + 0x80000000u + (uint64_t)((int64_t)acc * v);
    const uint32_t hi = (uint32_t)(t >> 32);
    return (hi >= 0x80000000u) ? -(int32_t)(0xFFFFFFFFu - hi) - 1 : (int32_t)hi;
}

static int32_t ref_horner(const int32_t *e, int n, int32_t v)
{
    int32_t acc = e[n - 1];
    int j;
    for (j = n - 2; j >= 0; --j) acc = ref_step(e[j], acc, v);
    return acc;
}

/* round(x / 2^n), ties up, by floor division of x + 2^(n-1) */
static int32_t ref_round(int32_t x, uint32_t n)
{
    const int64_t y = (int64_t)x + ((n > 0u) ? ((int64_t)1 << (n - 1u)) : 0);
    const int64_t d = (int64_t)1 << n;
    return (int32_t)((y >= 0) ? y / d : -((-y + d - 1) / d));
}

/* floor(x / 2^n) */
static int32_t ref_floor(int32_t x, uint32_t n)
{
    const int64_t d = (int64_t)1 << n;
    return (int32_t)((x >= 0) ? (int64_t)x / d : -((-(int64_t)x + d - 1) / d));
}

/* an output from its polynomial's value: a floor when the rounding half is in the constant term */
static int32_t ref_out(const mec_traj_coef_t *c, int32_t x, uint32_t n)
{
    return (c->rounded != 0u) ? ref_floor(x, n) : ref_round(x, n);
}

/* The reference of coefficients c at elapsed_us, from c's fields and the duration alone. */
static void ref_eval_coef(const mec_traj_coef_t *c, uint32_t duration_us, uint32_t elapsed_us, mec_traj_ref_t *r)
{
    const uint32_t tau = (duration_us == 0u) ? 0u : ref_tau(duration_us, elapsed_us);
    const int32_t v = (int32_t)((int64_t)tau * 4 - 2147483648);
    memset(r, 0, sizeof *r);
    r->x_q32_m = c->x0_q32_m + (int64_t)ref_horner(c->pos[0], 6, v) * ((int64_t)1 << c->pos_shl[0]);
    r->y_q32_m = c->y0_q32_m + (int64_t)ref_horner(c->pos[1], 6, v) * ((int64_t)1 << c->pos_shl[1]);
    r->psi = c->psi0 + (uint32_t)((uint64_t)(int64_t)ref_horner(c->pos[2], 6, v) << c->pos_shl[2]);
    r->vx_q24_m_s = ref_out(c, ref_horner(c->vel[0], 5, v), c->vel_shr[0]);
    r->vy_q24_m_s = ref_out(c, ref_horner(c->vel[1], 5, v), c->vel_shr[1]);
    r->omega_q24_rad_s = ref_out(c, ref_horner(c->vel[2], 5, v), c->vel_shr[2]);
    r->ax_q20_m_s2 = ref_out(c, ref_horner(c->acc[0], 4, v), c->acc_shr[0]);
    r->ay_q20_m_s2 = ref_out(c, ref_horner(c->acc[1], 4, v), c->acc_shr[1]);
    r->alpha_q20_rad_s2 = ref_out(c, ref_horner(c->acc[2], 4, v), c->acc_shr[2]);
}

/* the bound under which a folded rounding half gives the unfolded outputs (mec_traj.c):
 * 2 |e_0 - R| + |e_1| + ... + 2 + 2R <= 2^32 with e_0 - R the unfolded constant term */
static int ref_poly_fold_fits(const int32_t *e, int len, uint32_t n)
{
    const int64_t r = (n > 0u) ? ((int64_t)1 << (n - 1u)) : 0;
    int64_t b = 2 + 2 * r;
    int j;
    for (j = 0; j < len; ++j) {
        const int64_t x = (j == 0) ? (int64_t)e[0] - r : (int64_t)e[j];
        b += ((j == 0) ? 2 : 1) * ((x < 0) ? -x : x);
    }
    return b <= ((int64_t)1 << 32);
}

static int ref_fold_fits(const mec_traj_coef_t *c)
{
    int a;
    for (a = 0; a < 3; ++a) {
        if (!ref_poly_fold_fits(c->vel[a], 5, c->vel_shr[a]) || !ref_poly_fold_fits(c->acc[a], 4, c->acc_shr[a])) {
            return 0;
        }
    }
    return 1;
}

static void assert_ref_equal(const mec_traj_ref_t *a, const mec_traj_ref_t *b)
{
    assert_int_equal(a->x_q32_m, b->x_q32_m);
    assert_int_equal(a->y_q32_m, b->y_q32_m);
    assert_int_equal(a->psi, b->psi);
    assert_int_equal(a->vx_q24_m_s, b->vx_q24_m_s);
    assert_int_equal(a->vy_q24_m_s, b->vy_q24_m_s);
    assert_int_equal(a->omega_q24_rad_s, b->omega_q24_rad_s);
    assert_int_equal(a->ax_q20_m_s2, b->ax_q20_m_s2);
    assert_int_equal(a->ay_q20_m_s2, b->ay_q20_m_s2);
    assert_int_equal(a->alpha_q20_rad_s2, b->alpha_q20_rad_s2);
}

/* eval_at, eval and eval_motion at elapsed_us of the active segment against the reference */
static void check_eval_at(mec_traj_t *tr, uint32_t elapsed_us)
{
    const mec_traj_coef_t *c = (tr->cache != NULL && tr->index < tr->count) ? &tr->cache[tr->index] : &tr->coef;
    mec_traj_ref_t got;
    mec_traj_ref_t want;
    memset(&got, 0, sizeof got);
    ref_eval_coef(c, c->duration_us, elapsed_us, &want);
    assert_int_equal(mec_traj_eval_at(tr, tr->index, elapsed_us, &got), MEC_OK);
    assert_ref_equal(&got, &want);
    if ((c->rounded != 0u) && ref_fold_fits(c)) {
        /* the same outputs as the unfolded constant terms rounded by their shifts */
        mec_traj_coef_t u = *c;
        mec_traj_ref_t plain;
        int a;
        for (a = 0; a < 3; ++a) {
            u.vel[a][0] -= (c->vel_shr[a] > 0u) ? (int32_t)(1u << (c->vel_shr[a] - 1u)) : 0;
            u.acc[a][0] -= (c->acc_shr[a] > 0u) ? (int32_t)(1u << (c->acc_shr[a] - 1u)) : 0;
        }
        u.rounded = 0u;
        ref_eval_coef(&u, c->duration_us, elapsed_us, &plain);
        assert_ref_equal(&got, &plain);
    }
    if ((c->duration_us == 0u) || (elapsed_us < c->duration_us)) {
        const uint32_t keep = tr->elapsed_us;
        mec_traj_motion_t m;
        tr->elapsed_us = elapsed_us;
        mec_traj_eval(tr, &got);
        assert_ref_equal(&got, &want);
        mec_traj_eval_motion(tr, &m);
        assert_int_equal(m.psi, want.psi);
        assert_int_equal(m.vx_q24_m_s, want.vx_q24_m_s);
        assert_int_equal(m.vy_q24_m_s, want.vy_q24_m_s);
        assert_int_equal(m.omega_q24_rad_s, want.omega_q24_rad_s);
        assert_int_equal(m.ax_q20_m_s2, want.ax_q20_m_s2);
        assert_int_equal(m.ay_q20_m_s2, want.ay_q20_m_s2);
        assert_int_equal(m.alpha_q20_rad_s2, want.alpha_q20_rad_s2);
        tr->elapsed_us = keep;
    }
}

/*
 * The durations at the edges of the time scaling (the shortest and longest, and both sides of
 * every power of two that changes the shift), each evaluated at its start, one microsecond in,
 * the middle, one microsecond before the end and at the end (eval_at only), with the
 * coefficients the segment check gave and then with extreme ones: sums of magnitudes at the
 * largest the check allows (2^31 - 7), each with every shift of its range (the extreme
 * fractional bits), so that every form of the Horner step and of the output rounding runs at
 * its bounds. The time keeping: the active duration, a step to one microsecond before a
 * segment's end and one onto it.
 */
static void test_eval_edges(void **state)
{
    static const uint32_t durations[] = {1000u, 1023u, 1024u, 1025u, 65535u, 65536u, 65537u,
                                         33554431u, 33554432u, 67108863u, 67108864u, 100000000u};
    enum { NSEG = sizeof durations / sizeof durations[0] };
    mec_traj_segment_t segs[NSEG];
    mec_traj_coef_t cache[NSEG];
    mec_traj_point_t start;
    mec_traj_t tr;
    mec_traj_t un;
    uint32_t s;
    (void)state;
    memset(&start, 0, sizeof start);
    memset(segs, 0, sizeof segs);
    start.x_um = -1500000000;
    start.psi_urad = 123456;
    for (s = 0; s < NSEG; ++s) {
        /* rest to rest, a millimetre per second in x, y and a milliradian per second in psi */
        const int32_t d = (int32_t)(durations[s] / 1000u);
        const mec_traj_point_t *from = (s == 0u) ? &start : &segs[s - 1u].end;
        segs[s].duration_us = durations[s];
        segs[s].end.x_um = from->x_um + d;
        segs[s].end.y_um = from->y_um + ((s % 2u) ? d : -d);
        segs[s].end.psi_urad = from->psi_urad - d;
    }
    assert_int_equal(mec_traj_load_cached(&tr, &start, segs, NSEG, cache, NULL), MEC_OK);
    assert_int_equal(mec_traj_load(&un, &start, segs, NSEG, NULL), MEC_OK);
    for (s = 0; s < NSEG; ++s) {
        const uint32_t t = durations[s];
        const uint32_t at[5] = {0u, 1u, t / 2u, t - 1u, t};
        const uint32_t b = ref_bit_length(t);
        mec_traj_coef_t keep;
        int k, trial;
        assert_int_equal(tr.index, s);
        assert_int_equal(tr.seg_duration_us, t);
        assert_int_equal(un.seg_duration_us, t);
        assert_int_equal(cache[s].tau_shl, 32u - b);
        assert_int_equal(cache[s].tau_mul, (uint32_t)((((uint64_t)1 << (30u + b)) + t / 2u) / t));
        for (k = 0; k < 5; ++k) {
            check_eval_at(&tr, at[k]);
            check_eval_at(&un, at[k]);
        }
        /* extreme coefficients in the cache entry, restored afterwards */
        keep = cache[s];
        for (trial = 0; trial < 40; ++trial) {
            int a, j;
            for (a = 0; a < 3; ++a) {
                int32_t *polys[3] = {cache[s].pos[a], cache[s].vel[a], cache[s].acc[a]};
                const int len[3] = {6, 5, 4};
                const uint32_t shmax[3] = {(a == 2) ? 32u - MEC_TRAJ_FRAC_PSI_MIN : 32u - MEC_TRAJ_FRAC_POS_MIN,
                                           MEC_TRAJ_FRAC_VEL_MAX - 24u, MEC_TRAJ_FRAC_ACC_MAX - 20u};
                uint32_t *shifts[3] = {&cache[s].pos_shl[a], &cache[s].vel_shr[a], &cache[s].acc_shr[a]};
                int p;
                for (p = 0; p < 3; ++p) {
                    /* one coefficient takes what is left of 2^31 - 7, the others random */
                    const int big = trial % len[p];
                    int64_t left = 2147483641;
                    for (j = 0; j < len[p]; ++j) {
                        if (j != big) {
                            polys[p][j] = (trial % 4 == 0) ? 0 : rnd((int32_t)(left / (len[p] + 1)));
                            left -= (polys[p][j] < 0) ? -(int64_t)polys[p][j] : polys[p][j];
                        }
                    }
                    polys[p][big] = ((trial / 2) % 2) ? -(int32_t)left : (int32_t)left;
                    *shifts[p] = (uint32_t)trial % (shmax[p] + 1u);
                }
            }
            /* both forms of the output (the value's sums stay below 2^31 either way) */
            cache[s].rounded = (uint16_t)((trial / 3) % 2);
            for (k = 0; k < 5; ++k) check_eval_at(&tr, at[k]);
            for (k = 0; k < 8; ++k) check_eval_at(&tr, (uint32_t)rnd((int32_t)(t / 2u)) + t / 2u);
        }
        cache[s] = keep;
        /* to one microsecond before the end, then onto it: the next segment at 0 */
        assert_int_equal(mec_traj_advance(&tr, t - 1u - tr.elapsed_us), 0u);
        assert_int_equal(tr.index, s);
        assert_int_equal(tr.elapsed_us, t - 1u);
        assert_int_equal(mec_traj_advance(&tr, 0u), 0u);
        assert_int_equal(tr.elapsed_us, t - 1u);
        assert_int_equal(mec_traj_advance(&tr, 1u), (s + 1u == NSEG) ? 1u : 0u);
        assert_int_equal(tr.elapsed_us, 0u);
        assert_int_equal(tr.index, s + 1u);
        mec_traj_seek(&un, tr.time_us);
        assert_int_equal(un.index, tr.index);
        assert_int_equal(un.elapsed_us, 0u);
        assert_same_ref(&tr, &un);
    }
    /* finished: the hold state, evaluated at any time */
    assert_int_equal(tr.seg_duration_us, 0u);
    assert_int_equal(un.seg_duration_us, 0u);
    check_eval_at(&tr, 0u);
    check_eval_at(&tr, 0xFFFFFFFFu);
    assert_int_equal(mec_traj_advance(&tr, 0xFFFFFFFFu), 1u);
    assert_int_equal(tr.elapsed_us, 0u);
    /* one step over every segment from the start lands in the hold state */
    mec_traj_seek(&un, 0u);
    assert_int_equal(un.seg_duration_us, durations[0]);
    assert_int_equal(mec_traj_advance(&un, 0xFFFFFFFFu), 1u);
    assert_int_equal(mec_traj_finished(&un), 1u);
    assert_int_equal(un.seg_duration_us, 0u);
}

/* A constant in wire units (1e-6) as the segment check forms it: rounded (ties up) at fmax
 * fractional bits, then rounded again to frac. */
static int64_t ref_coef_q(int64_t wire, uint32_t fmax, uint32_t frac)
{
    const int64_t num = wire * ((int64_t)1 << fmax);
    const int64_t q = (num >= 0) ? (num + 500000) / 1000000 : -((-num + 499999) / 1000000);
    const uint32_t drop = fmax - frac;
    const int64_t d = (int64_t)1 << drop;
    const int64_t y = q + ((drop > 0u) ? d / 2 : 0);
    return (y >= 0) ? y / d : -((-y + d - 1) / d);
}

/*
 * The rounding half folded into the constant terms: real segments at the edges of the velocity
 * and acceleration formats (where the value comes closest to 2^31 in its format) fold, and
 * give the outputs of the unfolded terms; coefficients exactly at the bound of the fold
 * (2 |e_0| + |e_1| + ... + 2 + 2R = 2^32, the value largest where it is evaluated) give them
 * too, for every shift; one beyond it would not, which is why such a segment keeps the
 * rounding in the evaluation (rounded = 0).
 */
static void test_fold_edges(void **state)
{
    static const int32_t speeds[] = {1999999, 2000000, 3999999, 4000000, 7999999, 8000000,
                                     15999999, 16000000, 20000000};
    static const int32_t accels[] = {7999999, 8000000, 15999999, 16000000, 31999999, 32000000,
                                     63999999, 64000000, 100000000};
    mec_traj_point_t start;
    mec_traj_segment_t seg;
    mec_traj_coef_t cache[1];
    mec_traj_t tr;
    size_t i;
    uint32_t n, k;
    (void)state;
    for (i = 0; i < sizeof speeds / sizeof speeds[0]; ++i) {
        /* constant velocity for 1 s: the value at the top of its format */
        memset(&start, 0, sizeof start);
        memset(&seg, 0, sizeof seg);
        start.vx_um_s = start.omega_urad_s = seg.end.vx_um_s = seg.end.omega_urad_s = speeds[i];
        start.vy_um_s = seg.end.vy_um_s = -speeds[i];
        seg.duration_us = 1000000u;
        seg.end.x_um = seg.end.psi_urad = speeds[i];
        seg.end.y_um = -speeds[i];
        assert_int_equal(mec_traj_load_cached(&tr, &start, &seg, 1, cache, NULL), MEC_OK);
        assert_int_equal(cache[0].rounded, 1u);
        {
            /* constant: the rounded value plus the half, exactly (x in m/s, psi in rad/s) */
            int a, j;
            for (a = 0; a < 3; ++a) {
                const uint32_t sh = cache[0].vel_shr[a];
                const int64_t q = ref_coef_q((a == 1) ? -speeds[i] : speeds[i], MEC_TRAJ_FRAC_VEL_MAX, 24u + sh);
                assert_int_equal(cache[0].vel[a][0], q + ((sh > 0u) ? ((int64_t)1 << (sh - 1u)) : 0));
                for (j = 1; j < 5; ++j) assert_int_equal(cache[0].vel[a][j], 0);
            }
        }
        for (k = 0; k <= 8u; ++k) check_eval_at(&tr, k * 125000u);
        /* constant acceleration from rest for 0.5 s */
        memset(&start, 0, sizeof start);
        memset(&seg, 0, sizeof seg);
        start.ax_um_s2 = seg.end.ax_um_s2 = accels[i];
        start.ay_um_s2 = seg.end.ay_um_s2 = -accels[i];
        start.alpha_urad_s2 = seg.end.alpha_urad_s2 = accels[i];
        seg.duration_us = 200000u;
        seg.end.vx_um_s = seg.end.omega_urad_s = accels[i] / 5;
        seg.end.vy_um_s = -accels[i] / 5;
        seg.end.x_um = seg.end.psi_urad = accels[i] / 50;
        seg.end.y_um = -accels[i] / 50;
        assert_int_equal(mec_traj_load_cached(&tr, &start, &seg, 1, cache, NULL), MEC_OK);
        assert_int_equal(cache[0].rounded, 1u);
        if (accels[i] % 50 == 0) { /* the end state exact: a constant acceleration */
            int a, j;
            for (a = 0; a < 3; ++a) {
                const uint32_t sh = cache[0].acc_shr[a];
                const int64_t q = ref_coef_q((a == 1) ? -accels[i] : accels[i], MEC_TRAJ_FRAC_ACC_MAX, 20u + sh);
                assert_int_equal(cache[0].acc[a][0], q + ((sh > 0u) ? ((int64_t)1 << (sh - 1u)) : 0));
                for (j = 1; j < 4; ++j) assert_int_equal(cache[0].acc[a][j], 0);
            }
        }
        for (k = 0; k <= 8u; ++k) check_eval_at(&tr, k * 25000u);
    }
    /* at the bound, every shift, both signs: e_0 and e_1 only, the value largest at v = -1/2
     * (elapsed 0) or v = 1/2 - 2^-32 (the end) */
    memset(&start, 0, sizeof start);
    memset(&seg, 0, sizeof seg);
    seg.duration_us = 1000u;
    assert_int_equal(mec_traj_load_cached(&tr, &start, &seg, 1, cache, NULL), MEC_OK);
    for (n = 0; n <= 8u; ++n) {
        const int64_t r = (n > 0u) ? ((int64_t)1 << (n - 1u)) : 0;
        int sign;
        for (sign = -1; sign <= 1; sign += 2) {
            const int64_t e1 = 1000 + 2 * (int64_t)n; /* even: the bound is met exactly */
            const int64_t e0 = ((int64_t)1 << 31) - 1 - r - e1 / 2;
            int a;
            memset(cache[0].vel, 0, sizeof cache[0].vel);
            memset(cache[0].acc, 0, sizeof cache[0].acc);
            for (a = 0; a < 3; ++a) {
                cache[0].vel_shr[a] = (n <= 6u) ? n : 6u;
                cache[0].acc_shr[a] = n;
                {
                    const int64_t rv = (cache[0].vel_shr[a] > 0u) ? ((int64_t)1 << (cache[0].vel_shr[a] - 1u)) : 0;
                    const int64_t ev0 = ((int64_t)1 << 31) - 1 - rv - e1 / 2;
                    /* a = 0: largest at the start (e_1 against v = -1/2), else at the end */
                    const int64_t s1 = (a == 0) ? -sign : sign;
                    cache[0].vel[a][0] = (int32_t)(sign * ev0 + rv);
                    cache[0].vel[a][1] = (int32_t)(s1 * e1);
                    cache[0].acc[a][0] = (int32_t)(sign * e0 + r);
                    cache[0].acc[a][1] = (int32_t)(s1 * e1);
                }
            }
            cache[0].rounded = 1u;
            assert_true(ref_fold_fits(&cache[0]));
            check_eval_at(&tr, 0u);
            check_eval_at(&tr, 1u);
            check_eval_at(&tr, 500u);
            check_eval_at(&tr, 999u);
            check_eval_at(&tr, 1000u);
            /* one more in the magnitude of a constant term: beyond the bound */
            cache[0].acc[0][0] += sign;
            assert_false(ref_fold_fits(&cache[0]));
        }
    }
}

/* A coefficient cache changes nothing but the cost: the same references, bit for bit. */
static void test_cached_is_identical(void **state)
{
    mec_traj_segment_t segs[4];
    mec_traj_coef_t cache[4];
    mec_traj_point_t start;
    mec_traj_t a;
    mec_traj_t b;
    uint32_t bad = 99u;
    int s, t;
    (void)state;
    memset(&start, 0, sizeof start);
    memset(segs, 0, sizeof segs);
    start.x_um = 900000000;
    start.psi_urad = -2000000;
    for (s = 0; s < 4; ++s) {
        segs[s].duration_us = 300000u + 70000u * (uint32_t)s;
        segs[s].end.x_um = start.x_um + 200000 * (s + 1);
        segs[s].end.y_um = -150000 * (s + 1);
        segs[s].end.psi_urad = start.psi_urad + 400000 * (s + 1);
        segs[s].end.vx_um_s = (s == 3) ? 0 : 600000;
        segs[s].end.vy_um_s = (s == 3) ? 0 : -400000;
        segs[s].end.omega_urad_s = (s == 3) ? 0 : 1200000;
        segs[s].end.ax_um_s2 = (s % 2) ? 300000 : -300000;
    }
    assert_int_equal(mec_traj_load(&a, &start, segs, 4, NULL), MEC_OK);
    assert_int_equal(mec_traj_load_cached(&b, &start, segs, 4, cache, &bad), MEC_OK);
    for (t = 0; t < 2000; ++t) {
        assert_same_ref(&a, &b);
        assert_int_equal(mec_traj_advance(&a, 1000u), mec_traj_advance(&b, 1000u));
    }
    assert_int_equal(mec_traj_finished(&b), 1u);
    mec_traj_seek(&a, 777777u);
    mec_traj_seek(&b, 777777u);
    assert_same_ref(&a, &b);
    assert_int_equal(mec_traj_load_cached(&b, &start, segs, 4, NULL, &bad), MEC_ERR_NULL);
    segs[2].duration_us = 0u;
    assert_int_equal(mec_traj_load_cached(&b, &start, segs, 4, cache, &bad), MEC_ERR_TRAJ_DURATION);
    assert_int_equal(bad, 2u);
}

static void test_refusals(void **state)
{
    mec_traj_segment_t segs[2];
    mec_traj_point_t start;
    mec_traj_t tr;
    mec_traj_t before;
    uint32_t bad = 99u;
    (void)state;
    memset(&start, 0, sizeof start);
    memset(segs, 0, sizeof segs);
    segs[0].duration_us = 1000000;
    segs[1].duration_us = 1000000;
    segs[1].end.x_um = 1000;
    memset(&tr, 0x5A, sizeof tr);
    before = tr;

    assert_int_equal(mec_traj_load(NULL, &start, segs, 2, &bad), MEC_ERR_NULL);
    assert_int_equal(mec_traj_load(&tr, NULL, segs, 2, &bad), MEC_ERR_NULL);
    assert_int_equal(mec_traj_load(&tr, &start, NULL, 2, &bad), MEC_ERR_NULL);
    assert_int_equal(mec_traj_load(&tr, &start, segs, 0, &bad), MEC_ERR_TRAJ_EMPTY);
    assert_int_equal(mec_traj_segment_check(NULL, &segs[0], NULL), MEC_ERR_NULL);
    assert_int_equal(mec_traj_segment_check(&start, NULL, NULL), MEC_ERR_NULL);

#define REFUSE_AT(idx, stmt, code) do { mec_traj_segment_t s2[2]; memcpy(s2, segs, sizeof s2); stmt; bad = 99u; \
        assert_int_equal(mec_traj_load(&tr, &start, s2, 2, &bad), (code)); assert_int_equal(bad, (idx)); \
        assert_memory_equal(&tr, &before, sizeof tr); } while (0)
    REFUSE_AT(1u, s2[1].duration_us = 0u, MEC_ERR_TRAJ_DURATION);
    REFUSE_AT(0u, s2[0].duration_us = MEC_TRAJ_DURATION_MIN_US - 1u, MEC_ERR_TRAJ_DURATION);
    REFUSE_AT(1u, s2[1].duration_us = MEC_TRAJ_DURATION_MAX_US + 1u, MEC_ERR_TRAJ_DURATION);
    REFUSE_AT(1u, s2[1].duration_us = UINT32_MAX, MEC_ERR_TRAJ_DURATION);
    REFUSE_AT(0u, s2[0].end.x_um = MEC_TRAJ_POS_MAX_UM + 1, MEC_ERR_TRAJ_VALUE);
    REFUSE_AT(1u, s2[1].end.y_um = INT32_MIN, MEC_ERR_TRAJ_VALUE);
    REFUSE_AT(1u, s2[1].end.vx_um_s = MEC_TRAJ_VEL_MAX_UM_S + 1, MEC_ERR_TRAJ_VALUE);
    REFUSE_AT(0u, s2[0].end.omega_urad_s = -MEC_TRAJ_OMEGA_MAX_URAD_S - 1, MEC_ERR_TRAJ_VALUE);
    REFUSE_AT(1u, s2[1].end.ay_um_s2 = MEC_TRAJ_ACC_MAX_UM_S2 + 1, MEC_ERR_TRAJ_VALUE);
    REFUSE_AT(1u, s2[1].end.alpha_urad_s2 = MEC_TRAJ_ALPHA_MAX_URAD_S2 + 1, MEC_ERR_TRAJ_VALUE);
    /* in range value by value, but the segment's polynomial leaves its Q-format: 100 m/s^2
     * at both ends of a 100 s segment is half a million metres of coefficient */
    REFUSE_AT(1u, (s2[1].duration_us = MEC_TRAJ_DURATION_MAX_US, s2[1].end.ax_um_s2 = MEC_TRAJ_ACC_MAX_UM_S2),
              MEC_ERR_TRAJ_VALUE);
    /* 2 km in 1 ms */
    REFUSE_AT(0u, (s2[0].duration_us = 1000u, s2[0].end.x_um = MEC_TRAJ_POS_MAX_UM), MEC_ERR_TRAJ_VALUE);
#undef REFUSE_AT
    start.x_um = MEC_TRAJ_POS_MAX_UM + 1;
    bad = 99u;
    assert_int_equal(mec_traj_load(&tr, &start, segs, 2, &bad), MEC_ERR_TRAJ_VALUE);
    assert_int_equal(bad, 2u);
    assert_memory_equal(&tr, &before, sizeof tr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_against_reference),
        cmocka_unit_test(test_end_states_and_seek),
        cmocka_unit_test(test_refusals),
        cmocka_unit_test(test_cached_is_identical),
        cmocka_unit_test(test_eval_edges),
        cmocka_unit_test(test_fold_edges),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
