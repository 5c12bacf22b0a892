/*
 * fuzz_can.c - CAN frames into the CAN adapter (mec_link_can_handle) with its upload session
 * and parameter table.
 *
 * Input: records. Selector below 0xF0: one frame [sel, node, len, 8 data bytes], identifier
 * from the protocol's frame table (sel % table) or, for sel >= 0xC0, a raw 29-bit identifier
 * from 4 more bytes. Selector 0xF0 and up: [sel, seq lo, seq hi, 40 record bytes]: the six frames
 * of one record, encoded with the generated packers and the head check computed by a reference
 * CRC-16/CCITT-FALSE, with part sel & 7 corrupted when sel & 8.
 * Invariants: a frame for another node or longer than 8 bytes is refused with MEC_ERR_ARG and
 * changes nothing (adapter and session compared byte for byte); a reply is at most 8 bytes and
 * carries our node id; a record reaches the session only when its head check matches the
 * reference CRC-16 over (trajectory id, seq, record), and the stored copy is that record; an
 * accepted trajectory (a READY buffer) passes mec_traj_load; a refused parameter set changes
 * nothing.
 */
#include <string.h>

#include "fuzz_app_check.h"
#include "fuzz_common.h"
#include "fuzz_ref16.h"
#include "mec_link.h"
#include "mecanum_can.h"
#include "mecanum/mec_params.h"

enum { CAP = FZ_SLOT_CAP, WORDS = 1, NODE = 5 };

static mec_upload_t g_up;
static mec_traj_segment_t g_buf0[CAP];
static mec_traj_segment_t g_buf1[CAP];
static uint32_t g_bits[WORDS];
static mec_link_can_t g_can;
static mec_link_params_t g_lp;
static mec_robot_params_t g_params;
static mec_geom_t g_geom;
static mec_traj_t g_check_traj;

static const uint32_t k_frames[] = {
    MECANUM_CAN_MEC_COMMAND_FRAME_ID, MECANUM_CAN_MEC_TELEOP_FRAME_ID, MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_END_FRAME_ID, MECANUM_CAN_MEC_TRAJ_ABORT_FRAME_ID,
    MECANUM_CAN_MEC_PARAM_GET_FRAME_ID, MECANUM_CAN_MEC_PARAM_SET_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_SEG_P2_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P3_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_SEG_P4_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID,
    MECANUM_CAN_MEC_TRAJ_ACK_FRAME_ID, MECANUM_CAN_MEC_STATUS_FRAME_ID, MECANUM_CAN_MEC_IDENTITY_FRAME_ID
};

static mec_status_t check_hook(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&g_check_traj, start, segs, count, bad_index);
}

static uint16_t ref_check(uint16_t traj_id, uint16_t seq, const mec_traj_segment_t *rec)
{
    uint8_t b[4u + MEC_UPLOAD_RECORD_BYTES];
    b[0] = (uint8_t)(traj_id & 0xFFu);
    b[1] = (uint8_t)(traj_id >> 8);
    b[2] = (uint8_t)(seq & 0xFFu);
    b[3] = (uint8_t)(seq >> 8);
    mec_upload_record_to_wire(rec, &b[4]);
    return fz_ref_crc16(b, sizeof b);
}

/* The last READY trajectory of each slot that mec_traj_load accepted, and the last parameter
 * values found in range: both checks are functions of these bytes alone, so equal bytes (the
 * usual case from one frame to the next) need no second check. */
static fz_load_cache_t g_loads;
static mec_robot_params_t g_ranged;
static int g_ranged_valid;


static void check_state(void)
{
    uint32_t i;
    for (i = 0u; i < 2u; ++i) {
        uint16_t id = 0u;
        const mec_upload_slot_state_t s = mec_upload_slot_state(&g_up, i, &id);
        FZ_CHECK(s == MEC_UPLOAD_SLOT_FREE || s == MEC_UPLOAD_SLOT_STAGING || s == MEC_UPLOAD_SLOT_READY);
        if (s == MEC_UPLOAD_SLOT_READY) {
            const uint32_t n = g_up.slot_records[i];
            FZ_CHECK(n >= 2u && n <= CAP && g_up.buf[i][0].duration_us == 0u);
            fz_check_slot_loads(&g_loads, &g_up, i, n);
        }
    }
    if (g_ranged_valid && memcmp(&g_ranged, &g_params, sizeof g_params) == 0) {
        return;
    }
    for (i = 0u; i < (uint32_t)MEC_PARAM_COUNT; ++i) {
        int32_t v = 0;
        FZ_CHECK(mec_param_get(&g_params, i, &v) == MEC_OK);
        FZ_CHECK(v >= mec_param_table[i].min && v <= mec_param_table[i].max);
    }
    g_ranged = g_params;
    g_ranged_valid = 1;
}

/* The default parameters and their geometry, computed on the first input and copied on the
 * others: mec_param_defaults and mec_geom_compute are functions of nothing else, and the first
 * input checks that mec_geom_compute writes every byte of its result (computed over all-zero and
 * over all-one bytes, the two must agree), so the copy equals a recomputation. */
static mec_robot_params_t g_params0;
static mec_geom_t g_geom0;
static int g_geom0_valid;

static void init_params(void)
{
    if (!g_geom0_valid) {
        mec_param_defaults(&g_params);
        memset(&g_geom, 0xFF, sizeof g_geom);
        FZ_CHECK(mec_geom_compute(&g_params, &g_geom) == MEC_OK);
        g_geom0 = g_geom;
        memset(&g_geom, 0x00, sizeof g_geom);
        FZ_CHECK(mec_geom_compute(&g_params, &g_geom) == MEC_OK);
        FZ_CHECK(memcmp(&g_geom0, &g_geom, sizeof g_geom) == 0);
        g_params0 = g_params;
        g_geom0_valid = 1;
        return;
    }
    memcpy(&g_params, &g_params0, sizeof g_params);
    memcpy(&g_geom, &g_geom0, sizeof g_geom);
}

static void send_frame(uint32_t now, const mec_can_frame_t *f)
{
    static mec_upload_t up_before;
    static mec_link_can_t can_before;
    static mec_robot_params_t p_before;
    const uint32_t stored_before = g_up.stats.records + g_up.stats.duplicates;
    const uint32_t base = f->id & ~(uint32_t)MEC_CAN_NODE_MASK;
    const uint16_t sess = mec_upload_session_id(&g_up);
    mec_can_frame_t reply;
    int r;
    up_before = g_up;
    can_before = g_can;
    p_before = g_params;
    memset(&reply, 0, sizeof reply);
    r = mec_link_can_handle(&g_can, now, f, &reply);
    FZ_CHECK(r <= 1);
    if ((f->id & (uint32_t)MEC_CAN_NODE_MASK) != (uint32_t)NODE || f->len > 8u) {
        FZ_CHECK(r == MEC_ERR_ARG);
        FZ_CHECK(memcmp(&up_before, &g_up, sizeof g_up) == 0);
        FZ_CHECK(memcmp(&can_before, &g_can, sizeof g_can) == 0);
    }
    if (r == 1) {
        FZ_CHECK(reply.len <= 8u);
        FZ_CHECK((reply.id & (uint32_t)MEC_CAN_NODE_MASK) == (uint32_t)NODE);
    }
    if (g_up.stats.records + g_up.stats.duplicates != stored_before) {
        /* a record went into the session: only the last frame of a record with a good check */
        FZ_CHECK(base == MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID && sess != 0u);
        FZ_CHECK(ref_check(sess, can_before.seq, &g_can.record) == can_before.check);
        FZ_CHECK(memcmp(&g_up.buf[g_up.slot][can_before.seq], &g_can.record, sizeof g_can.record) == 0);
    }
    if (base == MECANUM_CAN_MEC_PARAM_SET_FRAME_ID && r < 0) {
        FZ_CHECK(memcmp(&p_before, &g_params, sizeof g_params) == 0);
    }
    FZ_CHECK(g_can.dropped_records >= can_before.dropped_records);
    check_state();
}

static void send_record(fz_in_t *in, uint32_t now, uint8_t sel)
{
    uint8_t w[MEC_UPLOAD_RECORD_BYTES];
    mec_traj_segment_t rec;
    mec_can_frame_t f[6];
    const uint16_t seq = fz_u16(in);
    uint32_t k;
    struct mecanum_can_mec_traj_seg_head_t h;
    struct mecanum_can_mec_traj_seg_p1_t p1;
    struct mecanum_can_mec_traj_seg_p2_t p2;
    struct mecanum_can_mec_traj_seg_p3_t p3;
    struct mecanum_can_mec_traj_seg_p4_t p4;
    struct mecanum_can_mec_traj_seg_p5_t p5;
    int n[6];
    fz_bytes(in, w, sizeof w);
    mec_upload_record_from_wire(w, &rec);
    h.seq = seq;
    h.duration_us = rec.duration_us;
    h.check = ref_check(mec_upload_session_id(&g_up), seq, &rec);
    p1.x_um = rec.end.x_um;
    p1.y_um = rec.end.y_um;
    p2.psi_urad = rec.end.psi_urad;
    p2.vx_um_s = rec.end.vx_um_s;
    p3.vy_um_s = rec.end.vy_um_s;
    p3.omega_urad_s = rec.end.omega_urad_s;
    p4.ax_um_s2 = rec.end.ax_um_s2;
    p4.ay_um_s2 = rec.end.ay_um_s2;
    p5.alpha_urad_s2 = rec.end.alpha_urad_s2;
    memset(f, 0, sizeof f);
    n[0] = mecanum_can_mec_traj_seg_head_pack(f[0].data, &h, 8u);
    n[1] = mecanum_can_mec_traj_seg_p1_pack(f[1].data, &p1, 8u);
    n[2] = mecanum_can_mec_traj_seg_p2_pack(f[2].data, &p2, 8u);
    n[3] = mecanum_can_mec_traj_seg_p3_pack(f[3].data, &p3, 8u);
    n[4] = mecanum_can_mec_traj_seg_p4_pack(f[4].data, &p4, 8u);
    n[5] = mecanum_can_mec_traj_seg_p5_pack(f[5].data, &p5, 8u);
    f[0].id = MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID;
    f[1].id = MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID;
    f[2].id = MECANUM_CAN_MEC_TRAJ_SEG_P2_FRAME_ID;
    f[3].id = MECANUM_CAN_MEC_TRAJ_SEG_P3_FRAME_ID;
    f[4].id = MECANUM_CAN_MEC_TRAJ_SEG_P4_FRAME_ID;
    f[5].id = MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID;
    for (k = 0u; k < 6u; ++k) {
        FZ_CHECK(n[k] > 0);
        f[k].id |= (uint32_t)NODE;
        f[k].len = (uint8_t)n[k];
    }
    if ((sel & 8u) != 0u) {
        const uint32_t part = (uint32_t)(sel & 7u) % 6u;
        f[part].data[fz_u8(in) % f[part].len] ^= (uint8_t)(fz_u8(in) | 1u);
    }
    for (k = 0u; k < 6u; ++k) {
        send_frame(now, &f[k]);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const mec_upload_config_t cfg = {2000u, 3u, check_hook, NULL};
    fz_in_t in = {data, size};
    uint32_t now = 0u;
    uint32_t ops = 0u;

    FZ_CHECK(mec_upload_init(&g_up, &cfg, g_buf0, g_buf1, CAP, g_bits, WORDS) == MEC_OK);
    init_params();
    g_lp.params = &g_params;
    g_lp.geom = &g_geom;
    memset(&g_can, 0, sizeof g_can);
    g_can.upload = &g_up;
    g_can.params = &g_lp;
    g_can.identity.version_major = 1u;
    g_can.identity.build_hash = 0x0123456789ABCDEFull;
    g_can.node_id = (uint8_t)NODE;

    while (in.n > 0u && ops < 256u) {
        const uint8_t sel = fz_u8(&in);
        ++ops;
        now += 7u;
        if (sel >= 0xF0u) {
            send_record(&in, now, sel);
        } else {
            mec_can_frame_t f;
            const uint8_t node = fz_u8(&in);
            memset(&f, 0, sizeof f);
            if (sel >= 0xC0u) {
                f.id = fz_u32(&in) & 0x1FFFFFFFu;
            } else {
                f.id = k_frames[sel % (sizeof k_frames / sizeof k_frames[0])] |
                       ((node & 0x80u) != 0u ? (uint32_t)(node & 0x7Fu) : (uint32_t)NODE);
            }
            f.len = fz_u8(&in);
            if ((f.len & 0xF0u) == 0u) {
                f.len &= 0x0Fu;
            }
            if (f.len > 8u && (f.len & 0x80u) == 0u) {
                f.len = 8u;
            }
            fz_bytes(&in, f.data, sizeof f.data);
            send_frame(now, &f);
        }
    }
#ifdef FZ_TRACE
    fprintf(stderr, "accepted %u rejected %u records %u refused %u\n", (unsigned)g_up.stats.accepted,
            (unsigned)g_up.stats.rejected, (unsigned)g_up.stats.records, (unsigned)g_up.stats.refused);
#endif
    return 0;
}
