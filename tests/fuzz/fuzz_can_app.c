/*
 * fuzz_can_app.c - CAN frames into the application's CAN receive path (mec_app_can_receive:
 * commands, teleop, the upload through mec_link, parameters of both tables), with control ticks
 * and the CAN telemetry after them (mec_app_can_after_tick).
 *
 * Input: records.
 *  - [sel < 0xF0, node, len, 8 data bytes]: one frame; identifier from the protocol's frame
 *    table (sel % table) with our node id, or another node's when node has bit 7 set; for
 *    sel >= 0xC0 a raw 29-bit identifier from 4 more bytes. len as the byte says when its high
 *    nibble is 0, else 8, unless bit 7 is set (then beyond 8).
 *  - [0xF0 | k, n, records...]: a whole upload as the host frames it: BEGIN (trajectory id k + 1,
 *    n % 8 + 1 segments, the reference CRC-32 of the records), the six frames of each record
 *    with the reference CRC-16 check, END. Records: the start at the origin at rest, then for
 *    each segment [dur, dx, dy, dpsi] -> a rest-to-rest segment of (dur % 16 + 2) / 10 s to
 *    (dx, dy) * 1 mm, dpsi * 1 mrad from the previous end, so that many are feasible; with
 *    k & 8 one byte of one frame is changed (the robot must refuse the record or the upload).
 *  - [0xFF, n, wheel]: n control ticks with encoder `wheel & 3` moving by (int8)(wheel & 0xFC)/4
 *    counts per tick.
 * Invariants after every frame and tick (public API and readable fields only):
 *  - the mode is one of enum mec_app_mode; in DISARMED and ESTOP the controller is idle and a
 *    tick's voltages are zero;
 *  - RUNNING or PAUSED only with a trajectory taken from the upload session (an ACTIVE buffer
 *    with the application's id), and an ACTIVE buffer always holds a trajectory that
 *    mec_traj_load accepts;
 *  - a READY or ACTIVE trajectory is exactly one a BEGIN of this input announced: its CRC-32
 *    (reference implementation) is one of theirs, so a damaged record never becomes runnable
 *    (a session may complete from records sent under a later BEGIN of the same session);
 *  - the CAN side's parameter shadow equals the controller's parameters (a refused change is
 *    undone), and every parameter of both tables lies in its range;
 *  - a frame for another node changes nothing of the application or the upload session;
 *  - every frame sent is at most 8 bytes and carries our node id.
 */
#include <string.h>

#include "fuzz_app_check.h"
#include "fuzz_common.h"
#include "fuzz_ref16.h"
#include "mec_app_can.h"
#include "mecanum_can.h"
#include "mecanum/mec_params.h"

enum { CAP = FZ_SLOT_CAP, WORDS = 1, NODE = 5, MAX_TICKS = 400, MAX_OPS = 256 };

static mec_app_t g_app;
static mec_app_can_t g_can;
static mec_upload_t g_up;
static mec_traj_segment_t g_buf0[CAP];
static mec_traj_segment_t g_buf1[CAP];
static uint32_t g_bits[WORDS];
static mec_traj_t g_check_traj;
static uint32_t g_counts[MEC_WHEELS];
static uint32_t g_ticks;
static uint32_t g_sent;

/* host-to-robot frames first (the ones the robot serves), then some of the robot's own */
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

static void on_send(void *ctx, const mec_can_frame_t *f)
{
    (void)ctx;
    g_sent++;
    FZ_CHECK(f->len <= 8u);
    FZ_CHECK((f->id & (uint32_t)MEC_CAN_NODE_MASK) == (uint32_t)NODE);
    FZ_CHECK(f->id <= 0x1FFFFFFFu);
}

static fz_load_cache_t g_loads;
static fz_range_cache_t g_ranges;

/* Slot s READY or ACTIVE: 1 and the CRC-32 of its stored records' wire forms. */
static int slot_runnable(uint32_t s, uint32_t *crc)
{
    uint16_t id = 0u;
    const mec_upload_slot_state_t st = mec_upload_slot_state(&g_up, s, &id);
    uint8_t w[MEC_UPLOAD_RECORD_BYTES];
    uint32_t j;
    uint32_t c = 0u;
    if (!(st == MEC_UPLOAD_SLOT_READY || st == MEC_UPLOAD_SLOT_ACTIVE)) {
        return 0;
    }
    FZ_CHECK(g_up.slot_records[s] <= CAP);
    for (j = 0u; j < g_up.slot_records[s]; ++j) {
        mec_upload_record_to_wire(&g_up.buf[s][j], w);
        c = fz_crc32(c, w, sizeof w);
    }
    *crc = c;
    return 1;
}

/* The CRC-32 announced by every BEGIN of this input that reached the robot (ours, raw or
 * framed by send_upload): a runnable trajectory must be exactly one of them. */
enum { MAX_ANNOUNCED = 2 * MAX_OPS };
static uint32_t g_announced[MAX_ANNOUNCED];
static uint32_t g_n_announced;

static void note_begin(const mec_can_frame_t *f)
{
    struct mecanum_can_mec_traj_begin_t b;
    if ((f->id & ~(uint32_t)MEC_CAN_NODE_MASK) != MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID || f->len > 8u ||
        mecanum_can_mec_traj_begin_unpack(&b, f->data, f->len) != 0) {
        return;
    }
    FZ_CHECK(g_n_announced < (uint32_t)MAX_ANNOUNCED);
    g_announced[g_n_announced++] = b.crc32;
}

/* Each slot's bytes last found runnable with an announced CRC need no second check. */
static mec_traj_segment_t g_crc_checked[2][CAP];
static uint32_t g_crc_checked_n[2];

static void check_runnable_announced(void)
{
    uint32_t s;
    for (s = 0u; s < 2u; ++s) {
        uint32_t crc = 0u;
        uint32_t k;
        int found = 0;
        const size_t bytes = (size_t)g_up.slot_records[s] * sizeof g_up.buf[s][0];
        if (!slot_runnable(s, &crc)) {
            continue;
        }
        if (g_crc_checked_n[s] == g_up.slot_records[s] && memcmp(g_crc_checked[s], g_up.buf[s], bytes) == 0) {
            continue;
        }
        for (k = 0u; k < g_n_announced; ++k) {
            found |= (g_announced[k] == crc);
        }
        FZ_CHECK(found);
        memcpy(g_crc_checked[s], g_up.buf[s], bytes);
        g_crc_checked_n[s] = g_up.slot_records[s];
    }
}

static void check_state(void)
{
    const mec_app_t *a = &g_app;
    uint32_t i;
    uint32_t active = 0u;
    FZ_CHECK(a->mode >= MEC_APP_DISARMED && a->mode <= MEC_APP_FAULT);
    for (i = 0u; i < 2u; ++i) {
        uint16_t id = 0u;
        if (mec_upload_slot_state(&g_up, i, &id) == MEC_UPLOAD_SLOT_ACTIVE) {
            const uint32_t n = g_up.slot_records[i];
            FZ_CHECK(n >= 2u && n <= CAP);
            fz_check_slot_loads(&g_loads, &g_up, i, n);
            if (id == a->active_id) {
                active = 1u;
            }
        }
    }
    if (a->mode == MEC_APP_RUNNING || a->mode == MEC_APP_PAUSED) {
        FZ_CHECK(active);
    }
    if (a->mode == MEC_APP_DISARMED || a->mode == MEC_APP_ESTOP) {
        FZ_CHECK(a->ctl.mode == MEC_CTL_IDLE);
    }
    FZ_CHECK(memcmp(&g_can.params, &a->ctl.params, sizeof g_can.params) == 0);
    fz_check_app_ranges(&g_ranges, a);
    check_runnable_announced();
}

/*
 * The application and its CAN side as the init functions leave them for this harness's fixed
 * arguments. Both clear their struct before filling it, so the result does not depend on what
 * the struct held, and every pointer in them is to a static object: restoring the copies is
 * the same as calling them again. The first input checks that independence once.
 */
static mec_app_t g_app0;
static mec_app_can_t g_can0;
static int g_init0_valid;

static void init_all(const mec_robot_params_t *params, const mec_pose_t *pose, const mec_link_identity_t *ident)
{
    if (!g_init0_valid) {
        memset(&g_app, 0xFF, sizeof g_app);
        memset(&g_can, 0xFF, sizeof g_can);
        FZ_CHECK(mec_app_init(&g_app, params, pose, g_counts, &g_up) == MEC_OK);
        FZ_CHECK(mec_app_can_init(&g_can, &g_app, ident, (uint8_t)NODE, on_send, NULL) == MEC_OK);
        g_app0 = g_app;
        g_can0 = g_can;
        memset(&g_app, 0x00, sizeof g_app);
        memset(&g_can, 0x00, sizeof g_can);
        FZ_CHECK(mec_app_init(&g_app, params, pose, g_counts, &g_up) == MEC_OK);
        FZ_CHECK(mec_app_can_init(&g_can, &g_app, ident, (uint8_t)NODE, on_send, NULL) == MEC_OK);
        FZ_CHECK(memcmp(&g_app0, &g_app, sizeof g_app) == 0);
        FZ_CHECK(memcmp(&g_can0, &g_can, sizeof g_can) == 0);
        g_init0_valid = 1;
        return;
    }
    memcpy(&g_app, &g_app0, sizeof g_app);
    memcpy(&g_can, &g_can0, sizeof g_can);
}

static void tick(void)
{
    mec_ctl_output_t out;
    uint32_t w;
    if (g_ticks >= (uint32_t)MAX_TICKS) {
        return;
    }
    g_ticks++;
    (void)mec_app_tick(&g_app, g_counts, &out);
    mec_app_can_after_tick(&g_can, 1);
    if (g_app.mode == MEC_APP_DISARMED || g_app.mode == MEC_APP_ESTOP) {
        for (w = 0u; w < MEC_WHEELS; ++w) {
            FZ_CHECK(out.volt_q16[w] == 0);
        }
    }
    check_state();
}

static void deliver(const mec_can_frame_t *f)
{
    static mec_app_t app_before;
    static mec_upload_t up_before;
    const int other = (f->id & (uint32_t)MEC_CAN_NODE_MASK) != (uint32_t)NODE;
    if (other) {
        app_before = g_app;
        up_before = g_up;
    }
    if (!other) {
        note_begin(f);
    }
    mec_app_can_receive(&g_can, f);
    if (other) {
        FZ_CHECK(memcmp(&app_before, &g_app, sizeof g_app) == 0);
        FZ_CHECK(memcmp(&up_before, &g_up, sizeof g_up) == 0);
    }
    check_state();
    tick();
}

static void frame(uint32_t base_id, const uint8_t *data, int len)
{
    mec_can_frame_t f;
    FZ_CHECK(len > 0 && len <= 8);
    memset(&f, 0, sizeof f);
    f.id = base_id | (uint32_t)NODE;
    f.len = (uint8_t)len;
    memcpy(f.data, data, (size_t)len);
    deliver(&f);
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

static void send_upload(fz_in_t *in, uint8_t sel)
{
    mec_traj_segment_t recs[CAP];
    uint8_t wire[CAP * MEC_UPLOAD_RECORD_BYTES];
    uint8_t d[8];
    const uint16_t traj_id = (uint16_t)((sel & 7u) + 1u);
    const uint32_t n = (uint32_t)(fz_u8(in) % (CAP - 1u)) + 2u; /* records: start + 1 .. 8 */
    uint32_t i;
    uint32_t bad_frame = 0xFFFFFFFFu; /* none */
    uint8_t bad_byte = 0u;
    uint8_t bad_xor = 0u;
    struct mecanum_can_mec_traj_begin_t b;
    struct mecanum_can_mec_traj_end_t e;
    memset(recs, 0, sizeof recs);
    for (i = 1u; i < n; ++i) {
        const uint8_t dur = fz_u8(in);
        recs[i] = recs[i - 1u];
        recs[i].duration_us = ((uint32_t)(dur % 16u) + 2u) * 100000u;
        recs[i].end.x_um += (int32_t)(int8_t)fz_u8(in) * 1000;
        recs[i].end.y_um += (int32_t)(int8_t)fz_u8(in) * 1000;
        recs[i].end.psi_urad += (int32_t)(int8_t)fz_u8(in) * 1000;
    }
    for (i = 0u; i < n; ++i) {
        mec_upload_record_to_wire(&recs[i], &wire[i * MEC_UPLOAD_RECORD_BYTES]);
    }
    if ((sel & 8u) != 0u) {
        bad_frame = fz_u8(in) % (6u * n);
        bad_byte = fz_u8(in);
        bad_xor = (uint8_t)(fz_u8(in) | 1u);
    }
    b.crc32 = fz_crc32(0u, wire, n * (uint32_t)MEC_UPLOAD_RECORD_BYTES);
    b.traj_id = traj_id;
    b.segment_count = (uint16_t)(n - 1u);
    frame(MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID, d, mecanum_can_mec_traj_begin_pack(d, &b, sizeof d));
    for (i = 0u; i < n; ++i) {
        const mec_traj_segment_t *r = &recs[i];
        struct mecanum_can_mec_traj_seg_head_t h;
        struct mecanum_can_mec_traj_seg_p1_t p1;
        struct mecanum_can_mec_traj_seg_p2_t p2;
        struct mecanum_can_mec_traj_seg_p3_t p3;
        struct mecanum_can_mec_traj_seg_p4_t p4;
        struct mecanum_can_mec_traj_seg_p5_t p5;
        uint8_t part[6][8];
        int len[6];
        uint32_t k;
        h.seq = (uint16_t)i;
        h.duration_us = r->duration_us;
        h.check = ref_check(traj_id, (uint16_t)i, r);
        p1.x_um = r->end.x_um;
        p1.y_um = r->end.y_um;
        p2.psi_urad = r->end.psi_urad;
        p2.vx_um_s = r->end.vx_um_s;
        p3.vy_um_s = r->end.vy_um_s;
        p3.omega_urad_s = r->end.omega_urad_s;
        p4.ax_um_s2 = r->end.ax_um_s2;
        p4.ay_um_s2 = r->end.ay_um_s2;
        p5.alpha_urad_s2 = r->end.alpha_urad_s2;
        len[0] = mecanum_can_mec_traj_seg_head_pack(part[0], &h, 8u);
        len[1] = mecanum_can_mec_traj_seg_p1_pack(part[1], &p1, 8u);
        len[2] = mecanum_can_mec_traj_seg_p2_pack(part[2], &p2, 8u);
        len[3] = mecanum_can_mec_traj_seg_p3_pack(part[3], &p3, 8u);
        len[4] = mecanum_can_mec_traj_seg_p4_pack(part[4], &p4, 8u);
        len[5] = mecanum_can_mec_traj_seg_p5_pack(part[5], &p5, 8u);
        for (k = 0u; k < 6u; ++k) {
            static const uint32_t ids[6] = {
                MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID,
                MECANUM_CAN_MEC_TRAJ_SEG_P2_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P3_FRAME_ID,
                MECANUM_CAN_MEC_TRAJ_SEG_P4_FRAME_ID, MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID};
            FZ_CHECK(len[k] > 0);
            if (6u * i + k == bad_frame) {
                part[k][bad_byte % (uint32_t)len[k]] ^= bad_xor;
            }
            frame(ids[k], part[k], len[k]);
        }
    }
    e.traj_id = traj_id;
    frame(MECANUM_CAN_MEC_TRAJ_END_FRAME_ID, d, mecanum_can_mec_traj_end_pack(d, &e, sizeof d));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const mec_upload_config_t cfg = {2000u, 4u, check_hook, NULL};
    const mec_pose_t pose = {0, 0, 0u};
    const mec_link_identity_t ident = {.version_major = 1u, .board_id = 0u, .build_hash = 0x0123456789ABCDEFull};
    mec_robot_params_t params;
    fz_in_t in = {data, size};
    uint32_t ops = 0u;

    memset(g_counts, 0, sizeof g_counts);
    g_ticks = 0u;
    g_sent = 0u;
    g_n_announced = 0u;
    g_crc_checked_n[0] = 0u;
    g_crc_checked_n[1] = 0u;
    mec_param_defaults(&params);
    FZ_CHECK(mec_upload_init(&g_up, &cfg, g_buf0, g_buf1, CAP, g_bits, WORDS) == MEC_OK);
    init_all(&params, &pose, &ident);
    check_state();

    while (in.n > 0u && ops < (uint32_t)MAX_OPS) {
        const uint8_t sel = fz_u8(&in);
        ++ops;
        if (sel == 0xFFu) {
            const uint8_t n = fz_u8(&in);
            const uint8_t wheel = fz_u8(&in);
            uint32_t k;
            for (k = 0u; k < n; ++k) {
                g_counts[wheel & 3u] += (uint32_t)(int32_t)(int8_t)(wheel & 0xFCu) / 4u;
                tick();
            }
        } else if (sel >= 0xF0u) {
            send_upload(&in, sel);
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
            if ((f.len & 0xF0u) != 0u && (f.len & 0x80u) == 0u) {
                f.len = 8u;
            }
            fz_bytes(&in, f.data, sizeof f.data);
            deliver(&f);
        }
    }
#ifdef FZ_TRACE
    fprintf(stderr, "mode %d ticks %u sent %u accepted %u rejected %u refused %u\n", (int)g_app.mode,
            (unsigned)g_ticks, (unsigned)g_sent, (unsigned)g_up.stats.accepted, (unsigned)g_up.stats.rejected,
            (unsigned)g_can.refused);
#endif
    return 0;
}
