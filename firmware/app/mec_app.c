/*
 * mec_app.c - mode state machine, commands, watchdog and telemetry schedule (mec_app.h).
 *
 * Every motion that is not an uploaded trajectory (holding still, a controlled stop, a teleop
 * ramp) is itself a short trajectory planned here from the reference state of the moment, so
 * the control tick always follows a C2 reference and there is one code path for the wheels.
 * Two synthetic buffers alternate: the controller keeps reading the running one while the next
 * is planned, and a plan the core refuses leaves the running one untouched.
 */
#include "mec_app.h"

#include <stddef.h>
#include <string.h>

#include "mecanum/mec_fix.h"

const mec_app_param_desc_t mec_app_param_table[MEC_APP_PARAM_COUNT] = {
    {"WDG_TIMEOUT_MS", 10, 60000, 500, "ms"},
    {"WDG_ACTION", 0, 1, MEC_APP_WDG_STOP, "enum"},
    {"STOP_DEC_MM_S2", 50, 20000, 2000, "mm/s^2"},
    {"STOP_DEC_MRAD_S2", 50, 100000, 8000, "mrad/s^2"},
    {"TELEOP_RAMP_MS", 10, 5000, 200, "ms"},
    {"TELEOP_MAX_MM_S", 1, 10000, 2000, "mm/s"},
    {"TELEOP_MAX_MRAD", 1, 50000, 6000, "mrad/s"},
    {"TLM_HB_HZ", 0, 1000, 2, "Hz"},
    {"TLM_POSE_HZ", 0, 1000, 50, "Hz"},
    {"TLM_WHEEL_HZ", 0, 1000, 20, "Hz"},
    {"TLM_TRAJ_HZ", 0, 1000, 50, "Hz"},
    {"TRACK_ERR_MM", 1, 10000, 100, "mm"},
    /* 50 mm / 0.1 rad: well above odometry's drift over a hold, well below a misplaced run */
    {"START_TOL_MM", 1, 100000, 50, "mm"},
    {"START_TOL_MRAD", 1, 3142, 100, "mrad"},
};

enum {
    STOP_MIN_US = 20000,      /* shortest controlled stop: keeps its peak deceleration finite */
    TELEOP_CRUISE_MIN_US = 100000
};

/* ---- fixed-point helpers ---------------------------------------------------------------- */

/* round(v * scale / 2^frac) without overflow for |v| < 2^62, scale <= 10^6, frac <= 32. */
static int64_t q_to_units(int64_t v, uint32_t frac, int64_t scale)
{
    const int64_t hi = mec_asr_s64(v, frac);
    const int64_t lo = v - (int64_t)((uint64_t)hi << frac);
    return hi * scale + mec_asr_s64(lo * scale + ((int64_t)1 << (frac - 1u)), frac);
}

static int32_t clamp64(int64_t v)
{
    return mec_sat_s32(v);
}

/* Signed heading of a binary angle in microradians, (-pi, pi]. */
static int32_t bangle_to_urad(mec_bangle_t a)
{
    return clamp64(q_to_units((int64_t)mec_bangle_to_rad_q29(a), 29u, 1000000));
}

/* A small angle in microradians (|a| < 10^9) to binary-angle units. 2 pi 10^6 rounded to
 * 6283185 makes a relative error of 5e-8, well below one control period of motion. */
static mec_bangle_t urad_to_bangle(int64_t urad)
{
    const int64_t b = (urad * 4294967296LL + (urad >= 0 ? 3141592 : -3141592)) / 6283185;
    return (mec_bangle_t)(uint64_t)b;
}

static int64_t abs64(int64_t v)
{
    return v < 0 ? -v : v;
}

/* ---- events ----------------------------------------------------------------------------- */

static void push_event(mec_app_t *app, uint8_t kind, uint8_t flag, uint16_t error, int32_t value)
{
    mec_app_event_t *e;
    if (app->ev_count >= (uint32_t)MEC_APP_EVENTS) {
        /* A full queue keeps fault events: they make room by dropping the oldest event. */
        app->ev_dropped++;
        if (kind != (uint8_t)MEC_APP_EVENT_FAULT_SET && kind != (uint8_t)MEC_APP_EVENT_FAULT_CLEARED) {
            return;
        }
        app->ev_head = (app->ev_head + 1u) % (uint32_t)MEC_APP_EVENTS;
        app->ev_count--;
    }
    e = &app->events[(app->ev_head + app->ev_count) % (uint32_t)MEC_APP_EVENTS];
    e->kind = kind;
    e->flag = flag;
    e->error = error;
    e->value = value;
    app->ev_count++;
}

int32_t mec_app_event_pop(mec_app_t *app, mec_app_event_t *ev)
{
    if (app == NULL || ev == NULL || app->ev_count == 0u) {
        return 0;
    }
    *ev = app->events[app->ev_head];
    app->ev_head = (app->ev_head + 1u) % (uint32_t)MEC_APP_EVENTS;
    app->ev_count--;
    return 1;
}

static uint16_t magnitude(mec_status_t st)
{
    return (uint16_t)(st < 0 ? -st : st);
}

void mec_app_event_refused(mec_app_t *app, uint32_t msgid, mec_status_t st)
{
    if (app != NULL) {
        push_event(app, (uint8_t)MEC_APP_EVENT_REFUSED, 0u, magnitude(st), (int32_t)msgid);
    }
}

static void raise_fault(mec_app_t *app, uint32_t flag, int32_t value)
{
    if ((app->faults & flag) == 0u) {
        app->faults |= flag;
        push_event(app, (uint8_t)MEC_APP_EVENT_FAULT_SET, (uint8_t)flag, 0u, value);
    }
}

/* ---- planning ----------------------------------------------------------------------------- */

/* The reference state the next tick would apply, in wire units; with the controller idle, the
 * odometry pose at rest. */
static void ref_to_point(const mec_traj_ref_t *r, mec_traj_point_t *p)
{
    p->x_um = clamp64(q_to_units(r->x_q32_m, 32u, 1000000));
    p->y_um = clamp64(q_to_units(r->y_q32_m, 32u, 1000000));
    p->psi_urad = bangle_to_urad(r->psi);
    p->vx_um_s = clamp64(q_to_units(r->vx_q24_m_s, 24u, 1000000));
    p->vy_um_s = clamp64(q_to_units(r->vy_q24_m_s, 24u, 1000000));
    p->omega_urad_s = clamp64(q_to_units(r->omega_q24_rad_s, 24u, 1000000));
    p->ax_um_s2 = clamp64(q_to_units(r->ax_q20_m_s2, 20u, 1000000));
    p->ay_um_s2 = clamp64(q_to_units(r->ay_q20_m_s2, 20u, 1000000));
    p->alpha_urad_s2 = clamp64(q_to_units(r->alpha_q20_rad_s2, 20u, 1000000));
}

static void current_state(const mec_app_t *app, mec_traj_point_t *p)
{
    if (app->ctl.mode == (int32_t)MEC_CTL_RUN) {
        mec_traj_ref_t r;
        mec_traj_eval(&app->ctl.traj, &r);
        ref_to_point(&r, p);
    } else {
        const mec_pose_t *pose = &app->ctl.odom.pose;
        memset(p, 0, sizeof *p);
        p->x_um = clamp64(q_to_units(pose->x_q32_m, 32u, 1000000));
        p->y_um = clamp64(q_to_units(pose->y_q32_m, 32u, 1000000));
        p->psi_urad = bangle_to_urad(mec_pose_heading(pose));
    }
}

/*
 * End position of a segment of duration t_us whose velocity and acceleration go from (v0, a0)
 * to (v1, a1): p0 + T (v0 + v1) / 2 + T^2 (a0 - a1) / 12, exact for a cubic velocity
 * (Euler-Maclaurin), so the quintic the core builds has no needless overshoot.
 */
static int64_t end_position(int64_t p0, int64_t v0, int64_t v1, int64_t a0, int64_t a1, int64_t t_us)
{
    const int64_t lin = (v0 + v1) * t_us / 2000000;
    const int64_t quad = ((a0 - a1) * t_us / 1000) * t_us / 12000000000LL;
    return p0 + lin + quad;
}

/* Loads start + n segments from synthetic buffer slot into the controller; on success the
 * controller reads that slot from now on. */
static mec_status_t load_synth(mec_app_t *app, uint32_t slot, uint32_t n)
{
    uint32_t bad = 0u;
    const mec_status_t st = mec_control_start(&app->ctl, &app->synth_start[slot], app->synth[slot], n, &bad);
    if (st == MEC_OK) {
        app->synth_slot = slot;
    }
    return st;
}

/* Holds the state s at rest (velocity and acceleration zero). */
static mec_status_t plan_hold_at(mec_app_t *app, const mec_traj_point_t *s)
{
    const uint32_t slot = app->synth_slot ^ 1u;
    mec_traj_point_t *p = &app->synth_start[slot];
    memset(p, 0, sizeof *p);
    p->x_um = s->x_um;
    p->y_um = s->y_um;
    p->psi_urad = s->psi_urad;
    app->synth[slot][0].duration_us = (uint32_t)MEC_TRAJ_DURATION_MIN_US;
    app->synth[slot][0].end = *p;
    return load_synth(app, slot, 1u);
}

static mec_status_t plan_hold(mec_app_t *app)
{
    mec_traj_point_t s;
    current_state(app, &s);
    return plan_hold_at(app, &s);
}

/*
 * Controlled stop from the current reference state. Velocities go to zero along the quintic
 * whose peak deceleration is 15/8 of the mean, so the duration is 15/8 |v0| / decel (the larger
 * of the linear and the angular need), at least STOP_MIN_US.
 */
static mec_status_t plan_stop(mec_app_t *app)
{
    const uint32_t slot = app->synth_slot ^ 1u;
    mec_traj_point_t s;
    mec_traj_point_t *e = &app->synth[slot][0].end;
    const int64_t dec_lin = app->param[MEC_APP_P_STOP_DECEL_MM_S2];
    const int64_t dec_ang = app->param[MEC_APP_P_STOP_DECEL_MRAD_S2];
    int64_t vmax;
    int64_t t_us;
    int64_t t_ang;
    current_state(app, &s);
    vmax = abs64(s.vx_um_s) > abs64(s.vy_um_s) ? abs64(s.vx_um_s) : abs64(s.vy_um_s);
    /* um/s over mm/s^2 gives ms; 15/8 for the peak. */
    t_us = vmax * 1000 * 15 / (dec_lin * 8);
    t_ang = abs64(s.omega_urad_s) * 1000 * 15 / (dec_ang * 8);
    if (t_ang > t_us) {
        t_us = t_ang;
    }
    if (t_us < STOP_MIN_US) {
        t_us = STOP_MIN_US;
    }
    if (t_us > MEC_TRAJ_DURATION_MAX_US) {
        t_us = MEC_TRAJ_DURATION_MAX_US;
    }
    app->synth_start[slot] = s;
    memset(e, 0, sizeof *e);
    e->x_um = clamp64(end_position(s.x_um, s.vx_um_s, 0, s.ax_um_s2, 0, t_us));
    e->y_um = clamp64(end_position(s.y_um, s.vy_um_s, 0, s.ay_um_s2, 0, t_us));
    e->psi_urad = clamp64(end_position(s.psi_urad, s.omega_urad_s, 0, s.alpha_urad_s2, 0, t_us));
    app->synth[slot][0].duration_us = (uint32_t)t_us;
    return load_synth(app, slot, 1u);
}

/* World velocity (um/s) and acceleration (um/s^2) of a constant body velocity v_b (um/s) and
 * yaw rate w (urad/s) at heading psi. */
static void body_motion(mec_bangle_t psi, int64_t vx_b, int64_t vy_b, int64_t w, int64_t vw[2], int64_t aw[2])
{
    int32_t s_q30;
    int32_t c_q30;
    mec_sincos(psi, &s_q30, &c_q30);
    vw[0] = mec_asr_s64((int64_t)c_q30 * vx_b - (int64_t)s_q30 * vy_b, 30u);
    vw[1] = mec_asr_s64((int64_t)s_q30 * vx_b + (int64_t)c_q30 * vy_b, 30u);
    aw[0] = -w * vw[1] / 1000000;
    aw[1] = w * vw[0] / 1000000;
}

/*
 * Teleop: a ramp of TELEOP_RAMP_MS from the current reference state to the commanded body
 * velocity, then a cruise at it (an arc when omega is not zero; its chord by Simpson's rule,
 * error O((omega T)^5)). The cruise lasts longer than the watchdog timeout, so a stream of
 * commands, each re-planning from the state of the moment, never reaches its end; the tick
 * re-plans when it gets close (a command whose link is fine but slow).
 */
static mec_status_t plan_teleop(mec_app_t *app, const int32_t cmd[3])
{
    const uint32_t slot = app->synth_slot ^ 1u;
    mec_traj_point_t s;
    mec_traj_point_t *e1 = &app->synth[slot][0].end;
    mec_traj_point_t *e2 = &app->synth[slot][1].end;
    const int64_t t1 = (int64_t)app->param[MEC_APP_P_TELEOP_RAMP_MS] * 1000;
    int64_t t2 = (int64_t)app->param[MEC_APP_P_WDG_TIMEOUT_MS] * 2000;
    const int64_t vx_b = (int64_t)cmd[0] * 1000;
    const int64_t vy_b = (int64_t)cmd[1] * 1000;
    const int64_t w = (int64_t)cmd[2] * 1000;
    int64_t vw[2];
    int64_t aw[2];
    int64_t vm[2];
    int64_t am[2];
    int64_t v2[2];
    int64_t a2[2];
    int64_t psi1;
    mec_bangle_t b1;
    if (t2 < TELEOP_CRUISE_MIN_US) {
        t2 = TELEOP_CRUISE_MIN_US;
    }
    current_state(app, &s);
    psi1 = end_position(s.psi_urad, s.omega_urad_s, w, s.alpha_urad_s2, 0, t1);
    b1 = urad_to_bangle(psi1 - s.psi_urad) + urad_to_bangle(s.psi_urad);
    body_motion(b1, vx_b, vy_b, w, vw, aw);
    app->synth_start[slot] = s;
    e1->x_um = clamp64(end_position(s.x_um, s.vx_um_s, vw[0], s.ax_um_s2, aw[0], t1));
    e1->y_um = clamp64(end_position(s.y_um, s.vy_um_s, vw[1], s.ay_um_s2, aw[1], t1));
    e1->psi_urad = clamp64(psi1);
    e1->vx_um_s = clamp64(vw[0]);
    e1->vy_um_s = clamp64(vw[1]);
    e1->omega_urad_s = clamp64(w);
    e1->ax_um_s2 = clamp64(aw[0]);
    e1->ay_um_s2 = clamp64(aw[1]);
    e1->alpha_urad_s2 = 0;
    app->synth[slot][0].duration_us = (uint32_t)t1;
    body_motion(b1 + urad_to_bangle(w * t2 / 2000000), vx_b, vy_b, w, vm, am);
    body_motion(b1 + urad_to_bangle(w * t2 / 1000000), vx_b, vy_b, w, v2, a2);
    e2->x_um = clamp64(e1->x_um + (vw[0] + 4 * vm[0] + v2[0]) * t2 / 6000000);
    e2->y_um = clamp64(e1->y_um + (vw[1] + 4 * vm[1] + v2[1]) * t2 / 6000000);
    e2->psi_urad = clamp64(psi1 + w * t2 / 1000000);
    e2->vx_um_s = clamp64(v2[0]);
    e2->vy_um_s = clamp64(v2[1]);
    e2->omega_urad_s = clamp64(w);
    e2->ax_um_s2 = clamp64(a2[0]);
    e2->ay_um_s2 = clamp64(a2[1]);
    e2->alpha_urad_s2 = 0;
    app->synth[slot][1].duration_us = (uint32_t)t2;
    return load_synth(app, slot, 2u);
}

/*
 * RESUME: a segment from the current reference state (at rest after the pause's stop) to the
 * paused trajectory's own state at time t' = t_pause + T_stop / 2 + T_join / 2, with
 * T_join = T_stop: the stop covered about v T_stop / 2 beyond the pause point and the ramp back
 * to speed covers v T_join / 2, so the joint lands where the trajectory would be. At t' the
 * tick switches back to the trajectory itself (mec_app_tick), continuous in position, velocity
 * and acceleration. A trajectory that would end within the join is joined at its end.
 */
static mec_status_t plan_rejoin(mec_app_t *app)
{
    const uint32_t slot = app->synth_slot ^ 1u;
    uint64_t total_us = 0u;
    uint64_t join_us = app->pause_stop_us < STOP_MIN_US ? STOP_MIN_US : app->pause_stop_us;
    uint64_t target_us = app->pause_time_us + app->pause_stop_us / 2u + join_us / 2u;
    uint32_t bad = 0u;
    uint32_t i;
    mec_traj_ref_t r;
    mec_status_t st;
    st = mec_traj_load(&app->resume_traj, &app->paused_first, app->paused_segs, app->paused_count, &bad);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0u; i < app->paused_count; ++i) {
        total_us += app->paused_segs[i].duration_us;
    }
    if (target_us > total_us) {
        target_us = total_us;
    }
    mec_traj_seek(&app->resume_traj, target_us);
    mec_traj_eval(&app->resume_traj, &r);
    current_state(app, &app->synth_start[slot]);
    ref_to_point(&r, &app->synth[slot][0].end);
    /* the join starts from the wrapped heading of the stop; end on the same turn */
    {
        const int32_t d = bangle_to_urad((mec_bangle_t)(urad_to_bangle(app->synth[slot][0].end.psi_urad) -
                                                        urad_to_bangle(app->synth_start[slot].psi_urad)));
        app->synth[slot][0].end.psi_urad = app->synth_start[slot].psi_urad + d;
    }
    app->synth[slot][0].duration_us = (uint32_t)join_us;
    st = load_synth(app, slot, 1u);
    if (st != MEC_OK) {
        return st;
    }
    app->rejoin = 1u;
    app->rejoin_time_us = target_us;
    app->rejoin_dur_us = (uint32_t)join_us;
    return MEC_OK;
}

/* The end of the join: the trajectory itself from t', before this tick evaluates. */
static void finish_rejoin(mec_app_t *app)
{
    uint32_t bad = 0u;
    app->rejoin = 0u;
    if (mec_control_start(&app->ctl, &app->paused_first, app->paused_segs, app->paused_count, &bad) == MEC_OK) {
        mec_traj_seek(&app->ctl.traj, app->rejoin_time_us);
    } else {
        /* cannot happen: the same segments were loaded at START; stop rather than guess */
        (void)plan_stop(app);
        app->mode = MEC_APP_STOPPING;
    }
}

/* ---- modes -------------------------------------------------------------------------------- */

static void release_active(mec_app_t *app)
{
    app->rejoin = 0u;
    if (app->active_id != 0u && app->upload != NULL) {
        (void)mec_upload_release(app->upload, app->active_id);
    }
    app->active_id = 0u;
}

/* Voltages off, the upload's trajectory released. */
static void motors_off(mec_app_t *app)
{
    mec_control_stop(&app->ctl);
    release_active(app);
}

/* Ends up holding still; a hold that cannot be planned (the pose is beyond the trajectory
 * limits) leaves the voltages off, which is the safe side. */
static void to_idle(mec_app_t *app)
{
    if (plan_hold(app) != MEC_OK) {
        mec_control_stop(&app->ctl);
    }
    release_active(app);
    app->mode = MEC_APP_IDLE;
}

/* START_TOL_MM / START_TOL_MRAD: a trajectory that begins away from where odometry puts the
 * robot would make the reference jump, and the first ticks would drive at full voltage towards
 * it. The distance is compared as a square first (exact, and keeps the squares below 2^57). */
static mec_status_t start_pose_check(const mec_app_t *app, const mec_traj_point_t *start)
{
    const mec_pose_t *pose = &app->ctl.odom.pose;
    const int64_t tol_um = (int64_t)app->param[MEC_APP_P_START_TOL_MM] * 1000;
    const int64_t dx_um = (int64_t)start->x_um - q_to_units(pose->x_q32_m, 32u, 1000000);
    const int64_t dy_um = (int64_t)start->y_um - q_to_units(pose->y_q32_m, 32u, 1000000);
    const int64_t dpsi_urad =
        bangle_to_urad((mec_bangle_t)(urad_to_bangle(start->psi_urad) - mec_pose_heading(pose)));
    if (abs64(dx_um) > tol_um || abs64(dy_um) > tol_um || dx_um * dx_um + dy_um * dy_um > tol_um * tol_um) {
        return MEC_ERR_TRAJ_START;
    }
    if (abs64(dpsi_urad) > (int64_t)app->param[MEC_APP_P_START_TOL_MRAD] * 1000) {
        return MEC_ERR_TRAJ_START;
    }
    return MEC_OK;
}

static mec_status_t start_traj(mec_app_t *app, uint16_t traj_id)
{
    const mec_traj_point_t *start = NULL;
    const mec_traj_segment_t *segs = NULL;
    uint32_t count = 0u;
    uint32_t bad = 0u;
    mec_status_t st;
    if (app->upload == NULL) {
        return MEC_ERR_UNSUPPORTED;
    }
    st = mec_upload_take(app->upload, traj_id, &start, &segs, &count);
    if (st != MEC_OK) {
        return st;
    }
    st = start_pose_check(app, start);
    if (st == MEC_OK) {
        st = mec_control_start(&app->ctl, start, segs, count, &bad);
    }
    if (st != MEC_OK) {
        (void)mec_upload_release(app->upload, traj_id);
        return st;
    }
    app->active_id = traj_id;
    app->run_id = traj_id;
    /* Telemetry restarts its schedule with the run, so repeated runs are sampled at the same
     * trajectory times and their logs line up sample by sample. */
    {
        uint32_t g;
        for (g = 0u; g < (uint32_t)MEC_APP_TLM_GROUPS; ++g) {
            app->tlm_next_us[g] = app->now_us;
        }
    }
    return MEC_OK;
}

mec_status_t mec_app_command(mec_app_t *app, int32_t cmd, uint16_t traj_id)
{
    mec_status_t st = MEC_OK;
    if (app == NULL) {
        return MEC_ERR_NULL;
    }
    switch (cmd) {
    case MEC_APP_CMD_ARM:
        if (app->mode == MEC_APP_IDLE) {
            return MEC_OK;
        }
        if (app->mode != MEC_APP_DISARMED) {
            return MEC_ERR_STATE;
        }
        st = plan_hold(app);
        if (st == MEC_OK) {
            app->mode = MEC_APP_IDLE;
        }
        return st;
    case MEC_APP_CMD_DISARM:
        if (app->mode == MEC_APP_DISARMED) {
            return MEC_OK;
        }
        if (app->mode != MEC_APP_IDLE) {
            return MEC_ERR_STATE;
        }
        motors_off(app);
        app->mode = MEC_APP_DISARMED;
        return MEC_OK;
    case MEC_APP_CMD_START:
        if (app->mode != MEC_APP_IDLE) {
            return MEC_ERR_STATE;
        }
        if (traj_id == 0u) {
            return MEC_ERR_ARG;
        }
        st = start_traj(app, traj_id);
        if (st == MEC_OK) {
            app->mode = MEC_APP_RUNNING;
        }
        return st;
    case MEC_APP_CMD_PAUSE:
        if (app->mode != MEC_APP_RUNNING) {
            return MEC_ERR_STATE;
        }
        if (app->rejoin != 0u) {
            /* paused again on the way back: the trajectory and its pause time are kept */
            st = plan_stop(app);
            if (st != MEC_OK) {
                return st;
            }
            app->rejoin = 0u;
        } else {
            /* The uploaded buffer stays ACTIVE (taken) while paused; its pointers are kept for
             * RESUME. */
            const uint64_t t = app->ctl.traj.time_us;
            const mec_traj_segment_t *segs = app->ctl.traj.segs;
            const uint32_t count = app->ctl.traj.count;
            const mec_traj_point_t first = app->ctl.traj.first;
            st = plan_stop(app);
            if (st != MEC_OK) {
                return st;
            }
            app->pause_time_us = t;
            app->paused_first = first;
            app->paused_segs = segs;
            app->paused_count = count;
        }
        app->pause_stop_us = app->synth[app->synth_slot][0].duration_us;
        app->mode = MEC_APP_PAUSED;
        return MEC_OK;
    case MEC_APP_CMD_RESUME:
        if (app->mode != MEC_APP_PAUSED) {
            return MEC_ERR_STATE;
        }
        st = plan_rejoin(app);
        if (st != MEC_OK) {
            return st;
        }
        app->mode = MEC_APP_RUNNING;
        return MEC_OK;
    case MEC_APP_CMD_STOP:
        if (app->mode == MEC_APP_IDLE) {
            return MEC_OK;
        }
        if (app->mode != MEC_APP_RUNNING && app->mode != MEC_APP_PAUSED && app->mode != MEC_APP_TELEOP &&
            app->mode != MEC_APP_STOPPING) {
            return MEC_ERR_STATE;
        }
        if (app->mode == MEC_APP_STOPPING) {
            return MEC_OK;
        }
        st = plan_stop(app);
        if (st != MEC_OK) {
            return st;
        }
        app->rejoin = 0u;
        app->mode = MEC_APP_STOPPING;
        return MEC_OK;
    case MEC_APP_CMD_ESTOP:
        motors_off(app);
        raise_fault(app, MEC_APP_FAULT_ESTOP, (int32_t)app->mode);
        app->mode = MEC_APP_ESTOP;
        return MEC_OK;
    case MEC_APP_CMD_CLEAR:
        if (app->mode != MEC_APP_ESTOP && app->mode != MEC_APP_FAULT) {
            return MEC_ERR_STATE;
        }
        {
            uint32_t bit;
            for (bit = 1u; bit <= MEC_APP_FAULT_TRACKING; bit <<= 1) {
                if ((app->faults & bit) != 0u) {
                    push_event(app, (uint8_t)MEC_APP_EVENT_FAULT_CLEARED, (uint8_t)bit, 0u, 0);
                }
            }
        }
        app->faults = 0u;
        motors_off(app);
        app->mode = MEC_APP_DISARMED;
        return MEC_OK;
    default:
        return MEC_ERR_ARG;
    }
}

mec_status_t mec_app_teleop(mec_app_t *app, int32_t vx_mm_s, int32_t vy_mm_s, int32_t omega_mrad_s)
{
    int32_t cmd[3];
    mec_status_t st;
    if (app == NULL) {
        return MEC_ERR_NULL;
    }
    if (app->mode != MEC_APP_IDLE && app->mode != MEC_APP_TELEOP) {
        return MEC_ERR_STATE;
    }
    if (mec_abs_sat_s32(vx_mm_s) > app->param[MEC_APP_P_TELEOP_MAX_MM_S] ||
        mec_abs_sat_s32(vy_mm_s) > app->param[MEC_APP_P_TELEOP_MAX_MM_S] ||
        mec_abs_sat_s32(omega_mrad_s) > app->param[MEC_APP_P_TELEOP_MAX_MRAD_S]) {
        return MEC_ERR_ARG;
    }
    cmd[0] = vx_mm_s;
    cmd[1] = vy_mm_s;
    cmd[2] = omega_mrad_s;
    st = plan_teleop(app, cmd);
    if (st != MEC_OK) {
        return st;
    }
    memcpy(app->teleop_cmd, cmd, sizeof cmd);
    app->teleop_last_us = app->now_us;
    app->mode = MEC_APP_TELEOP;
    app->run_id = 0u;
    return MEC_OK;
}

/* ---- tick --------------------------------------------------------------------------------- */

static void limit_edge(mec_app_t *app, uint32_t now, uint32_t flag, int32_t value)
{
    if ((now & flag) != 0u && (app->limits & flag) == 0u) {
        push_event(app, (uint8_t)MEC_APP_EVENT_LIMIT, (uint8_t)flag, 0u, value);
    }
}

static void watchdog(mec_app_t *app)
{
    const uint64_t timeout_us = (uint64_t)app->param[MEC_APP_P_WDG_TIMEOUT_MS] * 1000u;
    if (app->mode != MEC_APP_TELEOP || app->now_us - app->teleop_last_us < timeout_us) {
        return;
    }
    raise_fault(app, MEC_APP_FAULT_WATCHDOG, (int32_t)((app->now_us - app->teleop_last_us) / 1000u));
    if (app->param[MEC_APP_P_WDG_ACTION] == MEC_APP_WDG_STOP && plan_stop(app) == MEC_OK) {
        app->mode = MEC_APP_STOPPING;
    } else {
        motors_off(app);
        app->mode = MEC_APP_FAULT;
    }
}

mec_status_t mec_app_tick(mec_app_t *app, const uint32_t counts[MEC_WHEELS], mec_ctl_output_t *out)
{
    mec_ctl_input_t in;
    mec_status_t st;
    uint32_t lim = 0u;
    if (app == NULL || counts == NULL || out == NULL) {
        return MEC_ERR_NULL;
    }
    watchdog(app);
    if (app->mode == MEC_APP_TELEOP && app->ctl.traj.index >= 1u &&
        (mec_traj_finished(&app->ctl.traj) != 0u ||
         app->ctl.traj.elapsed_us >= app->synth[app->synth_slot][1].duration_us / 2u)) {
        /* Commands still arrive but slowly: extend the cruise from where it is. */
        (void)plan_teleop(app, app->teleop_cmd);
    }
    if (app->mode == MEC_APP_RUNNING && app->rejoin != 0u && app->ctl.traj.time_us >= app->rejoin_dur_us) {
        finish_rejoin(app);
    }
    memcpy(in.enc_counts, counts, sizeof in.enc_counts);
    memcpy(app->counts, counts, sizeof app->counts);
    st = mec_control_cycle(&app->ctl, &in, out);
    app->now_us += app->ctl.geom.period_us;
    if (st == MEC_ERR_ODOM_DELTA || st == MEC_ERR_ODOM_STEP) {
        raise_fault(app, MEC_APP_FAULT_ENCODER, -st);
        if (app->mode != MEC_APP_DISARMED && app->mode != MEC_APP_ESTOP) {
            motors_off(app);
            app->mode = MEC_APP_FAULT;
        }
    }
    if (app->mode == MEC_APP_RUNNING && (out->flags & MEC_CTL_FLAG_TRAJ_DONE) != 0u) {
        to_idle(app);
    } else if (app->mode == MEC_APP_STOPPING && (out->flags & MEC_CTL_FLAG_TRAJ_DONE) != 0u) {
        if ((app->faults & MEC_APP_FAULT_WATCHDOG) != 0u) {
            /* The wheels are held at zero rate by the loop rather than left to coast. */
            (void)plan_hold(app);
            release_active(app);
            app->mode = MEC_APP_FAULT;
        } else {
            to_idle(app);
        }
    }
    /* Tracking error: the reference of this tick minus the pose odometry has now. */
    if (app->ctl.mode == (int32_t)MEC_CTL_RUN) {
        const mec_pose_t *pose = &app->ctl.odom.pose;
        mec_traj_ref_t ref;
        int64_t e;
        if (mec_control_reference(&app->ctl, &ref) != MEC_OK) {
            ref.x_q32_m = pose->x_q32_m; /* restarted since the tick, or the buffer changed: none */
            ref.y_q32_m = pose->y_q32_m;
            ref.psi = mec_pose_heading(pose);
        }
        e = q_to_units(ref.x_q32_m - pose->x_q32_m, 32u, 1000);
        app->track_err_mm[0] = clamp64(e);
        e = q_to_units(ref.y_q32_m - pose->y_q32_m, 32u, 1000);
        app->track_err_mm[1] = clamp64(e);
        app->track_err_mrad =
            clamp64(q_to_units(mec_bangle_to_rad_q29((mec_bangle_t)mec_bangle_diff(ref.psi, mec_pose_heading(pose))),
                               29u, 1000));
    } else {
        app->track_err_mm[0] = 0;
        app->track_err_mm[1] = 0;
        app->track_err_mrad = 0;
    }
    if ((out->flags & (MEC_CTL_FLAG_SAT_NULL | MEC_CTL_FLAG_SAT_SCALED)) != 0u) {
        lim |= MEC_APP_FAULT_SATURATION;
    }
    if ((out->flags & MEC_CTL_FLAG_SLIP) != 0u) {
        lim |= MEC_APP_FAULT_SLIP;
    }
    if (mec_abs_sat_s32(app->track_err_mm[0]) > app->param[MEC_APP_P_TRACK_ERR_MM] ||
        mec_abs_sat_s32(app->track_err_mm[1]) > app->param[MEC_APP_P_TRACK_ERR_MM]) {
        lim |= MEC_APP_FAULT_TRACKING;
    }
    limit_edge(app, lim, MEC_APP_FAULT_SATURATION, 0);
    limit_edge(app, lim, MEC_APP_FAULT_SLIP, clamp64(q_to_units(out->slip_q16_rad_s, 16u, 1000)));
    limit_edge(app, lim, MEC_APP_FAULT_TRACKING,
               mec_abs_sat_s32(app->track_err_mm[0]) > mec_abs_sat_s32(app->track_err_mm[1]) ? app->track_err_mm[0]
                                                                                              : app->track_err_mm[1]);
    app->limits = lim;
    app->out = *out;
    return st;
}

/* ---- time, telemetry, parameters ----------------------------------------------------------- */

uint32_t mec_app_progress(const mec_app_t *app, uint64_t *time_us, uint16_t *segment)
{
    uint64_t t;
    uint64_t end = 0u;
    uint32_t i;
    if (app == NULL || time_us == NULL || segment == NULL ||
        (app->mode != MEC_APP_RUNNING && app->mode != MEC_APP_PAUSED)) {
        return 0u;
    }
    if (app->mode == MEC_APP_PAUSED) {
        t = app->pause_time_us;
    } else if (app->rejoin != 0u) {
        const uint64_t left = app->rejoin_dur_us > app->ctl.traj.time_us ? app->rejoin_dur_us - app->ctl.traj.time_us : 0u;
        t = app->rejoin_time_us > left ? app->rejoin_time_us - left : 0u;
    } else {
        *time_us = app->ctl.traj.time_us;
        *segment = (uint16_t)(app->ctl.traj.index < app->ctl.traj.count ? app->ctl.traj.index + 1u : app->ctl.traj.count);
        return 1u;
    }
    /* paused or joining: the segment of the paused trajectory at that time */
    for (i = 0u; i < app->paused_count; ++i) {
        end += app->paused_segs[i].duration_us;
        if (t < end) {
            break;
        }
    }
    *time_us = t;
    *segment = (uint16_t)(i < app->paused_count ? i + 1u : app->paused_count);
    return 1u;
}

uint64_t mec_app_now_us(const mec_app_t *app)
{
    return app == NULL ? 0u : app->now_us;
}

uint32_t mec_app_now_ms(const mec_app_t *app)
{
    return (uint32_t)(mec_app_now_us(app) / 1000u);
}

uint32_t mec_app_telemetry_due(mec_app_t *app)
{
    uint32_t mask = 0u;
    uint32_t g;
    if (app == NULL) {
        return 0u;
    }
    for (g = 0u; g < (uint32_t)MEC_APP_TLM_GROUPS; ++g) {
        const int32_t hz = app->param[(uint32_t)MEC_APP_P_TLM_HB_HZ + g];
        if (hz > 0 && app->now_us >= app->tlm_next_us[g]) {
            const uint64_t step = 1000000u / (uint64_t)hz;
            mask |= 1u << g;
            app->tlm_next_us[g] += step;
            /* After a rate change or a stall, resynchronise instead of bursting. */
            if (app->tlm_next_us[g] <= app->now_us) {
                app->tlm_next_us[g] = app->now_us + step;
            }
        }
    }
    return mask;
}

mec_status_t mec_app_param_get(const mec_app_t *app, uint32_t index, int32_t *value)
{
    if (app == NULL || value == NULL) {
        return MEC_ERR_NULL;
    }
    if (index >= (uint32_t)MEC_APP_PARAM_COUNT) {
        return MEC_ERR_PARAM_INDEX;
    }
    *value = app->param[index];
    return MEC_OK;
}

mec_status_t mec_app_param_set(mec_app_t *app, uint32_t index, int32_t value)
{
    if (app == NULL) {
        return MEC_ERR_NULL;
    }
    if (index >= (uint32_t)MEC_APP_PARAM_COUNT) {
        return MEC_ERR_PARAM_INDEX;
    }
    if (value < mec_app_param_table[index].min || value > mec_app_param_table[index].max) {
        return MEC_ERR_PARAM_RANGE;
    }
    if (index >= (uint32_t)MEC_APP_P_TLM_HB_HZ && index <= (uint32_t)MEC_APP_P_TLM_TRAJ_HZ && value > 0 &&
        (uint32_t)value * app->ctl.geom.period_us > 1000000u) {
        return MEC_ERR_PARAM_RANGE;
    }
    app->param[index] = value;
    return MEC_OK;
}

mec_status_t mec_app_param_find(const char *name, uint32_t *index)
{
    uint32_t i;
    if (name == NULL || index == NULL) {
        return MEC_ERR_NULL;
    }
    for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
        const char *n = mec_app_param_table[i].name;
        uint32_t k = 0u;
        while (k < 16u && n[k] != '\0' && n[k] == name[k]) {
            ++k;
        }
        if ((k == 16u) || (n[k] == '\0' && (k == 16u || name[k] == '\0'))) {
            *index = i;
            return MEC_OK;
        }
    }
    return MEC_ERR_PARAM_NAME;
}

mec_status_t mec_app_set_robot_params(mec_app_t *app, const mec_robot_params_t *params)
{
    if (app == NULL || params == NULL) {
        return MEC_ERR_NULL;
    }
    if (app->mode != MEC_APP_DISARMED && app->mode != MEC_APP_IDLE) {
        return MEC_ERR_STATE;
    }
    return mec_control_set_params(&app->ctl, params);
}

mec_status_t mec_app_init(mec_app_t *app, const mec_robot_params_t *params, const mec_pose_t *pose,
                          const uint32_t counts[MEC_WHEELS], mec_upload_t *upload)
{
    mec_status_t st;
    uint32_t i;
    if (app == NULL || params == NULL || pose == NULL || counts == NULL) {
        return MEC_ERR_NULL;
    }
    memset(app, 0, sizeof *app);
    st = mec_control_init(&app->ctl, params, pose, counts);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
        app->param[i] = mec_app_param_table[i].default_value;
    }
    memcpy(app->counts, counts, sizeof app->counts);
    app->upload = upload;
    app->mode = MEC_APP_DISARMED;
    return MEC_OK;
}

void mec_app_stored_values(const mec_app_t *app, int32_t vals[MEC_APP_STORED_VALUES])
{
    uint32_t i;
    for (i = 0u; i < (uint32_t)MEC_PARAM_COUNT; ++i) {
        if (mec_param_get(&app->ctl.params, i, &vals[i]) != MEC_OK) {
            vals[i] = 0;
        }
    }
    for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
        vals[MEC_PARAM_COUNT + i] = app->param[i];
    }
}

void mec_app_apply_stored(mec_app_t *app, const int32_t vals[MEC_APP_STORED_VALUES])
{
    uint32_t i;
    for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
        (void)mec_app_param_set(app, i, vals[MEC_PARAM_COUNT + i]);
    }
}
