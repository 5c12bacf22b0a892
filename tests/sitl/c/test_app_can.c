/*
 * test_app_can.c - the application behind CAN (firmware/app/mec_app_can.c): commands and their
 * acknowledgements, refusals, parameters by index, an upload and its timeout, and the telemetry,
 * checked field by field against what the MAVLink adapter sends for the same application.
 * Frames are built and read with the generated cantools code (build/gen/can/).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "mec_app_can.h"
#include "mec_app_mav.h"
#include "mec_protocol_hash.h"
#include "mecanum/mec_params.h"
#include "mecanum_can.h"
#include "test_app_support.h"

enum { CAP = 8, WORDS = 1, MAX_OUT = 8192, NODE = 5 };

static mec_app_t app;
static mec_upload_t upload;
static mec_traj_segment_t buf0[CAP];
static mec_traj_segment_t buf1[CAP];
static uint32_t bits[WORDS];
static mec_app_can_t can;
static mec_app_mav_t mav;
static mec_can_frame_t sent[MAX_OUT];
static uint32_t n_sent;
static mavlink_message_t mav_sent[MAX_OUT];
static uint32_t n_mav;
static const mec_link_identity_t ident = {.version_major = 1u, .version_minor = 2u, .version_patch = 3u, .board_id = 0u, .build_hash = 0x1122334455667788ull};

static void capture(void *ctx, const mec_can_frame_t *f)
{
    (void)ctx;
    assert_true(n_sent < (uint32_t)MAX_OUT);
    assert_int_equal(f->id & MEC_CAN_NODE_MASK, NODE); /* every frame carries the robot's node id */
    sent[n_sent++] = *f;
}

static void capture_mav(void *ctx, const mavlink_message_t *m)
{
    (void)ctx;
    assert_true(n_mav < (uint32_t)MAX_OUT);
    mav_sent[n_mav++] = *m;
}

static uint32_t count_of(uint32_t frame_id)
{
    uint32_t i;
    uint32_t n = 0u;
    for (i = 0u; i < n_sent; ++i) {
        n += (sent[i].id & ~(uint32_t)MEC_CAN_NODE_MASK) == frame_id ? 1u : 0u;
    }
    return n;
}

static uint32_t mav_count_of(uint32_t msgid)
{
    uint32_t i;
    uint32_t n = 0u;
    for (i = 0u; i < n_mav; ++i) {
        n += mav_sent[i].msgid == msgid ? 1u : 0u;
    }
    return n;
}

static const mec_can_frame_t *last_of(uint32_t frame_id)
{
    uint32_t i = n_sent;
    while (i > 0u) {
        --i;
        if ((sent[i].id & ~(uint32_t)MEC_CAN_NODE_MASK) == frame_id) {
            return &sent[i];
        }
    }
    fail_msg("no frame 0x%x sent", (unsigned)frame_id);
    return NULL;
}

static const mavlink_message_t *mav_last_of(uint32_t msgid)
{
    uint32_t i = n_mav;
    while (i > 0u) {
        --i;
        if (mav_sent[i].msgid == msgid) {
            return &mav_sent[i];
        }
    }
    fail_msg("no message %u sent", (unsigned)msgid);
    return NULL;
}

static int setup(void **state)
{
    const mec_upload_config_t cfg = {2000u, 4u, NULL, NULL};
    const mec_pose_t pose = {0, 0, 0u};
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    mec_robot_params_t params;
    (void)state;
    mec_param_defaults(&params);
    assert_int_equal(mec_upload_init(&upload, &cfg, buf0, buf1, CAP, bits, WORDS), MEC_OK);
    assert_int_equal(mec_app_init(&app, &params, &pose, counts, &upload), MEC_OK);
    assert_int_equal(mec_app_can_init(&can, &app, &ident, (uint8_t)NODE, capture, NULL), MEC_OK);
    assert_int_equal(mec_app_mav_init(&mav, &app, &ident, 1u, 1u, (uint8_t)MAVLINK_COMM_1, capture_mav, NULL), MEC_OK);
    n_sent = 0u;
    n_mav = 0u;
    return 0;
}

static void receive(uint32_t frame_id, const uint8_t *data, int len)
{
    mec_can_frame_t f;
    assert_true(len >= 0 && len <= 8);
    memset(&f, 0, sizeof f);
    f.id = frame_id | (uint32_t)NODE;
    f.len = (uint8_t)len;
    memcpy(f.data, data, (size_t)len);
    mec_app_can_receive(&can, &f);
}

static void command(uint8_t cmd, uint16_t traj_id)
{
    struct mecanum_can_mec_command_t m;
    uint8_t d[8];
    m.command = cmd;
    m.traj_id = traj_id;
    receive(MECANUM_CAN_MEC_COMMAND_FRAME_ID, d, mecanum_can_mec_command_pack(d, &m, sizeof d));
}

static struct mecanum_can_mec_command_ack_t last_ack(void)
{
    struct mecanum_can_mec_command_ack_t a;
    const mec_can_frame_t *f = last_of(MECANUM_CAN_MEC_COMMAND_ACK_FRAME_ID);
    assert_int_equal(f->len, MECANUM_CAN_MEC_COMMAND_ACK_LENGTH);
    assert_int_equal(mecanum_can_mec_command_ack_unpack(&a, f->data, f->len), 0);
    return a;
}

static struct mecanum_can_mec_event_t last_event(void)
{
    struct mecanum_can_mec_event_t e;
    const mec_can_frame_t *f = last_of(MECANUM_CAN_MEC_EVENT_FRAME_ID);
    assert_int_equal(mecanum_can_mec_event_unpack(&e, f->data, f->len), 0);
    return e;
}

static struct mecanum_can_mec_param_value_t param(int set, uint16_t index, int32_t value)
{
    struct mecanum_can_mec_param_value_t v;
    const mec_can_frame_t *f;
    uint8_t d[8];
    const uint32_t before = count_of(MECANUM_CAN_MEC_PARAM_VALUE_FRAME_ID);
    if (set) {
        struct mecanum_can_mec_param_set_t m;
        m.index = index;
        m.value = value;
        receive(MECANUM_CAN_MEC_PARAM_SET_FRAME_ID, d, mecanum_can_mec_param_set_pack(d, &m, sizeof d));
    } else {
        struct mecanum_can_mec_param_get_t m;
        m.index = index;
        receive(MECANUM_CAN_MEC_PARAM_GET_FRAME_ID, d, mecanum_can_mec_param_get_pack(d, &m, sizeof d));
    }
    assert_int_equal(count_of(MECANUM_CAN_MEC_PARAM_VALUE_FRAME_ID), before + 1u);
    f = last_of(MECANUM_CAN_MEC_PARAM_VALUE_FRAME_ID);
    assert_int_equal(mecanum_can_mec_param_value_unpack(&v, f->data, f->len), 0);
    assert_int_equal(v.index, index);
    return v;
}

static void tick(const uint32_t counts[MEC_WHEELS], int consume_can)
{
    mec_ctl_output_t out;
    (void)mec_app_tick(&app, counts, &out);
    mec_app_can_after_tick(&can, consume_can);
    if (!consume_can) {
        mec_app_mav_after_tick(&mav);
    }
}

// ---- tests ------------------------------------------------------------------------------------

static void test_init_refuses_null_and_bad_node_ids(void **state)
{
    mec_app_can_t c;
    (void)state;
    assert_int_equal(mec_app_can_init(NULL, &app, &ident, 1u, capture, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_can_init(&c, NULL, &ident, 1u, capture, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_can_init(&c, &app, NULL, 1u, capture, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_can_init(&c, &app, &ident, 1u, NULL, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_can_init(&c, &app, &ident, 0u, capture, NULL), MEC_ERR_ARG);
    assert_int_equal(mec_app_can_init(&c, &app, &ident, 128u, capture, NULL), MEC_ERR_ARG);
    mec_app_can_receive(NULL, NULL); /* cannot fail */
    mec_app_can_after_tick(NULL, 1);
}

static void test_commands_are_acknowledged(void **state)
{
    struct mecanum_can_mec_command_ack_t a;
    (void)state;
    command((uint8_t)MEC_APP_CMD_ARM, 0u);
    a = last_ack();
    assert_int_equal(a.command, MEC_APP_CMD_ARM);
    assert_int_equal(a.error, 0);
    assert_int_equal(a.mode, MEC_APP_IDLE);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    command((uint8_t)MEC_APP_CMD_CLEAR, 0u); /* not in ESTOP or FAULT */
    a = last_ack();
    assert_int_equal(a.error, (uint16_t)-MEC_ERR_STATE);
    assert_int_equal(a.mode, MEC_APP_IDLE);
    command((uint8_t)MEC_APP_CMD_START, 42u); /* nothing uploaded */
    assert_int_equal(last_ack().error, (uint16_t)-MEC_ERR_PROTO_NOT_READY);
    command((uint8_t)MEC_APP_CMD_ESTOP, 0u);
    a = last_ack();
    assert_int_equal(a.error, 0);
    assert_int_equal(a.mode, MEC_APP_ESTOP);
    command((uint8_t)MEC_APP_CMD_CLEAR, 0u);
    assert_int_equal(last_ack().mode, MEC_APP_DISARMED);
    assert_int_equal(count_of(MECANUM_CAN_MEC_COMMAND_ACK_FRAME_ID), 5u);
}

static void test_identify_answers_identity_then_build_id(void **state)
{
    struct mecanum_can_mec_identity_t id;
    struct mecanum_can_mec_build_id_t b;
    (void)state;
    command((uint8_t)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_IDENTIFY_CHOICE, 0u);
    assert_int_equal(n_sent, 2u);
    assert_int_equal(sent[0].id & ~(uint32_t)MEC_CAN_NODE_MASK, MECANUM_CAN_MEC_IDENTITY_FRAME_ID);
    assert_int_equal(sent[1].id & ~(uint32_t)MEC_CAN_NODE_MASK, MECANUM_CAN_MEC_BUILD_ID_FRAME_ID);
    assert_int_equal(mecanum_can_mec_identity_unpack(&id, sent[0].data, sent[0].len), 0);
    assert_int_equal(mecanum_can_mec_build_id_unpack(&b, sent[1].data, sent[1].len), 0);
    assert_int_equal(id.version_major, ident.version_major);
    assert_int_equal(id.version_patch, ident.version_patch);
    assert_int_equal(id.protocol_hash, (uint32_t)MEC_PROTOCOL_HASH32);
    assert_true(b.build_hash == ident.build_hash);
}

static void test_other_nodes_and_malformed_frames(void **state)
{
    mec_can_frame_t f;
    struct mecanum_can_mec_event_t e;
    (void)state;
    memset(&f, 0, sizeof f);
    f.id = MECANUM_CAN_MEC_COMMAND_FRAME_ID | (uint32_t)(NODE + 1);
    f.len = 3u;
    f.data[2] = (uint8_t)MEC_APP_CMD_ARM;
    mec_app_can_receive(&can, &f);
    assert_int_equal(n_sent, 0u);
    assert_int_equal(can.other_node, 1u);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    /* a command frame of the wrong length */
    receive(MECANUM_CAN_MEC_COMMAND_FRAME_ID, f.data, 2);
    e = last_event();
    assert_int_equal(e.kind, MEC_APP_EVENT_REFUSED);
    assert_int_equal(e.error, (uint16_t)-MEC_ERR_ARG);
    assert_int_equal(e.value, (int32_t)MECANUM_CAN_MEC_COMMAND_FRAME_ID);
    receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, f.data, 5);
    receive(MECANUM_CAN_MEC_PARAM_SET_FRAME_ID, f.data, 8);
    receive(MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID, f.data, 7);
    assert_int_equal(can.malformed, 4u);
    assert_int_equal(count_of(MECANUM_CAN_MEC_EVENT_FRAME_ID), 4u);
    assert_int_equal(last_event().value, (int32_t)MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID);
    /* a segment part of the wrong length after its head: dropped and counted, no event (the
     * session asks for the record again) */
    receive(MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID, f.data, 8);
    receive(MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID, f.data, 7);
    assert_int_equal(can.malformed, 5u);
    assert_int_equal(count_of(MECANUM_CAN_MEC_EVENT_FRAME_ID), 4u);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
}

static void test_teleop_and_its_refusal(void **state)
{
    struct mecanum_can_mec_teleop_t t;
    struct mecanum_can_mec_event_t e;
    uint8_t d[8];
    (void)state;
    t.vx_mm_s = 100;
    t.vy_mm_s = 0;
    t.omega_mrad_s = 0;
    receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, d, mecanum_can_mec_teleop_pack(d, &t, sizeof d));
    e = last_event();
    assert_int_equal(e.kind, MEC_APP_EVENT_REFUSED);
    assert_int_equal(e.error, (uint16_t)-MEC_ERR_STATE);
    assert_int_equal(e.value, (int32_t)MECANUM_CAN_MEC_TELEOP_FRAME_ID);
    command((uint8_t)MEC_APP_CMD_ARM, 0u);
    receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, d, mecanum_can_mec_teleop_pack(d, &t, sizeof d));
    assert_int_equal(app.mode, MEC_APP_TELEOP);
    assert_int_equal(app.teleop_cmd[0], 100);
    t.vx_mm_s = (int16_t)(mec_app_param_table[MEC_APP_P_TELEOP_MAX_MM_S].default_value + 1);
    receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, d, mecanum_can_mec_teleop_pack(d, &t, sizeof d));
    assert_int_equal(last_event().error, (uint16_t)-MEC_ERR_ARG);
    assert_int_equal(app.teleop_cmd[0], 100);
}

static void test_parameters_by_index(void **state)
{
    struct mecanum_can_mec_param_value_t v;
    const uint16_t wdg = (uint16_t)(MEC_PARAM_COUNT + MEC_APP_P_WDG_TIMEOUT_MS);
    int32_t r0 = 0;
    int32_t now = 0;
    (void)state;
    v = param(0, wdg, 0);
    assert_int_equal(v.error, 0);
    assert_int_equal(v.value, mec_app_param_table[MEC_APP_P_WDG_TIMEOUT_MS].default_value);
    v = param(1, wdg, 300);
    assert_int_equal(v.error, 0);
    assert_int_equal(v.value, 300);
    assert_int_equal(app.param[MEC_APP_P_WDG_TIMEOUT_MS], 300);
    v = param(1, wdg, mec_app_param_table[MEC_APP_P_WDG_TIMEOUT_MS].min - 1);
    assert_int_equal(v.error, (uint16_t)-MEC_ERR_PARAM_RANGE);
    assert_int_equal(v.value, 300);
    v = param(0, (uint16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT), 0);
    assert_int_equal(v.error, (uint16_t)-MEC_ERR_PARAM_INDEX);
    /* the robot's table through mec_link, applied to the controller */
    assert_int_equal(mec_param_get(&app.ctl.params, 0u, &r0), MEC_OK);
    v = param(0, 0u, 0);
    assert_int_equal(v.error, 0);
    assert_int_equal(v.value, r0);
    {
        const mec_param_desc_t *d = mec_param_info(0u);
        const int32_t other = r0 < d->max ? r0 + 1 : r0 - 1;
        v = param(1, 0u, other);
        if (v.error == 0) {
            assert_int_equal(mec_param_get(&app.ctl.params, 0u, &now), MEC_OK);
            assert_int_equal(now, other);
        } else {
            assert_int_equal(v.value, r0);
        }
        v = param(1, 0u, d->max == INT32_MAX ? d->min : d->max + 1);
        assert_true(v.error != 0);
    }
    /* a set made over MAVLink is the starting point of the next CAN frame: nothing stale is
     * written back (RATE_KP_UV_RADS: a gain, any value in range is a valid robot) */
    {
        mavlink_message_t in;
        uint32_t kp = 0u;
        int32_t kp0 = 0;
        assert_int_equal(mec_param_find("RATE_KP_UV_RADS", &kp), MEC_OK);
        assert_int_equal(mec_param_get(&app.ctl.params, kp, &kp0), MEC_OK);
        v = param(1, (uint16_t)kp, kp0 + 7);
        assert_int_equal(v.error, 0);
        assert_int_equal(v.value, kp0 + 7);
        /* the MAVLink side refreshes its copy after each CAN frame (as sitl_main.c does);
         * a message of any kind then leaves the CAN change in place */
        mav.params = app.ctl.params;
        mav.geom = app.ctl.geom;
        (void)mavlink_msg_heartbeat_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 6u, 8u, 0u, 0u, 0u);
        mec_app_mav_receive(&mav, &in);
        assert_int_equal(mec_param_get(&app.ctl.params, kp, &now), MEC_OK);
        assert_int_equal(now, kp0 + 7);
        (void)mavlink_msg_mec_param_set_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u, (uint16_t)kp,
                                                  kp0 + 3);
        mec_app_mav_receive(&mav, &in);
        assert_int_equal(mec_param_get(&app.ctl.params, kp, &now), MEC_OK);
        assert_int_equal(now, kp0 + 3);
        v = param(0, 0u, 0); /* any parameter frame over CAN */
        assert_int_equal(mec_param_get(&app.ctl.params, kp, &now), MEC_OK);
        assert_int_equal(now, kp0 + 3);
        command((uint8_t)MECANUM_CAN_MEC_COMMAND_COMMAND_MEC_CMD_IDENTIFY_CHOICE, 0u); /* any other frame */
        assert_int_equal(mec_param_get(&app.ctl.params, kp, &now), MEC_OK);
        assert_int_equal(now, kp0 + 3);
        assert_int_equal(param(0, (uint16_t)kp, 0).value, kp0 + 3);
        v = param(1, (uint16_t)kp, kp0);
        assert_int_equal(v.value, kp0);
    }
    /* while moving: refused with MEC_ERROR_STATE, unchanged */
    command((uint8_t)MEC_APP_CMD_ARM, 0u);
    {
        struct mecanum_can_mec_teleop_t t = {0, 0, 50};
        uint8_t d[8];
        receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, d, mecanum_can_mec_teleop_pack(d, &t, sizeof d));
    }
    assert_int_equal(app.mode, MEC_APP_TELEOP);
    assert_int_equal(mec_param_get(&app.ctl.params, 0u, &r0), MEC_OK);
    v = param(1, 0u, r0 - 1);
    assert_int_equal(v.error, (uint16_t)-MEC_ERR_STATE);
    assert_int_equal(v.value, r0);
    assert_int_equal(mec_param_get(&app.ctl.params, 0u, &now), MEC_OK);
    assert_int_equal(now, r0);
}

/* BEGIN, the six frames of each record, END, as the host's CanCodec frames them. */
static void send_upload(uint16_t traj_id, const mec_traj_segment_t *recs, uint32_t n, int with_end)
{
    uint8_t wire[CAP * MEC_UPLOAD_RECORD_BYTES] = {0u};
    uint8_t d[8];
    uint32_t i;
    struct mecanum_can_mec_traj_begin_t b;
    for (i = 0u; i < n; ++i) {
        mec_upload_record_to_wire(&recs[i], &wire[i * MEC_UPLOAD_RECORD_BYTES]);
    }
    b.crc32 = mec_upload_crc32(0u, wire, n * (uint32_t)MEC_UPLOAD_RECORD_BYTES);
    b.traj_id = traj_id;
    b.segment_count = (uint16_t)(n - 1u);
    receive(MECANUM_CAN_MEC_TRAJ_BEGIN_FRAME_ID, d, mecanum_can_mec_traj_begin_pack(d, &b, sizeof d));
    for (i = 0u; i < n; ++i) {
        const mec_traj_segment_t *r = &recs[i];
        struct mecanum_can_mec_traj_seg_head_t h;
        struct mecanum_can_mec_traj_seg_p1_t p1;
        struct mecanum_can_mec_traj_seg_p2_t p2;
        struct mecanum_can_mec_traj_seg_p3_t p3;
        struct mecanum_can_mec_traj_seg_p4_t p4;
        struct mecanum_can_mec_traj_seg_p5_t p5;
        h.seq = (uint16_t)i;
        h.duration_us = r->duration_us;
        h.check = mec_link_segment_check(traj_id, (uint16_t)i, r);
        receive(MECANUM_CAN_MEC_TRAJ_SEG_HEAD_FRAME_ID, d, mecanum_can_mec_traj_seg_head_pack(d, &h, sizeof d));
        p1.x_um = r->end.x_um;
        p1.y_um = r->end.y_um;
        receive(MECANUM_CAN_MEC_TRAJ_SEG_P1_FRAME_ID, d, mecanum_can_mec_traj_seg_p1_pack(d, &p1, sizeof d));
        p2.psi_urad = r->end.psi_urad;
        p2.vx_um_s = r->end.vx_um_s;
        receive(MECANUM_CAN_MEC_TRAJ_SEG_P2_FRAME_ID, d, mecanum_can_mec_traj_seg_p2_pack(d, &p2, sizeof d));
        p3.vy_um_s = r->end.vy_um_s;
        p3.omega_urad_s = r->end.omega_urad_s;
        receive(MECANUM_CAN_MEC_TRAJ_SEG_P3_FRAME_ID, d, mecanum_can_mec_traj_seg_p3_pack(d, &p3, sizeof d));
        p4.ax_um_s2 = r->end.ax_um_s2;
        p4.ay_um_s2 = r->end.ay_um_s2;
        receive(MECANUM_CAN_MEC_TRAJ_SEG_P4_FRAME_ID, d, mecanum_can_mec_traj_seg_p4_pack(d, &p4, sizeof d));
        p5.alpha_urad_s2 = r->end.alpha_urad_s2;
        receive(MECANUM_CAN_MEC_TRAJ_SEG_P5_FRAME_ID, d, mecanum_can_mec_traj_seg_p5_pack(d, &p5, sizeof d));
    }
    if (with_end) {
        struct mecanum_can_mec_traj_end_t e;
        e.traj_id = traj_id;
        receive(MECANUM_CAN_MEC_TRAJ_END_FRAME_ID, d, mecanum_can_mec_traj_end_pack(d, &e, sizeof d));
    }
}

static struct mecanum_can_mec_traj_result_t last_result(void)
{
    struct mecanum_can_mec_traj_result_t r;
    const mec_can_frame_t *f = last_of(MECANUM_CAN_MEC_TRAJ_RESULT_FRAME_ID);
    assert_int_equal(mecanum_can_mec_traj_result_unpack(&r, f->data, f->len), 0);
    return r;
}

static void test_upload_start_and_timeout_belong_to_the_bus(void **state)
{
    mec_traj_segment_t recs[2];
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    struct mecanum_can_mec_traj_result_t r;
    uint32_t i;
    (void)state;
    memset(recs, 0, sizeof recs);
    recs[1].duration_us = 200000u; /* stand still for 0.2 s */
    send_upload(21u, recs, 2u, 1);
    r = last_result();
    assert_int_equal(r.traj_id, 21u);
    assert_int_equal(r.result, MECANUM_CAN_MEC_TRAJ_RESULT_RESULT_MEC_UPLOAD_RESULT_ACCEPTED_CHOICE);
    command((uint8_t)MEC_APP_CMD_ARM, 0u);
    command((uint8_t)MEC_APP_CMD_START, 21u);
    assert_int_equal(last_ack().error, 0);
    assert_int_equal(last_ack().mode, MEC_APP_RUNNING);
    for (i = 0u; i < 300u && app.mode == MEC_APP_RUNNING; ++i) {
        tick(counts, 0);
    }
    assert_int_equal(app.mode, MEC_APP_IDLE);
    {
        struct mecanum_can_mec_traj_progress_t p;
        const mec_can_frame_t *f = last_of(MECANUM_CAN_MEC_TRAJ_PROGRESS_FRAME_ID);
        assert_int_equal(mecanum_can_mec_traj_progress_unpack(&p, f->data, f->len), 0);
        assert_true(count_of(MECANUM_CAN_MEC_TRAJ_PROGRESS_FRAME_ID) > 0u);
    }
    /* a session opened over CAN and left silent: its timeout RESULT goes out on CAN, not MAVLink */
    send_upload(22u, recs, 2u, 0);
    n_sent = 0u;
    n_mav = 0u;
    for (i = 0u; i < 2100u; ++i) {
        tick(counts, 0);
    }
    r = last_result();
    assert_int_equal(count_of(MECANUM_CAN_MEC_TRAJ_RESULT_FRAME_ID), 1u);
    assert_int_equal(r.traj_id, 22u);
    assert_int_equal(r.result, MECANUM_CAN_MEC_TRAJ_RESULT_RESULT_MEC_UPLOAD_RESULT_REJECTED_CHOICE);
    assert_int_equal(r.error, (uint16_t)-MEC_ERR_PROTO_TIMEOUT);
    assert_int_equal(mav_count_of(MAVLINK_MSG_ID_MEC_TRAJ_RESULT), 0u);
    /* one opened over MAVLink times out on MAVLink only */
    {
        mavlink_message_t in;
        (void)mavlink_msg_mec_traj_begin_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u, 23u, 1u, 0u);
        mec_app_mav_receive(&mav, &in);
    }
    n_sent = 0u;
    n_mav = 0u;
    for (i = 0u; i < 2100u; ++i) {
        tick(counts, 0);
    }
    assert_int_equal(count_of(MECANUM_CAN_MEC_TRAJ_RESULT_FRAME_ID), 0u);
    assert_int_equal(mav_count_of(MAVLINK_MSG_ID_MEC_TRAJ_RESULT), 1u);
}

static void test_telemetry_alone_follows_the_rates(void **state)
{
    static const tlm_kind_t can_kinds[] = {
        {MECANUM_CAN_MEC_STATUS_FRAME_ID, MEC_APP_TLM_HEARTBEAT, 1u},
        {MECANUM_CAN_MEC_POSE_FRAME_ID, MEC_APP_TLM_POSE, 1u},
        {MECANUM_CAN_MEC_HEADING_VEL_FRAME_ID, MEC_APP_TLM_POSE, 1u},
        {MECANUM_CAN_MEC_WHEEL_STATE_FRAME_ID, MEC_APP_TLM_WHEELS, 4u}, /* one frame per wheel */
        {MECANUM_CAN_MEC_WHEEL_COUNT_FRAME_ID, MEC_APP_TLM_WHEELS, 4u},
        {MECANUM_CAN_MEC_SLIP_FRAME_ID, MEC_APP_TLM_WHEELS, 1u},
        {MECANUM_CAN_MEC_TRAJ_PROGRESS_FRAME_ID, MEC_APP_TLM_TRAJ, 1u},
    };
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    uint32_t i;
    (void)state;
    for (i = 0u; i < 999u; ++i) {
        tick(counts, 1);
    }
    assert_true(expected(MEC_APP_TLM_POSE, 999u) > 0u);
    assert_sent_at_rates(can_kinds, sizeof can_kinds / sizeof can_kinds[0], count_of, 999u);
    assert_int_equal(n_mav, 0u);
    command((uint8_t)MEC_APP_CMD_ESTOP, 0u);
    tick(counts, 1);
    assert_int_equal(last_event().kind, MEC_APP_EVENT_FAULT_SET);
    assert_int_equal(last_event().flag, MEC_APP_FAULT_ESTOP);
    assert_int_equal(app.ev_count, 0u); /* consumed */
}

/*
 * SAME_NEWEST(name, NAME, checks): the newest CAN frame mecanum_can_mec_<name> unpacked into
 * can_msg and the newest MAVLink message mec_<name> decoded into mav_msg, then the checks, each
 * SAME(field): the field is equal in both.
 */
#define SAME(field) assert_int_equal(can_msg.field, mav_msg.field)
#define SAME_NEWEST(name, NAME, checks)                                                                    \
    do {                                                                                                   \
        struct mecanum_can_mec_##name##_t can_msg;                                                         \
        mavlink_mec_##name##_t mav_msg;                                                                    \
        const mec_can_frame_t *frame = last_of(MECANUM_CAN_MEC_##NAME##_FRAME_ID);                         \
        assert_int_equal(mecanum_can_mec_##name##_unpack(&can_msg, frame->data, frame->len), 0);           \
        mavlink_msg_mec_##name##_decode(mav_last_of(MAVLINK_MSG_ID_MEC_##NAME), &mav_msg);                 \
        checks                                                                                             \
    } while (0)

/* Beside MAVLink: the same samples at the same ticks, field for field, and the same events. */
static void test_telemetry_beside_mavlink_is_the_same(void **state)
{
    uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    uint32_t i;
    (void)state;
    command((uint8_t)MEC_APP_CMD_ARM, 0u);
    {
        struct mecanum_can_mec_teleop_t t = {120, -40, 300};
        uint8_t d[8];
        receive(MECANUM_CAN_MEC_TELEOP_FRAME_ID, d, mecanum_can_mec_teleop_pack(d, &t, sizeof d));
    }
    for (i = 0u; i < 400u; ++i) {
        uint32_t w;
        for (w = 0u; w < (uint32_t)MEC_WHEELS; ++w) {
            counts[w] += 3u + w; /* the wheels turn (no plant here): odometry and rates move */
        }
        tick(counts, 0);
        if (i % 97u == 0u) {
            /* compare the newest sample of every group (MAVLink decoded with memcpy: its
             * packed messages are not aligned for the getters) */
            SAME_NEWEST(pose, POSE, SAME(x_mm); SAME(y_mm););
            SAME_NEWEST(heading_vel, HEADING_VEL, SAME(psi_mrad); SAME(vx_mm_s); SAME(vy_mm_s); SAME(omega_mrad_s););
            SAME_NEWEST(wheel_state, WHEEL_STATE, SAME(wheel); SAME(rate_mrad_s); SAME(voltage_mv););
            SAME_NEWEST(wheel_count, WHEEL_COUNT, SAME(count););
            SAME_NEWEST(slip, SLIP, SAME(residual_mrad_s););
            SAME_NEWEST(status, STATUS, SAME(mode); SAME(fault_flags); SAME(active_traj_id););
            SAME_NEWEST(tracking_error, TRACKING_ERROR, SAME(ex_mm); SAME(ey_mm); SAME(epsi_mrad););
        }
    }
    assert_true(app.ctl.odom.pose.x_q32_m != 0 || app.ctl.odom.pose.y_q32_m != 0);
    assert_int_equal(count_of(MECANUM_CAN_MEC_STATUS_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_STATUS));
    assert_int_equal(count_of(MECANUM_CAN_MEC_POSE_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_POSE));
    assert_int_equal(count_of(MECANUM_CAN_MEC_WHEEL_STATE_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_WHEEL_STATE));
    assert_int_equal(count_of(MECANUM_CAN_MEC_TRAJ_PROGRESS_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_TRAJ_PROGRESS));
    assert_int_equal(count_of(MECANUM_CAN_MEC_EVENT_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_EVENT));
    command((uint8_t)MEC_APP_CMD_ESTOP, 0u);
    tick(counts, 0);
    {
        const struct mecanum_can_mec_event_t e = last_event();
        mavlink_mec_event_t m;
        mavlink_msg_mec_event_decode(mav_last_of(MAVLINK_MSG_ID_MEC_EVENT), &m);
        assert_int_equal(e.kind, MEC_APP_EVENT_FAULT_SET);
        assert_int_equal(e.kind, m.kind);
        assert_int_equal(e.flag, m.flag);
        assert_int_equal(e.value, m.value);
        assert_int_equal(e.error, m.error);
        assert_int_equal(count_of(MECANUM_CAN_MEC_EVENT_FRAME_ID), mav_count_of(MAVLINK_MSG_ID_MEC_EVENT));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_init_refuses_null_and_bad_node_ids, setup),
        cmocka_unit_test_setup(test_commands_are_acknowledged, setup),
        cmocka_unit_test_setup(test_identify_answers_identity_then_build_id, setup),
        cmocka_unit_test_setup(test_other_nodes_and_malformed_frames, setup),
        cmocka_unit_test_setup(test_teleop_and_its_refusal, setup),
        cmocka_unit_test_setup(test_parameters_by_index, setup),
        cmocka_unit_test_setup(test_upload_start_and_timeout_belong_to_the_bus, setup),
        cmocka_unit_test_setup(test_telemetry_alone_follows_the_rates, setup),
        cmocka_unit_test_setup(test_telemetry_beside_mavlink_is_the_same, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
