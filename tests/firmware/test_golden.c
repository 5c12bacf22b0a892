/*
 * test_golden.c - replays the golden vectors of the double-precision host model through the
 * core's public API and checks every output against its expected value and tolerance.
 *
 * The vectors are written by `python -m mecanum.fw.vectors --out build/vectors` (make vectors);
 * the directory comes from the environment variable MEC_VECTORS_DIR. Their format is described
 * in host/src/mecanum/fw/vectors.py and docs/verification.md. A missing file, a malformed line
 * or a robot the core refuses is a failure, never a skip: the vectors are part of the test.
 *
 * Robots are set the way a host sets them: from mec_param_defaults, each named parameter is
 * found in mec_param_table, range-checked with mec_param_check and written at the table's
 * offset; then mec_geom_compute validates the whole robot.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec.h"
#include "mecanum/mec_params.h"

static const double PI = 3.14159265358979323846;

/* ---- reading ---------------------------------------------------------------------------- */

typedef struct vec_file {
    FILE *f;
    char path[1024];
    unsigned line_records;
} vec_file_t;

static void vec_open(vec_file_t *v, const char *name, const char *kind)
{
    const char *dir = getenv("MEC_VECTORS_DIR");
    char word[64];
    char got_kind[64];
    int version = 0;
    if (dir == NULL || dir[0] == '\0') {
        print_error("MEC_VECTORS_DIR is not set: run the tests through `make fw-test` (it makes the vectors)\n");
        fail();
    }
    (void)snprintf(v->path, sizeof v->path, "%s/%s", dir, name);
    v->f = fopen(v->path, "r");
    if (v->f == NULL) {
        print_error("%s: cannot open (run `make vectors`)\n", v->path);
        fail();
    }
    if (fscanf(v->f, "%63s %d %63s", word, &version, got_kind) != 3 || strcmp(word, "MECVEC") != 0 ||
        version != 1 || strcmp(got_kind, kind) != 0) {
        print_error("%s: not a version 1 '%s' vector file\n", v->path, kind);
        fail();
    }
    v->line_records = 0;
}

static void vec_close(vec_file_t *v)
{
    if (v->f != NULL) {
        (void)fclose(v->f);
        v->f = NULL;
    }
}

/* Next keyword; returns 0 at END. */
static int vec_keyword(vec_file_t *v, char word[64])
{
    if (fscanf(v->f, "%63s", word) != 1) {
        print_error("%s: unexpected end of file (no END)\n", v->path);
        fail();
    }
    return strcmp(word, "END") != 0;
}

static void vec_expect(vec_file_t *v, const char *want, char word[64])
{
    if (!vec_keyword(v, word) || strcmp(word, want) != 0) {
        print_error("%s: expected %s, found %s\n", v->path, want, word);
        fail();
    }
}

static long long vec_int(vec_file_t *v)
{
    long long x = 0;
    if (fscanf(v->f, "%lld", &x) != 1) {
        print_error("%s: malformed integer after %u records\n", v->path, v->line_records);
        fail();
    }
    return x;
}

static unsigned long long vec_uint(vec_file_t *v)
{
    unsigned long long x = 0;
    if (fscanf(v->f, "%llu", &x) != 1) {
        print_error("%s: malformed unsigned integer after %u records\n", v->path, v->line_records);
        fail();
    }
    return x;
}

static double vec_real(vec_file_t *v)
{
    double x = 0;
    if (fscanf(v->f, "%lf", &x) != 1) {
        print_error("%s: malformed number after %u records\n", v->path, v->line_records);
        fail();
    }
    return x;
}

static int32_t vec_i32(vec_file_t *v)
{
    const long long x = vec_int(v);
    if (x < INT32_MIN || x > INT32_MAX) {
        print_error("%s: %lld does not fit int32_t\n", v->path, x);
        fail();
    }
    return (int32_t)x;
}

static uint32_t vec_u32(vec_file_t *v)
{
    const unsigned long long x = vec_uint(v);
    if (x > UINT32_MAX) {
        print_error("%s: %llu does not fit uint32_t\n", v->path, x);
        fail();
    }
    return (uint32_t)x;
}

/* Reads "ROBOT <name> <n>" (the keyword already consumed) and n parameter lines. */
static void vec_robot(vec_file_t *v, char name[64], mec_robot_params_t *params, mec_geom_t *geom)
{
    long long n;
    long long i;
    mec_status_t st;
    if (fscanf(v->f, "%63s", name) != 1) {
        print_error("%s: ROBOT without a name\n", v->path);
        fail();
    }
    n = vec_int(v);
    mec_param_defaults(params);
    for (i = 0; i < n; ++i) {
        char pname[64];
        uint32_t index = 0;
        int32_t value;
        const mec_param_desc_t *desc;
        if (fscanf(v->f, "%63s", pname) != 1) {
            print_error("%s: robot %s: parameter line %lld malformed\n", v->path, name, i);
            fail();
        }
        value = vec_i32(v);
        if (mec_param_find(pname, &index) != MEC_OK) {
            print_error("%s: robot %s: the core has no parameter %s\n", v->path, name, pname);
            fail();
        }
        if (mec_param_check(index, value) != MEC_OK) {
            print_error("%s: robot %s: %s = %ld is outside its table range\n", v->path, name, pname, (long)value);
            fail();
        }
        desc = mec_param_info(index);
        assert_non_null(desc);
        memcpy((char *)params + desc->offset, &value, sizeof value);
    }
    st = mec_geom_compute(params, geom);
    if (st != MEC_OK) {
        print_error("%s: robot %s: mec_geom_compute refused the parameters with %ld\n", v->path, name, (long)st);
        fail();
    }
}

/* ---- checking ---------------------------------------------------------------------------- */

typedef struct check {
    const char *what;
    double worst;       /* largest |error| / tolerance seen */
    double worst_abs;   /* largest |error| seen */
    unsigned count;
    unsigned failures;
} check_t;

static void check_init(check_t *c, const char *what)
{
    c->what = what;
    c->worst = 0;
    c->worst_abs = 0;
    c->count = 0;
    c->failures = 0;
}

static void check_value(check_t *c, const char *robot, unsigned rec, int idx, double got, double want, double tol)
{
    const double err = fabs(got - want);
    c->count++;
    if (err > c->worst_abs) c->worst_abs = err;
    if (tol > 0 && err / tol > c->worst) c->worst = err / tol;
    if (!(err <= tol)) {
        if (c->failures < 10) {
            print_error("%s %s record %u [%d]: got %.12g want %.12g (|error| %.3g > tol %.3g)\n", robot, c->what, rec,
                        idx, got, want, err, tol);
        }
        c->failures++;
    }
}

static void check_done(const check_t *c, const char *robot)
{
    print_message("%-12s %-10s %6u values, worst |error| %.3g (%.2f of tolerance)\n", robot, c->what, c->count,
                  c->worst_abs, c->worst);
    if (c->failures != 0) {
        print_error("%s %s: %u values outside tolerance\n", robot, c->what, c->failures);
        fail();
    }
    if (c->count == 0) {
        print_error("%s %s: no values checked\n", robot, c->what);
        fail();
    }
}

/* A fixed-point value with frac fractional bits, as a double. */
static double fq(long long x, int frac)
{
    return ldexp((double)x, -frac);
}

static double wrap_pi(double a)
{
    double r = fmod(a + PI, 2 * PI);
    if (r < 0) r += 2 * PI;
    return r - PI;
}

/* ---- files of robots and their sections ------------------------------------------------------ */

/* The robot a file last set with a ROBOT section; its name is "?" before the first. */
typedef struct golden_robot {
    char name[64];
    mec_robot_params_t params;
    mec_geom_t geom;
} golden_robot_t;

/* One kind of section (after its keyword): reads its records and checks every value. */
typedef struct golden_section {
    const char *keyword;
    void (*replay)(vec_file_t *v, const golden_robot_t *robot);
} golden_section_t;

typedef struct golden_counts {
    int robots;   /* ROBOT sections read */
    int sections; /* other sections replayed */
} golden_counts_t;

/* Replays a file of ROBOT sections and sections of the given kinds; any other keyword fails. */
static golden_counts_t replay_robot_file(const char *name, const char *kind, const golden_section_t *sections,
                                         size_t n_sections)
{
    vec_file_t v;
    char word[64];
    golden_robot_t robot;
    golden_counts_t counts = {0, 0};
    memset(&robot, 0, sizeof robot);
    robot.name[0] = '?';
    vec_open(&v, name, kind);
    while (vec_keyword(&v, word)) {
        size_t s = 0;
        if (strcmp(word, "ROBOT") == 0) {
            vec_robot(&v, robot.name, &robot.params, &robot.geom);
            counts.robots++;
            continue;
        }
        while (s < n_sections && strcmp(word, sections[s].keyword) != 0) ++s;
        if (s == n_sections) {
            print_error("%s: unknown section %s\n", v.path, word);
            fail();
        }
        sections[s].replay(&v, &robot);
        counts.sections++;
    }
    vec_close(&v);
    return counts;
}

#define GOLDEN_LEN(a) (sizeof(a) / sizeof((a)[0]))

static void read_body_vel(vec_file_t *v, mec_body_vel_t *nu)
{
    nu->vx_q24_m_s = vec_i32(v);
    nu->vy_q24_m_s = vec_i32(v);
    nu->omega_q24_rad_s = vec_i32(v);
}

/* ---- kinematics ---------------------------------------------------------------------------- */

static void replay_ik(vec_file_t *v, const golden_robot_t *robot)
{
    const long long n = vec_int(v);
    long long r;
    check_t c;
    check_init(&c, "IK");
    for (r = 0; r < n; ++r) {
        mec_body_vel_t nu;
        int32_t rate[MEC_WHEELS];
        double want[4];
        double tol;
        int i;
        read_body_vel(v, &nu);
        for (i = 0; i < 4; ++i) want[i] = vec_real(v);
        tol = vec_real(v);
        mec_kin_inverse(&robot->geom, &nu, rate);
        for (i = 0; i < 4; ++i) check_value(&c, robot->name, (unsigned)r, i, fq(rate[i], MEC_FRAC_RATE), want[i], tol);
        v->line_records++;
    }
    check_done(&c, robot->name);
}

static void replay_fk(vec_file_t *v, const golden_robot_t *robot)
{
    const long long n = vec_int(v);
    long long r;
    check_t c;
    check_t cr;
    check_init(&c, "FK");
    check_init(&cr, "residual");
    for (r = 0; r < n; ++r) {
        int32_t rate[MEC_WHEELS];
        mec_body_vel_t nu;
        double want[3];
        double tol;
        double res;
        double tol_res;
        int i;
        for (i = 0; i < 4; ++i) rate[i] = vec_i32(v);
        for (i = 0; i < 3; ++i) want[i] = vec_real(v);
        tol = vec_real(v);
        res = vec_real(v);
        tol_res = vec_real(v);
        mec_kin_forward(&robot->geom, rate, &nu);
        check_value(&c, robot->name, (unsigned)r, 0, fq(nu.vx_q24_m_s, MEC_FRAC_VEL), want[0], tol);
        check_value(&c, robot->name, (unsigned)r, 1, fq(nu.vy_q24_m_s, MEC_FRAC_VEL), want[1], tol);
        check_value(&c, robot->name, (unsigned)r, 2, fq(nu.omega_q24_rad_s, MEC_FRAC_VEL), want[2], tol);
        check_value(&cr, robot->name, (unsigned)r, 0, fq(mec_kin_residual(&robot->geom, rate), MEC_FRAC_RATE), res,
                    tol_res);
        v->line_records++;
    }
    check_done(&c, robot->name);
    check_done(&cr, robot->name);
}

static void test_golden_kinematics(void **state)
{
    static const golden_section_t sections[] = {{"IK", replay_ik}, {"FK", replay_fk}};
    (void)state;
    assert_true(replay_robot_file("kinematics.vec", "kinematics", sections, GOLDEN_LEN(sections)).robots >= 2);
}

/* ---- allocation ---------------------------------------------------------------------------- */

static void replay_ff(vec_file_t *v, const golden_robot_t *robot)
{
    const long long n = vec_int(v);
    long long r;
    check_t cu;
    check_t cm;
    check_init(&cu, "FF volts");
    check_init(&cm, "FF torque");
    for (r = 0; r < n; ++r) {
        mec_body_vel_t nu;
        mec_body_acc_t acc;
        int32_t rate[MEC_WHEELS];
        int32_t torque[MEC_WHEELS]; /* Q(MEC_FRAC_TORQUE_FF) N m */
        int32_t volt[MEC_WHEELS];
        double want_u[4];
        double want_m[4];
        double tol_u;
        double tol_m;
        int i;
        read_body_vel(v, &nu);
        acc.ax_q20_m_s2 = vec_i32(v);
        acc.ay_q20_m_s2 = vec_i32(v);
        acc.alpha_q20_rad_s2 = vec_i32(v);
        for (i = 0; i < 4; ++i) want_u[i] = vec_real(v);
        tol_u = vec_real(v);
        for (i = 0; i < 4; ++i) want_m[i] = vec_real(v);
        tol_m = vec_real(v);
        mec_kin_inverse(&robot->geom, &nu, rate);
        mec_alloc_torques(&robot->geom, &nu, &acc, torque);
        mec_alloc_voltages(&robot->geom, torque, rate, volt);
        for (i = 0; i < 4; ++i) {
            check_value(&cu, robot->name, (unsigned)r, i, fq(volt[i], MEC_FRAC_VOLT), want_u[i], tol_u);
            check_value(&cm, robot->name, (unsigned)r, i, fq(torque[i], MEC_FRAC_TORQUE_FF), want_m[i], tol_m);
        }
        v->line_records++;
    }
    check_done(&cu, robot->name);
    check_done(&cm, robot->name);
}

static void replay_sat(vec_file_t *v, const golden_robot_t *robot)
{
    const long long n = vec_int(v);
    long long r;
    check_t c;
    unsigned flag_errors = 0;
    check_init(&c, "SAT volts");
    for (r = 0; r < n; ++r) {
        int32_t volt[MEC_WHEELS];
        int32_t limit;
        uint32_t want_flags;
        uint32_t flags;
        double want[4];
        double tol;
        int i;
        int32_t peak = 0;
        for (i = 0; i < 4; ++i) volt[i] = vec_i32(v);
        limit = vec_i32(v);
        want_flags = vec_u32(v);
        for (i = 0; i < 4; ++i) want[i] = vec_real(v);
        tol = vec_real(v);
        flags = mec_alloc_saturate(&robot->geom, volt, limit);
        if (flags != want_flags) {
            if (flag_errors < 10) {
                print_error("%s SAT record %ld: flags %lu, want %lu\n", robot->name, (long)r, (unsigned long)flags,
                            (unsigned long)want_flags);
            }
            flag_errors++;
        }
        for (i = 0; i < 4; ++i) {
            const int32_t a = volt[i] < 0 ? -volt[i] : volt[i];
            if (a > peak) peak = a;
            check_value(&c, robot->name, (unsigned)r, i, fq(volt[i], MEC_FRAC_VOLT), want[i], tol);
        }
        /* The limit holds exactly, not within a tolerance. */
        if (peak > limit) {
            print_error("%s SAT record %ld: max |U| %ld above the limit %ld\n", robot->name, (long)r, (long)peak,
                        (long)limit);
            flag_errors++;
        }
        v->line_records++;
    }
    check_done(&c, robot->name);
    assert_int_equal(flag_errors, 0);
}

static void test_golden_alloc(void **state)
{
    static const golden_section_t sections[] = {{"FF", replay_ff}, {"SAT", replay_sat}};
    (void)state;
    assert_true(replay_robot_file("alloc.vec", "alloc", sections, GOLDEN_LEN(sections)).robots >= 2);
}

/* ---- trajectories ---------------------------------------------------------------------------- */

static void read_point(vec_file_t *v, mec_traj_point_t *p)
{
    p->x_um = vec_i32(v);
    p->y_um = vec_i32(v);
    p->psi_urad = vec_i32(v);
    p->vx_um_s = vec_i32(v);
    p->vy_um_s = vec_i32(v);
    p->omega_urad_s = vec_i32(v);
    p->ax_um_s2 = vec_i32(v);
    p->ay_um_s2 = vec_i32(v);
    p->alpha_urad_s2 = vec_i32(v);
}

enum { GOLDEN_MAX_SEGS = 16 };

static void test_golden_traj(void **state)
{
    vec_file_t v;
    char word[64];
    int trajs = 0;
    check_t cp;
    check_t ch;
    check_t cv;
    check_t ca;
    (void)state;
    check_init(&cp, "traj pos");
    check_init(&ch, "traj psi");
    check_init(&cv, "traj vel");
    check_init(&ca, "traj acc");
    vec_open(&v, "traj.vec", "traj");
    while (vec_keyword(&v, word)) {
        mec_traj_point_t start;
        mec_traj_segment_t segs[GOLDEN_MAX_SEGS];
        mec_traj_t traj;
        uint32_t bad = 0;
        long long nseg;
        long long s;
        long long n;
        long long r;
        mec_status_t st;
        if (strcmp(word, "TRAJ") != 0) {
            print_error("%s: unknown section %s\n", v.path, word);
            fail();
        }
        nseg = vec_int(&v);
        assert_true(nseg >= 1 && nseg <= GOLDEN_MAX_SEGS);
        vec_expect(&v, "START", word);
        read_point(&v, &start);
        for (s = 0; s < nseg; ++s) {
            vec_expect(&v, "SEG", word);
            segs[s].duration_us = vec_u32(&v);
            read_point(&v, &segs[s].end);
        }
        st = mec_traj_load(&traj, &start, segs, (uint32_t)nseg, &bad);
        if (st != MEC_OK) {
            print_error("%s: trajectory %d refused with %ld at segment %lu\n", v.path, trajs, (long)st, (unsigned long)bad);
            fail();
        }
        vec_expect(&v, "EVAL", word);
        n = vec_int(&v);
        for (r = 0; r < n; ++r) {
            mec_traj_ref_t ref;
            const unsigned long long t = vec_uint(&v);
            double want[9];
            double tol[4];
            int i;
            for (i = 0; i < 9; ++i) want[i] = vec_real(&v);
            for (i = 0; i < 4; ++i) tol[i] = vec_real(&v);
            mec_traj_seek(&traj, (uint64_t)t);
            mec_traj_eval(&traj, &ref);
            check_value(&cp, "traj", (unsigned)r, 0, fq(ref.x_q32_m, MEC_FRAC_POS), want[0], tol[0]);
            check_value(&cp, "traj", (unsigned)r, 1, fq(ref.y_q32_m, MEC_FRAC_POS), want[1], tol[0]);
            check_value(&ch, "traj", (unsigned)r, 2,
                        wrap_pi((double)ref.psi / 4294967296.0 * 2 * PI - want[2]), 0.0, tol[1]);
            check_value(&cv, "traj", (unsigned)r, 3, fq(ref.vx_q24_m_s, MEC_FRAC_VEL), want[3], tol[2]);
            check_value(&cv, "traj", (unsigned)r, 4, fq(ref.vy_q24_m_s, MEC_FRAC_VEL), want[4], tol[2]);
            check_value(&cv, "traj", (unsigned)r, 5, fq(ref.omega_q24_rad_s, MEC_FRAC_VEL), want[5], tol[2]);
            check_value(&ca, "traj", (unsigned)r, 6, fq(ref.ax_q20_m_s2, MEC_FRAC_ACC), want[6], tol[3]);
            check_value(&ca, "traj", (unsigned)r, 7, fq(ref.ay_q20_m_s2, MEC_FRAC_ACC), want[7], tol[3]);
            check_value(&ca, "traj", (unsigned)r, 8, fq(ref.alpha_q20_rad_s2, MEC_FRAC_ACC), want[8], tol[3]);
            v.line_records++;
        }
        trajs++;
    }
    vec_close(&v);
    check_done(&cp, "all");
    check_done(&ch, "all");
    check_done(&cv, "all");
    check_done(&ca, "all");
    assert_true(trajs >= 1);
}

/* ---- odometry ---------------------------------------------------------------------------- */

static void replay_odom(vec_file_t *v, const golden_robot_t *robot)
{
    const int32_t mode = vec_i32(v);
    const int32_t bits = vec_i32(v);
    const long long steps = vec_int(v);
    char word[64];
    mec_odom_t odom;
    mec_pose_t pose;
    uint32_t counts[MEC_WHEELS];
    long long k;
    int i;
    check_t cp;
    check_t ch;
    check_init(&cp, "odom pos");
    check_init(&ch, "odom psi");
    assert_int_equal(robot->params.odom_integration, mode);
    assert_int_equal(robot->params.encoder_bits, bits);
    vec_expect(v, "POSE", word);
    pose.x_q32_m = (int64_t)vec_int(v);
    pose.y_q32_m = (int64_t)vec_int(v);
    pose.heading = (uint64_t)vec_uint(v);
    vec_expect(v, "COUNTS", word);
    for (i = 0; i < 4; ++i) counts[i] = vec_u32(v);
    assert_int_equal(mec_odom_configure(&odom, &robot->params, &robot->geom), MEC_OK);
    assert_int_equal(mec_odom_reset(&odom, &pose, counts), MEC_OK);
    for (k = 0; k < steps; ++k) {
        double want[3];
        double tol_pos;
        double tol_psi;
        double x;
        double y;
        double psi;
        mec_status_t st;
        for (i = 0; i < 4; ++i) counts[i] = vec_u32(v);
        for (i = 0; i < 3; ++i) want[i] = vec_real(v);
        tol_pos = vec_real(v);
        tol_psi = vec_real(v);
        st = mec_odom_update(&odom, counts);
        if (st != MEC_OK) {
            print_error("%s odometry step %lld refused with %ld\n", robot->name, k, (long)st);
            fail();
        }
        x = fq(odom.pose.x_q32_m, MEC_FRAC_POS);
        y = fq(odom.pose.y_q32_m, MEC_FRAC_POS);
        psi = (double)odom.pose.heading / 18446744073709551616.0 * 2 * PI;
        check_value(&cp, robot->name, (unsigned)k, 0, hypot(x - want[0], y - want[1]), 0.0, tol_pos);
        check_value(&ch, robot->name, (unsigned)k, 2, wrap_pi(psi - want[2]), 0.0, tol_psi);
        v->line_records++;
    }
    check_done(&cp, robot->name);
    check_done(&ch, robot->name);
}

static void test_golden_odometry(void **state)
{
    static const golden_section_t sections[] = {{"ODOM", replay_odom}};
    (void)state;
    assert_true(replay_robot_file("odometry.vec", "odometry", sections, GOLDEN_LEN(sections)).sections >= 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_golden_kinematics),
        cmocka_unit_test(test_golden_alloc),
        cmocka_unit_test(test_golden_traj),
        cmocka_unit_test(test_golden_odometry),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
