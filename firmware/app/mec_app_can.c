/*
 * mec_app_can.c - the application behind CAN (contract in mec_app_can.h).
 */
#include "mec_app_can.h"

#include <stddef.h>
#include <string.h>

#include "mec_app_wire.h"
#include "mecanum/mec_fix.h"
#include "mecanum_can.h"

/* The application's enums are the DBC's choices: checked at compile time. */
typedef char mec_app_can_check[((int)MEC_APP_CMD_ARM == (int)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_ARM_CHOICE &&
                                (int)MEC_APP_CMD_CLEAR == (int)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_CLEAR_CHOICE &&
                                (int)MEC_APP_FAULT == (int)MECANUM_CAN_MEC_STATUS_MODE_MEC_MODE_FAULT_CHOICE &&
                                (int)MEC_APP_TELEOP == (int)MECANUM_CAN_MEC_STATUS_MODE_MEC_MODE_TELEOP_CHOICE &&
                                (int)MEC_APP_EVENT_REFUSED == (int)MECANUM_CAN_MEC_EVENT_KIND_MEC_EVENT_KIND_REFUSED_CHOICE)
                                   ? 1
                                   : -1];

/* Sends a packed frame of base identifier frame_id; a pack failure (cannot happen with the
 * generated sizes) sends nothing. */
static void emit(mec_app_can_t *c, uint32_t frame_id, const uint8_t *data, int n)
{
    mec_can_frame_t f;
    if (n < 0 || n > 8) {
        return;
    }
    memset(&f, 0, sizeof f);
    f.id = frame_id | c->link.node_id;
    f.len = (uint8_t)n;
    memcpy(f.data, data, (size_t)n);
    c->send(c->send_ctx, &f);
}

static void send_event(mec_app_can_t *c, const mec_app_event_t *e)
{
    struct mecanum_can_mec_event_t m;
    uint8_t d[8];
    m.value = e->value;
    m.error = e->error;
    m.kind = e->kind;
    m.flag = e->flag;
    emit(c, MECANUM_CAN_MEC_EVENT_FRAME_ID, d, mecanum_can_mec_event_pack(d, &m, sizeof d));
}

static void send_refused(mec_app_can_t *c, uint32_t frame_id, mec_status_t st)
{
    mec_app_event_t e;
    e.value = (int32_t)frame_id;
    e.error = mec_wire_error(st);
    e.kind = (uint8_t)MEC_APP_EVENT_REFUSED;
    e.flag = 0u;
    c->refused++;
    send_event(c, &e);
}

static void send_param_value(mec_app_can_t *c, uint16_t index, int32_t value, mec_status_t st)
{
    struct mecanum_can_mec_param_value_t m;
    uint8_t d[8];
    m.value = value;
    m.index = index;
    m.error = mec_wire_error(st);
    emit(c, MECANUM_CAN_MEC_PARAM_VALUE_FRAME_ID, d, mecanum_can_mec_param_value_pack(d, &m, sizeof d));
}

// ---- receive ----------------------------------------------------------------------------------

static void link_handle(mec_app_can_t *c, const mec_can_frame_t *in)
{
    mec_can_frame_t out;
    const uint32_t base = in->id & ~(uint32_t)MEC_CAN_NODE_MASK;
    const int r = mec_link_can_handle(&c->link, mec_app_now_ms(c->app), in, &out);
    if (r == 1) {
        c->send(c->send_ctx, &out);
        if ((out.id & ~(uint32_t)MEC_CAN_NODE_MASK) == (uint32_t)MECANUM_CAN_MEC_IDENTITY_FRAME_ID) {
            mec_link_can_build_id(&c->link, &out);
            c->send(c->send_ctx, &out);
        }
    } else if (r == (int)MEC_ERR_ARG) {
        /* A known message of the wrong length (the node id was checked before). For a segment
         * part the record is dropped and the session asks for it again: no event. */
        c->malformed++;
        if (base < (uint32_t)MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID ||
            base > (uint32_t)MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID) {
            send_refused(c, base, MEC_ERR_ARG);
        }
    }
    if (base == (uint32_t)MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID && mec_upload_session_id(c->app->upload) != 0u) {
        c->session_id = mec_upload_session_id(c->app->upload);
    }
}

/* MEC_PARAM_GET / _SET: the application's table here, the robot's through mec_link. */
static void param_frame(mec_app_can_t *c, const mec_can_frame_t *in, uint32_t base)
{
    uint16_t index;
    int32_t value = 0;
    int set = 0;
    if (base == (uint32_t)MECANUM_CAN_MEC_PARAM_GET_FRAME_ID) {
        struct mecanum_can_mec_param_get_t m;
        if (in->len != MECANUM_CAN_MEC_PARAM_GET_LENGTH || mecanum_can_mec_param_get_unpack(&m, in->data, in->len) != 0) {
            c->malformed++;
            send_refused(c, base, MEC_ERR_ARG);
            return;
        }
        index = m.index;
    } else {
        struct mecanum_can_mec_param_set_t m;
        if (in->len != MECANUM_CAN_MEC_PARAM_SET_LENGTH || mecanum_can_mec_param_set_unpack(&m, in->data, in->len) != 0) {
            c->malformed++;
            send_refused(c, base, MEC_ERR_ARG);
            return;
        }
        index = m.index;
        value = m.value;
        set = 1;
    }
    if (index >= (uint16_t)MEC_PARAM_COUNT) {
        const uint32_t i = (uint32_t)index - (uint32_t)MEC_PARAM_COUNT;
        const mec_status_t st = set ? mec_app_param_set(c->app, i, value) : mec_app_param_get(c->app, i, &value);
        value = 0;
        (void)mec_app_param_get(c->app, i, &value);
        send_param_value(c, index, value, st);
        return;
    }
    if (set && c->app->mode != MEC_APP_DISARMED && c->app->mode != MEC_APP_IDLE) {
        (void)mec_param_get(&c->app->ctl.params, index, &value);
        send_param_value(c, index, value, MEC_ERR_STATE);
        return;
    }
    /* What the other transport set is the starting point (file comment of the header); only a
     * parameter frame changes the shadow, so only here is it applied, and a frame of another
     * kind can never write a stale copy back. */
    c->params = c->app->ctl.params;
    c->geom = c->app->ctl.geom;
    link_handle(c, in);
    if (memcmp(&c->params, &c->app->ctl.params, sizeof c->params) != 0) {
        const mec_status_t st = mec_app_set_robot_params(c->app, &c->params);
        if (st != MEC_OK) {
            c->params = c->app->ctl.params;
            c->geom = c->app->ctl.geom;
            send_refused(c, base, st);
        }
    }
}

void mec_app_can_receive(mec_app_can_t *c, const mec_can_frame_t *in)
{
    uint32_t base;
    if (c == NULL || in == NULL) {
        return;
    }
    if ((in->id & (uint32_t)MEC_CAN_NODE_MASK) != c->link.node_id || in->len > 8u) {
        c->other_node++;
        return;
    }
    c->rx_frames++;
    base = in->id & ~(uint32_t)MEC_CAN_NODE_MASK;
    switch (base) {
    case MECANUM_CAN_MEC_COMMAND_FRAME_ID: {
        struct mecanum_can_mec_command_t m;
        struct mecanum_can_mec_command_ack_t a;
        mec_status_t st;
        uint8_t d[8];
        if (in->len != MECANUM_CAN_MEC_COMMAND_LENGTH || mecanum_can_mec_command_unpack(&m, in->data, in->len) != 0) {
            c->malformed++;
            send_refused(c, base, MEC_ERR_ARG);
            return;
        }
        if (m.command == (uint8_t)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_IDENTIFY_CHOICE) {
            link_handle(c, in);
            return;
        }
        st = mec_app_command(c->app, (int32_t)m.command, m.traj_id);
        a.error = mec_wire_error(st);
        a.command = m.command;
        a.mode = (uint8_t)c->app->mode;
        emit(c, MECANUM_CAN_MEC_COMMAND_ACK_FRAME_ID, d, mecanum_can_mec_command_ack_pack(d, &a, sizeof d));
        return;
    }
    case MECANUM_CAN_MEC_TELEOP_FRAME_ID: {
        struct mecanum_can_mec_teleop_t m;
        mec_status_t st;
        if (in->len != MECANUM_CAN_MEC_TELEOP_LENGTH || mecanum_can_mec_teleop_unpack(&m, in->data, in->len) != 0) {
            c->malformed++;
            send_refused(c, base, MEC_ERR_ARG);
            return;
        }
        st = mec_app_teleop(c->app, m.vx_mm_s, m.vy_mm_s, m.omega_mrad_s);
        if (st != MEC_OK) {
            send_refused(c, base, st);
        }
        return;
    }
    case MECANUM_CAN_MEC_PARAM_GET_FRAME_ID:
    case MECANUM_CAN_MEC_PARAM_SET_FRAME_ID:
        param_frame(c, in, base);
        return;
    default:
        link_handle(c, in);
        return;
    }
}

// ---- telemetry --------------------------------------------------------------------------------

static void send_status(mec_app_can_t *c)
{
    struct mecanum_can_mec_status_t m;
    uint8_t d[8];
    m.fault_flags = c->app->faults;
    m.active_traj_id = c->app->active_id;
    m.mode = (uint8_t)c->app->mode;
    emit(c, MECANUM_CAN_MEC_STATUS_FRAME_ID, d, mecanum_can_mec_status_pack(d, &m, sizeof d));
}

static void send_pose(mec_app_can_t *c)
{
    struct mecanum_can_mec_pose_t p;
    struct mecanum_can_mec_heading_vel_t h;
    uint8_t d[8];
    const mec_odom_t *o = &c->app->ctl.odom;
    const int32_t psi = mec_bangle_to_rad_q29(mec_pose_heading(&o->pose));
    int32_t vel_q24[MEC_DOF];
    mec_odom_velocity(o, vel_q24);
    p.x_mm = mec_sat_s32(mec_wire_milli(o->pose.x_q32_m, 32u));
    p.y_mm = mec_sat_s32(mec_wire_milli(o->pose.y_q32_m, 32u));
    emit(c, MECANUM_CAN_MEC_POSE_FRAME_ID, d, mecanum_can_mec_pose_pack(d, &p, sizeof d));
    h.psi_mrad = mec_wire_sat16(mec_wire_milli(psi, 29u));
    h.vx_mm_s = mec_wire_sat16(mec_wire_milli(vel_q24[0], 24u));
    h.vy_mm_s = mec_wire_sat16(mec_wire_milli(vel_q24[1], 24u));
    h.omega_mrad_s = mec_wire_sat16(mec_wire_milli(vel_q24[2], 24u));
    emit(c, MECANUM_CAN_MEC_HEADING_VEL_FRAME_ID, d, mecanum_can_mec_heading_vel_pack(d, &h, sizeof d));
}

static void send_wheels(mec_app_can_t *c)
{
    const mec_app_t *a = c->app;
    uint8_t d[8];
    uint32_t i;
    struct mecanum_can_mec_slip_t s;
    for (i = 0u; i < (uint32_t)MEC_WHEELS; ++i) {
        struct mecanum_can_mec_wheel_state_t w;
        w.rate_mrad_s = mec_sat_s32(mec_wire_milli(a->out.rate_meas_q16[i], 16u));
        w.voltage_mv = mec_wire_sat16(mec_wire_milli(a->out.volt_q16[i], 16u));
        w.wheel = (uint8_t)(i + 1u);
        emit(c, MECANUM_CAN_MEC_WHEEL_STATE_FRAME_ID, d, mecanum_can_mec_wheel_state_pack(d, &w, sizeof d));
    }
    for (i = 0u; i < (uint32_t)MEC_WHEELS; ++i) {
        struct mecanum_can_mec_wheel_count_t w;
        w.count = mec_s32_from_u32(a->counts[i]);
        w.wheel = (uint8_t)(i + 1u);
        emit(c, MECANUM_CAN_MEC_WHEEL_COUNT_FRAME_ID, d, mecanum_can_mec_wheel_count_pack(d, &w, sizeof d));
    }
    s.residual_mrad_s = mec_sat_s32(mec_wire_milli(a->out.slip_q16_rad_s, 16u));
    emit(c, MECANUM_CAN_MEC_SLIP_FRAME_ID, d, mecanum_can_mec_slip_pack(d, &s, sizeof d));
}

static void send_traj(mec_app_can_t *c)
{
    const mec_app_t *a = c->app;
    struct mecanum_can_mec_traj_progress_t p;
    struct mecanum_can_mec_tracking_error_t e;
    uint8_t d[8];
    uint64_t t_us = 0u;
    uint16_t seg = 0u;
    const uint32_t running = mec_app_progress(a, &t_us, &seg);
    p.time_ms = (uint32_t)(t_us / 1000u);
    p.traj_id = running != 0u ? a->active_id : (uint16_t)0u;
    p.segment_index = seg;
    emit(c, MECANUM_CAN_MEC_TRAJ_PROGRESS_FRAME_ID, d, mecanum_can_mec_traj_progress_pack(d, &p, sizeof d));
    e.ex_mm = mec_wire_sat16(a->track_err_mm[0]);
    e.ey_mm = mec_wire_sat16(a->track_err_mm[1]);
    e.epsi_mrad = mec_wire_sat16(a->track_err_mrad);
    emit(c, MECANUM_CAN_MEC_TRACKING_ERROR_FRAME_ID, d, mecanum_can_mec_tracking_error_pack(d, &e, sizeof d));
}

/* The groups mec_app_telemetry_due would report now, without advancing its schedule. */
static uint32_t due_peek(const mec_app_t *a)
{
    uint32_t mask = 0u;
    uint32_t g;
    for (g = 0u; g < (uint32_t)MEC_APP_TLM_GROUPS; ++g) {
        if (a->param[(uint32_t)MEC_APP_P_TLM_HB_HZ + g] > 0 && a->now_us >= a->tlm_next_us[g]) {
            mask |= 1u << g;
        }
    }
    return mask;
}

void mec_app_can_after_tick(mec_app_can_t *c, int consume)
{
    uint32_t due;
    mec_app_event_t e;
    mec_upload_reply_t r;
    mec_can_frame_t out;
    if (c == NULL) {
        return;
    }
    due = consume ? mec_app_telemetry_due(c->app) : due_peek(c->app);
    if ((due & (1u << MEC_APP_TLM_HEARTBEAT)) != 0u) {
        send_status(c);
    }
    if ((due & (1u << MEC_APP_TLM_POSE)) != 0u) {
        send_pose(c);
    }
    if ((due & (1u << MEC_APP_TLM_WHEELS)) != 0u) {
        send_wheels(c);
    }
    if ((due & (1u << MEC_APP_TLM_TRAJ)) != 0u) {
        send_traj(c);
    }
    if (consume) {
        while (mec_app_event_pop(c->app, &e) == 1) {
            send_event(c, &e);
        }
    } else {
        uint32_t i;
        for (i = 0u; i < c->app->ev_count; ++i) {
            send_event(c, &c->app->events[(c->app->ev_head + i) % (uint32_t)MEC_APP_EVENTS]);
        }
    }
    /* Only the session this transport opened: its timeout RESULT belongs to this bus. */
    if (c->app->upload != NULL && c->session_id != 0u && mec_upload_session_id(c->app->upload) == c->session_id &&
        mec_upload_poll(c->app->upload, mec_app_now_ms(c->app), &r) == MEC_OK &&
        mec_link_can_reply(&c->link, &r, &out) == 1) {
        c->send(c->send_ctx, &out);
    }
}

mec_status_t mec_app_can_init(mec_app_can_t *c, mec_app_t *app, const mec_link_identity_t *identity,
                              uint8_t node_id, mec_app_can_send_fn send, void *send_ctx)
{
    if (c == NULL || app == NULL || identity == NULL || send == NULL) {
        return MEC_ERR_NULL;
    }
    if (node_id < 1u || node_id > (uint8_t)MEC_CAN_NODE_MASK) {
        return MEC_ERR_ARG;
    }
    memset(c, 0, sizeof *c);
    c->app = app;
    c->params = app->ctl.params;
    c->geom = app->ctl.geom;
    c->link_params.params = &c->params;
    c->link_params.geom = &c->geom;
    c->link.upload = app->upload;
    c->link.params = &c->link_params;
    c->link.identity = *identity;
    c->link.node_id = node_id;
    c->send = send;
    c->send_ctx = send_ctx;
    return MEC_OK;
}
