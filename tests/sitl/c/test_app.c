/*
 * test_app.c - the application's mode state machine, commands and watchdog, in closed loop with
 * the double-precision plant (firmware/sim/plant.c) configured from the same robot parameters.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "mec_app.h"
#include "mecanum/mec_params.h"
#include "plant.h"
#include "plant_params.h"
#include "test_app_support.h"

enum { CAP = 64, WORDS = 2 };

typedef struct rig {
    mec_robot_params_t params;
    mec_app_t app;
    mec_upload_t upload;
    mec_traj_segment_t buf0[CAP];
    mec_traj_segment_t buf1[CAP];
    uint32_t bits[WORDS];
    plant_t plant;
    mec_ctl_output_t out;
    mec_status_t last_status;
} rig_t;

static rig_t rig_storage;

static mec_status_t check_hook(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad)
{
    static mec_traj_t t;
    (void)ctx;
    return mec_traj_load(&t, start, segs, count, bad);
}

static rig_t *rig_new(void)
{
    rig_t *r = &rig_storage;
    const mec_upload_config_t cfg = {2000u, 8u, check_hook, NULL};
    const mec_pose_t pose = {0, 0, 0u};
    uint32_t counts[MEC_WHEELS];
    plant_config_t pc;
    memset(r, 0, sizeof *r);
    mec_param_defaults(&r->params);
    assert_int_equal(mec_upload_init(&r->upload, &cfg, r->buf0, r->buf1, CAP, r->bits, WORDS), MEC_OK);
    plant_config_from_params(&r->params, &pc);
    assert_int_equal(plant_init(&r->plant, &pc), PLANT_OK);
    plant_counts(&r->plant, counts);
    assert_int_equal(mec_app_init(&r->app, &r->params, &pose, counts, &r->upload), MEC_OK);
    return r;
}

/* One closed-loop tick: counts from the plant, the application, voltages to the plant. */
static void step(rig_t *r)
{
    uint32_t counts[MEC_WHEELS];
    double volt[MEC_WHEELS];
    int i;
    plant_counts(&r->plant, counts);
    r->last_status = mec_app_tick(&r->app, counts, &r->out);
    for (i = 0; i < MEC_WHEELS; ++i) {
        volt[i] = (double)r->out.volt_q16[i] / 65536.0;
    }
    assert_int_equal(plant_step(&r->plant, volt), PLANT_OK);
}

static void run_ms(rig_t *r, uint32_t ms)
{
    uint32_t i;
    for (i = 0u; i < ms; ++i) {
        step(r);
    }
}

static double max_wheel_rate(const rig_t *r)
{
    double rate[MEC_WHEELS];
    double m = 0.0;
    int i;
    plant_wheel_rates(&r->plant, rate);
    for (i = 0; i < MEC_WHEELS; ++i) {
        if (fabs(rate[i]) > m) {
            m = fabs(rate[i]);
        }
    }
    return m;
}

static int volts_zero(const rig_t *r)
{
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        if (r->out.volt_q16[i] != 0) {
            return 0;
        }
    }
    return 1;
}

static int find_event(mec_app_t *app, uint8_t kind, uint8_t flag)
{
    mec_app_event_t e;
    int found = 0;
    while (mec_app_event_pop(app, &e) == 1) {
        if (e.kind == kind && e.flag == flag) {
            found = 1;
        }
    }
    return found;
}

/* ---- modes ---------------------------------------------------------------------------------- */

static void test_modes_and_refusals(void **state)
{
    rig_t *r = rig_new();
    (void)state;
    assert_int_equal(r->app.mode, MEC_APP_DISARMED);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 1u), MEC_ERR_STATE);
    assert_int_equal(mec_app_teleop(&r->app, 100, 0, 0), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_PAUSE, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_RESUME, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_CLEAR, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, 0, 0u), MEC_ERR_ARG);
    assert_int_equal(mec_app_command(&r->app, 9, 0u), MEC_ERR_ARG);
    assert_int_equal(mec_app_command(NULL, MEC_APP_CMD_ARM, 0u), MEC_ERR_NULL);
    assert_int_equal(r->app.mode, MEC_APP_DISARMED);
    run_ms(r, 10u);
    assert_true(volts_zero(r));
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_IDLE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    /* START of a trajectory that was never uploaded */
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 5u), MEC_ERR_PROTO_NOT_READY);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 0u), MEC_ERR_ARG);
    assert_int_equal(r->app.mode, MEC_APP_IDLE);
    run_ms(r, 50u);
    assert_true(max_wheel_rate(r) < 1e-6);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_DISARM, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_DISARMED);
}

static void test_teleop_refusals_do_not_feed_watchdog(void **state)
{
    rig_t *r = rig_new();
    (void)state;
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 2001, 0, 0), MEC_ERR_ARG);
    assert_int_equal(mec_app_teleop(&r->app, 0, -2001, 0), MEC_ERR_ARG);
    assert_int_equal(mec_app_teleop(&r->app, 0, 0, 6001), MEC_ERR_ARG);
    assert_int_equal(mec_app_teleop(&r->app, INT32_MIN, 0, 0), MEC_ERR_ARG);
    assert_int_equal(r->app.mode, MEC_APP_IDLE);
    assert_int_equal(mec_app_teleop(&r->app, 200, 0, 0), MEC_OK);
    run_ms(r, 400u);
    assert_int_equal(mec_app_teleop(&r->app, 3000, 0, 0), MEC_ERR_ARG);
    run_ms(r, 101u); /* 501 ticks since the last accepted command: the refused one did not count */
    assert_int_equal(r->app.mode, MEC_APP_STOPPING);
}

/* ---- watchdog ------------------------------------------------------------------------------ */

static void test_watchdog_stops_and_latches(void **state)
{
    rig_t *r = rig_new();
    const uint32_t timeout_ms = 300u;
    uint32_t t;
    double stop_s;
    (void)state;
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_WDG_TIMEOUT_MS, (int32_t)timeout_ms), MEC_OK);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    for (t = 0u; t < 1000u; t += 50u) {
        assert_int_equal(mec_app_teleop(&r->app, 300, 100, 500), MEC_OK);
        run_ms(r, 50u);
        assert_int_equal(r->app.mode, MEC_APP_TELEOP);
    }
    /* body velocity reached (plant state, body frame) */
    assert_true(fabs(r->plant.state[3] - 0.3) < 0.01);
    assert_true(fabs(r->plant.state[4] - 0.1) < 0.01);
    assert_true(fabs(r->plant.state[5] - 0.5) < 0.02);
    /* the link goes silent: the last command arrived 50 ms ago */
    run_ms(r, timeout_ms - 50u);
    assert_int_equal(r->app.mode, MEC_APP_TELEOP);
    assert_int_equal(r->app.faults, 0u);
    step(r);
    assert_int_equal(r->app.mode, MEC_APP_STOPPING);
    assert_int_equal(r->app.faults, MEC_APP_FAULT_WATCHDOG);
    assert_true(find_event(&r->app, MEC_APP_EVENT_FAULT_SET, MEC_APP_FAULT_WATCHDOG));
    /* the stop's duration follows from the deceleration parameters (mec_app.h) */
    stop_s = 15.0 / 8.0 * 0.5 / 8.0;
    if (15.0 / 8.0 * 0.3 / 2.0 > stop_s) {
        stop_s = 15.0 / 8.0 * 0.3 / 2.0;
    }
    t = 0u;
    while (r->app.mode == MEC_APP_STOPPING && t < 2000u) {
        step(r);
        ++t;
    }
    assert_int_equal(r->app.mode, MEC_APP_FAULT);
    assert_true((double)t <= stop_s * 1000.0 + 2.0);
    assert_true(max_wheel_rate(r) < 0.5); /* of about 60 rad/s while moving */
    run_ms(r, 300u);
    print_message("after stop: %g rad/s\n", max_wheel_rate(r));
    assert_true(max_wheel_rate(r) < 0.2);
    /* latched: nothing moves it until CLEAR, and CLEAR leaves it disarmed */
    assert_int_equal(mec_app_teleop(&r->app, 100, 0, 0), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_DISARM, 0u), MEC_ERR_STATE);
    run_ms(r, 1000u);
    assert_int_equal(r->app.mode, MEC_APP_FAULT);
    assert_int_equal(r->app.faults, MEC_APP_FAULT_WATCHDOG);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_CLEAR, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_DISARMED);
    assert_int_equal(r->app.faults, 0u);
    assert_true(find_event(&r->app, MEC_APP_EVENT_FAULT_CLEARED, MEC_APP_FAULT_WATCHDOG));
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 100, 0, 0), MEC_OK);
}

static void test_watchdog_action_off(void **state)
{
    rig_t *r = rig_new();
    (void)state;
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_WDG_ACTION, MEC_APP_WDG_OFF), MEC_OK);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_WDG_TIMEOUT_MS, 100), MEC_OK);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 200, 0, 0), MEC_OK);
    run_ms(r, 100u);
    assert_int_equal(r->app.mode, MEC_APP_TELEOP);
    assert_false(volts_zero(r));
    step(r);
    assert_int_equal(r->app.mode, MEC_APP_FAULT);
    assert_true(volts_zero(r));
    assert_int_equal(r->app.faults, MEC_APP_FAULT_WATCHDOG);
}

/* ---- emergency stop ------------------------------------------------------------------------- */

static void test_estop_latches(void **state)
{
    rig_t *r = rig_new();
    (void)state;
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 300, 0, 0), MEC_OK);
    run_ms(r, 100u);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ESTOP, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_ESTOP);
    step(r);
    assert_true(volts_zero(r));
    assert_int_equal(mec_app_teleop(&r->app, 300, 0, 0), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 1u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_RESUME, 0u), MEC_ERR_STATE);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ESTOP, 0u), MEC_OK);
    run_ms(r, 2000u);
    assert_int_equal(r->app.mode, MEC_APP_ESTOP);
    assert_int_equal(r->app.faults, MEC_APP_FAULT_ESTOP);
    assert_true(volts_zero(r));
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_CLEAR, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_DISARMED);
    assert_int_equal(r->app.faults, 0u);
}

/* ---- trajectories --------------------------------------------------------------------------- */

static void upload_line(rig_t *r, uint16_t id)
{
    mec_traj_segment_t rec[3];
    memset(rec, 0, sizeof rec);
    rec[1].duration_us = 1000000u;
    rec[1].end.x_um = 100000;
    rec[1].end.vx_um_s = 200000;
    rec[2].duration_us = 1000000u;
    rec[2].end.x_um = 200000;
    upload_records(&r->upload, id, rec, 3u);
}

/* One tick, returning the largest change of a reference wheel rate since the previous tick. */
static double step_rate_jump(rig_t *r)
{
    int32_t before[MEC_WHEELS];
    double m = 0.0;
    int i;
    memcpy(before, r->out.rate_ref_q16, sizeof before);
    step(r);
    for (i = 0; i < MEC_WHEELS; ++i) {
        const double d = fabs((double)(r->out.rate_ref_q16[i] - before[i])) / 65536.0;
        m = d > m ? d : m;
    }
    return m;
}

static void test_trajectory_pause_resume_end(void **state)
{
    rig_t *r = rig_new();
    uint16_t slot_id = 0u;
    uint16_t seg = 0u;
    uint64_t t_us = 0u;
    uint32_t t = 0u;
    double jump = 0.0;
    double x_pause;
    (void)state;
    upload_line(r, 7u);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 7u), MEC_ERR_STATE); /* disarmed */
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 7u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_RUNNING);
    run_ms(r, 1000u);
    assert_true(fabs(r->plant.state[3] - 0.2) < 0.02);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_PAUSE, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_PAUSED);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_PAUSE, 0u), MEC_ERR_STATE);
    x_pause = r->plant.state[0];
    /* a controlled stop: no step in the reference, at rest soon after the stop's duration */
    for (t = 0u; t < 1000u; ++t) {
        const double j = step_rate_jump(r);
        jump = j > jump ? j : jump;
    }
    assert_true(max_wheel_rate(r) < 0.2);
    print_message("pause: rate %g x %g -> %g, largest reference step %g rad/s\n", max_wheel_rate(r), x_pause,
                  r->plant.state[0], jump);
    /* the stop covers about v T_stop / 2 = 0.2 * 0.1875 / 2 m */
    assert_true(r->plant.state[0] - x_pause > 0.01 && r->plant.state[0] - x_pause < 0.03);
    assert_int_equal(mec_app_progress(&r->app, &t_us, &seg), 1u);
    assert_true(t_us == 1000000u);
    assert_int_equal(seg, 2u); /* 1 s is where segment 2 begins */
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_RESUME, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_RUNNING);
    t = 0u;
    while (r->app.mode == MEC_APP_RUNNING && t < 3000u) {
        const double j = step_rate_jump(r);
        jump = j > jump ? j : jump;
        ++t;
        if (t == 100u) {
            /* joining: progress runs towards the joint, t' = t_pause + T_stop / 2 + T_join / 2 */
            assert_int_equal(mec_app_progress(&r->app, &t_us, &seg), 1u);
            assert_true(t_us > 1000000u && t_us < 1187500u);
        }
    }
    print_message("resume: %u ms to the end, largest reference step %g rad/s\n", t, jump);
    /* the stop is C2, so a tick changes a reference rate by at most the stop's own wheel
     * acceleration times the period: 2 m/s^2 / R (0.01 m) * 1 ms = 0.2 rad/s (a step from the
     * running speed would be 20 rad/s) */
    assert_true(jump < 0.25);
    assert_int_equal(r->app.mode, MEC_APP_IDLE);
    /* T_join + (2 s - t') = the 1 s that was left at the pause */
    assert_true(t >= 990u && t <= 1010u);
    run_ms(r, 300u);
    print_message("end: x %g y %g\n", r->plant.state[0], r->plant.state[1]);
    assert_true(fabs(r->plant.state[0] - 0.2) < 0.005);
    assert_true(fabs(r->plant.state[1]) < 0.005);
    assert_int_equal(mec_app_progress(&r->app, &t_us, &seg), 0u);
    /* the trajectory was released: neither buffer is ACTIVE */
    assert_int_not_equal(mec_upload_slot_state(&r->upload, 0u, &slot_id), MEC_UPLOAD_SLOT_ACTIVE);
    assert_int_not_equal(mec_upload_slot_state(&r->upload, 1u, &slot_id), MEC_UPLOAD_SLOT_ACTIVE);
}

static void test_stop_decelerates_to_idle(void **state)
{
    rig_t *r = rig_new();
    uint32_t t = 0u;
    (void)state;
    upload_line(r, 3u);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_START, 3u), MEC_OK);
    run_ms(r, 800u);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_STOP, 0u), MEC_OK);
    assert_int_equal(r->app.mode, MEC_APP_STOPPING);
    while (r->app.mode == MEC_APP_STOPPING && t < 2000u) {
        step(r);
        ++t;
    }
    assert_int_equal(r->app.mode, MEC_APP_IDLE);
    run_ms(r, 100u);
    assert_true(max_wheel_rate(r) < 0.05);
    assert_true(r->plant.state[0] < 0.2 - 0.02); /* it stopped before the trajectory's end */
    assert_int_equal(r->app.faults, 0u);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_STOP, 0u), MEC_OK);
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_DISARM, 0u), MEC_OK);
}

/* ---- parameters and telemetry --------------------------------------------------------------- */

static void test_params_and_telemetry_rates(void **state)
{
    rig_t *r = rig_new();
    uint32_t idx = 99u;
    int32_t v = 0;
    uint32_t counts[4] = {0u, 0u, 0u, 0u};
    uint32_t i;
    (void)state;
    assert_int_equal(mec_app_param_find("WDG_TIMEOUT_MS", &idx), MEC_OK);
    assert_int_equal(idx, MEC_APP_P_WDG_TIMEOUT_MS);
    assert_int_equal(mec_app_param_find("WDG_TIMEOUT", &idx), MEC_ERR_PARAM_NAME);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_WDG_TIMEOUT_MS, 9), MEC_ERR_PARAM_RANGE);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_WDG_ACTION, 2), MEC_ERR_PARAM_RANGE);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_PARAM_COUNT, 1), MEC_ERR_PARAM_INDEX);
    assert_int_equal(mec_app_param_get(&r->app, MEC_APP_P_WDG_TIMEOUT_MS, &v), MEC_OK);
    assert_int_equal(v, 500);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_TLM_HB_HZ, 5), MEC_OK);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_TLM_POSE_HZ, 1000), MEC_OK);
    assert_int_equal(mec_app_param_set(&r->app, MEC_APP_P_TLM_WHEEL_HZ, 0), MEC_OK);
    {
        uint32_t n[MEC_APP_TLM_GROUPS] = {0u, 0u, 0u, 0u};
        /* 999 ticks: times 1 .. 999 ms; a group is due at 0, 1/rate, ... */
        for (i = 0u; i < 999u; ++i) {
            uint32_t due;
            uint32_t g;
            (void)mec_app_tick(&r->app, counts, &r->out);
            due = mec_app_telemetry_due(&r->app);
            for (g = 0u; g < MEC_APP_TLM_GROUPS; ++g) {
                n[g] += (due >> g) & 1u;
            }
        }
        assert_int_equal(n[MEC_APP_TLM_HEARTBEAT], 5u);
        assert_int_equal(n[MEC_APP_TLM_POSE], 999u);
        assert_int_equal(n[MEC_APP_TLM_WHEELS], 0u);
        assert_int_equal(n[MEC_APP_TLM_TRAJ], 50u);
    }
    /* a robot parameter change is refused while the robot moves */
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 100, 0, 0), MEC_OK);
    assert_int_equal(mec_app_set_robot_params(&r->app, &r->params), MEC_ERR_STATE);
}

static void test_encoder_glitch_faults(void **state)
{
    rig_t *r = rig_new();
    uint32_t counts[MEC_WHEELS];
    (void)state;
    assert_int_equal(mec_app_command(&r->app, MEC_APP_CMD_ARM, 0u), MEC_OK);
    assert_int_equal(mec_app_teleop(&r->app, 100, 0, 0), MEC_OK);
    run_ms(r, 50u);
    /* a 32-bit counter reading that jumps by 2^30 in one tick */
    assert_int_equal(mec_param_set_control(&r->app.ctl, 25u, 32), MEC_OK);
    plant_counts(&r->plant, counts);
    counts[0] += 1073741824u;
    assert_int_equal(mec_app_tick(&r->app, counts, &r->out), MEC_ERR_ODOM_DELTA);
    assert_int_equal(r->app.mode, MEC_APP_FAULT);
    assert_true((r->app.faults & MEC_APP_FAULT_ENCODER) != 0u);
    assert_true(volts_zero(r));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_modes_and_refusals),
        cmocka_unit_test(test_teleop_refusals_do_not_feed_watchdog),
        cmocka_unit_test(test_watchdog_stops_and_latches),
        cmocka_unit_test(test_watchdog_action_off),
        cmocka_unit_test(test_estop_latches),
        cmocka_unit_test(test_trajectory_pause_resume_end),
        cmocka_unit_test(test_stop_decelerates_to_idle),
        cmocka_unit_test(test_params_and_telemetry_rates),
        cmocka_unit_test(test_encoder_glitch_faults),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
