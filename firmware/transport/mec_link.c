/*
 * mec_link.c - MAVLink 2 and CAN adapters of the upload session (contract in mec_link.h).
 */
#include "mec_link.h"
#include "mec_f32.h"

#include <string.h>

#include "mec_protocol_hash.h"
#include "mecanum_can.h"

// ---- parameters -------------------------------------------------------------------------------

/* Applies a get (set == 0) or a set and gives the value afterwards and the status. */
static mec_status_t param_request(const mec_link_params_t *p, uint32_t index, uint32_t set,
                                  int32_t value, int32_t *after)
{
    mec_status_t st = MEC_OK;
    *after = 0;
    if (set != 0u) {
        st = mec_param_set(p->params, p->geom, index, value);
    }
    {
        const mec_status_t got = mec_param_get(p->params, index, after);
        if (got != MEC_OK) {
            *after = 0;
            return got;
        }
    }
    return st;
}

static uint16_t magnitude(mec_status_t st)
{
    return (st < 0 && st > -65536) ? (uint16_t)(-st) : (uint16_t)0u;
}

// ---- MAVLink ----------------------------------------------------------------------------------

int mec_link_mav_reply(const mec_link_mav_t *l, const mec_upload_reply_t *r, mavlink_message_t *out)
{
    switch (r->kind) {
    case MEC_UPLOAD_REPLY_ACK: {
        mavlink_mec_traj_ack_t m;
        m.received_mask = r->received_mask;
        m.traj_id = r->traj_id;
        m.base_seq = r->base_seq;
        (void)mavlink_msg_mec_traj_ack_encode_chan(l->system_id, l->component_id, l->chan, out, &m);
        return 1;
    }
    case MEC_UPLOAD_REPLY_RESULT: {
        mavlink_mec_traj_result_t m;
        m.traj_id = r->traj_id;
        m.error = r->error;
        m.detail = r->detail;
        m.result = r->result;
        (void)mavlink_msg_mec_traj_result_encode_chan(l->system_id, l->component_id, l->chan, out, &m);
        return 1;
    }
    case MEC_UPLOAD_REPLY_NONE:
        return 0;
    }
    return 0;
}

static int param_standard(mec_link_mav_t *l, const mavlink_message_t *in, mavlink_message_t *reply);

static int targets_us(const mec_link_mav_t *l, uint8_t sys, uint8_t comp)
{
    /* Messages that change state must name this robot exactly: no broadcast. */
    return sys == l->system_id && comp == l->component_id;
}

static int mav_finish(const mec_link_mav_t *l, mec_status_t st, const mec_upload_reply_t *r,
                      mavlink_message_t *reply)
{
    const int have = mec_link_mav_reply(l, r, reply);
    if (st != MEC_OK && have == 0) {
        return (int)st;
    }
    return have;
}

int mec_link_mav_handle(mec_link_mav_t *l, uint32_t now_ms, const mavlink_message_t *in,
                        mavlink_message_t *reply)
{
    mec_upload_reply_t r;
    mec_status_t st;
    r.kind = MEC_UPLOAD_REPLY_NONE;
    switch (in->msgid) {
    case MAVLINK_MSG_ID_MEC_TRAJ_BEGIN: {
        mavlink_mec_traj_begin_t m;
        mavlink_msg_mec_traj_begin_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        st = mec_upload_on_begin(l->upload, now_ms, m.traj_id, m.segment_count, m.crc32, &r);
        return mav_finish(l, st, &r, reply);
    }
    case MAVLINK_MSG_ID_MEC_TRAJ_SEGMENT: {
        mavlink_mec_traj_segment_t m;
        mec_traj_segment_t rec;
        mavlink_msg_mec_traj_segment_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        rec.duration_us = m.duration_us;
        rec.end.x_um = m.x_um;
        rec.end.y_um = m.y_um;
        rec.end.psi_urad = m.psi_urad;
        rec.end.vx_um_s = m.vx_um_s;
        rec.end.vy_um_s = m.vy_um_s;
        rec.end.omega_urad_s = m.omega_urad_s;
        rec.end.ax_um_s2 = m.ax_um_s2;
        rec.end.ay_um_s2 = m.ay_um_s2;
        rec.end.alpha_urad_s2 = m.alpha_urad_s2;
        st = mec_upload_on_record(l->upload, now_ms, m.traj_id, m.seq, &rec, &r);
        return mav_finish(l, st, &r, reply);
    }
    case MAVLINK_MSG_ID_MEC_TRAJ_END: {
        mavlink_mec_traj_end_t m;
        mavlink_msg_mec_traj_end_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        st = mec_upload_on_end(l->upload, now_ms, m.traj_id, &r);
        return mav_finish(l, st, &r, reply);
    }
    case MAVLINK_MSG_ID_MEC_PARAM_GET:
    case MAVLINK_MSG_ID_MEC_PARAM_SET: {
        mavlink_mec_param_value_t v;
        uint8_t sys;
        uint8_t comp;
        uint32_t set = 0u;
        int32_t value = 0;
        if (in->msgid == MAVLINK_MSG_ID_MEC_PARAM_GET) {
            mavlink_mec_param_get_t m;
            mavlink_msg_mec_param_get_decode(in, &m);
            sys = m.target_system;
            comp = m.target_component;
            v.index = m.index;
        } else {
            mavlink_mec_param_set_t m;
            mavlink_msg_mec_param_set_decode(in, &m);
            sys = m.target_system;
            comp = m.target_component;
            v.index = m.index;
            value = m.value;
            set = 1u;
        }
        if (!targets_us(l, sys, comp)) {
            return MEC_ERR_ARG;
        }
        if (l->params == NULL) {
            return MEC_ERR_UNSUPPORTED;
        }
        v.error = magnitude(param_request(l->params, v.index, set, value, &v.value));
        (void)mavlink_msg_mec_param_value_encode_chan(l->system_id, l->component_id, l->chan, reply, &v);
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ:
    case MAVLINK_MSG_ID_PARAM_SET:
        if (l->params == NULL) {
            return MEC_ERR_UNSUPPORTED;
        }
        return param_standard(l, in, reply);
    case MAVLINK_MSG_ID_MEC_COMMAND: {
        mavlink_mec_command_t m;
        mavlink_mec_identity_t id;
        mavlink_msg_mec_command_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        if (m.command != (uint8_t)MEC_CMD_IDENTIFY) {
            return MEC_ERR_UNSUPPORTED;
        }
        id.protocol_hash = (uint32_t)MEC_PROTOCOL_HASH32;
        id.version_major = l->identity.version_major;
        id.version_minor = l->identity.version_minor;
        id.version_patch = l->identity.version_patch;
        id.board_id = l->identity.board_id;
        (void)mavlink_msg_mec_identity_encode_chan(l->system_id, l->component_id, l->chan, reply, &id);
        return 1;
    }
    case MAVLINK_MSG_ID_MEC_TRAJ_ABORT: {
        mavlink_mec_traj_abort_t m;
        mavlink_msg_mec_traj_abort_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        st = mec_upload_on_abort(l->upload, m.traj_id, &r);
        return mav_finish(l, st, &r, reply);
    }
    default:
        return MEC_ERR_UNSUPPORTED;
    }
}

bool mec_link_mav_accept_unsigned(const mavlink_status_t *status, uint32_t msgid)
{
    (void)status;
    /* An allow-list: a message added to the dialect is protected until it is listed here. */
    return msgid == MAVLINK_MSG_ID_HEARTBEAT || msgid == MAVLINK_MSG_ID_PARAM_REQUEST_READ ||
           msgid == MAVLINK_MSG_ID_PARAM_REQUEST_LIST;
}

void mec_link_mav_refused(const mec_link_mav_t *l, uint32_t msgid, mec_status_t st,
                          mavlink_message_t *out)
{
    mavlink_mec_event_t m;
    m.value = (int32_t)msgid;
    m.error = (st < 0 && st > -65536) ? (uint16_t)(-st) : (uint16_t)0u;
    m.kind = (uint8_t)MEC_EVENT_KIND_REFUSED;
    m.flag = 0u;
    (void)mavlink_msg_mec_event_encode_chan(l->system_id, l->component_id, l->chan, out, &m);
}

static void param_value_msg(const mec_link_mav_t *l, uint32_t index, mavlink_message_t *out)
{
    mavlink_param_value_t v;
    const mec_param_desc_t *d = mec_param_info(index);
    int32_t value = 0;
    uint32_t bits;
    size_t i;
    memset(&v, 0, sizeof v);
    (void)mec_param_get(l->params->params, index, &value);
    bits = mec_f32_from_i32(value);
    memcpy(&v.param_value, &bits, sizeof bits); /* the float's bits, no float arithmetic */
    v.param_count = (uint16_t)MEC_PARAM_COUNT;
    v.param_index = (uint16_t)index;
    v.param_type = (uint8_t)MAV_PARAM_TYPE_INT32;
    for (i = 0u; d != NULL && d->name[i] != '\0' && i < sizeof v.param_id; ++i) {
        v.param_id[i] = d->name[i];
    }
    (void)mavlink_msg_param_value_encode_chan(l->system_id, l->component_id, l->chan, out, &v);
}

int mec_link_mav_poll(mec_link_mav_t *l, mavlink_message_t *out)
{
    if (l->refused_pending != 0u) {
        l->refused_pending = 0u;
        mec_link_mav_refused(l, (uint32_t)l->refused_index, l->refused_status, out);
        /* The event's value names the parameter index, not a message id. */
        return 1;
    }
    if (l->params != NULL && l->list_next < l->list_end) {
        param_value_msg(l, l->list_next, out);
        ++l->list_next;
        return 1;
    }
    return 0;
}

static int param_standard(mec_link_mav_t *l, const mavlink_message_t *in, mavlink_message_t *reply)
{
    uint32_t index = 0u;
    switch (in->msgid) {
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: {
        mavlink_param_request_list_t m;
        mavlink_msg_param_request_list_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        l->list_next = 1u;
        l->list_end = (uint32_t)MEC_PARAM_COUNT;
        param_value_msg(l, 0u, reply);
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t m;
        mec_status_t st = MEC_OK;
        mavlink_msg_param_request_read_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        if (m.param_index >= 0) {
            index = (uint32_t)m.param_index;
            st = (index < (uint32_t)MEC_PARAM_COUNT) ? MEC_OK : MEC_ERR_PARAM_INDEX;
        } else {
            char name[sizeof m.param_id + 1u];
            memcpy(name, m.param_id, sizeof m.param_id);
            name[sizeof m.param_id] = '\0';
            st = mec_param_find(name, &index);
        }
        if (st != MEC_OK) {
            mec_link_mav_refused(l, (uint32_t)(m.param_index >= 0 ? (uint32_t)m.param_index : 0xFFFFu), st, reply);
            return 1;
        }
        param_value_msg(l, index, reply);
        return 1;
    }
    default: { /* MAVLINK_MSG_ID_PARAM_SET */
        mavlink_param_set_t m;
        char name[sizeof m.param_id + 1u];
        uint32_t bits;
        int32_t value = 0;
        mec_status_t st;
        mavlink_msg_param_set_decode(in, &m);
        if (!targets_us(l, m.target_system, m.target_component)) {
            return MEC_ERR_ARG;
        }
        memcpy(name, m.param_id, sizeof m.param_id);
        name[sizeof m.param_id] = '\0';
        st = mec_param_find(name, &index);
        if (st != MEC_OK) {
            mec_link_mav_refused(l, 0xFFFFu, st, reply);
            return 1;
        }
        memcpy(&bits, &m.param_value, sizeof bits);
        st = (m.param_type == (uint8_t)MAV_PARAM_TYPE_INT32) ? mec_i32_from_f32(bits, &value)
                                                              : MEC_ERR_PARAM_TYPE;
        if (st == MEC_OK) {
            st = mec_param_set(l->params->params, l->params->geom, index, value);
        }
        if (st != MEC_OK) {
            l->refused_pending = 1u;
            l->refused_index = (uint16_t)index;
            l->refused_status = st;
        }
        param_value_msg(l, index, reply);
        return 1;
    }
    }
}

void mec_link_mav_build_id(const mec_link_mav_t *l, mavlink_message_t *out)
{
    (void)mavlink_msg_mec_build_id_pack_chan(l->system_id, l->component_id, l->chan, out,
                                              l->identity.build_hash);
}

// ---- CAN --------------------------------------------------------------------------------------

uint16_t mec_link_segment_check(uint16_t traj_id, uint16_t seq, const mec_traj_segment_t *record)
{
    uint8_t buf[4u + (uint32_t)MEC_UPLOAD_RECORD_BYTES];
    uint32_t crc = 0xFFFFu;
    uint32_t i;
    buf[0] = (uint8_t)(traj_id & 0xFFu);
    buf[1] = (uint8_t)(traj_id >> 8);
    buf[2] = (uint8_t)(seq & 0xFFu);
    buf[3] = (uint8_t)(seq >> 8);
    mec_upload_record_to_wire(record, &buf[4]);
    for (i = 0u; i < sizeof buf; ++i) {
        uint32_t k;
        crc ^= (uint32_t)buf[i] << 8;
        for (k = 0u; k < 8u; ++k) {
            crc = ((crc & 0x8000u) != 0u) ? ((crc << 1) ^ 0x1021u) : (crc << 1);
            crc &= 0xFFFFu;
        }
    }
    return (uint16_t)crc;
}

int mec_link_can_reply(const mec_link_can_t *l, const mec_upload_reply_t *r, mec_can_frame_t *out)
{
    int n;
    switch (r->kind) {
    case MEC_UPLOAD_REPLY_ACK: {
        struct mecanum_can_mec_traj_ack_t m;
        m.received_mask = r->received_mask;
        m.traj_id = r->traj_id;
        m.base_seq = r->base_seq;
        n = mecanum_can_mec_traj_ack_pack(out->data, &m, sizeof out->data);
        out->id = (uint32_t)MECANUM_CAN_MEC_TRAJ_ACK_FRAME_ID | l->node_id;
        break;
    }
    case MEC_UPLOAD_REPLY_RESULT: {
        struct mecanum_can_mec_traj_result_t m;
        m.traj_id = r->traj_id;
        m.error = r->error;
        m.detail = r->detail;
        m.result = r->result;
        n = mecanum_can_mec_traj_result_pack(out->data, &m, sizeof out->data);
        out->id = (uint32_t)MECANUM_CAN_MEC_TRAJ_RESULT_FRAME_ID | l->node_id;
        break;
    }
    case MEC_UPLOAD_REPLY_NONE:
    default:
        return 0;
    }
    out->len = (uint8_t)((n > 0) ? n : 0);
    return (n > 0) ? 1 : 0;
}

static int can_finish(const mec_link_can_t *l, mec_status_t st, const mec_upload_reply_t *r,
                      mec_can_frame_t *reply)
{
    const int have = mec_link_can_reply(l, r, reply);
    if (st != MEC_OK && have == 0) {
        return (int)st;
    }
    return have;
}

/* The six record frames, in the order they must arrive. */
static const uint32_t seg_parts[6] = {
    MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_SEG_P2_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P3_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_SEG_P4_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID
};

static int can_segment_part(mec_link_can_t *l, uint32_t now_ms, uint32_t part,
                            const mec_can_frame_t *in, mec_can_frame_t *reply)
{
    mec_upload_reply_t r;
    mec_status_t st;
    uint16_t id;
    if (part == 0u) {
        struct mecanum_can_mec_traj_seg_head_t m;
        if (in->len != MECANUM_CAN_MEC_TRAJ_SEG_HEAD_LENGTH ||
            mecanum_can_mec_traj_seg_head_unpack(&m, in->data, in->len) != 0) {
            return MEC_ERR_ARG;
        }
        if (l->next_part != 0u) {
            l->dropped_records++; /* the previous record was cut short */
        }
        l->seq = m.seq;
        l->check = m.check;
        l->record.duration_us = m.duration_us;
        l->next_part = 1u;
        return 0;
    }
    if (part != l->next_part) {
        /* A lost or reordered frame: drop the record, the selective ACK asks for it again. */
        if (l->next_part != 0u) {
            l->dropped_records++;
        }
        l->next_part = 0u;
        return MEC_ERR_TRAJ_SEQUENCE;
    }
    switch (part) {
    case 1u: {
        struct mecanum_can_mec_traj_seg_p1_t m;
        if (in->len != 8u || mecanum_can_mec_traj_seg_p1_unpack(&m, in->data, in->len) != 0) {
            l->next_part = 0u;
            return MEC_ERR_ARG;
        }
        l->record.end.x_um = m.x_um;
        l->record.end.y_um = m.y_um;
        break;
    }
    case 2u: {
        struct mecanum_can_mec_traj_seg_p2_t m;
        if (in->len != 8u || mecanum_can_mec_traj_seg_p2_unpack(&m, in->data, in->len) != 0) {
            l->next_part = 0u;
            return MEC_ERR_ARG;
        }
        l->record.end.psi_urad = m.psi_urad;
        l->record.end.vx_um_s = m.vx_um_s;
        break;
    }
    case 3u: {
        struct mecanum_can_mec_traj_seg_p3_t m;
        if (in->len != 8u || mecanum_can_mec_traj_seg_p3_unpack(&m, in->data, in->len) != 0) {
            l->next_part = 0u;
            return MEC_ERR_ARG;
        }
        l->record.end.vy_um_s = m.vy_um_s;
        l->record.end.omega_urad_s = m.omega_urad_s;
        break;
    }
    case 4u: {
        struct mecanum_can_mec_traj_seg_p4_t m;
        if (in->len != 8u || mecanum_can_mec_traj_seg_p4_unpack(&m, in->data, in->len) != 0) {
            l->next_part = 0u;
            return MEC_ERR_ARG;
        }
        l->record.end.ax_um_s2 = m.ax_um_s2;
        l->record.end.ay_um_s2 = m.ay_um_s2;
        break;
    }
    default: {
        struct mecanum_can_mec_traj_seg_p5_t m;
        if (in->len != MECANUM_CAN_MEC_TRAJ_SEG_P5_LENGTH ||
            mecanum_can_mec_traj_seg_p5_unpack(&m, in->data, in->len) != 0) {
            l->next_part = 0u;
            return MEC_ERR_ARG;
        }
        l->record.end.alpha_urad_s2 = m.alpha_urad_s2;
        break;
    }
    }
    if (part < 5u) {
        l->next_part = part + 1u;
        return 0;
    }
    l->next_part = 0u;
    id = mec_upload_session_id(l->upload);
    if (id == 0u) {
        return MEC_ERR_PROTO_SESSION;
    }
    if (mec_link_segment_check(id, l->seq, &l->record) != l->check) {
        l->dropped_records++;
        return MEC_ERR_PROTO_CRC;
    }
    st = mec_upload_on_record(l->upload, now_ms, id, l->seq, &l->record, &r);
    return can_finish(l, st, &r, reply);
}

int mec_link_can_handle(mec_link_can_t *l, uint32_t now_ms, const mec_can_frame_t *in,
                        mec_can_frame_t *reply)
{
    const uint32_t base = in->id & ~(uint32_t)MEC_CAN_NODE_MASK;
    mec_upload_reply_t r;
    mec_status_t st;
    uint32_t part;
    r.kind = MEC_UPLOAD_REPLY_NONE;
    if ((in->id & (uint32_t)MEC_CAN_NODE_MASK) != l->node_id || in->len > 8u) {
        return MEC_ERR_ARG;
    }
    for (part = 0u; part < 6u; ++part) {
        if (base == seg_parts[part]) {
            return can_segment_part(l, now_ms, part, in, reply);
        }
    }
    switch (base) {
    case MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID: {
        struct mecanum_can_mec_traj_begin_t m;
        if (in->len != MECANUM_CAN_MEC_TRAJ_BEGIN_LENGTH ||
            mecanum_can_mec_traj_begin_unpack(&m, in->data, in->len) != 0) {
            return MEC_ERR_ARG;
        }
        l->next_part = 0u;
        st = mec_upload_on_begin(l->upload, now_ms, m.traj_id, m.segment_count, m.crc32, &r);
        return can_finish(l, st, &r, reply);
    }
    case MECANUM_CAN_MEC_TRAJ_END_FRAME_ID: {
        struct mecanum_can_mec_traj_end_t m;
        if (in->len != MECANUM_CAN_MEC_TRAJ_END_LENGTH ||
            mecanum_can_mec_traj_end_unpack(&m, in->data, in->len) != 0) {
            return MEC_ERR_ARG;
        }
        st = mec_upload_on_end(l->upload, now_ms, m.traj_id, &r);
        return can_finish(l, st, &r, reply);
    }
    case MECANUM_CAN_MEC_PARAM_GET_FRAME_ID:
    case MECANUM_CAN_MEC_PARAM_SET_FRAME_ID: {
        struct mecanum_can_mec_param_value_t v;
        uint32_t set = 0u;
        int32_t value = 0;
        int n;
        if (base == MECANUM_CAN_MEC_PARAM_GET_FRAME_ID) {
            struct mecanum_can_mec_param_get_t m;
            if (in->len != MECANUM_CAN_MEC_PARAM_GET_LENGTH ||
                mecanum_can_mec_param_get_unpack(&m, in->data, in->len) != 0) {
                return MEC_ERR_ARG;
            }
            v.index = m.index;
        } else {
            struct mecanum_can_mec_param_set_t m;
            if (in->len != MECANUM_CAN_MEC_PARAM_SET_LENGTH ||
                mecanum_can_mec_param_set_unpack(&m, in->data, in->len) != 0) {
                return MEC_ERR_ARG;
            }
            v.index = m.index;
            value = m.value;
            set = 1u;
        }
        if (l->params == NULL) {
            return MEC_ERR_UNSUPPORTED;
        }
        v.error = magnitude(param_request(l->params, v.index, set, value, &v.value));
        n = mecanum_can_mec_param_value_pack(reply->data, &v, sizeof reply->data);
        reply->id = (uint32_t)MECANUM_CAN_MEC_PARAM_VALUE_FRAME_ID | l->node_id;
        reply->len = (uint8_t)((n > 0) ? n : 0);
        return (n > 0) ? 1 : 0;
    }
    case MECANUM_CAN_MEC_COMMAND_FRAME_ID: {
        struct mecanum_can_mec_command_t m;
        struct mecanum_can_mec_identity_t id;
        int n;
        if (in->len != MECANUM_CAN_MEC_COMMAND_LENGTH ||
            mecanum_can_mec_command_unpack(&m, in->data, in->len) != 0) {
            return MEC_ERR_ARG;
        }
        if (m.command != (uint8_t)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_IDENTIFY_CHOICE) {
            return MEC_ERR_UNSUPPORTED;
        }
        id.protocol_hash = (uint32_t)MEC_PROTOCOL_HASH32;
        id.version_major = l->identity.version_major;
        id.version_minor = l->identity.version_minor;
        id.version_patch = l->identity.version_patch;
        id.board_id = l->identity.board_id;
        n = mecanum_can_mec_identity_pack(reply->data, &id, sizeof reply->data);
        reply->id = (uint32_t)MECANUM_CAN_MEC_IDENTITY_FRAME_ID | l->node_id;
        reply->len = (uint8_t)((n > 0) ? n : 0);
        return (n > 0) ? 1 : 0;
    }
    case MECANUM_CAN_MEC_TRAJ_ABORT_FRAME_ID: {
        struct mecanum_can_mec_traj_abort_t m;
        if (in->len != MECANUM_CAN_MEC_TRAJ_ABORT_LENGTH ||
            mecanum_can_mec_traj_abort_unpack(&m, in->data, in->len) != 0) {
            return MEC_ERR_ARG;
        }
        st = mec_upload_on_abort(l->upload, m.traj_id, &r);
        return can_finish(l, st, &r, reply);
    }
    default:
        return MEC_ERR_UNSUPPORTED;
    }
}

void mec_link_can_build_id(const mec_link_can_t *l, mec_can_frame_t *out)
{
    struct mecanum_can_mec_build_id_t m;
    int n;
    m.build_hash = l->identity.build_hash;
    n = mecanum_can_mec_build_id_pack(out->data, &m, sizeof out->data);
    out->id = (uint32_t)MECANUM_CAN_MEC_BUILD_ID_FRAME_ID | l->node_id;
    out->len = (uint8_t)((n > 0) ? n : 0);
}
