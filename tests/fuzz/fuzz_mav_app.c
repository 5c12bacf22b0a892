/*
 * fuzz_mav_app.c - MAVLink bytes into the application's receive path: the MAVLink 2 parser
 * (mavlink_parse_char) and mec_app_mav_receive (commands, teleop, upload, parameters), with a
 * control tick after every message.
 *
 * Input: first byte even: the rest is a raw byte stream for the parser. First byte odd: records
 * of [selector, length, payload...] turned into well-formed frames (the harness adds header and
 * CRC, so that the handlers are reached; the length may still be wrong for the message), or
 * selector 0xFF: [0xFF, n, wheel] runs n control ticks with encoder wheel moving.
 * Invariants after every message and tick (public API and readable fields only):
 *  - the mode is one of enum mec_app_mode; in DISARMED and ESTOP every voltage is zero and the
 *    controller is idle;
 *  - RUNNING or PAUSED only with a trajectory taken from the upload session (an ACTIVE buffer
 *    with the application's id), and an ACTIVE buffer always holds a trajectory that
 *    mec_traj_load accepts (it was verified);
 *  - the parameter shadow of the link equals the controller's parameters (a refused change is
 *    undone), every parameter lies in its range;
 *  - every message sent is a valid MAVLink 2 frame that the parser reads back unchanged.
 */
#include <string.h>

#include "fuzz_app_check.h"
#include "fuzz_common.h"
#include "fuzz_mav_check.h"
#include "mec_app_mav.h"
#include "mecanum/mec_params.h"

enum { CAP = FZ_SLOT_CAP, WORDS = 1, MAX_TICKS = 400 };

static mec_app_t g_app;
static mec_upload_t g_up;
static mec_traj_segment_t g_buf0[CAP];
static mec_traj_segment_t g_buf1[CAP];
static uint32_t g_bits[WORDS];
static mec_app_mav_t g_mav;
static mec_traj_t g_check_traj;
static uint32_t g_counts[MEC_WHEELS];
static uint32_t g_ticks;
static uint32_t g_sent;

static const uint32_t k_ids[] = {
    MAVLINK_MSG_ID_MEC_COMMAND, MAVLINK_MSG_ID_MEC_TELEOP, MAVLINK_MSG_ID_MEC_TRAJ_BEGIN,
    MAVLINK_MSG_ID_MEC_TRAJ_SEGMENT, MAVLINK_MSG_ID_MEC_TRAJ_END, MAVLINK_MSG_ID_MEC_TRAJ_ABORT,
    MAVLINK_MSG_ID_MEC_PARAM_GET, MAVLINK_MSG_ID_MEC_PARAM_SET, MAVLINK_MSG_ID_PARAM_SET,
    MAVLINK_MSG_ID_PARAM_REQUEST_READ, MAVLINK_MSG_ID_PARAM_REQUEST_LIST, MAVLINK_MSG_ID_HEARTBEAT,
    MAVLINK_MSG_ID_MEC_STATUS, MAVLINK_MSG_ID_MEC_TRAJ_ACK, MAVLINK_MSG_ID_COMMAND_LONG,
    MAVLINK_MSG_ID_MEC_EVENT
};

static mec_status_t check_hook(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&g_check_traj, start, segs, count, bad_index);
}

/* Every outgoing message must survive serialisation and parsing (fuzz_mav_check.c). */
static void on_send(void *ctx, const mavlink_message_t *m)
{
    (void)ctx;
    g_sent++;
    FZ_CHECK(fz_mav_parse_back(m, (uint8_t)MAVLINK_COMM_2) == 1u);
}

static fz_load_cache_t g_loads;
static fz_range_cache_t g_ranges;

/*
 * The application as mec_app_init leaves it for this harness's fixed arguments (default
 * parameters, zero pose and counts, g_up). mec_app_init clears the whole struct before filling
 * it, so its result does not depend on what the struct held: restoring this copy is the same
 * as calling it again, without recomputing the geometry every input. The first input checks
 * that independence once (an init over all-zero and over all-one bytes must agree).
 */
static mec_app_t g_app0;
static int g_app0_valid;

static void init_app(const mec_robot_params_t *params, const mec_pose_t *pose)
{
    if (!g_app0_valid) {
        memset(&g_app, 0xFF, sizeof g_app);
        FZ_CHECK(mec_app_init(&g_app, params, pose, g_counts, &g_up) == MEC_OK);
        g_app0 = g_app;
        memset(&g_app, 0x00, sizeof g_app);
        FZ_CHECK(mec_app_init(&g_app, params, pose, g_counts, &g_up) == MEC_OK);
        FZ_CHECK(memcmp(&g_app0, &g_app, sizeof g_app) == 0);
        g_app0_valid = 1;
        return;
    }
    memcpy(&g_app, &g_app0, sizeof g_app);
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
    FZ_CHECK(memcmp(&g_mav.params, &a->ctl.params, sizeof g_mav.params) == 0);
    fz_check_app_ranges(&g_ranges, a);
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
    mec_app_mav_after_tick(&g_mav);
#ifdef FZ_TRACE
    fprintf(stderr, "tick %u mode %d ctl %d sent %u\n", (unsigned)g_ticks, (int)g_app.mode, (int)g_app.ctl.mode,
            (unsigned)g_sent);
#endif
    if (g_app.mode == MEC_APP_DISARMED || g_app.mode == MEC_APP_ESTOP) {
        for (w = 0u; w < MEC_WHEELS; ++w) {
            FZ_CHECK(out.volt_q16[w] == 0);
        }
    }
    check_state();
}

static void deliver(const mavlink_message_t *msg)
{
    mec_app_mav_receive(&g_mav, msg);
    check_state();
    tick();
}

static void feed(const uint8_t *b, size_t n)
{
    size_t i;
    mavlink_message_t msg;
    mavlink_status_t st;
    for (i = 0u; i < n; ++i) {
        if (mavlink_parse_char((uint8_t)MAVLINK_COMM_0, b[i], &msg, &st) != 0u) {
            deliver(&msg);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const mec_upload_config_t cfg = {2000u, 4u, check_hook, NULL};
    const mec_pose_t pose = {0, 0, 0u};
    const mec_link_identity_t ident = {.version_major = 1u, .board_id = 0u, .build_hash = 0x0123456789ABCDEFull};
    mec_robot_params_t params;
    fz_in_t in = {data, size};
    uint8_t seq = 0u;

    memset(g_counts, 0, sizeof g_counts);
    g_ticks = 0u;
    g_sent = 0u;
    mec_param_defaults(&params);
    FZ_CHECK(mec_upload_init(&g_up, &cfg, g_buf0, g_buf1, CAP, g_bits, WORDS) == MEC_OK);
    init_app(&params, &pose);
    FZ_CHECK(mec_app_mav_init(&g_mav, &g_app, &ident, 1u, 1u, (uint8_t)MAVLINK_COMM_1, on_send, NULL) == MEC_OK);
    mavlink_reset_channel_status((uint8_t)MAVLINK_COMM_0);
    check_state();

    if ((fz_u8(&in) & 1u) == 0u) {
        feed(in.p, in.n);
        return 0;
    }
    while (in.n > 0u) {
        const uint8_t sel = fz_u8(&in);
        const uint8_t len = fz_u8(&in);
        if (sel == 0xFFu) {
            const uint8_t wheel = fz_u8(&in);
            uint32_t k;
            for (k = 0u; k < len; ++k) {
                g_counts[wheel & 3u] += (uint32_t)(int32_t)(int8_t)(wheel & 0xFCu) / 4u;
                tick();
            }
            continue;
        }
        {
            mavlink_message_t msg;
            uint8_t frame[MAVLINK_MAX_PACKET_LEN];
            const uint32_t msgid = k_ids[sel % (sizeof k_ids / sizeof k_ids[0])];
            const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msgid);
            const uint8_t plen = (uint8_t)(len > MAVLINK_MAX_PAYLOAD_LEN ? MAVLINK_MAX_PAYLOAD_LEN : len);
            uint16_t n;
            memset(&msg, 0, sizeof msg);
            msg.msgid = msgid;
            fz_bytes(&in, (uint8_t *)_MAV_PAYLOAD_NON_CONST(&msg), plen);
            msg.seq = seq++;
            (void)mavlink_finalize_message_chan(&msg, 255u, 190u, (uint8_t)MAVLINK_COMM_3,
                                                plen, plen, e != NULL ? e->crc_extra : 0u);
            n = mavlink_msg_to_send_buffer(frame, &msg);
            feed(frame, n);
        }
    }
    return 0;
}
