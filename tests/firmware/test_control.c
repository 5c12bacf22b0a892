/*
 * test_control.c - the control tick in closed loop with a double-precision plant built from
 * the conventions' dynamics (rigid body with wheel masses, spinning wheels, DC motors, no
 * slip), and the tick's contracts: idle, saturation and anti-windup, odometry faults,
 * atomic parameter changes, determinism.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanum/mec.h"
#include "test_geometry_model.h"

static const double PI = 3.14159265358979323846;

/* ---- plant ---- */
typedef struct {
    model_t md;
    double nu[3];      /* body velocity */
    double x, y, psi;  /* pose of G */
    double phi[4];     /* wheel angles */
    double cpr;
    double mass_scale; /* plant mass / model mass, to test the feedback */
} plant_t;

static void solve3(double a[3][3], double b[3], double x[3])
{
    double inv[3][3];
    double det;
    int i, j;
    inv[0][0] = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    inv[0][1] = a[0][2] * a[2][1] - a[0][1] * a[2][2];
    inv[0][2] = a[0][1] * a[1][2] - a[0][2] * a[1][1];
    inv[1][0] = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    inv[1][1] = a[0][0] * a[2][2] - a[0][2] * a[2][0];
    inv[1][2] = a[0][2] * a[1][0] - a[0][0] * a[1][2];
    inv[2][0] = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    inv[2][1] = a[0][1] * a[2][0] - a[0][0] * a[2][1];
    inv[2][2] = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    det = a[0][0] * inv[0][0] + a[0][1] * inv[1][0] + a[0][2] * inv[2][0];
    for (i = 0; i < 3; ++i) {
        x[i] = 0;
        for (j = 0; j < 3; ++j) x[i] += inv[i][j] * b[j] / det;
    }
}

/* (M_rigid + J33 K^T K) nu_dot = K^T (C_u U - C_v K nu) - M_rigid (h, 0) + omega^2 (c, 0),
 * h = omega z x v: the conventions' equations solved for the acceleration. */
static void plant_deriv(const plant_t *pl, const double nu[3], const double u[4], double nud[3])
{
    const model_t *md = &pl->md;
    const double m = md->m * pl->mass_scale;
    const double mr[3][3] = {{m, 0, -md->cy}, {0, m, md->cx}, {-md->cy, md->cx, md->iz}};
    double a[3][3], b[3], rate[4], torque[4];
    const double w = nu[2];
    const double h[3] = {-w * nu[1], w * nu[0], 0};
    int i, j, k;
    model_ik(md, nu, rate);
    for (i = 0; i < 4; ++i) torque[i] = md->cu * u[i] - md->cv * rate[i];
    for (i = 0; i < 3; ++i) {
        b[i] = 0;
        for (k = 0; k < 4; ++k) b[i] += md->k[k][i] * torque[k];
        for (j = 0; j < 3; ++j) {
            a[i][j] = mr[i][j];
            for (k = 0; k < 4; ++k) a[i][j] += md->j33 * md->k[k][i] * md->k[k][j];
            b[i] -= mr[i][j] * h[j];
        }
    }
    b[0] += w * w * md->cx;
    b[1] += w * w * md->cy;
    solve3(a, b, nud);
}

static void plant_step(plant_t *pl, const double u[4], double dt)
{
    const int sub = 20;
    int s, i;
    for (s = 0; s < sub; ++s) {
        const double h = dt / sub;
        double k1[3], k2[3], n2[3], rate[4];
        plant_deriv(pl, pl->nu, u, k1);
        for (i = 0; i < 3; ++i) n2[i] = pl->nu[i] + 0.5 * h * k1[i];
        plant_deriv(pl, n2, u, k2);
        /* pose and wheel angles with the midpoint velocity */
        model_ik(&pl->md, n2, rate);
        for (i = 0; i < 4; ++i) pl->phi[i] += h * rate[i];
        {
            const double ps = pl->psi + 0.5 * h * n2[2];
            pl->x += h * (cos(ps) * n2[0] - sin(ps) * n2[1]);
            pl->y += h * (sin(ps) * n2[0] + cos(ps) * n2[1]);
            pl->psi += h * n2[2];
        }
        for (i = 0; i < 3; ++i) pl->nu[i] += h * k2[i];
    }
}

static void plant_counts(const plant_t *pl, uint32_t counts[4], int bits)
{
    int i;
    for (i = 0; i < 4; ++i) {
        const int64_t c = (int64_t)floor(pl->phi[i] * pl->cpr / (2.0 * PI));
        counts[i] = (uint32_t)((uint64_t)c & ((bits == 16) ? 0xFFFFu : 0xFFFFFFFFu));
    }
}

/* ---- set-up ---- */

static void make_ctl(mec_ctl_t *ctl, const mec_robot_params_t *p, plant_t *pl)
{
    mec_pose_t pose = {0, 0, 0};
    uint32_t counts[4];
    memset(pl, 0, sizeof *pl);
    model_build(p, &pl->md);
    pl->cpr = p->encoder_cpr;
    pl->mass_scale = 1.0;
    plant_counts(pl, counts, p->encoder_bits);
    assert_int_equal(mec_control_init(ctl, p, &pose, counts), MEC_OK);
}

/* A drive: accelerate diagonally while turning, cruise, then stop; world coordinates. */
static int make_traj(mec_traj_point_t *start, mec_traj_segment_t segs[3], double speed, double turn)
{
    memset(start, 0, sizeof *start);
    memset(segs, 0, 3 * sizeof segs[0]);
    segs[0].duration_us = 1000000;
    segs[0].end.vx_um_s = (int32_t)(speed * 0.8e6);
    segs[0].end.vy_um_s = (int32_t)(speed * 0.6e6);
    segs[0].end.omega_urad_s = (int32_t)(turn * 1e6);
    segs[0].end.x_um = segs[0].end.vx_um_s / 2;
    segs[0].end.y_um = segs[0].end.vy_um_s / 2;
    segs[0].end.psi_urad = segs[0].end.omega_urad_s / 2;
    segs[1] = segs[0];
    segs[1].end.x_um += segs[0].end.vx_um_s;
    segs[1].end.y_um += segs[0].end.vy_um_s;
    segs[1].end.psi_urad += segs[0].end.omega_urad_s;
    segs[2].duration_us = 1000000;
    segs[2].end.x_um = segs[1].end.x_um + segs[0].end.vx_um_s / 2;
    segs[2].end.y_um = segs[1].end.y_um + segs[0].end.vy_um_s / 2;
    segs[2].end.psi_urad = segs[1].end.psi_urad + segs[0].end.omega_urad_s / 2;
    return 3;
}

/* The general robot on the drive of make_traj (1.5 m/s, 3 rad/s), started without a cache. */
static void start_general_drive(mec_ctl_t *ctl, mec_robot_params_t *p, plant_t *pl, mec_traj_point_t *start,
                                mec_traj_segment_t segs[3])
{
    robot_general(p);
    make_ctl(ctl, p, pl);
    (void)make_traj(start, segs, 1.5, 3.0);
    assert_int_equal(mec_control_start(ctl, start, segs, 3, NULL), MEC_OK);
}

typedef struct {
    double max_rate_err;     /* while running, after the first 50 ticks */
    double mean_rate_err;
    double final_pos_err;    /* plant pose against the trajectory end */
    double final_psi_err;
    double odom_pos_err;     /* odometry against the plant */
    uint32_t flags_or;
    int32_t max_volt;
} run_t;

static void run(mec_ctl_t *ctl, plant_t *pl, int bits, int ticks, run_t *r)
{
    int t;
    const double dt = ctl->params.control_period_us * 1e-6;
    memset(r, 0, sizeof *r);
    for (t = 0; t < ticks; ++t) {
        mec_ctl_input_t in;
        mec_ctl_output_t out;
        double u[4];
        int i;
        plant_counts(pl, in.enc_counts, bits);
        assert_int_equal(mec_control_cycle(ctl, &in, &out), MEC_OK);
        r->flags_or |= out.flags;
        for (i = 0; i < 4; ++i) {
            u[i] = out.volt_q16[i] / 65536.0;
            if (abs(out.volt_q16[i]) > r->max_volt) r->max_volt = abs(out.volt_q16[i]);
            assert_true(abs(out.volt_q16[i]) <= ctl->geom.supply_q16);
        }
        if (t > 50) {
            double rate[4];
            model_ik(&pl->md, pl->nu, rate);
            for (i = 0; i < 4; ++i) {
                r->max_rate_err = fmax(r->max_rate_err, fabs(rate[i] - out.rate_ref_q16[i] / 65536.0));
                r->mean_rate_err += fabs(rate[i] - out.rate_ref_q16[i] / 65536.0) / (4.0 * (ticks - 51));
            }
        }
        plant_step(pl, u, dt);
    }
    r->odom_pos_err = hypot((double)ctl->odom.pose.x_q32_m / 4294967296.0 - pl->x, (double)ctl->odom.pose.y_q32_m / 4294967296.0 - pl->y);
}

/* ctl on its plant pl for the robot p (make_ctl), started on the drive make_traj(speed, turn)
 * whose segments go to segs (they must outlive the run). */
static void start_drive(mec_ctl_t *ctl, const mec_robot_params_t *p, plant_t *pl, double speed, double turn,
                        mec_traj_segment_t segs[3])
{
    mec_traj_point_t start;
    const int n = make_traj(&start, segs, speed, turn);
    make_ctl(ctl, p, pl);
    assert_int_equal(mec_control_start(ctl, &start, segs, (uint32_t)n, NULL), MEC_OK);
}

static void test_tracking(void **state)
{
    mec_robot_params_t p;
    mec_ctl_t ctl;
    plant_t pl;
    mec_traj_segment_t segs[3];
    run_t r;
    (void)state;
    robot_kit(&p);
    start_drive(&ctl, &p, &pl, 0.6, 1.5, segs);
    run(&ctl, &pl, p.encoder_bits, 3500, &r);
    r.final_pos_err = hypot(pl.x - segs[2].end.x_um * 1e-6, pl.y - segs[2].end.y_um * 1e-6);
    r.final_psi_err = fabs(pl.psi - segs[2].end.psi_urad * 1e-6);
    print_message("tracking: max rate err %.3g rad/s, final pos err %.3g m, psi err %.3g rad, odom err %.3g m, max U %.2f V\n",
                  r.max_rate_err, r.final_pos_err, r.final_psi_err, r.odom_pos_err, r.max_volt / 65536.0);
    /* the feedforward is the plant's own inverse: only encoder quantisation is left to correct */
    assert_true(r.max_rate_err < 1.0);
    assert_true(r.final_pos_err < 0.01);
    assert_true(r.final_psi_err < 0.01);
    assert_true(r.odom_pos_err < 0.005);
    assert_true(r.flags_or & MEC_CTL_FLAG_TRAJ_DONE);
    assert_false(r.flags_or & (MEC_CTL_FLAG_SAT_SCALED | MEC_CTL_FLAG_ODOM_FAULT | MEC_CTL_FLAG_IDLE));
}

/* The kit robot with the rate gains kp, ki on a plant 50 % heavier than its model, along the
 * trajectory of make_traj(1 m/s, 1 rad/s) for 3.5 s; the final position error is filled in. */
static void run_heavy_kit(int32_t kp_uv_per_rad_s, int32_t ki_uv_per_rad, run_t *r)
{
    mec_robot_params_t p;
    mec_ctl_t ctl;
    plant_t pl;
    mec_traj_segment_t segs[3];
    robot_kit(&p);
    p.rate_kp_uv_per_rad_s = kp_uv_per_rad_s;
    p.rate_ki_uv_per_rad = ki_uv_per_rad;
    start_drive(&ctl, &p, &pl, 1.0, 1.0, segs);
    pl.mass_scale = 1.5;
    run(&ctl, &pl, p.encoder_bits, 3500, r);
    r->final_pos_err = hypot(pl.x - segs[2].end.x_um * 1e-6, pl.y - segs[2].end.y_um * 1e-6);
}

/* A 50 % heavier plant than the model: the PI has to make up the feedforward's error. */
static void test_feedback_corrects_model_error(void **state)
{
    run_t with_pi, without_pi;
    (void)state;
    run_heavy_kit(0, 0, &without_pi);
    run_heavy_kit(30000, 3000000, &with_pi);
    print_message("model error: mean rate err without PI %.3g, with PI %.3g rad/s; final pos err %.3g, %.3g m\n",
                  without_pi.mean_rate_err, with_pi.mean_rate_err, without_pi.final_pos_err, with_pi.final_pos_err);
    /* the rate loop has no position term, so only the rate error is its business */
    assert_true(with_pi.mean_rate_err < 0.7 * without_pi.mean_rate_err);
}

/* Too fast for the supply: the command stays at the limit, flags say so, integrators hold. */
static void test_saturation_and_windup(void **state)
{
    mec_robot_params_t p;
    mec_ctl_t ctl;
    plant_t pl;
    mec_traj_segment_t segs[3];
    run_t r;
    int i;
    (void)state;
    robot_kit(&p);
    p.supply_limit_mv = 6000;
    start_drive(&ctl, &p, &pl, 3.0, 6.0, segs);
    run(&ctl, &pl, p.encoder_bits, 1500, &r);
    assert_true(r.flags_or & MEC_CTL_FLAG_SAT_SCALED);
    assert_true(r.flags_or & MEC_CTL_FLAG_INTEG_HELD);
    /* the scale rounds down: at the limit to the last unit */
    assert_true(r.max_volt >= ctl.geom.supply_q16 - 2);
    assert_true(ctl.sat_ticks > 100u);
    for (i = 0; i < 4; ++i) assert_true(abs(ctl.integ_q24[i]) <= ctl.geom.supply_q16 * 256);
}

static void test_idle_and_faults(void **state)
{
    mec_robot_params_t p;
    mec_ctl_t ctl;
    plant_t pl;
    mec_ctl_input_t in;
    mec_ctl_output_t out;
    int i, t;
    (void)state;
    robot_thesis(&p); /* 16-bit counters */
    make_ctl(&ctl, &p, &pl);
    /* idle: zero voltages, but odometry follows the wheels pushed by hand, across the 16-bit wrap */
    pl.nu[0] = 1.5;
    for (t = 0; t < 1500; ++t) {
        double u[4] = {0, 0, 0, 0};
        plant_counts(&pl, in.enc_counts, 16);
        assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
        assert_true(out.flags & MEC_CTL_FLAG_IDLE);
        for (i = 0; i < 4; ++i) assert_int_equal(out.volt_q16[i], 0);
        plant_step(&pl, u, 1e-3);
        pl.nu[0] = 1.5; /* held at constant speed */
        pl.nu[1] = pl.nu[2] = 0;
    }
    assert_true(fabs((double)ctl.odom.pose.x_q32_m / 4294967296.0 - pl.x) < 0.005);
    assert_true(pl.phi[0] * p.encoder_cpr / (2 * PI) > 65536.0); /* the counters wrapped */
    /* a jump no wheel can make in one period: refused, zero voltages, counted */
    plant_counts(&pl, in.enc_counts, 16);
    for (i = 0; i < 4; ++i) in.enc_counts[i] += 30000u;
    p.encoder_bits = 32;
    assert_int_equal(mec_control_set_params(&ctl, &p), MEC_OK);
    for (i = 0; i < 4; ++i) in.enc_counts[i] = ctl.odom.last_counts[i] + (uint32_t)MEC_ODOM_MAX_DELTA_COUNTS + 1u;
    assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_ERR_ODOM_DELTA);
    assert_int_equal(out.status, MEC_ERR_ODOM_DELTA);
    assert_true(out.flags & MEC_CTL_FLAG_ODOM_FAULT);
    assert_int_equal(ctl.odom_faults, 1u);
    for (i = 0; i < 4; ++i) assert_int_equal(out.volt_q16[i], 0);
    /* the next tick from the new counts is fine again */
    assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
    assert_int_equal(mec_control_cycle(NULL, &in, &out), MEC_ERR_NULL);
    assert_int_equal(mec_control_cycle(&ctl, NULL, &out), MEC_ERR_NULL);
    assert_int_equal(mec_control_cycle(&ctl, &in, NULL), MEC_ERR_NULL);
}

static void test_atomic_set_and_start(void **state)
{
    mec_robot_params_t p;
    mec_robot_params_t bad;
    mec_ctl_t ctl;
    mec_ctl_t before;
    plant_t pl;
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    uint32_t idx = 99u;
    mec_pose_t pose = {0, 0, 0};
    const uint32_t counts[4] = {0, 0, 0, 0};
    (void)state;
    robot_kit(&p);
    make_ctl(&ctl, &p, &pl);
    (void)make_traj(&start, segs, 1.0, 1.0);
    before = ctl;
    bad = p;
    bad.wheel_radius_um = 0;
    assert_int_equal(mec_control_set_params(&ctl, &bad), MEC_ERR_GEOM_WHEEL_RADIUS);
    assert_memory_equal(&ctl, &before, sizeof ctl);
    assert_int_equal(mec_control_init(&ctl, &bad, &pose, counts), MEC_ERR_GEOM_WHEEL_RADIUS);
    assert_memory_equal(&ctl, &before, sizeof ctl);
    assert_int_equal(mec_control_init(NULL, &p, &pose, counts), MEC_ERR_NULL);
    assert_int_equal(mec_control_set_params(&ctl, NULL), MEC_ERR_NULL);
    segs[1].duration_us = 0;
    assert_int_equal(mec_control_start(&ctl, &start, segs, 3, &idx), MEC_ERR_TRAJ_DURATION);
    assert_int_equal(idx, 1u);
    assert_memory_equal(&ctl, &before, sizeof ctl);
    assert_int_equal(mec_control_start(NULL, &start, segs, 3, &idx), MEC_ERR_NULL);
    {
        mec_traj_coef_t cache[3];
        assert_int_equal(mec_control_start_cached(&ctl, &start, segs, 3, NULL, &idx), MEC_ERR_NULL);
        assert_int_equal(mec_control_start_cached(NULL, &start, segs, 3, cache, &idx), MEC_ERR_NULL);
        assert_int_equal(mec_control_start_cached(&ctl, &start, segs, 3, cache, &idx), MEC_ERR_TRAJ_DURATION);
        assert_memory_equal(&ctl, &before, sizeof ctl);
    }
    /* a good change is taken, and recomputes the geometry */
    p.wheel_radius_um = 40000;
    assert_int_equal(mec_control_set_params(&ctl, &p), MEC_OK);
    assert_true(ctl.geom.k_q20[0][0] == (int32_t)lround(1048576.0 / 0.04));
}

/* Two controllers fed the same inputs produce the same bytes; stop goes idle. */
static void test_deterministic_and_stop(void **state)
{
    mec_robot_params_t p;
    mec_traj_coef_t cache[3];
    mec_ctl_t a, b;
    plant_t pl;
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    int t;
    (void)state;
    start_general_drive(&a, &p, &pl, &start, segs);
    b = a;
    /* b runs from a coefficient cache: the outputs must not differ */
    assert_int_equal(mec_control_start_cached(&b, &start, segs, 3, cache, NULL), MEC_OK);
    for (t = 0; t < 3200; ++t) {
        mec_ctl_input_t in;
        mec_ctl_output_t oa, ob;
        double u[4];
        int i;
        memset(&oa, 0, sizeof oa);
        memset(&ob, 0x77, sizeof ob);
        plant_counts(&pl, in.enc_counts, 32);
        assert_int_equal(mec_control_cycle(&a, &in, &oa), MEC_OK);
        assert_int_equal(mec_control_cycle(&b, &in, &ob), MEC_OK);
        assert_memory_equal(oa.volt_q16, ob.volt_q16, sizeof oa.volt_q16);
        assert_memory_equal(oa.rate_ref_q16, ob.rate_ref_q16, sizeof oa.rate_ref_q16);
        {
            /* the telemetry of both, from the coefficients each has (recomputed from the
             * segments after a switch without a cache): the same bits */
            mec_ctl_snapshot_t sa, sb;
            assert_int_equal(mec_control_snapshot(&a, &sa), MEC_OK);
            assert_int_equal(mec_control_snapshot(&b, &sb), MEC_OK);
            assert_memory_equal(sa.torque_ff_q20, sb.torque_ff_q20, sizeof sa.torque_ff_q20);
            assert_true(sa.ref.x_q32_m == sb.ref.x_q32_m);
            assert_true(sa.ref.y_q32_m == sb.ref.y_q32_m);
            assert_true(sa.ref.psi == sb.ref.psi);
        }
        assert_int_equal(oa.flags, ob.flags);
        for (i = 0; i < 4; ++i) u[i] = oa.volt_q16[i] / 65536.0;
        plant_step(&pl, u, 1e-3);
    }
    /* the controllers differ only in where the coefficients live */
    assert_memory_equal(a.integ_q24, b.integ_q24, sizeof a.integ_q24);
    assert_memory_equal(&a.odom, &b.odom, sizeof a.odom);
    mec_control_stop(&a);
    {
        mec_ctl_input_t in;
        mec_ctl_output_t o;
        int i;
        plant_counts(&pl, in.enc_counts, 32);
        assert_int_equal(mec_control_cycle(&a, &in, &o), MEC_OK);
        assert_true(o.flags & MEC_CTL_FLAG_IDLE);
        for (i = 0; i < 4; ++i) {
            assert_int_equal(o.volt_q16[i], 0);
            assert_int_equal(a.integ_q24[i], 0);
        }
    }
}

/* round(x / 2^n), ties up, saturated to [lo, hi]: the PI law's reference, by 64-bit division */
static int64_t ref_round(int64_t x, int n, int64_t lo, int64_t hi)
{
    const int64_t d = (int64_t)1 << n;
    const int64_t y = x + d / 2;
    int64_t q = y / d;
    if ((y % d != 0) && (y < 0)) q -= 1;
    return (q < lo) ? lo : (q > hi) ? hi : q;
}

/* (c x + s y, c y - s x) rounded to nearest (ties up) and saturated: the world-to-body
 * rotation by its definition, in 64-bit arithmetic */
static void ref_rot_minus(int32_t c, int32_t s, int32_t x, int32_t y, int32_t *bx, int32_t *by)
{
    *bx = (int32_t)ref_round((int64_t)c * x + (int64_t)s * y, 30, INT32_MIN, INT32_MAX);
    *by = (int32_t)ref_round((int64_t)c * y - (int64_t)s * x, 30, INT32_MIN, INT32_MAX);
}

/*
 * The snapshot reports what the tick used to output, bit for bit: the reference from
 * mec_traj_eval on the trajectory as it was before the tick, its rotation to body axes with
 * sin/cos of the reference heading, the torques of mec_alloc_torques; the odometry step's
 * velocity and slip against K^+ and n applied to the measured rates. Cached and uncached
 * trajectories (after a switch the uncached one recomputes the segment left), then idle.
 */
static void test_snapshot_matches_tick(void **state)
{
    mec_robot_params_t p;
    mec_traj_coef_t cache[3];
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    int cached;
    (void)state;
    robot_general(&p);
    for (cached = 0; cached < 2; ++cached) {
        mec_ctl_t ctl;
        plant_t pl;
        mec_ctl_snapshot_t snap;
        int t;
        int checked = 0;
        const int n = make_traj(&start, segs, 1.2, 2.0);
        make_ctl(&ctl, &p, &pl);
        assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_ERR_STATE); /* no tick yet */
        if (cached) {
            assert_int_equal(mec_control_start_cached(&ctl, &start, segs, (uint32_t)n, cache, NULL), MEC_OK);
        } else {
            assert_int_equal(mec_control_start(&ctl, &start, segs, (uint32_t)n, NULL), MEC_OK);
        }
        for (t = 0; t < 3100; ++t) {
            mec_ctl_input_t in;
            mec_ctl_output_t out;
            mec_traj_t before = ctl.traj;
            mec_traj_ref_t want;
            mec_body_vel_t nu;
            mec_body_acc_t acc;
            int32_t s30, c30, torque[4], vel[3];
            double u[4];
            double rate[4], slip = 0.0;
            int i, k;
            mec_traj_eval(&before, &want);
            plant_counts(&pl, in.enc_counts, 32);
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            for (i = 0; i < 4; ++i) u[i] = out.volt_q16[i] / 65536.0;
            plant_step(&pl, u, 1e-3);
            /* every tick near a segment switch, a sample elsewhere (a recomputed segment costs) */
            if ((t % 97 != 0) && ((t % 1000) > 2) && ((t % 1000) < 998)) continue;
            ++checked;
            assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_OK);
            assert_int_equal(snap.tick, ctl.ticks);
            assert_true(snap.ref.x_q32_m == want.x_q32_m);
            assert_true(snap.ref.y_q32_m == want.y_q32_m);
            assert_true(snap.ref.psi == want.psi);
            assert_int_equal(snap.ref.vx_q24_m_s, want.vx_q24_m_s);
            assert_int_equal(snap.ref.vy_q24_m_s, want.vy_q24_m_s);
            assert_int_equal(snap.ref.omega_q24_rad_s, want.omega_q24_rad_s);
            assert_int_equal(snap.ref.ax_q20_m_s2, want.ax_q20_m_s2);
            assert_int_equal(snap.ref.ay_q20_m_s2, want.ay_q20_m_s2);
            assert_int_equal(snap.ref.alpha_q20_rad_s2, want.alpha_q20_rad_s2);
            mec_sincos(want.psi, &s30, &c30);
            ref_rot_minus(c30, s30, want.vx_q24_m_s, want.vy_q24_m_s, &nu.vx_q24_m_s, &nu.vy_q24_m_s);
            nu.omega_q24_rad_s = want.omega_q24_rad_s;
            ref_rot_minus(c30, s30, want.ax_q20_m_s2, want.ay_q20_m_s2, &acc.ax_q20_m_s2, &acc.ay_q20_m_s2);
            acc.alpha_q20_rad_s2 = want.alpha_q20_rad_s2;
            assert_memory_equal(&snap.nu_ref, &nu, sizeof nu);
            assert_memory_equal(&snap.acc_ref, &acc, sizeof acc);
            mec_alloc_torques(&ctl.geom, &nu, &acc, torque);
            assert_memory_equal(snap.torque_ff_q20, torque, sizeof torque);
            {
                /* the reference position of the application's tracking check is the same */
                mec_traj_ref_t r2;
                assert_int_equal(mec_control_reference(&ctl, &r2), MEC_OK);
                assert_true(r2.x_q32_m == want.x_q32_m && r2.y_q32_m == want.y_q32_m && r2.psi == want.psi);
            }
            mec_odom_velocity(&ctl.odom, vel);
            assert_memory_equal(snap.odom_vel_q24, vel, sizeof vel);
            for (i = 0; i < 4; ++i) {
                rate[i] = out.rate_meas_q16[i] / 65536.0;
                slip += ctl.geom.null_q30[i] / 1073741824.0 * rate[i];
            }
            for (k = 0; k < 3; ++k) {
                double v = 0.0;
                for (i = 0; i < 4; ++i) v += ctl.geom.kinv_q30[k][i] / 1073741824.0 * rate[i];
                assert_true(fabs(vel[k] / 16777216.0 - v) < 2e-4);
            }
            assert_true(fabs(snap.slip_step_q16_rad_s / 65536.0 - slip) < 2e-4);
        }
        assert_true(checked > 40);
        /* idle: the pose at the tick's start, zero motion and torques */
        mec_control_stop(&ctl);
        assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_ERR_STATE);
        {
            mec_ctl_input_t in;
            mec_ctl_output_t out;
            const mec_pose_t pose = ctl.odom.pose;
            int i;
            pl.nu[0] = 0.5;
            plant_step(&pl, (double[4]){0, 0, 0, 0}, 1e-3);
            plant_counts(&pl, in.enc_counts, 32);
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_OK);
            assert_true(snap.ref.x_q32_m == pose.x_q32_m && snap.ref.y_q32_m == pose.y_q32_m);
            assert_true(snap.ref.psi == mec_pose_heading(&pose));
            assert_int_equal(snap.ref.vx_q24_m_s, 0);
            assert_int_equal(snap.nu_ref.vx_q24_m_s, 0);
            for (i = 0; i < 4; ++i) assert_int_equal(snap.torque_ff_q20[i], 0);
            assert_true(ctl.odom.pose.x_q32_m != pose.x_q32_m); /* odometry moved on */
        }
        /* a parameter change invalidates it until the next tick */
        assert_int_equal(mec_control_set_params(&ctl, &p), MEC_OK);
        assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_ERR_STATE);
        assert_int_equal(mec_control_snapshot(NULL, &snap), MEC_ERR_NULL);
        assert_int_equal(mec_control_snapshot(&ctl, NULL), MEC_ERR_NULL);
        assert_int_equal(mec_control_reference(&ctl, NULL), MEC_ERR_NULL);
        assert_int_equal(mec_control_reference(&ctl, &snap.ref), MEC_ERR_STATE);
    }
}

/*
 * The tick's shortcuts give the bits of the general arithmetic on both sides of their bounds:
 * the world-to-body rotation without saturation (taken when the four world inputs are below
 * 2^29: 32 m/s, 512 m/s^2) against the saturating 64-bit rotation, through the reference
 * rates and the feedforward voltages; the measured rates of 16-bit encoders as one 32-bit
 * product (taken when rate_per_count < 2^15) against the saturated, clamped 64-bit product,
 * at the extreme deltas +-2^15 and at cpr on both sides of rate_per_count = 2^15.
 */
static void test_tick_shortcuts(void **state)
{
    /* cpr and period: the kit's own, rate_per_count 2^15 - 1, 2^15, 2^15 + 1, far above */
    static const int32_t cprs[][3] = {{0, 0, 0}, {50267, 250, 32767}, {25133, 500, 32768}, {12566, 1000, 32769}, {1000, 1000, 0}};
    static const int32_t deltas[][4] = {{-32768, 32767, 0, 1}, {32767, -32768, -1, 12345}, {100, -100, 7, -7}};
    mec_robot_params_t p;
    int fast_ticks = 0, slow_ticks = 0;
    size_t ci, di;
    (void)state;
    /* The segment check keeps real references far below 2^29 (about 5 m/s and 80 m/s^2 per
     * axis), so the inputs at and beyond the bound are written into the caller-owned cache of
     * a loaded trajectory: constant x, y velocity and acceleration polynomials (the constant
     * term in the output's own format) and a constant heading. */
    enum { B = 1 << 29 }; /* the bound of the shortcut */
    static const int32_t vals[] = {0, B - 1, -(B - 1), B, -B, 1 << 30, INT32_MAX, INT32_MIN, 123456789};
    static const uint32_t headings[] = {0u, 1u << 29, 3u << 29, 0u - (1u << 29), 0x12345678u};
    mec_traj_coef_t cache[3];
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    mec_ctl_t ctl;
    plant_t pl;
    size_t k, vi, hi;
    robot_kit(&p);
    make_ctl(&ctl, &p, &pl);
    assert_true(ctl.geom.ffv_fused);
    assert_int_equal(mec_control_start_cached(&ctl, &start, segs, (uint32_t)make_traj(&start, segs, 1.0, 1.0), cache, NULL),
                     MEC_OK);
    for (hi = 0; hi < sizeof headings / sizeof headings[0]; ++hi) {
        for (k = 0; k < 5; ++k) { /* k = 4: all four at the largest value that takes the shortcut */
            for (vi = 0; vi < sizeof vals / sizeof vals[0]; ++vi) {
                mec_ctl_input_t in;
                mec_ctl_output_t out;
                mec_traj_ref_t want;
                mec_body_vel_t nu;
                mec_body_acc_t acc;
                int32_t s30, c30, rate[4], ff[4], w[4];
                int i, j;
                mec_traj_coef_t *c = &cache[ctl.traj.index];
                for (i = 0; i < 4; ++i) w[i] = (i & 1) ? -(B - 1) : B - 1;
                if (k < 4) w[k] = vals[vi];
                c->psi0 = headings[hi];
                for (j = 0; j < 6; ++j) c->pos[2][j] = 0;
                for (i = 0; i < 2; ++i) {
                    for (j = 0; j < 5; ++j) c->vel[i][j] = (j == 0) ? w[i] : 0;
                    for (j = 0; j < 4; ++j) c->acc[i][j] = (j == 0) ? w[2 + i] : 0;
                    c->vel_shr[i] = 0u; /* Q24 */
                    c->acc_shr[i] = 0u; /* Q20 */
                }
                mec_traj_eval(&ctl.traj, &want);
                assert_int_equal(want.vx_q24_m_s, w[0]);
                assert_int_equal(want.ay_q20_m_s2, w[3]);
                for (i = 0; i < 4; ++i) in.enc_counts[i] = ctl.odom.last_counts[i]; /* standing still */
                assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
                {
                    const int slow = (llabs((long long)w[0]) >= B) || (llabs((long long)w[1]) >= B) ||
                                     (llabs((long long)w[2]) >= B) || (llabs((long long)w[3]) >= B);
                    slow_ticks += slow;
                    fast_ticks += !slow;
                }
                mec_sincos(want.psi, &s30, &c30);
                ref_rot_minus(c30, s30, want.vx_q24_m_s, want.vy_q24_m_s, &nu.vx_q24_m_s, &nu.vy_q24_m_s);
                nu.omega_q24_rad_s = want.omega_q24_rad_s;
                ref_rot_minus(c30, s30, want.ax_q20_m_s2, want.ay_q20_m_s2, &acc.ax_q20_m_s2, &acc.ay_q20_m_s2);
                acc.alpha_q20_rad_s2 = want.alpha_q20_rad_s2;
                mec_kin_inverse(&ctl.geom, &nu, rate);
                assert_memory_equal(out.rate_ref_q16, rate, sizeof rate);
                mec_alloc_ff_voltages(&ctl.geom, &nu, &acc, rate, ff);
                assert_memory_equal(out.volt_ff_q16, ff, sizeof ff);
            }
        }
    }
    print_message("rotation shortcut: %d ticks below the bound, %d at or above\n", fast_ticks, slow_ticks);
    assert_true(fast_ticks >= 40);
    assert_true(slow_ticks >= 80);

    for (ci = 0; ci < sizeof cprs / sizeof cprs[0]; ++ci) {
        int clamped = 0;
        robot_kit(&p);
        p.encoder_bits = 16;
        if (cprs[ci][0] != 0) {
            p.encoder_cpr = cprs[ci][0];
            p.control_period_us = cprs[ci][1];
        }
        make_ctl(&ctl, &p, &pl);
        if (cprs[ci][2] != 0) assert_int_equal(ctl.geom.rate_per_count_q16, cprs[ci][2]);
        for (di = 0; di < sizeof deltas / sizeof deltas[0]; ++di) {
            mec_ctl_input_t in;
            mec_ctl_output_t out;
            int i;
            for (i = 0; i < 4; ++i) {
                in.enc_counts[i] = (ctl.odom.last_counts[i] + (uint32_t)deltas[di][i]) & 0xFFFFu;
            }
            (void)mec_control_cycle(&ctl, &in, &out); /* odometry may refuse such a step */
            for (i = 0; i < 4; ++i) {
                const int64_t r = (int64_t)deltas[di][i] * ctl.geom.rate_per_count_q16;
                const int64_t want = (r > (1 << 30) - 1) ? (1 << 30) - 1 : (r < -(1 << 30)) ? -(1 << 30) : r;
                clamped |= (want != r);
                assert_true(out.rate_meas_q16[i] == want);
            }
        }
        /* the general path's clamp acts exactly from rate_per_count 2^15 + 1 on */
        assert_int_equal(clamped, ctl.geom.rate_per_count_q16 > 32768);
    }
}

/* mec_traj_eval_motion is the motion part of mec_traj_eval; mec_traj_eval_at evaluates a
 * segment already left exactly as mec_traj_eval did while it was active, and refuses others. */
static void test_traj_eval_parts(void **state)
{
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    mec_traj_coef_t cache[3];
    int cached;
    (void)state;
    for (cached = 0; cached < 2; ++cached) {
        mec_traj_t tr;
        const int n = make_traj(&start, segs, 1.0, 1.0);
        uint32_t k;
        if (cached) {
            assert_int_equal(mec_traj_load_cached(&tr, &start, segs, (uint32_t)n, cache, NULL), MEC_OK);
        } else {
            assert_int_equal(mec_traj_load(&tr, &start, segs, (uint32_t)n, NULL), MEC_OK);
        }
        for (k = 0; k < 3400u; k += 7u) {
            mec_traj_ref_t a, b;
            mec_traj_motion_t m;
            const uint32_t idx = tr.index, el = tr.elapsed_us;
            mec_traj_eval(&tr, &a);
            mec_traj_eval_motion(&tr, &m);
            assert_true(m.psi == a.psi);
            assert_int_equal(m.vx_q24_m_s, a.vx_q24_m_s);
            assert_int_equal(m.vy_q24_m_s, a.vy_q24_m_s);
            assert_int_equal(m.omega_q24_rad_s, a.omega_q24_rad_s);
            assert_int_equal(m.ax_q20_m_s2, a.ax_q20_m_s2);
            assert_int_equal(m.ay_q20_m_s2, a.ay_q20_m_s2);
            assert_int_equal(m.alpha_q20_rad_s2, a.alpha_q20_rad_s2);
            (void)mec_traj_advance(&tr, 7000u); /* crosses every switch */
            assert_int_equal(mec_traj_eval_at(&tr, idx, el, &b), MEC_OK);
            assert_true(a.x_q32_m == b.x_q32_m && a.y_q32_m == b.y_q32_m && a.psi == b.psi);
            assert_true(a.vx_q24_m_s == b.vx_q24_m_s && a.vy_q24_m_s == b.vy_q24_m_s && a.omega_q24_rad_s == b.omega_q24_rad_s);
            assert_true(a.ax_q20_m_s2 == b.ax_q20_m_s2 && a.ay_q20_m_s2 == b.ay_q20_m_s2 &&
                        a.alpha_q20_rad_s2 == b.alpha_q20_rad_s2);
            if (tr.index < tr.count) {
                assert_int_equal(mec_traj_eval_at(&tr, tr.index + 1u, 0u, &b), MEC_ERR_ARG);
                assert_int_equal(mec_traj_eval_at(&tr, tr.index, segs[tr.index].duration_us + 1u, &b), MEC_ERR_ARG);
            }
        }
        assert_int_equal(mec_traj_eval_at(NULL, 0u, 0u, NULL), MEC_ERR_NULL);
    }
    /* an uncached trajectory whose buffer changed after a switch: refused, not a wrong value */
    {
        mec_traj_t tr;
        mec_traj_ref_t b;
        const int n = make_traj(&start, segs, 1.0, 1.0);
        assert_int_equal(mec_traj_load(&tr, &start, segs, (uint32_t)n, NULL), MEC_OK);
        (void)mec_traj_advance(&tr, 1000500u);
        assert_int_equal(tr.index, 1u);
        segs[0].duration_us = 1u;
        assert_int_equal(mec_traj_eval_at(&tr, 0u, 999000u, &b), MEC_ERR_STATE);
    }
}

/*
 * The slip flag on quantised counts (the encoder's floor of the wheel angle): a clean run of
 * the no-slip plant raises no flag, neither at the default threshold nor at a threshold below
 * the quantisation floor (raised to the floor), although its per-step residual passes the
 * threshold many times (one count per period is 4.8 rad/s here); one wheel running 8 rad/s
 * off the rigid motion raises it within a few filter time constants and keeps it.
 */
static void test_slip_flag(void **state)
{
    mec_robot_params_t p;
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    int pass;
    (void)state;
    for (pass = 0; pass < 3; ++pass) {
        mec_ctl_t ctl;
        plant_t pl;
        int t;
        int step_over = 0;
        int flagged = 0;
        int first_flag = -1;
        const int n = make_traj(&start, segs, 1.0, 1.5);
        robot_kit(&p);
        p.slip_threshold_mrad_s = (pass == 1) ? 1 : 2000;
        make_ctl(&ctl, &p, &pl);
        assert_true(ctl.geom.slip_floor_q16 > 0);
        assert_int_equal(ctl.geom.slip_flag_q16, (pass == 1) ? ctl.geom.slip_floor_q16 : ctl.geom.slip_threshold_q16);
        assert_int_equal(mec_control_start(&ctl, &start, segs, (uint32_t)n, NULL), MEC_OK);
        for (t = 0; t < 3500; ++t) {
            mec_ctl_input_t in;
            mec_ctl_output_t out;
            mec_ctl_snapshot_t snap;
            double u[4];
            int i;
            plant_counts(&pl, in.enc_counts, 32);
            if (pass == 2) {
                /* wheel 1 slips: its encoder turns 8 rad/s faster than the rigid motion */
                const double extra = 8.0 * t * 1e-3 * pl.cpr / (2.0 * PI);
                in.enc_counts[0] += (uint32_t)(int64_t)floor(extra);
            }
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            assert_int_equal(mec_control_snapshot(&ctl, &snap), MEC_OK);
            if (abs(snap.slip_step_q16_rad_s) > ctl.geom.slip_threshold_q16) ++step_over;
            if (out.flags & MEC_CTL_FLAG_SLIP) {
                ++flagged;
                if (first_flag < 0) first_flag = t;
            }
            for (i = 0; i < 4; ++i) u[i] = out.volt_q16[i] / 65536.0;
            plant_step(&pl, u, 1e-3);
        }
        print_message("slip pass %d: per-step residual over the threshold %d ticks, flag %d ticks (first %d)\n", pass,
                      step_over, flagged, first_flag);
        if (pass < 2) {
            assert_true(step_over > 50); /* the unfiltered residual would have flagged */
            assert_int_equal(flagged, 0);
        } else {
            assert_true(first_flag >= 0 && first_flag < 100);
            assert_true(flagged > 3500 - 150);
        }
    }
}

/*
 * The PI with anti-windup against its contract (mec_control.h), term by term, for gains on
 * both sides of the bounds below which the tick skips the per-term limits, and for gains
 * large enough that the limits act. Measured rates from random count steps make large errors.
 */
/*
 * The encoder plausibility limit (mec_geometry.h, rate_plaus_q16): MEC_GEOM_RATE_MARGIN times
 * the no-load wheel rate at the supply limit, U_lim C_u / C_v of the double model. A count
 * change one count above it in one tick is refused as odometry refuses a step (status, flag,
 * counted, pose unchanged, the counts resynchronised); one at it is accepted; both signs, on
 * 16- and 32-bit counters.
 */
static void test_encoder_plausibility(void **state)
{
    int bits;
    (void)state;
    for (bits = 16; bits <= 32; bits += 16) {
        mec_robot_params_t p;
        mec_ctl_t ctl;
        plant_t pl;
        mec_ctl_input_t in;
        mec_ctl_output_t out;
        int32_t dmax;
        int sign, i;
        robot_kit(&p);
        p.encoder_bits = bits;
        make_ctl(&ctl, &p, &pl);
        {
            const double w0 = p.supply_limit_mv * 1e-3 * pl.md.cu / pl.md.cv;
            const double plaus = ctl.geom.rate_plaus_q16 / 65536.0;
            print_message("plausibility (%d-bit): limit %.3f rad/s, no-load %.3f rad/s\n", bits, plaus, w0);
            assert_true(fabs(plaus - MEC_GEOM_RATE_MARGIN * w0) < 1e-4 * plaus);
        }
        dmax = ctl.geom.rate_plaus_q16 / ctl.geom.rate_per_count_q16;
        assert_true((dmax > 0) && (dmax + 1 < 32768));
        for (sign = -1; sign <= 1; sign += 2) {
            mec_pose_t before;
            const uint32_t mask = (bits == 16) ? 0xFFFFu : 0xFFFFFFFFu;
            uint32_t faults0;
            for (i = 0; i < 4; ++i) in.enc_counts[i] = ctl.odom.last_counts[i];
            in.enc_counts[2] = (ctl.odom.last_counts[2] + (uint32_t)(sign * dmax)) & mask;
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            assert_false(out.flags & MEC_CTL_FLAG_ODOM_FAULT);
            before = ctl.odom.pose;
            faults0 = ctl.odom_faults;
            in.enc_counts[2] = (ctl.odom.last_counts[2] + (uint32_t)(sign * (dmax + 1))) & mask;
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_ERR_ODOM_DELTA);
            assert_int_equal(out.status, MEC_ERR_ODOM_DELTA);
            assert_true(out.flags & MEC_CTL_FLAG_ODOM_FAULT);
            assert_int_equal(ctl.odom_faults, faults0 + 1u);
            assert_memory_equal(&ctl.odom.pose, &before, sizeof before);
            for (i = 0; i < 4; ++i) assert_int_equal(out.volt_q16[i], 0);
            /* resynchronised: no motion from the new counts is a good step */
            assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
            assert_memory_equal(&ctl.odom.pose, &before, sizeof before);
        }
    }
}

/*
 * The period's two calls: mec_control_tick then mec_control_odometry give, bit for bit, what
 * mec_control_cycle gives, and the tick's voltages are final before the odometry step runs.
 * Misuse gets MEC_ERR_STATE: an odometry step without a tick changes nothing; a tick whose last
 * period had no odometry step commands zero and holds the integrators, and the odometry step
 * after it integrates the counts of both periods. A step odometry refuses with plausible
 * rates (more than 0.5 m in one period) zeroes the voltages the tick computed.
 */
static void test_tick_then_odometry(void **state)
{
    mec_robot_params_t p;
    mec_ctl_t a, b;
    plant_t pl;
    mec_traj_point_t start;
    mec_traj_segment_t segs[3];
    int t, i;
    (void)state;
    start_general_drive(&a, &p, &pl, &start, segs);
    b = a;
    for (t = 0; t < 1500; ++t) {
        mec_ctl_input_t in;
        mec_ctl_output_t oa, ob;
        int32_t after_tick[4];
        double u[4];
        memset(&oa, 0x55, sizeof oa);
        memset(&ob, 0x55, sizeof ob);
        plant_counts(&pl, in.enc_counts, 32);
        assert_int_equal(mec_control_cycle(&a, &in, &oa), MEC_OK);
        assert_int_equal(mec_control_tick(&b, &in, &ob), MEC_OK);
        memcpy(after_tick, ob.volt_q16, sizeof after_tick);
        assert_int_equal(mec_control_odometry(&b, &in, &ob), MEC_OK);
        assert_memory_equal(&oa, &ob, sizeof oa);
        assert_memory_equal(after_tick, ob.volt_q16, sizeof after_tick);
        assert_memory_equal(&a, &b, sizeof a);
        for (i = 0; i < 4; ++i) u[i] = oa.volt_q16[i] / 65536.0;
        plant_step(&pl, u, 1e-3);
    }
    assert_true(a.slip_filt_q16 != 0 || a.odom.pose.x_q32_m != 0); /* the steps did run */
    {
        mec_ctl_input_t in;
        mec_ctl_output_t o;
        mec_ctl_t before;
        mec_pose_t pose_before;
        int32_t integ[4];
        plant_counts(&pl, in.enc_counts, 32);
        /* an odometry step with no tick since the last one: refused, nothing changes */
        before = b;
        memset(&o, 0, sizeof o);
        assert_int_equal(mec_control_odometry(&b, &in, &o), MEC_ERR_STATE);
        assert_memory_equal(&before, &b, sizeof b);
        /* two ticks without the odometry step between them: the second commands nothing */
        assert_int_equal(mec_control_tick(&b, &in, &o), MEC_OK);
        pose_before = b.odom.pose;
        memcpy(integ, b.integ_q24, sizeof integ);
        for (i = 0; i < 4; ++i) in.enc_counts[i] += 3u;
        assert_int_equal(mec_control_tick(&b, &in, &o), MEC_ERR_STATE);
        assert_int_equal(o.status, MEC_ERR_STATE);
        assert_true(o.flags & MEC_CTL_FLAG_ODOM_FAULT);
        for (i = 0; i < 4; ++i) assert_int_equal(o.volt_q16[i], 0);
        assert_memory_equal(integ, b.integ_q24, sizeof integ);
        /* the odometry step takes both periods' counts: the pose moves, nothing is refused */
        assert_int_equal(mec_control_odometry(&b, &in, &o), MEC_OK);
        assert_int_equal(o.status, MEC_ERR_STATE); /* the period's status stays the tick's */
        assert_memory_equal(b.odom.last_counts, in.enc_counts, sizeof in.enc_counts);
        assert_true(memcmp(&pose_before, &b.odom.pose, sizeof pose_before) != 0);
        assert_int_equal(b.odom_faults, 0u);
        /* and the next period is a normal one */
        assert_int_equal(mec_control_cycle(&b, &in, &o), MEC_OK);
        assert_false(o.flags & MEC_CTL_FLAG_ODOM_FAULT);
    }

    /* A fast robot whose plausibility limit is the 16384 rad/s clamp: 122 counts of a 64-count
     * encoder in 1 ms on every wheel is 12,000 rad/s, plausible, but 0.6 m along x in one
     * period, a step odometry refuses. */
    robot_kit(&p);
    p.motor_voltage_nom_mv = 3000;
    p.motor_speed_nom_mrad_s = 2000000;
    p.gear_ratio_milli = 1000;
    p.supply_limit_mv = 48000;
    p.encoder_cpr = 64;
    p.encoder_bits = 32;
    p.control_period_us = 1000;
    make_ctl(&a, &p, &pl);
    assert_int_equal(a.geom.rate_plaus_q16, 1 << 30);
    assert_int_equal(mec_control_start(&a, &start, segs, 3, NULL), MEC_OK);
    {
        mec_ctl_input_t in;
        mec_ctl_output_t o;
        const mec_pose_t pose_before = a.odom.pose;
        int any = 0;
        for (i = 0; i < 4; ++i) in.enc_counts[i] = a.odom.last_counts[i] + 122u;
        assert_int_equal(mec_control_tick(&a, &in, &o), MEC_OK);
        for (i = 0; i < 4; ++i) any |= (o.volt_q16[i] != 0);
        assert_true(any); /* the tick commands: the rates are plausible */
        assert_false(o.flags & MEC_CTL_FLAG_ODOM_FAULT);
        assert_int_equal(mec_control_odometry(&a, &in, &o), MEC_ERR_ODOM_STEP);
        assert_int_equal(o.status, MEC_ERR_ODOM_STEP);
        assert_true(o.flags & MEC_CTL_FLAG_ODOM_FAULT);
        for (i = 0; i < 4; ++i) assert_int_equal(o.volt_q16[i], 0);
        assert_int_equal(a.odom_faults, 1u);
        assert_memory_equal(&pose_before, &a.odom.pose, sizeof pose_before);
        assert_memory_equal(a.odom.last_counts, in.enc_counts, sizeof in.enc_counts);
    }
}

static void test_pi_law(void **state)
{
    /* kp, ki, and the robot: 0 the kit, 1 the general robot (|n_i| differ: the pair search) */
    static const int32_t gains[][3] = {
        {20000, 400000, 0},        /* kit profile */
        {249999, 488000, 0},       /* just below both bounds (2^22 in Q24; 2^19 in Q30 at 1 kHz) */
        {250000, 488300, 0},       /* just above both */
        {20000, 488300, 0},        /* one below, one above */
        {120000000, 1900000000, 0}, /* the per-term limits act */
        {20000, 400000, 1},        /* the general robot, pi_fast */
        {250000, 488300, 1}        /* the general robot, pi_general */
    };
    uint64_t rng = 0x0123456789ABCDEFu;
    size_t gi;
    (void)state;
    for (gi = 0; gi < sizeof gains / sizeof gains[0]; ++gi) {
        mec_robot_params_t p;
        mec_ctl_t ctl;
        plant_t pl;
        mec_traj_point_t start;
        mec_traj_segment_t segs[3];
        uint32_t counts[4];
        int checked = 0;
        int saturated = 0;
        int limited = 0;
        int held = 0;
        int k, i;
        const int n = make_traj(&start, segs, 1.0, 1.0);
        if (gains[gi][2] != 0) {
            robot_general(&p);
        } else {
            robot_kit(&p);
        }
        p.rate_kp_uv_per_rad_s = gains[gi][0];
        p.rate_ki_uv_per_rad = gains[gi][1];
        make_ctl(&ctl, &p, &pl);
        assert_int_equal(mec_control_start(&ctl, &start, segs, (uint32_t)n, NULL), MEC_OK);
        for (i = 0; i < 4; ++i) counts[i] = ctl.odom.last_counts[i];
        for (k = 0; k < 600; ++k) {
            mec_ctl_input_t in;
            mec_ctl_output_t out;
            int32_t integ0[4];
            const int32_t lim = ctl.geom.supply_q16 * 256;
            const int64_t kp = ctl.geom.kp_q24;
            const int64_t ki = ctl.geom.ki_dt_q30;
            int64_t unsat[4], e[4];
            int32_t sat_in[4];
            uint32_t sat;
            for (i = 0; i < 4; ++i) {
                /* steps of up to +-2^(2..4) counts (up to 76 rad/s), so that some errors are
                 * large, inside the plausibility limit (127 rad/s here) that would refuse them */
                rng = rng * 6364136223846793005u + 1442695040888963407u;
                counts[i] += (uint32_t)((int32_t)((rng >> 40) % (2u << ((rng >> 20) % 3u + 2u))) - (int32_t)(1u << ((rng >> 20) % 3u + 2u)));
                in.enc_counts[i] = (p.encoder_bits == 16) ? (counts[i] & 0xFFFFu) : counts[i];
                integ0[i] = ctl.integ_q24[i];
            }
            if (mec_control_cycle(&ctl, &in, &out) != MEC_OK) continue;
            sat = out.flags & (MEC_CTL_FLAG_SAT_NULL | MEC_CTL_FLAG_SAT_SCALED);
            for (i = 0; i < 4; ++i) {
                const int64_t r = out.rate_ref_q16[i];
                int64_t pterm, ff, integ;
                e[i] = ((r > (1 << 30) - 1) ? (1 << 30) - 1 : (r < -(1 << 30)) ? -(1 << 30) : r) - out.rate_meas_q16[i];
                pterm = ref_round(kp * e[i], 24, -(1 << 29), (1 << 29) - 1);
                ff = out.volt_ff_q16[i];
                ff = (ff > (1 << 29) - 1) ? (1 << 29) - 1 : (ff < -(1 << 29)) ? -(1 << 29) : ff;
                unsat[i] = pterm + ref_round(integ0[i], 8, INT32_MIN, INT32_MAX) + ff;
                limited |= (pterm == (1 << 29) - 1) || (pterm == -(1 << 29));
                if (sat == 0u) assert_true(out.volt_q16[i] == unsat[i]);
                sat_in[i] = (int32_t)unsat[i];
                if ((sat != 0u) && (((e[i] > 0) && (unsat[i] > 0)) || ((e[i] < 0) && (unsat[i] < 0)))) {
                    assert_int_equal(ctl.integ_q24[i], integ0[i]);
                    held++;
                } else {
                    integ = integ0[i] + ref_round(ki * e[i], 22, -(1 << 28), (1 << 28) - 1);
                    integ = (integ > lim) ? lim : (integ < -lim) ? -lim : integ;
                    assert_true(ctl.integ_q24[i] == integ);
                }
            }
            if (sat != 0u) {
                /* the saturated command is mec_alloc_saturate's of the unsaturated one, bit
                 * for bit, whatever form the tick computes it in */
                assert_int_equal(mec_alloc_saturate(&ctl.geom, sat_in, ctl.geom.supply_q16), sat);
                assert_memory_equal(sat_in, out.volt_q16, sizeof sat_in);
                saturated++;
            }
            checked++;
        }
        assert_true(checked > 500);
        assert_true(saturated > 0);
        print_message("pi law: %s, kp_q24 %ld ki_dt_q30 %ld (pi_fast %d), %d ticks checked, %d saturated, %d integrators held\n",
                      (gains[gi][2] != 0) ? "general" : "kit", (long)ctl.geom.kp_q24, (long)ctl.geom.ki_dt_q30,
                      (int)ctl.geom.pi_fast, checked, saturated, held);
        if (gi == 4) assert_true(limited);
        /* every gain pair saturates some ticks, so both PI forms (pi_fast 1 and 0) are seen
         * holding integrators, not only stepping them */
        assert_true(held > 0);
    }
}

/*
 * The integrator clamp at both limits, through the tick, for both PI forms (pi_fast 1 and 0).
 * A forward run whose wheels turn twice as fast as the reference (e < 0) drives every
 * integrator down to -supply: the feedforward, above the supply, keeps the command positive
 * against the error and the integrator, so no winding test holds it. The same backwards
 * (e > 0, u < 0) drives them up to +supply. The counts are made from the last tick's
 * reference rates, so the error stays about -ref.
 */
static void test_integrator_limits(void **state)
{
    static const int32_t ki_uv_per_rad[] = {400000, 488300}; /* pi_fast 1, then 0 */
    size_t gi;
    (void)state;
    for (gi = 0; gi < sizeof ki_uv_per_rad / sizeof ki_uv_per_rad[0]; ++gi) {
        mec_robot_params_t p;
        mec_ctl_t ctl;
        plant_t pl;
        mec_traj_point_t start;
        mec_traj_segment_t segs[4];
        uint32_t counts[4];
        double carry[4] = {0, 0, 0, 0};
        int32_t rate_ref[4] = {0, 0, 0, 0};
        int phase, k, i;
        double noload_rad_s, v_um_s;
        robot_kit(&p);
        p.rate_ki_uv_per_rad = ki_uv_per_rad[gi];
        make_ctl(&ctl, &p, &pl);
        assert_int_equal(ctl.geom.pi_fast, (gi == 0) ? 1 : 0);
        /* forward at 1.5 times the no-load wheel rate supply / kv (so the feedforward is above
         * the supply, and twice it, the measured rate, stays inside the plausibility limit of
         * MEC_GEOM_RATE_MARGIN times the no-load rate): 1.2 s of cruise after 0.2 s of
         * acceleration, then a reversal to the same speed backwards and 1.8 s of it */
        noload_rad_s = (double)ctl.geom.supply_q16 / 65536.0 / ((double)ctl.geom.kv_q24 / 16777216.0);
        v_um_s = 1.5 * noload_rad_s * p.wheel_radius_um;
        assert_true(2.0 * 1.5 < (double)MEC_GEOM_RATE_MARGIN);
        memset(&start, 0, sizeof start);
        memset(segs, 0, sizeof segs);
        segs[0].duration_us = 200000;
        segs[0].end.vx_um_s = (int32_t)v_um_s;
        segs[0].end.x_um = (int32_t)(v_um_s * 0.1);
        segs[1].duration_us = 1200000;
        segs[1].end = segs[0].end;
        segs[1].end.x_um += (int32_t)(v_um_s * 1.2);
        segs[2].duration_us = 400000;
        segs[2].end.x_um = segs[1].end.x_um;
        segs[2].end.vx_um_s = -(int32_t)v_um_s;
        segs[3].duration_us = 1800000;
        segs[3].end = segs[2].end;
        segs[3].end.x_um -= (int32_t)(v_um_s * 1.8);
        assert_int_equal(mec_control_start(&ctl, &start, segs, 4, NULL), MEC_OK);
        for (i = 0; i < 4; ++i) counts[i] = ctl.odom.last_counts[i];
        for (phase = 0; phase < 2; ++phase) {
            const int32_t lim = ctl.geom.supply_q16 * 256;
            /* phase 0: the forward cruise; phase 1: the backward run after the reversal */
            const int ticks = (phase == 0) ? 1400 : 2000;
            for (k = 0; k < ticks; ++k) {
                mec_ctl_input_t in;
                mec_ctl_output_t out;
                for (i = 0; i < 4; ++i) {
                    /* twice the reference rate, in counts (rate_per_count rad/s per count) */
                    carry[i] += 2.0 * rate_ref[i] / ctl.geom.rate_per_count_q16;
                    counts[i] += (uint32_t)(int32_t)floor(carry[i]);
                    carry[i] -= floor(carry[i]);
                    in.enc_counts[i] = (p.encoder_bits == 16) ? (counts[i] & 0xFFFFu) : counts[i];
                }
                assert_int_equal(mec_control_cycle(&ctl, &in, &out), MEC_OK);
                for (i = 0; i < 4; ++i) rate_ref[i] = out.rate_ref_q16[i];
                if (k == ticks - 1) {
                    print_message("integrator limits: ki %ld uV/rad, phase %d: integ %ld %ld %ld %ld, limit %ld, "
                                  "flags 0x%lx\n",
                                  (long)ki_uv_per_rad[gi], phase, (long)ctl.integ_q24[0], (long)ctl.integ_q24[1],
                                  (long)ctl.integ_q24[2], (long)ctl.integ_q24[3], (long)lim, (unsigned long)out.flags);
                    for (i = 0; i < 4; ++i) {
                        assert_int_equal(ctl.integ_q24[i], (phase == 0) ? -lim : lim);
                    }
                }
            }
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tracking),
        cmocka_unit_test(test_tick_shortcuts),
        cmocka_unit_test(test_feedback_corrects_model_error),
        cmocka_unit_test(test_saturation_and_windup),
        cmocka_unit_test(test_idle_and_faults),
        cmocka_unit_test(test_atomic_set_and_start),
        cmocka_unit_test(test_deterministic_and_stop),
        cmocka_unit_test(test_pi_law),
        cmocka_unit_test(test_integrator_limits),
        cmocka_unit_test(test_tick_then_odometry),
        cmocka_unit_test(test_encoder_plausibility),
        cmocka_unit_test(test_snapshot_matches_tick),
        cmocka_unit_test(test_traj_eval_parts),
        cmocka_unit_test(test_slip_flag),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
