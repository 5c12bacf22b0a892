/*
 * test_odometry.c - encoder odometry against a double-precision integration of the same counts.
 *
 * The reference here is written from docs/conventions.md alone: K from the parameters, K^+ by
 * the normal equations, the left null vector n by cofactors, then the same counts integrated in
 * double with the midpoint or the exact arc rule. The fixed-point core shares nothing with it but
 * the parameters.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec_geometry.h"
#include "mecanum/mec_odometry.h"
#include "test_geometry_model.h"

static const double PI = 3.14159265358979323846;
static const double TWO32 = 4294967296.0;

/* ---- double reference ----------------------------------------------------------------- */

typedef struct ref_robot {
    double k[4][3];
    double kinv[3][4];
    double n[4];
    double rad_per_count;
    double period_s;
} ref_robot_t;

static void ref_build(const mec_robot_params_t *p, ref_robot_t *r)
{
    double a[3][3];
    double inv[3][3];
    double det;
    double cof[4];
    double norm = 0.0;
    const double radius = p->wheel_radius_um * 1e-6;
    int i;
    int j;
    int k;
    for (i = 0; i < 4; i++) {
        const double dl = p->roller_angle_mdeg[i] * 1e-3 * PI / 180.0;
        const double ax = p->wheel_x_um[i] * 1e-6;
        const double by = p->wheel_y_um[i] * 1e-6;
        const double ci = ax * cos(dl) + by * sin(dl);
        r->k[i][0] = 1.0 / radius;
        r->k[i][1] = -cos(dl) / sin(dl) / radius;
        r->k[i][2] = -ci / sin(dl) / radius;
    }
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            a[i][j] = 0.0;
            for (k = 0; k < 4; k++) {
                a[i][j] += r->k[k][i] * r->k[k][j];
            }
        }
    }
    det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
          a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
          a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            const int i1 = (j + 1) % 3;
            const int i2 = (j + 2) % 3;
            const int j1 = (i + 1) % 3;
            const int j2 = (i + 2) % 3;
            inv[i][j] = (a[i1][j1] * a[i2][j2] - a[i1][j2] * a[i2][j1]) / det;
        }
    }
    for (i = 0; i < 3; i++) {
        for (k = 0; k < 4; k++) {
            r->kinv[i][k] = 0.0;
            for (j = 0; j < 3; j++) {
                r->kinv[i][k] += inv[i][j] * r->k[k][j];
            }
        }
    }
    /* left null vector: n_i = (-1)^i det(K without row i) */
    for (i = 0; i < 4; i++) {
        double m[3][3];
        int row = 0;
        for (k = 0; k < 4; k++) {
            if (k != i) {
                for (j = 0; j < 3; j++) {
                    m[row][j] = r->k[k][j];
                }
                row++;
            }
        }
        cof[i] = ((i % 2 == 0) ? 1.0 : -1.0) *
                 (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                  m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                  m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]));
        norm += cof[i] * cof[i];
    }
    norm = sqrt(norm);
    for (i = 0; i < 4; i++) {
        r->n[i] = cof[i] / norm;
    }
    for (i = 0; i < 4; i++) {
        if (fabs(r->n[i]) > 1e-12) {
            if (r->n[i] < 0.0) {
                for (k = 0; k < 4; k++) {
                    r->n[k] = -r->n[k];
                }
            }
            break;
        }
    }
    r->rad_per_count = 2.0 * PI / p->encoder_cpr;
    r->period_s = p->control_period_us * 1e-6;
}

typedef struct ref_pose {
    double x;
    double y;
    double psi;
} ref_pose_t;

static void ref_step(const ref_robot_t *r, int exact, const int32_t d[4], ref_pose_t *pose)
{
    double b[3] = {0.0, 0.0, 0.0};
    double f = 1.0;
    double hm;
    int i;
    int k;
    for (i = 0; i < 3; i++) {
        for (k = 0; k < 4; k++) {
            b[i] += r->kinv[i][k] * d[k] * r->rad_per_count;
        }
    }
    hm = pose->psi + 0.5 * b[2];
    if (exact && fabs(b[2]) > 1e-300) {
        f = sin(0.5 * b[2]) / (0.5 * b[2]);
    }
    pose->x += f * (cos(hm) * b[0] - sin(hm) * b[1]);
    pose->y += f * (sin(hm) * b[0] + cos(hm) * b[1]);
    pose->psi += b[2];
}

/* ---- helpers --------------------------------------------------------------------------- */

static uint64_t rng_state = 0x243F6A8885A308D3u;
static double rng_uniform(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717u) >> 11) / 9007199254740992.0;
}

static void setup_robot(mec_robot_params_t *p, mec_geom_t *g, mec_odom_t *o)
{
    assert_int_equal(mec_geom_compute(p, g), MEC_OK);
    memset(o, 0, sizeof *o);
    assert_int_equal(mec_odom_configure(o, p, g), MEC_OK);
}

static double pose_x_m(const mec_odom_t *o)
{
    return (double)o->pose.x_q32_m / TWO32;
}

static double pose_y_m(const mec_odom_t *o)
{
    return (double)o->pose.y_q32_m / TWO32;
}

/* heading of the core minus psi, wrapped to (-pi, pi] */
static double heading_err(const mec_odom_t *o, double psi)
{
    const double h = (double)o->pose.heading / 18446744073709551616.0 * 2.0 * PI;
    double e = fmod(h - psi, 2.0 * PI);
    if (e > PI) {
        e -= 2.0 * PI;
    }
    if (e <= -PI) {
        e += 2.0 * PI;
    }
    return e;
}

static mec_pose_t make_pose(double x, double y, double psi)
{
    mec_pose_t p;
    p.x_q32_m = (int64_t)llround(x * TWO32);
    p.y_q32_m = (int64_t)llround(y * TWO32);
    p.heading = (uint64_t)(int64_t)llround(psi / (2.0 * PI) * 4294967296.0) << 32;
    return p;
}

/* The reference's pose at the core's pose p (its heading to the 32 bits make_pose sets). */
static ref_pose_t ref_pose_of(const mec_pose_t *p)
{
    ref_pose_t rp;
    rp.x = (double)p->x_q32_m / TWO32;
    rp.y = (double)p->y_q32_m / TWO32;
    rp.psi = (double)(p->heading >> 32) / 4294967296.0 * 2.0 * PI;
    return rp;
}

/* The robot p set up (setup_robot) with its odometry reset to start at the counts c. */
static void start_robot(mec_robot_params_t *p, mec_geom_t *g, mec_odom_t *o, const mec_pose_t *start,
                        const uint32_t c[4])
{
    setup_robot(p, g, o);
    assert_int_equal(mec_odom_reset(o, start, c), MEC_OK);
}

/* ---- tests ----------------------------------------------------------------------------- */

static void test_configure_refuses(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    mec_odom_t before;
    (void)state;
    robot_thesis(&p);
    setup_robot(&p, &g, &o);
    before = o;
    assert_int_equal(mec_odom_configure(NULL, &p, &g), MEC_ERR_NULL);
    assert_int_equal(mec_odom_configure(&o, NULL, &g), MEC_ERR_NULL);
    assert_int_equal(mec_odom_configure(&o, &p, NULL), MEC_ERR_NULL);
    p.encoder_cpr = 3;
    assert_int_equal(mec_odom_configure(&o, &p, &g), MEC_ERR_GEOM_ENCODER);
    p.encoder_cpr = MEC_GEOM_CPR_MAX + 1;
    assert_int_equal(mec_odom_configure(&o, &p, &g), MEC_ERR_GEOM_ENCODER);
    robot_thesis(&p);
    p.encoder_bits = 24;
    assert_int_equal(mec_odom_configure(&o, &p, &g), MEC_ERR_GEOM_ENCODER);
    robot_thesis(&p);
    p.control_period_us = MEC_GEOM_PERIOD_MIN_US - 1;
    assert_int_equal(mec_odom_configure(&o, &p, &g), MEC_ERR_GEOM_PERIOD);
    robot_thesis(&p);
    p.odom_integration = 2;
    assert_int_equal(mec_odom_configure(&o, &p, &g), MEC_ERR_ODOM_MODE);
    /* a gain beyond its format: K^+ of 16 (m or rad per rad) on a 4-count encoder is 4 turns
     * per count; mec_geom_compute never produces it, so the geometry is forged here */
    robot_thesis(&p);
    p.encoder_cpr = 4;
    {
        mec_geom_t forged = g;
        forged.kinv_q48[2][0] = (int64_t)1 << 52;
        assert_int_equal(mec_odom_configure(&o, &p, &forged), MEC_ERR_GEOM_CONDITION);
        forged = g;
        forged.kinv_q48[0][1] = -((int64_t)1 << 52);
        assert_int_equal(mec_odom_configure(&o, &p, &forged), MEC_ERR_GEOM_CONDITION);
    }
    assert_memory_equal(&o, &before, sizeof o);
    assert_int_equal(mec_odom_reset(NULL, &o.pose, o.last_counts), MEC_ERR_NULL);
    assert_int_equal(mec_odom_update(&o, NULL), MEC_ERR_NULL);
}

/*
 * One hour at 1 kHz of random driving (speed up to 3 m/s, yaw rate up to 10 rad/s, smoothly
 * varying), starting 700 m from the origin in x and y; the counts come from the exact wheel
 * angles of that motion, floored to whole counts, on wrapping 16- or 32-bit counters.
 */
static void drive_one_hour(void (*robot)(mec_robot_params_t *), int exact, long steps,
                           double *err_pos_m, double *err_psi_rad)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    ref_robot_t r;
    ref_pose_t rp;
    mec_pose_t start;
    double phi[4] = {0.0, 0.0, 0.0, 0.0};
    int64_t cnt_prev[4] = {0, 0, 0, 0};
    uint32_t raw[4] = {0u, 0u, 0u, 0u};
    double nu[3] = {0.0, 0.0, 0.0};
    double nu_target[3] = {0.0, 0.0, 0.0};
    double worst_pos = 0.0;
    double worst_psi = 0.0;
    long t;
    int i;
    int k;

    robot(&p);
    p.odom_integration = exact ? MEC_ODOM_EXACT : MEC_ODOM_MIDPOINT;
    setup_robot(&p, &g, &o);
    ref_build(&p, &r);
    start = make_pose(700.0, -700.0, 2.5);
    rp = ref_pose_of(&start);
    /* start the counters near their wrap so that it happens early */
    for (i = 0; i < 4; i++) {
        raw[i] = (p.encoder_bits == 16) ? 65000u : 4294967000u;
        cnt_prev[i] = 0;
    }
    assert_int_equal(mec_odom_reset(&o, &start, raw), MEC_OK);

    for (t = 0; t < steps; t++) {
        int32_t d[4];
        if (t % 500 == 0) {
            /* a new target every half second: speed <= 3 m/s, |omega| <= 10 rad/s */
            const double sp = 3.0 * rng_uniform();
            const double dir = 2.0 * PI * rng_uniform();
            nu_target[0] = sp * cos(dir);
            nu_target[1] = sp * sin(dir);
            nu_target[2] = 20.0 * rng_uniform() - 10.0;
        }
        for (k = 0; k < 3; k++) {
            nu[k] += 0.01 * (nu_target[k] - nu[k]);
        }
        for (i = 0; i < 4; i++) {
            int64_t c;
            double rate = 0.0;
            for (k = 0; k < 3; k++) {
                rate += r.k[i][k] * nu[k];
            }
            phi[i] += rate * r.period_s;
            c = (int64_t)floor(phi[i] / r.rad_per_count);
            d[i] = (int32_t)(c - cnt_prev[i]);
            cnt_prev[i] = c;
            raw[i] += (uint32_t)d[i];
            if (p.encoder_bits == 16) {
                raw[i] &= 0xFFFFu;
            }
        }
        assert_int_equal(mec_odom_update(&o, raw), MEC_OK);
        ref_step(&r, exact, d, &rp);
        if (t % 997 == 0 || t == steps - 1) {
            const double ep = hypot(pose_x_m(&o) - rp.x, pose_y_m(&o) - rp.y);
            const double eh = fabs(heading_err(&o, rp.psi));
            worst_pos = fmax(worst_pos, ep);
            worst_psi = fmax(worst_psi, eh);
        }
    }
    *err_pos_m = worst_pos;
    *err_psi_rad = worst_psi;
}

static void test_one_hour_random_drive(void **state)
{
    static const struct {
        const char *name;
        void (*robot)(mec_robot_params_t *);
    } robots[] = {{"thesis (R 10 mm, 16-bit)", robot_thesis},
                  {"kit (R 50 mm, 32-bit)", robot_kit},
                  {"general", robot_general}};
    size_t i;
    int exact;
    (void)state;
    for (i = 0; i < sizeof robots / sizeof robots[0]; i++) {
        for (exact = 0; exact < 2; exact++) {
            double ep;
            double eh;
            const long steps = 3600000L; /* one hour at 1 kHz */
            drive_one_hour(robots[i].robot, exact, steps, &ep, &eh);
            printf("odometry %s, %s, %ld steps: max |pos err| %.3e m, max |psi err| %.3e rad\n",
                   robots[i].name, exact ? "exact" : "midpoint", steps, ep, eh);
            assert_true(ep < 1e-3);
            assert_true(eh < 1e-4);
        }
    }
}

static void test_counter_wrap_is_seamless(void **state)
{
    /* the same motion from two different counter origins gives the same pose, bit for bit */
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t a;
    mec_odom_t b;
    const mec_pose_t start = make_pose(1.0, 2.0, 0.3);
    uint32_t ca[4] = {100u, 200u, 300u, 400u};
    uint32_t cb[4] = {65530u, 65500u, 65535u, 65000u};
    int bits;
    int t;
    int i;
    (void)state;
    for (bits = 16; bits <= 32; bits += 16) {
        robot_thesis(&p);
        p.encoder_bits = bits;
        if (bits == 32) {
            cb[0] = 4294967290u;
            cb[1] = 4294967000u;
            cb[2] = 4294967295u;
            cb[3] = 4294900000u;
        }
        setup_robot(&p, &g, &a);
        setup_robot(&p, &g, &b);
        assert_int_equal(mec_odom_reset(&a, &start, ca), MEC_OK);
        assert_int_equal(mec_odom_reset(&b, &start, cb), MEC_OK);
        for (t = 0; t < 2000; t++) {
            static const int32_t step[4] = {37, -29, 41, -13};
            for (i = 0; i < 4; i++) {
                ca[i] += (uint32_t)step[i];
                cb[i] += (uint32_t)step[i];
                if (bits == 16) {
                    ca[i] &= 0xFFFFu;
                    cb[i] &= 0xFFFFu;
                }
            }
            assert_int_equal(mec_odom_update(&a, ca), MEC_OK);
            assert_int_equal(mec_odom_update(&b, cb), MEC_OK);
        }
        assert_true(a.pose.x_q32_m == b.pose.x_q32_m);
        assert_true(a.pose.y_q32_m == b.pose.y_q32_m);
        assert_true(a.pose.heading == b.pose.heading);
        assert_true(a.pose.x_q32_m != start.x_q32_m);
    }
}

static void test_refused_steps(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    mec_pose_t before;
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    uint32_t c[4] = {0u, 0u, 0u, 0u};
    (void)state;
    robot_kit(&p); /* 32-bit counters */
    start_robot(&p, &g, &o, &start, c);
    /* a delta beyond MEC_ODOM_MAX_DELTA_COUNTS */
    c[2] = (uint32_t)MEC_ODOM_MAX_DELTA_COUNTS + 1u;
    before = o.pose;
    assert_int_equal(mec_odom_update(&o, c), MEC_ERR_ODOM_DELTA);
    assert_memory_equal(&o.pose, &before, sizeof before);
    assert_int_equal(o.fault_count, 1u);
    /* the counters were resynchronised: a small step from there is accepted */
    c[0] += 10u;
    c[1] += 10u;
    c[2] += 10u;
    c[3] += 10u;
    assert_int_equal(mec_odom_update(&o, c), MEC_OK);
    assert_true(o.pose.x_q32_m > 0);
    /* a step of more than 0.5 m: R = 50 mm, 1320 counts per turn -> 5000 counts = 1.19 m */
    before = o.pose;
    c[0] += 5000u;
    c[1] += 5000u;
    c[2] += 5000u;
    c[3] += 5000u;
    assert_int_equal(mec_odom_update(&o, c), MEC_ERR_ODOM_STEP);
    assert_memory_equal(&o.pose, &before, sizeof before);
    assert_int_equal(o.fault_count, 2u);
}

static void test_velocity_and_slip(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    ref_robot_t r;
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    uint32_t c[4] = {0u, 0u, 0u, 0u};
    int32_t d[4] = {12, -7, 30, 5};
    int32_t vel[3];
    double rate[4];
    int i;
    int k;
    (void)state;
    robot_general(&p);
    start_robot(&p, &g, &o, &start, c);
    ref_build(&p, &r);
    for (i = 0; i < 4; i++) {
        c[i] += (uint32_t)d[i];
        rate[i] = d[i] * r.rad_per_count / r.period_s;
    }
    assert_int_equal(mec_odom_update(&o, c), MEC_OK);
    mec_odom_velocity(&o, vel);
    for (k = 0; k < 3; k++) {
        double v = 0.0;
        for (i = 0; i < 4; i++) {
            v += r.kinv[k][i] * rate[i];
        }
        assert_true(fabs(vel[k] / 16777216.0 - v) < 1e-6);
    }
    {
        double s = 0.0;
        for (i = 0; i < 4; i++) {
            s += r.n[i] * rate[i];
        }
        /* these counts are not a rigid motion: the residual is large and must match */
        assert_true(fabs(s) > 1.0);
        assert_true(fabs(mec_odom_slip(&o) / 65536.0 - s) < 1e-4);
    }
}

static void test_large_deltas(void **state)
{
    /* deltas of thousands of counts per step take the general product path on every build;
     * small ones the 16-bit limb path where it exists: both against the double reference */
    static const int32_t steps[3][4] = {{10000, 9000, 9500, 9200}, {12, -7, 30, 5}, {-9000, -8200, -8191, -8500}};
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    ref_robot_t r;
    const mec_pose_t start = make_pose(3.0, -4.0, 1.0);
    ref_pose_t rp = ref_pose_of(&start);
    uint32_t c[4] = {0u, 0u, 0u, 0u};
    int t;
    int i;
    (void)state;
    robot_thesis(&p);
    p.encoder_bits = 32;
    start_robot(&p, &g, &o, &start, c);
    ref_build(&p, &r);
    for (t = 0; t < 3; t++) {
        double s = 0.0;
        for (i = 0; i < 4; i++) {
            c[i] += (uint32_t)steps[t][i];
            s += r.n[i] * steps[t][i] * r.rad_per_count / r.period_s;
        }
        assert_int_equal(mec_odom_update(&o, c), MEC_OK);
        ref_step(&r, 1, steps[t], &rp);
        assert_true(hypot(pose_x_m(&o) - rp.x, pose_y_m(&o) - rp.y) < 1e-8);
        assert_true(fabs(heading_err(&o, rp.psi)) < 1e-9);
        assert_true(fabs(mec_odom_slip(&o) / 65536.0 - s) < 1e-4);
    }
}

static void test_exact_arc(void **state)
{
    /* a pure rotation in place followed by a constant twist: exact integration follows the
     * circle; compare with the closed form of the arc for the same (quantised) wheel angles */
    mec_robot_params_t p;
    mec_geom_t g;
    mec_odom_t o;
    ref_robot_t r;
    ref_pose_t rp = {0.0, 0.0, 0.0};
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    uint32_t c[4] = {0u, 0u, 0u, 0u};
    int32_t d[4];
    int t;
    int i;
    (void)state;
    robot_kit(&p);
    p.odom_integration = MEC_ODOM_EXACT;
    p.control_period_us = 20000; /* large steps: 50 Hz, so the arc correction matters */
    start_robot(&p, &g, &o, &start, c);
    ref_build(&p, &r);
    for (i = 0; i < 4; i++) {
        /* wheel steps of v_x = 1 m/s with omega = 2 rad/s for 20 ms, rounded to counts */
        d[i] = (int32_t)lround((r.k[i][0] * 1.0 + r.k[i][2] * 2.0) * 0.02 / r.rad_per_count);
    }
    for (t = 0; t < 300; t++) {
        for (i = 0; i < 4; i++) {
            c[i] += (uint32_t)d[i];
        }
        assert_int_equal(mec_odom_update(&o, c), MEC_OK);
        ref_step(&r, 1, d, &rp);
    }
    printf("exact arc, 300 steps of 20 ms: |pos err| %.3e m\n",
           hypot(pose_x_m(&o) - rp.x, pose_y_m(&o) - rp.y));
    assert_true(hypot(pose_x_m(&o) - rp.x, pose_y_m(&o) - rp.y) < 1e-6);
    assert_true(fabs(heading_err(&o, rp.psi)) < 1e-8);
}

/* ---- edges of the step's bounds, on hand-set gains ----------------------------------------- */

/* A kit odometer (32-bit counters) at the pose start with every gain zero, so that a test
 * sets exactly the gains it needs (gain rows: value = sum d_i (hi_i 2^32 + lo_i), Q64). */
static void start_bare(mec_odom_t *o, int exact, const mec_pose_t *start)
{
    mec_robot_params_t p;
    mec_geom_t g;
    const uint32_t zero[4] = {0u, 0u, 0u, 0u};
    robot_kit(&p);
    p.odom_integration = exact ? MEC_ODOM_EXACT : MEC_ODOM_MIDPOINT;
    start_robot(&p, &g, o, start, zero);
    memset(o->disp, 0, sizeof o->disp);
    memset(&o->turn, 0, sizeof o->turn);
    memset(&o->slip, 0, sizeof o->slip);
}

/* One step of the deltas d from a copy of *o0 (reset at zero counts); the copy in *o. */
static mec_status_t step_from(const mec_odom_t *o0, mec_odom_t *o, int32_t d0, int32_t d1,
                              int32_t d2, int32_t d3)
{
    const uint32_t c[4] = {(uint32_t)d0, (uint32_t)d1, (uint32_t)d2, (uint32_t)d3};
    *o = *o0;
    return mec_odom_update(o, c);
}

static void test_step_limit_edges(void **state)
{
    /* the body displacement of one step: accepted in [-(2^31 - 1), 2^31 - 1] Q32 m after the
     * rounding (ties up), refused outside, whether the value fits 32 bits or not */
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    mec_odom_t o0;
    mec_odom_t o;
    int row;
    (void)state;
    for (row = 0; row < 2; row++) {
        mec_odom_gain_row_t *gr;
        int64_t got;
        start_bare(&o0, 0, &start);
        gr = &o0.disp[row];
        gr->hi[0] = 128; /* 2^-25 m per count: 2^24 counts are 2^31 Q32 m */
        gr->hi[1] = 1;
        gr->lo[2] = INT32_MAX; /* just under half a unit */
        gr->lo[3] = INT32_MIN; /* minus half a unit per count */
        assert_int_equal(step_from(&o0, &o, 16777216, -1, 0, 0), MEC_OK);
        got = row ? o.pose.y_q32_m : o.pose.x_q32_m; /* heading 0: the world step is the body step */
        assert_int_equal(got, INT32_MAX);
        assert_int_equal(step_from(&o0, &o, 16777216, 0, 0, 0), MEC_ERR_ODOM_STEP);
        assert_int_equal(step_from(&o0, &o, -16777216, 1, 0, 0), MEC_OK);
        got = row ? o.pose.y_q32_m : o.pose.x_q32_m;
        assert_int_equal(got, -(int64_t)INT32_MAX);
        assert_int_equal(step_from(&o0, &o, -16777216, 0, 0, 0), MEC_ERR_ODOM_STEP); /* -2^31 */
        /* rounding at the edge: 2^31 - 1 + (2^31 - 1) / 2^32 rounds down, + 1/2 rounds up */
        assert_int_equal(step_from(&o0, &o, 16777216, -1, 1, 0), MEC_OK);
        assert_int_equal(step_from(&o0, &o, 16777216, -1, 0, -1), MEC_ERR_ODOM_STEP);
        assert_int_equal(o.fault_count, 1u);
        assert_int_equal(o.pose.x_q32_m, 0);
        assert_int_equal(o.pose.y_q32_m, 0);
        /* values whose low 32 bits look small: 2^32 and 2^32 + 5 Q32 m, and far beyond */
        gr->hi[2] = 256;
        assert_int_equal(step_from(&o0, &o, 0, 0, 16777216, 0), MEC_ERR_ODOM_STEP);
        assert_int_equal(step_from(&o0, &o, 0, 5, 16777216, 0), MEC_ERR_ODOM_STEP);
        gr->hi[2] = INT32_MAX;
        assert_int_equal(step_from(&o0, &o, 0, 0, -16777216, 0), MEC_ERR_ODOM_STEP);
    }
}

static void test_turn_limit_edges(void **state)
{
    /* the heading change D of one step (2^-64 turn): accepted for |D| <= 2^61 (1/8 turn),
     * refused beyond, also where D's upper part does not fit 32 bits and its 64-bit form
     * wraps to a small value (D = 2^64) */
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    mec_odom_t o0;
    mec_odom_t o;
    (void)state;
    start_bare(&o0, 0, &start);
    o0.turn.hi[0] = 32; /* 2^24 counts: D = 2^29 2^32 = 2^61 */
    o0.turn.lo[1] = 1;
    assert_int_equal(step_from(&o0, &o, 16777216, 0, 0, 0), MEC_OK);
    assert_true(o.pose.heading == (uint64_t)1u << 61);
    assert_int_equal(step_from(&o0, &o, 16777216, 1, 0, 0), MEC_ERR_ODOM_STEP);
    assert_int_equal(step_from(&o0, &o, -16777216, 0, 0, 0), MEC_OK);
    assert_true(o.pose.heading == (uint64_t)0u - ((uint64_t)1u << 61));
    assert_int_equal(step_from(&o0, &o, -16777216, -1, 0, 0), MEC_ERR_ODOM_STEP);
    assert_int_equal(step_from(&o0, &o, 16777216, -1, 0, 0), MEC_OK);
    o0.turn.hi[2] = 256; /* D = 2^64: 0 modulo 2^64 */
    assert_int_equal(step_from(&o0, &o, 0, 0, 16777216, 0), MEC_ERR_ODOM_STEP);
    assert_true(o.pose.heading == 0u);
    o0.turn.hi[2] = 128; /* D = 2^63, and 2^63 - 2^61 (upper part 2^31 - 2^29) */
    assert_int_equal(step_from(&o0, &o, 0, 0, 16777216, 0), MEC_ERR_ODOM_STEP);
    assert_int_equal(step_from(&o0, &o, -16777216, 0, 16777216, 0), MEC_ERR_ODOM_STEP);
    o0.turn.hi[2] = -128; /* D = -2^63 and -2^63 - 2^32 */
    assert_int_equal(step_from(&o0, &o, 0, 0, 16777216, 0), MEC_ERR_ODOM_STEP);
    o0.turn.hi[3] = -1;
    assert_int_equal(step_from(&o0, &o, 0, 0, 16777216, 1), MEC_ERR_ODOM_STEP);
}

static void test_exact_arc_at_the_limits(void **state)
{
    /* the arc factor at the largest heading change (1/8 turn) with the largest body step, at
     * the edge of its internal bounds, against the closed form */
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    mec_odom_t o0;
    mec_odom_t o;
    int sign;
    (void)state;
    for (sign = -1; sign <= 1; sign += 2) {
        const double dpsi = sign * 2.0 * PI / 8.0;
        const double u2 = dpsi * dpsi / 4.0;
        const double f = 1.0 - u2 / 6.0 * (1.0 - u2 / 20.0); /* the series the core evaluates */
        const double b = (double)INT32_MAX / TWO32; /* m, both axes */
        const double x = f * (b * cos(dpsi / 2.0) - b * sin(dpsi / 2.0));
        const double y = f * (b * sin(dpsi / 2.0) + b * cos(dpsi / 2.0));
        start_bare(&o0, 1, &start);
        o0.disp[0].hi[0] = 128;
        o0.disp[0].hi[1] = 1;
        o0.disp[1].hi[0] = 128;
        o0.disp[1].hi[1] = 1;
        o0.turn.hi[0] = 32;
        assert_int_equal(step_from(&o0, &o, sign * 16777216, -sign, 0, 0), MEC_OK);
        /* the heading is exactly +-1/8 turn; the position within the roundings (a few 2^-30
         * relative) and the sin/cos error (1e-8) of the series' value, which is itself within
         * 1e-6 relative of sin(u)/u there */
        assert_true(o.pose.heading == (sign > 0 ? (uint64_t)1u << 61 : (uint64_t)0u - ((uint64_t)1u << 61)));
        assert_true(fabs(pose_x_m(&o) - sign * x) < 3e-8);
        assert_true(fabs(pose_y_m(&o) - sign * y) < 3e-8);
        assert_true(fabs(f - sin(dpsi / 2.0) / (dpsi / 2.0)) < 1e-6);
    }
}

static void test_pose_saturates(void **state)
{
    /* the position saturates at the ends of int64_t instead of wrapping; up to them it is exact */
    mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    mec_odom_t o0;
    mec_odom_t o;
    (void)state;
    start.x_q32_m = INT64_MAX - 10;
    start.y_q32_m = INT64_MIN + 10;
    start_bare(&o0, 0, &start);
    o0.disp[0].hi[0] = 1; /* dx = d0, dy = d1 in Q32 m at heading 0 */
    o0.disp[1].hi[1] = 1;
    assert_int_equal(step_from(&o0, &o, 10, -10, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MAX);
    assert_true(o.pose.y_q32_m == INT64_MIN);
    assert_int_equal(step_from(&o0, &o, 11, -11, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MAX);
    assert_true(o.pose.y_q32_m == INT64_MIN);
    assert_int_equal(step_from(&o0, &o, 16777216, -16777216, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MAX);
    assert_true(o.pose.y_q32_m == INT64_MIN);
    /* towards the inside nothing saturates */
    assert_int_equal(step_from(&o0, &o, -16777216, 16777216, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MAX - 10 - 16777216);
    assert_true(o.pose.y_q32_m == INT64_MIN + 10 + 16777216);
    /* from the other ends */
    start.x_q32_m = INT64_MIN;
    start.y_q32_m = INT64_MAX;
    assert_int_equal(mec_odom_reset(&o0, &start, (const uint32_t[4]){0u, 0u, 0u, 0u}), MEC_OK);
    assert_int_equal(step_from(&o0, &o, -1, 1, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MIN);
    assert_true(o.pose.y_q32_m == INT64_MAX);
    assert_int_equal(step_from(&o0, &o, 5, -5, 0, 0), MEC_OK);
    assert_true(o.pose.x_q32_m == INT64_MIN + 5);
    assert_true(o.pose.y_q32_m == INT64_MAX - 5);
}

/* round(x / 2^n), ties up, for any sign (without shifting a negative value) */
static int64_t round_pow2(int64_t x, int n)
{
    const int64_t q = (int64_t)1 << n;
    const int64_t y = x + q / 2;
    return (y >= 0) ? y / q : -((-y + q - 1) / q);
}

static int32_t sat32(int64_t x)
{
    return (x > INT32_MAX) ? INT32_MAX : (x < INT32_MIN) ? INT32_MIN : (int32_t)x;
}

static void test_velocity_recomputed_from_the_deltas(void **state)
{
    /* the velocity comes from the stored deltas and the gains now: the step's own values,
     * and after a gain change that makes the displacement exceed 32 bits, saturated */
    const mec_pose_t start = make_pose(0.0, 0.0, 0.0);
    mec_odom_t o0;
    mec_odom_t o;
    int32_t vel[3];
    (void)state;
    start_bare(&o0, 0, &start);
    o0.disp[0].hi[0] = 128;
    o0.disp[0].hi[1] = 1;
    o0.turn.hi[0] = 32;
    assert_int_equal(step_from(&o0, &o, 16777216, -1, 0, 0), MEC_OK);
    mec_odom_velocity(&o, vel);
    /* round((2^31 - 1) inv_period_q16 / 2^24) and the heading rate of 2^61 (1/8 turn) */
    assert_int_equal(vel[0], sat32(round_pow2((int64_t)INT32_MAX * o.inv_period_q16, 24)));
    assert_int_equal(vel[1], 0);
    assert_int_equal(vel[2], sat32(round_pow2((int64_t)536870912 * o.two_pi_inv_period_q15, 23)));
    o.disp[0].hi[0] = 256; /* the recomputed displacement is now 2^32 - 1 */
    o.disp[1].hi[0] = -256;
    mec_odom_velocity(&o, vel);
    assert_int_equal(vel[0], sat32(round_pow2((int64_t)INT32_MAX * o.inv_period_q16, 24)));
    assert_int_equal(vel[1], sat32(round_pow2((int64_t)INT32_MIN * o.inv_period_q16, 24)));
    /* after a reset, everything is zero */
    assert_int_equal(mec_odom_reset(&o, &start, (const uint32_t[4]){0u, 0u, 0u, 0u}), MEC_OK);
    mec_odom_velocity(&o, vel);
    assert_int_equal(vel[0], 0);
    assert_int_equal(vel[1], 0);
    assert_int_equal(vel[2], 0);
    assert_int_equal(mec_odom_slip(&o), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_configure_refuses),
        cmocka_unit_test(test_counter_wrap_is_seamless),
        cmocka_unit_test(test_refused_steps),
        cmocka_unit_test(test_velocity_and_slip),
        cmocka_unit_test(test_large_deltas),
        cmocka_unit_test(test_exact_arc),
        cmocka_unit_test(test_step_limit_edges),
        cmocka_unit_test(test_turn_limit_edges),
        cmocka_unit_test(test_exact_arc_at_the_limits),
        cmocka_unit_test(test_pose_saturates),
        cmocka_unit_test(test_velocity_recomputed_from_the_deltas),
        cmocka_unit_test(test_one_hour_random_drive),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
