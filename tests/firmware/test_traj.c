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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
