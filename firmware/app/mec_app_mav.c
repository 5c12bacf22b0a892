/*
 * mec_app_mav.c - the application behind MAVLink (contract in mec_app_mav.h).
 */
#include "mec_app_mav.h"

#include <stddef.h>
#include <string.h>

#include "mec_f32.h"
#include "mec_app_wire.h"
#include "mecanum/mec_fix.h"

/* The application's enums are the dialect's: checked at compile time, so one cannot drift. */
typedef char mec_app_check_modes[((int)MEC_APP_DISARMED == (int)MEC_MODE_DISARMED && (int)MEC_APP_IDLE == (int)MEC_MODE_IDLE &&
                                  (int)MEC_APP_RUNNING == (int)MEC_MODE_RUNNING && (int)MEC_APP_PAUSED == (int)MEC_MODE_PAUSED &&
                                  (int)MEC_APP_STOPPING == (int)MEC_MODE_STOPPING && (int)MEC_APP_TELEOP == (int)MEC_MODE_TELEOP &&
                                  (int)MEC_APP_ESTOP == (int)MEC_MODE_ESTOP && (int)MEC_APP_FAULT == (int)MEC_MODE_FAULT)
                                     ? 1
                                     : -1];
typedef char mec_app_check_cmds[((int)MEC_APP_CMD_ARM == (int)MEC_CMD_ARM && (int)MEC_APP_CMD_DISARM == (int)MEC_CMD_DISARM &&
                                 (int)MEC_APP_CMD_START == (int)MEC_CMD_START && (int)MEC_APP_CMD_PAUSE == (int)MEC_CMD_PAUSE &&
                                 (int)MEC_APP_CMD_RESUME == (int)MEC_CMD_RESUME && (int)MEC_APP_CMD_STOP == (int)MEC_CMD_STOP &&
                                 (int)MEC_APP_CMD_ESTOP == (int)MEC_CMD_ESTOP && (int)MEC_APP_CMD_CLEAR == (int)MEC_CMD_CLEAR)
                                    ? 1
                                    : -1];
typedef char mec_app_check_faults[((int)MEC_APP_FAULT_WATCHDOG == (int)MEC_FAULT_WATCHDOG && (int)MEC_APP_FAULT_ESTOP == (int)MEC_FAULT_ESTOP &&
                                   (int)MEC_APP_FAULT_SUPPLY == (int)MEC_FAULT_SUPPLY && (int)MEC_APP_FAULT_ENCODER == (int)MEC_FAULT_ENCODER &&
                                   (int)MEC_APP_FAULT_SLIP == (int)MEC_FAULT_SLIP &&
                                   (int)MEC_APP_FAULT_SATURATION == (int)MEC_FAULT_SATURATION &&
                                   (int)MEC_APP_FAULT_TRACKING == (int)MEC_FAULT_TRACKING &&
                                   (int)MEC_APP_EVENT_FAULT_SET == (int)MEC_EVENT_KIND_FAULT_SET &&
                                   (int)MEC_APP_EVENT_FAULT_CLEARED == (int)MEC_EVENT_KIND_FAULT_CLEARED &&
                                   (int)MEC_APP_EVENT_LIMIT == (int)MEC_EVENT_KIND_LIMIT &&
                                   (int)MEC_APP_EVENT_REFUSED == (int)MEC_EVENT_KIND_REFUSED)
                                      ? 1
                                      : -1];

static void emit(mec_app_mav_t *m, const mavlink_message_t *msg)
{
    m->send(m->send_ctx, msg);
}

static int targets_us(const mec_app_mav_t *m, uint8_t sys, uint8_t comp)
{
    return sys == m->link.system_id && comp == m->link.component_id;
}

static void send_event(mec_app_mav_t *m, const mec_app_event_t *e)
{
    mavlink_message_t out;
    (void)mavlink_msg_mec_event_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, e->value,
                                          e->error, e->kind, e->flag);
    emit(m, &out);
}

static void send_refused(mec_app_mav_t *m, int32_t value, mec_status_t st)
{
    mec_app_event_t e;
    e.value = value;
    e.error = mec_wire_error(st);
    e.kind = (uint8_t)MEC_APP_EVENT_REFUSED;
    e.flag = 0u;
    m->refused++;
    send_event(m, &e);
}

// ---- the application's parameters -------------------------------------------------------------

static void app_param_value(mec_app_mav_t *m, uint32_t i)
{
    mavlink_param_value_t v;
    mavlink_message_t out;
    uint32_t bits;
    size_t k;
    memset(&v, 0, sizeof v);
    bits = mec_f32_from_i32(m->app->param[i]);
    memcpy(&v.param_value, &bits, sizeof bits); /* the float's bits, no float arithmetic */
    v.param_count = (uint16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT);
    v.param_index = (uint16_t)(MEC_PARAM_COUNT + i);
    v.param_type = (uint8_t)MAV_PARAM_TYPE_INT32;
    for (k = 0u; mec_app_param_table[i].name[k] != '\0' && k < sizeof v.param_id; ++k) {
        v.param_id[k] = mec_app_param_table[i].name[k];
    }
    (void)mavlink_msg_param_value_encode_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, &v);
    emit(m, &out);
}

static void app_mec_param_value(mec_app_mav_t *m, uint32_t index, mec_status_t st)
{
    mavlink_message_t out;
    int32_t value = 0;
    if (index >= (uint32_t)MEC_PARAM_COUNT) {
        (void)mec_app_param_get(m->app, index - (uint32_t)MEC_PARAM_COUNT, &value);
    }
    (void)mavlink_msg_mec_param_value_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, value,
                                                (uint16_t)index, mec_wire_error(st));
    emit(m, &out);
}

/* Returns 1 when the message concerned an application parameter and was answered here. */
static int app_params(mec_app_mav_t *m, const mavlink_message_t *in)
{
    uint32_t i = 0u;
    switch (in->msgid) {
    case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t p;
        uint32_t bits;
        int32_t value = 0;
        mec_status_t st;
        mavlink_msg_param_set_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component) || mec_app_param_find(p.param_id, &i) != MEC_OK) {
            return 0;
        }
        memcpy(&bits, &p.param_value, sizeof bits);
        st = (p.param_type == (uint8_t)MAV_PARAM_TYPE_INT32) ? mec_i32_from_f32(bits, &value) : MEC_ERR_PARAM_TYPE;
        if (st == MEC_OK) {
            st = mec_app_param_set(m->app, i, value);
        }
        app_param_value(m, i);
        if (st != MEC_OK) {
            send_refused(m, (int32_t)(MEC_PARAM_COUNT + i), st);
        }
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t p;
        mavlink_msg_param_request_read_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component)) {
            return 0;
        }
        if (p.param_index >= (int16_t)MEC_PARAM_COUNT &&
            p.param_index < (int16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT)) {
            i = (uint32_t)p.param_index - (uint32_t)MEC_PARAM_COUNT;
        } else if (p.param_index >= 0 || mec_app_param_find(p.param_id, &i) != MEC_OK) {
            return 0;
        }
        app_param_value(m, i);
        return 1;
    }
    case MAVLINK_MSG_ID_MEC_PARAM_GET: {
        mavlink_mec_param_get_t p;
        mavlink_msg_mec_param_get_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component) || p.index < (uint16_t)MEC_PARAM_COUNT) {
            return 0;
        }
        app_mec_param_value(m, p.index,
                            (p.index < (uint16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT)) ? MEC_OK : MEC_ERR_PARAM_INDEX);
        return 1;
    }
    case MAVLINK_MSG_ID_MEC_PARAM_SET: {
        mavlink_mec_param_set_t p;
        mavlink_msg_mec_param_set_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component) || p.index < (uint16_t)MEC_PARAM_COUNT) {
            return 0;
        }
        app_mec_param_value(m, p.index,
                            mec_app_param_set(m->app, (uint32_t)p.index - (uint32_t)MEC_PARAM_COUNT, p.value));
        return 1;
    }
    default:
        return 0;
    }
}

/* MAVProxy (and QGroundControl for a robot it does not know) sends PARAM_SET with param_type
 * MAV_PARAM_TYPE_REAL32 and the value as the float itself, the "C-cast" form the robot uses for
 * its int32 parameters anyway. Such a set of an integral float is rewritten here into the
 * INT32 form both tables accept; any other (a fraction, NaN) stays REAL32 and is refused with
 * MEC_ERROR_PARAM_TYPE as before. The rewritten copy is encoded on the robot's channel, whose
 * sequence number is put back, so the outgoing stream has no gap. Returns in or the copy. */
static const mavlink_message_t *param_set_as_int32(const mec_app_mav_t *m, const mavlink_message_t *in,
                                                   mavlink_message_t *copy)
{
    mavlink_param_set_t p;
    uint32_t bits;
    int32_t value = 0;
    mavlink_status_t *tx;
    uint8_t seq;
    if (in->msgid != MAVLINK_MSG_ID_PARAM_SET) {
        return in;
    }
    mavlink_msg_param_set_decode(in, &p);
    if (p.param_type != (uint8_t)MAV_PARAM_TYPE_REAL32) {
        return in;
    }
    memcpy(&bits, &p.param_value, sizeof bits);
    if (bits == 0x80000000u) {
        bits = 0u; /* -0.0 is zero */
    }
    if (mec_i32_from_f32(bits, &value) != MEC_OK || mec_f32_from_i32(value) != bits) {
        return in;
    }
    p.param_type = (uint8_t)MAV_PARAM_TYPE_INT32;
    memcpy(&p.param_value, &bits, sizeof bits);
    tx = mavlink_get_channel_status(m->link.chan);
    seq = tx->current_tx_seq;
    (void)mavlink_msg_param_set_encode_chan(in->sysid, in->compid, m->link.chan, copy, &p);
    tx->current_tx_seq = seq;
    return copy;
}

// ---- signing -----------------------------------------------------------------------------------

static int key_is_zero(const uint8_t *key)
{
    uint8_t any = 0u;
    uint32_t i;
    for (i = 0u; i < 32u; ++i) {
        any |= key[i];
    }
    return any == 0u;
}

/* Sets (key not NULL nor zero) or clears the key. A new key starts with no streams: the newest
 * timestamps seen belonged to the old key's senders. Only the sending channel gets the signing
 * state; received messages are checked in mec_app_mav_accept, not by the parser's callback, so
 * the image has no function pointer call on its receive path. */
static void set_key(mec_app_mav_t *m, const uint8_t *key, uint64_t timestamp_10us)
{
    mavlink_status_t *tx = mavlink_get_channel_status(m->link.chan);
    if (key == NULL || key_is_zero(key)) {
        memset(m->sign.secret_key, 0, sizeof m->sign.secret_key);
        tx->signing = NULL;
        m->keyed = 0u;
        return;
    }
    memcpy(m->sign.secret_key, key, sizeof m->sign.secret_key);
    memset(&m->sign_streams, 0, sizeof m->sign_streams);
    if (timestamp_10us > m->sign.timestamp) {
        m->sign.timestamp = timestamp_10us;
    }
    m->sign.link_id = 0u;
    m->sign.flags = (uint8_t)MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    m->sign.accept_unsigned_callback = NULL;
    tx->signing = &m->sign;
    m->keyed = 1u;
}

mec_status_t mec_app_mav_signing_init(mec_app_mav_t *m, const uint8_t *key, uint64_t timestamp_10us)
{
    if (m == NULL) {
        return MEC_ERR_NULL;
    }
    m->sign.timestamp = 0u;
    set_key(m, key, timestamp_10us);
    return MEC_OK;
}

int mec_app_mav_keyed(const mec_app_mav_t *m)
{
    return (m != NULL && m->keyed != 0u) ? 1 : 0;
}

/* What a keyed robot takes unsigned: the link's allow-list (heartbeat, parameter reads) and
 * MEC_COMMAND(IDENTIFY), which only reads too, so that an unkeyed host can still learn which
 * robot and protocol it talks to before it is told that the robot wants signatures. */
static int open_unsigned(const mavlink_message_t *msg)
{
    return mec_link_mav_accept_unsigned(NULL, msg->msgid) ||
           (msg->msgid == (uint32_t)MAVLINK_MSG_ID_MEC_COMMAND &&
            mavlink_msg_mec_command_get_command(msg) == (uint8_t)MEC_CMD_IDENTIFY);
}

int mec_app_mav_accept(mec_app_mav_t *m, uint8_t framing, const mavlink_message_t *msg)
{
    int ok;
    if (m == NULL || msg == NULL) {
        return MEC_ERR_NULL;
    }
    m->verified = 0u;
    if (framing != (uint8_t)MAVLINK_FRAMING_OK) {
        return 0;
    }
    if (m->keyed == 0u) {
        return 1;
    }
    /* As MAVLink's own check with the allow-list as accept_unsigned_callback: a valid signature
     * advances the clock and the sender's stream; an allow-listed message passes whatever its
     * signature, unverified. */
    ok = (msg->incompat_flags & MAVLINK_IFLAG_SIGNED) != 0u && mavlink_signature_check(&m->sign, &m->sign_streams, msg);
    if (ok) {
        m->verified = 1u;
        return 1;
    }
    if (open_unsigned(msg)) {
        return 1;
    }
    send_refused(m, (int32_t)msg->msgid, MEC_ERR_PROTO_SIGNATURE);
    return 0;
}

/* SETUP_SIGNING (see mec_app_mav.h for who may send it): while keyed, mec_app_mav_receive lets
 * it through only verified, since it is not on the allow-list. */
static void setup_signing(mec_app_mav_t *m, const mavlink_message_t *in)
{
    mavlink_setup_signing_t s;
    mavlink_msg_setup_signing_decode(in, &s);
    if (!targets_us(m, s.target_system, s.target_component)) {
        return;
    }
    set_key(m, s.secret_key, s.initial_timestamp);
}

// ---- receive ---------------------------------------------------------------------------------

static void link_handle(mec_app_mav_t *m, const mavlink_message_t *in);

/* The robot's parameters change only while it stands still (mec_app_set_robot_params): a set
 * while it moves is answered here with the unchanged value and MEC_ERROR_STATE, before mec_link
 * would report the new value as taken. Returns 1 when the message was answered. */
static int robot_param_while_moving(mec_app_mav_t *m, const mavlink_message_t *in)
{
    mavlink_message_t out;
    if (m->app->mode == MEC_APP_DISARMED || m->app->mode == MEC_APP_IDLE) {
        return 0;
    }
    if (in->msgid == MAVLINK_MSG_ID_PARAM_SET) {
        mavlink_param_set_t p;
        mavlink_message_t read;
        uint32_t index = 0u;
        mavlink_msg_param_set_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component) || mec_param_find(p.param_id, &index) != MEC_OK) {
            return 0;
        }
        /* PARAM_VALUE of the unchanged value, as mec_link encodes it */
        (void)mavlink_msg_param_request_read_pack_chan(in->sysid, in->compid, m->link.chan, &read, p.target_system,
                                                       p.target_component, p.param_id, -1);
        link_handle(m, &read);
        send_refused(m, (int32_t)index, MEC_ERR_STATE);
        return 1;
    }
    if (in->msgid == MAVLINK_MSG_ID_MEC_PARAM_SET) {
        mavlink_mec_param_set_t p;
        int32_t value = 0;
        mavlink_msg_mec_param_set_decode(in, &p);
        if (!targets_us(m, p.target_system, p.target_component) || p.index >= (uint16_t)MEC_PARAM_COUNT) {
            return 0;
        }
        (void)mec_param_get(&m->app->ctl.params, p.index, &value);
        (void)mavlink_msg_mec_param_value_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, value,
                                                    p.index, mec_wire_error(MEC_ERR_STATE));
        emit(m, &out);
        return 1;
    }
    return 0;
}

/* mec_link numbers the core's table alone (param_count MEC_PARAM_COUNT); the robot's table is
 * both, the application's parameters after the core's. A client (MAVProxy, QGroundControl)
 * takes param_count as the length of the whole list, so every PARAM_VALUE mec_link encodes is
 * encoded again with the total count under the same sequence number (no gap in the stream). */
static void emit_link(mec_app_mav_t *m, mavlink_message_t *out)
{
    if (out->msgid == MAVLINK_MSG_ID_PARAM_VALUE) {
        mavlink_param_value_t v;
        mavlink_msg_param_value_decode(out, &v);
        v.param_count = (uint16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT);
        mavlink_get_channel_status(m->link.chan)->current_tx_seq = out->seq;
        (void)mavlink_msg_param_value_encode_chan(m->link.system_id, m->link.component_id, m->link.chan, out, &v);
    }
    emit(m, out);
}

static void link_handle(mec_app_mav_t *m, const mavlink_message_t *in)
{
    mavlink_message_t out;
    const int r = mec_link_mav_handle(&m->link, mec_app_now_ms(m->app), in, &out);
    if (r == 1) {
        emit_link(m, &out);
        if (out.msgid == MAVLINK_MSG_ID_MEC_IDENTITY) {
            mec_link_mav_build_id(&m->link, &out);
            emit(m, &out);
        }
    }
    while (mec_link_mav_poll(&m->link, &out) == 1) {
        emit_link(m, &out);
    }
    if (memcmp(&m->params, &m->app->ctl.params, sizeof m->params) != 0) {
        const mec_status_t st = mec_app_set_robot_params(m->app, &m->params);
        if (st != MEC_OK) {
            m->params = m->app->ctl.params;
            m->geom = m->app->ctl.geom;
            send_refused(m, (int32_t)in->msgid, st);
        }
    }
}

void mec_app_mav_receive(mec_app_mav_t *m, const mavlink_message_t *in)
{
    mavlink_message_t out;
    mavlink_message_t as_int32;
    int verified;
    if (m == NULL || in == NULL) {
        return;
    }
    m->rx_messages++;
    verified = m->verified != 0u;
    m->verified = 0u;
    if (m->keyed != 0u && !verified && !open_unsigned(in)) {
        send_refused(m, (int32_t)in->msgid, MEC_ERR_PROTO_SIGNATURE);
        return;
    }
    if (in->msgid == MAVLINK_MSG_ID_SETUP_SIGNING) {
        setup_signing(m, in);
        return;
    }
    in = param_set_as_int32(m, in, &as_int32);
    switch (in->msgid) {
    case MAVLINK_MSG_ID_MEC_COMMAND: {
        mavlink_mec_command_t c;
        mec_status_t st;
        mavlink_msg_mec_command_decode(in, &c);
        if (c.command == (uint8_t)MEC_CMD_IDENTIFY) {
            link_handle(m, in);
            return;
        }
        if (!targets_us(m, c.target_system, c.target_component)) {
            return;
        }
        st = mec_app_command(m->app, (int32_t)c.command, c.traj_id);
        (void)mavlink_msg_mec_command_ack_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                                    c.command, mec_wire_error(st), (uint8_t)m->app->mode);
        emit(m, &out);
        return;
    }
    case MAVLINK_MSG_ID_MEC_TELEOP: {
        mavlink_mec_teleop_t t;
        mec_status_t st;
        mavlink_msg_mec_teleop_decode(in, &t);
        if (!targets_us(m, t.target_system, t.target_component)) {
            return;
        }
        st = mec_app_teleop(m->app, t.vx_mm_s, t.vy_mm_s, t.omega_mrad_s);
        if (st != MEC_OK) {
            send_refused(m, (int32_t)in->msgid, st);
        }
        return;
    }
    default:
        if (app_params(m, in) == 0 && robot_param_while_moving(m, in) == 0) {
            link_handle(m, in);
            if (in->msgid == MAVLINK_MSG_ID_PARAM_REQUEST_LIST &&
                targets_us(m, mavlink_msg_param_request_list_get_target_system(in),
                           mavlink_msg_param_request_list_get_target_component(in))) {
                /* the list goes on with the application's table (mec_link sent the core's) */
                uint32_t i;
                for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
                    app_param_value(m, i);
                }
            }
        }
        return;
    }
}

// ---- telemetry ---------------------------------------------------------------------------------

static void send_heartbeat(mec_app_mav_t *m)
{
    mavlink_message_t out;
    const mec_app_t *a = m->app;
    const int armed = a->mode != MEC_APP_DISARMED && a->mode != MEC_APP_ESTOP && a->mode != MEC_APP_FAULT;
    uint8_t state = (uint8_t)MAV_STATE_STANDBY;
    if (a->mode == MEC_APP_ESTOP || a->mode == MEC_APP_FAULT) {
        state = (uint8_t)MAV_STATE_CRITICAL;
    } else if (armed) {
        state = (uint8_t)MAV_STATE_ACTIVE;
    }
    (void)mavlink_msg_heartbeat_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                          (uint8_t)MAV_TYPE_GROUND_ROVER, (uint8_t)MAV_AUTOPILOT_GENERIC,
                                          (uint8_t)(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED |
                                                    (armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0)),
                                          (uint32_t)a->mode, state);
    emit(m, &out);
    (void)mavlink_msg_mec_status_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, a->faults,
                                           a->active_id, (uint8_t)a->mode);
    emit(m, &out);
}

static void send_pose(mec_app_mav_t *m)
{
    mavlink_message_t out;
    const mec_odom_t *o = &m->app->ctl.odom;
    const int32_t psi = mec_bangle_to_rad_q29(mec_pose_heading(&o->pose));
    int32_t vel_q24[MEC_DOF];
    mec_odom_velocity(o, vel_q24);
    (void)mavlink_msg_mec_pose_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                         mec_sat_s32(mec_wire_milli(o->pose.x_q32_m, 32u)),
                                         mec_sat_s32(mec_wire_milli(o->pose.y_q32_m, 32u)));
    emit(m, &out);
    (void)mavlink_msg_mec_heading_vel_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                                mec_wire_sat16(mec_wire_milli(psi, 29u)), mec_wire_sat16(mec_wire_milli(vel_q24[0], 24u)),
                                                mec_wire_sat16(mec_wire_milli(vel_q24[1], 24u)), mec_wire_sat16(mec_wire_milli(vel_q24[2], 24u)));
    emit(m, &out);
}

static void send_wheels(mec_app_mav_t *m)
{
    mavlink_message_t out;
    const mec_app_t *a = m->app;
    uint32_t i;
    for (i = 0u; i < (uint32_t)MEC_WHEELS; ++i) {
        (void)mavlink_msg_mec_wheel_state_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                                    mec_sat_s32(mec_wire_milli(a->out.rate_meas_q16[i], 16u)),
                                                    mec_wire_sat16(mec_wire_milli(a->out.volt_q16[i], 16u)), (uint8_t)(i + 1u));
        emit(m, &out);
    }
    for (i = 0u; i < (uint32_t)MEC_WHEELS; ++i) {
        (void)mavlink_msg_mec_wheel_count_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                                    mec_s32_from_u32(a->counts[i]), (uint8_t)(i + 1u));
        emit(m, &out);
    }
    (void)mavlink_msg_mec_slip_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                         mec_sat_s32(mec_wire_milli(a->out.slip_q16_rad_s, 16u)));
    emit(m, &out);
}

static void send_traj(mec_app_mav_t *m)
{
    mavlink_message_t out;
    const mec_app_t *a = m->app;
    uint64_t t_us = 0u;
    uint16_t seg = 0u;
    const uint32_t running = mec_app_progress(a, &t_us, &seg);
    const uint32_t t_ms = (uint32_t)(t_us / 1000u);
    (void)mavlink_msg_mec_traj_progress_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out, t_ms,
                                                  running != 0u ? a->active_id : (uint16_t)0u, seg);
    emit(m, &out);
    (void)mavlink_msg_mec_tracking_error_pack_chan(m->link.system_id, m->link.component_id, m->link.chan, &out,
                                                   mec_wire_sat16(a->track_err_mm[0]), mec_wire_sat16(a->track_err_mm[1]),
                                                   mec_wire_sat16(a->track_err_mrad));
    emit(m, &out);
}

void mec_app_mav_after_tick(mec_app_mav_t *m)
{
    uint32_t due;
    mec_app_event_t e;
    mec_upload_reply_t r;
    mavlink_message_t out;
    if (m == NULL) {
        return;
    }
    due = mec_app_telemetry_due(m->app);
    if ((due & (1u << MEC_APP_TLM_HEARTBEAT)) != 0u) {
        send_heartbeat(m);
    }
    if ((due & (1u << MEC_APP_TLM_POSE)) != 0u) {
        send_pose(m);
    }
    if ((due & (1u << MEC_APP_TLM_WHEELS)) != 0u) {
        send_wheels(m);
    }
    if ((due & (1u << MEC_APP_TLM_TRAJ)) != 0u) {
        send_traj(m);
    }
    while (mec_app_event_pop(m->app, &e) == 1) {
        send_event(m, &e);
    }
    if (m->app->upload != NULL && mec_upload_poll(m->app->upload, mec_app_now_ms(m->app), &r) == MEC_OK &&
        mec_link_mav_reply(&m->link, &r, &out) == 1) {
        emit(m, &out);
    }
}

mec_status_t mec_app_mav_init(mec_app_mav_t *m, mec_app_t *app, const mec_link_identity_t *identity,
                              uint8_t system_id, uint8_t component_id, uint8_t chan, mec_app_send_fn send,
                              void *send_ctx)
{
    if (m == NULL || app == NULL || identity == NULL || send == NULL) {
        return MEC_ERR_NULL;
    }
    if (chan >= (uint8_t)MAVLINK_COMM_NUM_BUFFERS) {
        return MEC_ERR_ARG;
    }
    memset(m, 0, sizeof *m);
    /* no key: the channel may still point at the signing state of an earlier instance */
    mavlink_get_channel_status(chan)->signing = NULL;
    m->app = app;
    m->params = app->ctl.params;
    m->geom = app->ctl.geom;
    m->link_params.params = &m->params;
    m->link_params.geom = &m->geom;
    m->link.upload = app->upload;
    m->link.params = &m->link_params;
    m->link.identity = *identity;
    m->link.system_id = system_id;
    m->link.component_id = component_id;
    m->link.chan = chan;
    m->send = send;
    m->send_ctx = send_ctx;
    return MEC_OK;
}
