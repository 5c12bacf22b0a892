/*
 * mec_upload.c - the trajectory upload session (contract in mec_upload.h).
 */
#include "mecanum/mec_upload.h"

#include <stddef.h>

// ---- small helpers ----------------------------------------------------------------------------

static int32_t s32_from_bits(uint32_t u)
{
    /* The two's-complement reading of u without the implementation-defined conversion. */
    return (u <= 0x7FFFFFFFu) ? (int32_t)u : -(int32_t)(0xFFFFFFFFu - u) - 1;
}

static uint16_t error_magnitude(mec_status_t st)
{
    /* Codes are small negative numbers by contract; anything else would be a core bug. */
    return (st < 0 && st > -65536) ? (uint16_t)(-st) : (uint16_t)0xFFFFu;
}

static void reply_none(mec_upload_reply_t *r)
{
    r->kind = MEC_UPLOAD_REPLY_NONE;
    r->traj_id = 0u;
    r->base_seq = 0u;
    r->received_mask = 0u;
    r->error = 0u;
    r->detail = (uint16_t)MEC_UPLOAD_DETAIL_NONE;
    r->result = 0u;
}

static void reply_result(mec_upload_reply_t *r, uint16_t traj_id, mec_status_t st, uint32_t detail)
{
    reply_none(r);
    r->kind = MEC_UPLOAD_REPLY_RESULT;
    r->traj_id = traj_id;
    r->error = (st == MEC_OK) ? (uint16_t)0u : error_magnitude(st);
    r->detail = (detail <= 0xFFFFu) ? (uint16_t)detail : (uint16_t)MEC_UPLOAD_DETAIL_NONE;
    r->result = (uint8_t)((st == MEC_OK) ? MEC_UPLOAD_ACCEPTED : MEC_UPLOAD_REJECTED);
}

static uint32_t bit_get(const mec_upload_t *u, uint32_t seq)
{
    return (u->recv_bits[seq >> 5] >> (seq & 31u)) & 1u;
}

static void bit_set(mec_upload_t *u, uint32_t seq)
{
    u->recv_bits[seq >> 5] |= (uint32_t)1u << (seq & 31u);
}

static void reply_ack(const mec_upload_t *u, mec_upload_reply_t *r)
{
    uint32_t mask = 0u;
    uint32_t i;
    reply_none(r);
    r->kind = MEC_UPLOAD_REPLY_ACK;
    r->traj_id = u->traj_id;
    /* base <= record_count <= MEC_UPLOAD_MAX_RECORDS (init), so it fits 16 bits. */
    r->base_seq = (uint16_t)u->base;
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_ACK_BITS; ++i) {
        const uint32_t seq = u->base + 1u + i;
        if (seq < u->record_count && bit_get(u, seq) != 0u) {
            mask |= (uint32_t)1u << i;
        }
    }
    r->received_mask = mask;
}

static void close_session(mec_upload_t *u, uint32_t keep_ready)
{
    if (u->open != 0u) {
        u->slot_state[u->slot] = (keep_ready != 0u) ? MEC_UPLOAD_SLOT_READY : MEC_UPLOAD_SLOT_FREE;
        u->open = 0u;
    }
}

static void remember(mec_upload_t *u, const mec_upload_reply_t *r)
{
    u->last_result = *r;
    if (r->result == (uint8_t)MEC_UPLOAD_ACCEPTED) {
        u->stats.accepted++;
    } else {
        u->stats.rejected++;
    }
}

// ---- wire helpers -------------------------------------------------------------------------------

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)((v >> 24) & 0xFFu);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

void mec_upload_record_to_wire(const mec_traj_segment_t *record,
                               uint8_t out[MEC_UPLOAD_RECORD_BYTES])
{
    const mec_traj_point_t *e = &record->end;
    put_u32(&out[0], record->duration_us);
    put_u32(&out[4], (uint32_t)e->x_um);
    put_u32(&out[8], (uint32_t)e->y_um);
    put_u32(&out[12], (uint32_t)e->psi_urad);
    put_u32(&out[16], (uint32_t)e->vx_um_s);
    put_u32(&out[20], (uint32_t)e->vy_um_s);
    put_u32(&out[24], (uint32_t)e->omega_urad_s);
    put_u32(&out[28], (uint32_t)e->ax_um_s2);
    put_u32(&out[32], (uint32_t)e->ay_um_s2);
    put_u32(&out[36], (uint32_t)e->alpha_urad_s2);
}

void mec_upload_record_from_wire(const uint8_t in[MEC_UPLOAD_RECORD_BYTES],
                                 mec_traj_segment_t *record)
{
    mec_traj_point_t *e = &record->end;
    record->duration_us = get_u32(&in[0]);
    e->x_um = s32_from_bits(get_u32(&in[4]));
    e->y_um = s32_from_bits(get_u32(&in[8]));
    e->psi_urad = s32_from_bits(get_u32(&in[12]));
    e->vx_um_s = s32_from_bits(get_u32(&in[16]));
    e->vy_um_s = s32_from_bits(get_u32(&in[20]));
    e->omega_urad_s = s32_from_bits(get_u32(&in[24]));
    e->ax_um_s2 = s32_from_bits(get_u32(&in[28]));
    e->ay_um_s2 = s32_from_bits(get_u32(&in[32]));
    e->alpha_urad_s2 = s32_from_bits(get_u32(&in[36]));
}

/* Four bits per step with a 16-entry table: 64 bytes of flash instead of 1 KiB, and about
 * 8 table steps per byte, fast enough for 40 KiB at END. */
static const uint32_t crc32_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu
};

uint32_t mec_upload_crc32(uint32_t crc, const uint8_t *data, uint32_t n)
{
    uint32_t c = ~crc;
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        c ^= (uint32_t)data[i];
        c = (c >> 4) ^ crc32_nibble[c & 15u];
        c = (c >> 4) ^ crc32_nibble[c & 15u];
    }
    return ~c;
}

// ---- session ------------------------------------------------------------------------------------

mec_status_t mec_upload_init(mec_upload_t *u, const mec_upload_config_t *cfg,
                             mec_traj_segment_t *buf0, mec_traj_segment_t *buf1,
                             uint32_t capacity_records, uint32_t *recv_bits, uint32_t recv_words)
{
    uint32_t i;
    if (u == NULL || cfg == NULL || buf0 == NULL || buf1 == NULL || recv_bits == NULL) {
        return MEC_ERR_NULL;
    }
    if (capacity_records < 2u || capacity_records > (uint32_t)MEC_UPLOAD_MAX_RECORDS ||
        recv_words < (capacity_records + 31u) / 32u || buf0 == buf1 || cfg->timeout_ms == 0u ||
        cfg->ack_every == 0u) {
        return MEC_ERR_ARG;
    }
    u->cfg = *cfg;
    u->buf[0] = buf0;
    u->buf[1] = buf1;
    u->capacity = capacity_records;
    u->recv_bits = recv_bits;
    u->recv_words = recv_words;
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
        u->slot_state[i] = MEC_UPLOAD_SLOT_FREE;
        u->slot_id[i] = 0u;
        u->slot_records[i] = 0u;
    }
    u->open = 0u;
    u->slot = 0u;
    u->traj_id = 0u;
    u->record_count = 0u;
    u->crc32 = 0u;
    u->received = 0u;
    u->base = 0u;
    u->since_ack = 0u;
    u->last_ms = 0u;
    reply_none(&u->last_result);
    u->stats.begins = 0u;
    u->stats.superseded = 0u;
    u->stats.records = 0u;
    u->stats.duplicates = 0u;
    u->stats.refused = 0u;
    u->stats.accepted = 0u;
    u->stats.rejected = 0u;
    u->stats.timeouts = 0u;
    for (i = 0u; i < recv_words; ++i) {
        recv_bits[i] = 0u;
    }
    return MEC_OK;
}

/* The buffer a new upload goes to: never the ACTIVE one; a READY one only if the other is
 * ACTIVE (the caller has already closed any open session, so nothing is STAGING). */
static uint32_t pick_slot(const mec_upload_t *u)
{
    uint32_t i;
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
        if (u->slot_state[i] == MEC_UPLOAD_SLOT_FREE) {
            return i;
        }
    }
    return (u->slot_state[0] == MEC_UPLOAD_SLOT_ACTIVE) ? 1u : 0u;
}

mec_status_t mec_upload_on_begin(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                                 uint16_t segment_count, uint32_t crc32,
                                 mec_upload_reply_t *reply)
{
    mec_status_t st = MEC_OK;
    uint32_t i;
    uint32_t words;
    if (u == NULL || reply == NULL) {
        return MEC_ERR_NULL;
    }
    if (traj_id == 0u) {
        st = MEC_ERR_ARG;
    } else if (segment_count == 0u) {
        st = MEC_ERR_TRAJ_EMPTY;
    } else if ((uint32_t)segment_count + 1u > u->capacity) {
        st = MEC_ERR_TRAJ_FULL;
    } else {
        for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
            if (u->slot_state[i] == MEC_UPLOAD_SLOT_ACTIVE && u->slot_id[i] == traj_id) {
                st = MEC_ERR_PROTO_BUSY;
            }
        }
    }
    if (st != MEC_OK) {
        /* A refused BEGIN leaves an open session untouched; the RESULT names the refused id. */
        u->stats.refused++;
        reply_result(reply, traj_id, st, (uint32_t)MEC_UPLOAD_DETAIL_NONE);
        return st;
    }
    if (u->open != 0u && u->traj_id == traj_id && u->record_count == (uint32_t)segment_count + 1u &&
        u->crc32 == crc32) {
        /* The host missed our ACK and asks again: keep what has arrived. */
        u->last_ms = now_ms;
        reply_ack(u, reply);
        return MEC_OK;
    }
    if (u->open != 0u) {
        u->stats.superseded++;
        close_session(u, 0u);
    }
    u->slot = pick_slot(u);
    u->slot_state[u->slot] = MEC_UPLOAD_SLOT_STAGING;
    u->slot_id[u->slot] = traj_id;
    u->slot_records[u->slot] = (uint32_t)segment_count + 1u;
    u->open = 1u;
    u->traj_id = traj_id;
    u->record_count = (uint32_t)segment_count + 1u;
    u->crc32 = crc32;
    u->received = 0u;
    u->base = 0u;
    u->since_ack = 0u;
    u->last_ms = now_ms;
    words = (u->record_count + 31u) / 32u;
    for (i = 0u; i < words; ++i) {
        u->recv_bits[i] = 0u;
    }
    u->stats.begins++;
    reply_ack(u, reply);
    return MEC_OK;
}

mec_status_t mec_upload_on_record(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                                  uint16_t seq, const mec_traj_segment_t *record,
                                  mec_upload_reply_t *reply)
{
    const uint32_t s = (uint32_t)seq;
    if (u == NULL || record == NULL || reply == NULL) {
        return MEC_ERR_NULL;
    }
    reply_none(reply);
    if (u->open == 0u || traj_id != u->traj_id) {
        /* Stale records of a superseded or finished session arrive in bursts: answering each
         * would flood the link, so they are only counted. */
        u->stats.refused++;
        return MEC_ERR_PROTO_SESSION;
    }
    if (s >= u->record_count) {
        u->stats.refused++;
        return MEC_ERR_PROTO_SEQ;
    }
    u->buf[u->slot][s] = *record;
    u->last_ms = now_ms;
    if (bit_get(u, s) != 0u) {
        u->stats.duplicates++;
        return MEC_OK;
    }
    bit_set(u, s);
    u->received++;
    u->stats.records++;
    u->since_ack++;
    while (u->base < u->record_count && bit_get(u, u->base) != 0u) {
        u->base++;
    }
    if (u->since_ack >= u->cfg.ack_every || u->received == u->record_count) {
        u->since_ack = 0u;
        reply_ack(u, reply);
    }
    return MEC_OK;
}

mec_status_t mec_upload_on_end(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                               mec_upload_reply_t *reply)
{
    mec_status_t st = MEC_OK;
    uint32_t detail = (uint32_t)MEC_UPLOAD_DETAIL_NONE;
    uint32_t crc = 0u;
    uint32_t i;
    const mec_traj_segment_t *recs;
    if (u == NULL || reply == NULL) {
        return MEC_ERR_NULL;
    }
    if (u->open == 0u || traj_id != u->traj_id) {
        if (u->open == 0u && u->last_result.kind == MEC_UPLOAD_REPLY_RESULT &&
            u->last_result.traj_id == traj_id) {
            *reply = u->last_result;
            return (reply->error == 0u) ? MEC_OK : -(mec_status_t)reply->error;
        }
        u->stats.refused++;
        reply_result(reply, traj_id, MEC_ERR_PROTO_SESSION, (uint32_t)MEC_UPLOAD_DETAIL_NONE);
        return MEC_ERR_PROTO_SESSION;
    }
    u->last_ms = now_ms;
    if (u->received != u->record_count) {
        u->since_ack = 0u;
        reply_ack(u, reply);
        return MEC_ERR_TRAJ_SEQUENCE;
    }
    recs = u->buf[u->slot];
    for (i = 0u; i < u->record_count; ++i) {
        uint8_t wire[MEC_UPLOAD_RECORD_BYTES];
        mec_upload_record_to_wire(&recs[i], wire);
        crc = mec_upload_crc32(crc, wire, (uint32_t)MEC_UPLOAD_RECORD_BYTES);
    }
    if (crc != u->crc32) {
        st = MEC_ERR_PROTO_CRC;
    } else if (recs[0].duration_us != 0u) {
        st = MEC_ERR_TRAJ_DURATION;
        detail = 0u;
    } else if (u->cfg.check != NULL) {
        uint32_t bad = 0u;
        const uint32_t n = u->record_count - 1u;
        st = u->cfg.check(u->cfg.check_ctx, &recs[0].end, &recs[1], n, &bad);
        if (st != MEC_OK) {
            /* mec_traj_load convention: an index into the segments, or n for the start. */
            detail = (bad >= n) ? 0u : bad + 1u;
        }
    }
    if (st == MEC_OK) {
        /* The newest verified trajectory replaces an older one that nobody took. */
        for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
            if (i != u->slot && u->slot_state[i] == MEC_UPLOAD_SLOT_READY) {
                u->slot_state[i] = MEC_UPLOAD_SLOT_FREE;
            }
        }
    }
    close_session(u, (st == MEC_OK) ? 1u : 0u);
    reply_result(reply, traj_id, st, detail);
    remember(u, reply);
    return st;
}

mec_status_t mec_upload_on_abort(mec_upload_t *u, uint16_t traj_id, mec_upload_reply_t *reply)
{
    if (u == NULL || reply == NULL) {
        return MEC_ERR_NULL;
    }
    if (u->open == 0u || traj_id != u->traj_id) {
        u->stats.refused++;
        reply_result(reply, traj_id, MEC_ERR_PROTO_SESSION, (uint32_t)MEC_UPLOAD_DETAIL_NONE);
        return MEC_ERR_PROTO_SESSION;
    }
    close_session(u, 0u);
    reply_result(reply, traj_id, MEC_ERR_PROTO_ABORTED, (uint32_t)MEC_UPLOAD_DETAIL_NONE);
    remember(u, reply);
    return MEC_OK;
}

mec_status_t mec_upload_poll(mec_upload_t *u, uint32_t now_ms, mec_upload_reply_t *reply)
{
    if (u == NULL || reply == NULL) {
        return MEC_ERR_NULL;
    }
    reply_none(reply);
    /* Unsigned difference: correct across the wrap of the millisecond clock. */
    if (u->open != 0u && (uint32_t)(now_ms - u->last_ms) >= u->cfg.timeout_ms) {
        const uint16_t id = u->traj_id;
        close_session(u, 0u);
        u->stats.timeouts++;
        reply_result(reply, id, MEC_ERR_PROTO_TIMEOUT, (uint32_t)MEC_UPLOAD_DETAIL_NONE);
        remember(u, reply);
    }
    return MEC_OK;
}

// ---- hand-over to the runner --------------------------------------------------------------------

mec_status_t mec_upload_take(mec_upload_t *u, uint16_t traj_id, const mec_traj_point_t **start,
                             const mec_traj_segment_t **segs, uint32_t *count)
{
    uint32_t i;
    if (u == NULL || start == NULL || segs == NULL || count == NULL) {
        return MEC_ERR_NULL;
    }
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
        if (u->slot_state[i] == MEC_UPLOAD_SLOT_ACTIVE) {
            return MEC_ERR_STATE;
        }
    }
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
        if (u->slot_state[i] == MEC_UPLOAD_SLOT_READY && u->slot_id[i] == traj_id) {
            u->slot_state[i] = MEC_UPLOAD_SLOT_ACTIVE;
            *start = &u->buf[i][0].end;
            *segs = &u->buf[i][1];
            *count = u->slot_records[i] - 1u;
            return MEC_OK;
        }
    }
    return MEC_ERR_PROTO_NOT_READY;
}

mec_status_t mec_upload_release(mec_upload_t *u, uint16_t traj_id)
{
    uint32_t i;
    if (u == NULL) {
        return MEC_ERR_NULL;
    }
    for (i = 0u; i < (uint32_t)MEC_UPLOAD_SLOTS; ++i) {
        if (u->slot_state[i] == MEC_UPLOAD_SLOT_ACTIVE && u->slot_id[i] == traj_id) {
            u->slot_state[i] = MEC_UPLOAD_SLOT_FREE;
            return MEC_OK;
        }
    }
    return MEC_ERR_STATE;
}

mec_upload_slot_state_t mec_upload_slot_state(const mec_upload_t *u, uint32_t i, uint16_t *traj_id)
{
    if (u == NULL || i >= (uint32_t)MEC_UPLOAD_SLOTS) {
        if (traj_id != NULL) {
            *traj_id = 0u;
        }
        return MEC_UPLOAD_SLOT_FREE;
    }
    if (traj_id != NULL) {
        *traj_id = u->slot_id[i];
    }
    return u->slot_state[i];
}

uint16_t mec_upload_session_id(const mec_upload_t *u)
{
    return (u == NULL || u->open == 0u) ? (uint16_t)0u : u->traj_id;
}

const mec_upload_stats_t *mec_upload_stats(const mec_upload_t *u)
{
    return (u == NULL) ? NULL : &u->stats;
}
