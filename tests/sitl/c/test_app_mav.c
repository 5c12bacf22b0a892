/*
 * test_app_mav.c - the application behind MAVLink (firmware/app/mec_app_mav.c): commands and
 * their acknowledgements, refusals, the application's parameters in the standard protocol, and
 * the telemetry schedule as it appears on the link; MAVLink 2 signing and SETUP_SIGNING.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "mec_app_mav.h"
#include "mec_f32.h"
#include "mecanum/mec_params.h"
#include "test_app_support.h"

enum { CAP = 8, WORDS = 1, MAX_OUT = 4096 };

static mec_app_t app;
static mec_upload_t upload;
static mec_traj_segment_t buf0[CAP];
static mec_traj_segment_t buf1[CAP];
static uint32_t bits[WORDS];
static mec_app_mav_t mav;
static mavlink_message_t sent[MAX_OUT];
static uint32_t n_sent;

static void capture(void *ctx, const mavlink_message_t *m)
{
    (void)ctx;
    if (n_sent < (uint32_t)MAX_OUT) {
        sent[n_sent] = *m;
    }
    n_sent++;
}

static uint32_t count_of(uint32_t msgid)
{
    uint32_t i;
    uint32_t n = 0u;
    for (i = 0u; i < n_sent && i < (uint32_t)MAX_OUT; ++i) {
        n += sent[i].msgid == msgid ? 1u : 0u;
    }
    return n;
}

static const mavlink_message_t *last_of(uint32_t msgid)
{
    uint32_t i = n_sent < (uint32_t)MAX_OUT ? n_sent : (uint32_t)MAX_OUT;
    while (i > 0u) {
        --i;
        if (sent[i].msgid == msgid) {
            return &sent[i];
        }
    }
    return NULL;
}

static int setup(void **state)
{
    const mec_upload_config_t cfg = {2000u, 4u, NULL, NULL};
    const mec_pose_t pose = {0, 0, 0u};
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    const mec_link_identity_t id = {.version_major = 1u, .version_minor = 2u, .version_patch = 3u, .board_id = 0u, .build_hash = 0x1122334455667788ull};
    mec_robot_params_t params;
    (void)state;
    memset(m_mavlink_status, 0, sizeof m_mavlink_status); /* no signing left from a previous test */
    mec_param_defaults(&params);
    assert_int_equal(mec_upload_init(&upload, &cfg, buf0, buf1, CAP, bits, WORDS), MEC_OK);
    assert_int_equal(mec_app_init(&app, &params, &pose, counts, &upload), MEC_OK);
    assert_int_equal(mec_app_mav_init(&mav, &app, &id, 1u, 1u, (uint8_t)MAVLINK_COMM_1, capture, NULL), MEC_OK);
    n_sent = 0u;
    return 0;
}

static void command(uint8_t sys, uint8_t cmd)
{
    mavlink_message_t in;
    (void)mavlink_msg_mec_command_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, sys, 1u, cmd, 0u);
    mec_app_mav_receive(&mav, &in);
}

/* A PARAM_SET to robot 1 of the parameter name (at most 16 characters) with the INT32 value
 * whose bits are value_bits. */
static void param_set_int32(mavlink_param_set_t *ps, const char *name, uint32_t value_bits)
{
    memset(ps, 0, sizeof *ps);
    ps->target_system = 1u;
    ps->target_component = 1u;
    memcpy(ps->param_id, name, strlen(name));
    memcpy(&ps->param_value, &value_bits, sizeof value_bits);
    ps->param_type = (uint8_t)MAV_PARAM_TYPE_INT32;
}

static void test_init_refuses_null(void **state)
{
    const mec_link_identity_t id = {.version_major = 0u, .build_hash = 0u};
    (void)state;
    assert_int_equal(mec_app_mav_init(NULL, &app, &id, 1u, 1u, 0u, capture, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_mav_init(&mav, &app, &id, 1u, 1u, 0u, NULL, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_mav_init(&mav, &app, &id, 1u, 1u, (uint8_t)MAVLINK_COMM_NUM_BUFFERS, capture, NULL),
                     MEC_ERR_ARG);
}

static void test_commands_are_acknowledged(void **state)
{
    mavlink_mec_command_ack_t ack;
    (void)state;
    command(1u, (uint8_t)MEC_CMD_START);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), 1u);
    mavlink_msg_mec_command_ack_decode(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), &ack);
    assert_int_equal(ack.command, MEC_CMD_START);
    assert_int_equal(ack.error, MEC_ERROR_STATE);
    assert_int_equal(ack.mode, MEC_MODE_DISARMED);
    command(1u, (uint8_t)MEC_CMD_ARM);
    mavlink_msg_mec_command_ack_decode(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), &ack);
    assert_int_equal(ack.error, 0);
    assert_int_equal(ack.mode, MEC_MODE_IDLE);
    /* addressed to another robot: ignored, no answer */
    command(2u, (uint8_t)MEC_CMD_ESTOP);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), 2u);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    /* an unknown command value */
    command(1u, 42u);
    mavlink_msg_mec_command_ack_decode(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), &ack);
    assert_int_equal(ack.error, MEC_ERROR_ARG);
    /* IDENTIFY goes to the transport adapter: identity and build id */
    command(1u, (uint8_t)MEC_CMD_IDENTIFY);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_IDENTITY), 1u);
    assert_int_equal(mavlink_msg_mec_build_id_get_build_hash(last_of(MAVLINK_MSG_ID_MEC_BUILD_ID)),
                     0x1122334455667788ull);
}

static void test_refused_teleop_gets_an_event(void **state)
{
    mavlink_message_t in;
    mavlink_mec_event_t ev;
    (void)state;
    (void)mavlink_msg_mec_teleop_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u, 100, 0, 0);
    mec_app_mav_receive(&mav, &in);   /* disarmed */
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 1u);
    mavlink_msg_mec_event_decode(last_of(MAVLINK_MSG_ID_MEC_EVENT), &ev);
    assert_int_equal(ev.kind, MEC_EVENT_KIND_REFUSED);
    assert_int_equal(ev.error, MEC_ERROR_STATE);
    assert_int_equal(ev.value, MAVLINK_MSG_ID_MEC_TELEOP);
    command(1u, (uint8_t)MEC_CMD_ARM);
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(app.mode, MEC_APP_TELEOP);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 1u);
}

static void test_application_parameters_by_name(void **state)
{
    mavlink_message_t in;
    mavlink_param_value_t v;
    mavlink_mec_event_t ev;
    mavlink_mec_param_value_t mv;
    mavlink_param_set_t ps;
    uint32_t bits_300 = mec_f32_from_i32(300);
    int32_t got = 0;
    (void)state;
    param_set_int32(&ps, "WDG_TIMEOUT_MS", bits_300);
    (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, &ps);
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(mec_app_param_get(&app, MEC_APP_P_WDG_TIMEOUT_MS, &got), MEC_OK);
    assert_int_equal(got, 300);
    mavlink_msg_param_value_decode(last_of(MAVLINK_MSG_ID_PARAM_VALUE), &v);
    assert_int_equal(v.param_index, MEC_PARAM_COUNT + MEC_APP_P_WDG_TIMEOUT_MS);
    assert_int_equal(v.param_count, MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT);
    assert_int_equal(v.param_type, MAV_PARAM_TYPE_INT32);
    /* REAL32, as MAVProxy sends it: the float's value, accepted when it is an integer */
    {
        const uint32_t bits_400 = mec_f32_from_i32(400);
        const uint32_t bits_400_5 = bits_400 + 0x2000u; /* 400.5: one more bit of the mantissa */
        ps.param_type = (uint8_t)MAV_PARAM_TYPE_REAL32;
        memcpy(&ps.param_value, &bits_400, sizeof bits_400);
        (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, &ps);
        mec_app_mav_receive(&mav, &in);
        assert_int_equal(mec_app_param_get(&app, MEC_APP_P_WDG_TIMEOUT_MS, &got), MEC_OK);
        assert_int_equal(got, 400);
        /* a fraction (or any other type) is refused with its reason, unchanged */
        memcpy(&ps.param_value, &bits_400_5, sizeof bits_400_5);
        (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, &ps);
        mec_app_mav_receive(&mav, &in);
        mavlink_msg_mec_event_decode(last_of(MAVLINK_MSG_ID_MEC_EVENT), &ev);
        assert_int_equal(ev.error, MEC_ERROR_PARAM_TYPE);
        assert_int_equal(ev.value, MEC_PARAM_COUNT + MEC_APP_P_WDG_TIMEOUT_MS);
        assert_int_equal(mec_app_param_get(&app, MEC_APP_P_WDG_TIMEOUT_MS, &got), MEC_OK);
        assert_int_equal(got, 400);
        ps.param_type = (uint8_t)MAV_PARAM_TYPE_INT16;
        memcpy(&ps.param_value, &bits_400, sizeof bits_400);
        (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, &ps);
        n_sent = 0u;
        mec_app_mav_receive(&mav, &in);
        assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 1u);
        mavlink_msg_mec_event_decode(last_of(MAVLINK_MSG_ID_MEC_EVENT), &ev);
        assert_int_equal(ev.error, MEC_ERROR_PARAM_TYPE);
    }
    /* a core parameter set as REAL32 reaches the core's table the same way */
    {
        const uint32_t bits_44000 = mec_f32_from_i32(44000);
        int32_t roller = 0;
        memset(ps.param_id, 0, sizeof ps.param_id);
        memcpy(ps.param_id, "ROLLER1_MDEG", 12u);
        ps.param_type = (uint8_t)MAV_PARAM_TYPE_REAL32;
        memcpy(&ps.param_value, &bits_44000, sizeof bits_44000);
        (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, &ps);
        mec_app_mav_receive(&mav, &in);
        assert_int_equal(mec_param_get(&app.ctl.params, 8u, &roller), MEC_OK);
        assert_int_equal(roller, 44000);
        mavlink_msg_param_value_decode(last_of(MAVLINK_MSG_ID_PARAM_VALUE), &v);
        assert_int_equal(v.param_index, 8);
        assert_int_equal(v.param_count, MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT);
    }
    /* by index: out of range, then an index beyond both tables */
    (void)mavlink_msg_mec_param_set_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u,
                                              (uint16_t)(MEC_PARAM_COUNT + MEC_APP_P_WDG_ACTION), 7);
    mec_app_mav_receive(&mav, &in);
    mavlink_msg_mec_param_value_decode(last_of(MAVLINK_MSG_ID_MEC_PARAM_VALUE), &mv);
    assert_int_equal(mv.error, MEC_ERROR_PARAM_RANGE);
    assert_int_equal(mv.value, MEC_APP_WDG_STOP);
    (void)mavlink_msg_mec_param_get_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u,
                                              (uint16_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT));
    mec_app_mav_receive(&mav, &in);
    mavlink_msg_mec_param_value_decode(last_of(MAVLINK_MSG_ID_MEC_PARAM_VALUE), &mv);
    assert_int_equal(mv.error, MEC_ERROR_PARAM_INDEX);
}

/* PARAM_REQUEST_LIST: every parameter of both tables once, in index order, each PARAM_VALUE
 * with the total count and the name of its table's row, in consecutive sequence numbers. */
static void test_parameter_list_is_both_tables(void **state)
{
    const uint32_t total = (uint32_t)(MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT);
    mavlink_message_t in;
    mavlink_param_value_t v;
    uint32_t i;
    uint32_t n = 0u;
    uint8_t seq = 0u;
    (void)state;
    (void)mavlink_msg_param_request_list_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u);
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(n_sent, total);
    for (i = 0u; i < n_sent; ++i) {
        const char *name;
        assert_int_equal(sent[i].msgid, MAVLINK_MSG_ID_PARAM_VALUE);
        if (i > 0u) {
            assert_int_equal(sent[i].seq, (uint8_t)(seq + 1u));
        }
        seq = sent[i].seq;
        mavlink_msg_param_value_decode(&sent[i], &v);
        assert_int_equal(v.param_index, i);
        assert_int_equal(v.param_count, total);
        assert_int_equal(v.param_type, MAV_PARAM_TYPE_INT32);
        name = i < (uint32_t)MEC_PARAM_COUNT ? mec_param_info(i)->name
                                             : mec_app_param_table[i - (uint32_t)MEC_PARAM_COUNT].name;
        assert_memory_equal(v.param_id, name, strlen(name));
        n++;
    }
    assert_int_equal(n, total);
    /* addressed to another robot: nothing */
    n_sent = 0u;
    (void)mavlink_msg_param_request_list_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 2u, 1u);
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(n_sent, 0u);
    /* a core parameter read by name carries the same total count */
    {
        char id[16];
        memset(id, 0, sizeof id);
        memcpy(id, "ROLLER1_MDEG", 12u);
        (void)mavlink_msg_param_request_read_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u, id, -1);
    }
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(n_sent, 1u);
    mavlink_msg_param_value_decode(&sent[0], &v);
    assert_int_equal(v.param_count, total);
    assert_memory_equal(v.param_id, "ROLLER1_MDEG", 12u);
}

/* A verified trajectory id from rest at (x, y, psi) to 0.1 m further along x in 1 s. */
static void upload_from(uint16_t id, int32_t x_um, int32_t y_um, int32_t psi_urad)
{
    mec_traj_segment_t rec[2];
    memset(rec, 0, sizeof rec);
    rec[0].end.x_um = x_um;
    rec[0].end.y_um = y_um;
    rec[0].end.psi_urad = psi_urad;
    rec[1] = rec[0];
    rec[1].duration_us = 1000000u;
    rec[1].end.x_um = x_um + 100000;
    upload_records(&upload, id, rec, 2u);
}

static uint16_t start_error(uint16_t id)
{
    mavlink_message_t in;
    mavlink_mec_command_ack_t ack;
    (void)mavlink_msg_mec_command_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u,
                                            (uint8_t)MEC_CMD_START, id);
    mec_app_mav_receive(&mav, &in);
    mavlink_msg_mec_command_ack_decode(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), &ack);
    assert_int_equal(ack.command, MEC_CMD_START);
    return ack.error;
}

/* START refuses a trajectory that begins away from the odometry pose (the robot at rest at the
 * origin): START_TOL_MM (default 50) on the distance, START_TOL_MRAD (default 100) on the
 * heading modulo one turn; the robot stays IDLE. */
static void test_start_refuses_a_trajectory_away_from_the_pose(void **state)
{
    (void)state;
    assert_int_equal(mec_app_param_table[MEC_APP_P_START_TOL_MM].default_value, 50);
    assert_int_equal(mec_app_param_table[MEC_APP_P_START_TOL_MRAD].default_value, 100);
    command(1u, (uint8_t)MEC_CMD_ARM);
    upload_from(2u, 40000, 40000, 0);          /* 56.6 mm away: each axis within, not the distance */
    assert_int_equal(start_error(2u), MEC_ERROR_TRAJ_START);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    upload_from(3u, 0, -60000, 0);             /* 60 mm on one axis */
    assert_int_equal(start_error(3u), MEC_ERROR_TRAJ_START);
    upload_from(4u, 0, 0, 150000);             /* 0.15 rad */
    assert_int_equal(start_error(4u), MEC_ERROR_TRAJ_START);
    upload_from(5u, 0, 0, -150000);
    assert_int_equal(start_error(5u), MEC_ERROR_TRAJ_START);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    upload_from(6u, 30000, -35000, 6283185 - 90000); /* 46 mm, -0.09 rad after a whole turn */
    assert_int_equal(start_error(6u), 0);
    assert_int_equal(app.mode, MEC_APP_RUNNING);
}

static void test_start_tolerance_is_a_parameter(void **state)
{
    mavlink_message_t in;
    (void)state;
    (void)mavlink_msg_mec_param_set_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &in, 1u, 1u,
                                              (uint16_t)(MEC_PARAM_COUNT + MEC_APP_P_START_TOL_MM), 70);
    mec_app_mav_receive(&mav, &in);
    assert_int_equal(app.param[MEC_APP_P_START_TOL_MM], 70);
    command(1u, (uint8_t)MEC_CMD_ARM);
    upload_from(2u, 0, -60000, 0);
    assert_int_equal(start_error(2u), 0);
    assert_int_equal(app.mode, MEC_APP_RUNNING);
}

static void test_telemetry_rates_on_the_link(void **state)
{
    static const tlm_kind_t mav_kinds[] = {
        {MAVLINK_MSG_ID_HEARTBEAT, MEC_APP_TLM_HEARTBEAT, 1u},
        {MAVLINK_MSG_ID_MEC_STATUS, MEC_APP_TLM_HEARTBEAT, 1u},
        {MAVLINK_MSG_ID_MEC_POSE, MEC_APP_TLM_POSE, 1u},
        {MAVLINK_MSG_ID_MEC_HEADING_VEL, MEC_APP_TLM_POSE, 1u},
        {MAVLINK_MSG_ID_MEC_WHEEL_STATE, MEC_APP_TLM_WHEELS, 4u}, /* one message per wheel */
        {MAVLINK_MSG_ID_MEC_WHEEL_COUNT, MEC_APP_TLM_WHEELS, 4u},
        {MAVLINK_MSG_ID_MEC_SLIP, MEC_APP_TLM_WHEELS, 1u},
        {MAVLINK_MSG_ID_MEC_TRAJ_PROGRESS, MEC_APP_TLM_TRAJ, 1u},
    };
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    mec_ctl_output_t out;
    uint32_t i;
    (void)state;
    /* the default rates, 999 ticks of 1 ms */
    for (i = 0u; i < 999u; ++i) {
        (void)mec_app_tick(&app, counts, &out);
        mec_app_mav_after_tick(&mav);
    }
    assert_true(expected(MEC_APP_TLM_HEARTBEAT, 999u) > 0u);
    assert_sent_at_rates(mav_kinds, sizeof mav_kinds / sizeof mav_kinds[0], count_of, 999u);
    assert_int_equal(mavlink_msg_heartbeat_get_custom_mode(last_of(MAVLINK_MSG_ID_HEARTBEAT)), MEC_MODE_DISARMED);
    command(1u, (uint8_t)MEC_CMD_ESTOP);
    (void)mec_app_tick(&app, counts, &out);
    mec_app_mav_after_tick(&mav);
    /* the fault event goes out after the tick that follows it */
    assert_int_equal(mavlink_msg_mec_event_get_kind(last_of(MAVLINK_MSG_ID_MEC_EVENT)), MEC_EVENT_KIND_FAULT_SET);
    assert_int_equal(mavlink_msg_mec_event_get_flag(last_of(MAVLINK_MSG_ID_MEC_EVENT)), MEC_FAULT_ESTOP);
}

// ---- signing ---------------------------------------------------------------------------------

/* The robot parses on COMM_0 and sends on COMM_1; the host encodes on COMM_2 and checks the
 * robot's signatures on COMM_3. Timestamps in 10 us since 2015-01-01. */
enum { ROBOT_T0 = 1000000, HOST_T0 = 2000000 };
static const uint8_t key_a[32] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                                  17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};
static const uint8_t key_b[32] = {0xA5, 0x5A, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                                  17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 0x77};
static const uint8_t key_zero[32];
static mavlink_signing_t host_sign;

/* The host signs what it encodes with key (NULL: unsigned), its clock running on. */
static void host_key(const uint8_t *key)
{
    if (key == NULL) {
        mavlink_get_channel_status(MAVLINK_COMM_2)->signing = NULL;
        return;
    }
    memcpy(host_sign.secret_key, key, sizeof host_sign.secret_key);
    host_sign.flags = (uint8_t)MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    host_sign.link_id = 1u;
    if (host_sign.timestamp < (uint64_t)HOST_T0) {
        host_sign.timestamp = (uint64_t)HOST_T0;
    }
    mavlink_get_channel_status(MAVLINK_COMM_2)->signing = &host_sign;
}

static uint16_t to_bytes(const mavlink_message_t *msg, uint8_t *b)
{
    return mavlink_msg_to_send_buffer(b, msg);
}

/* Feeds bytes through the robot's parser; what passes goes to mec_app_mav_receive. Returns the
 * number of messages that passed. */
static int feed_bytes(const uint8_t *b, uint16_t n)
{
    static mavlink_message_t rx;
    int passed = 0;
    uint16_t i;
    for (i = 0u; i < n; ++i) {
        const int r = mec_app_mav_accept(&mav, mavlink_frame_char(MAVLINK_COMM_0, b[i], &rx, NULL), &rx);
        assert_true(r >= 0);
        if (r == 1) {
            mec_app_mav_receive(&mav, &rx);
            passed++;
        }
    }
    return passed;
}

static int feed(const mavlink_message_t *msg)
{
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    return feed_bytes(b, to_bytes(msg, b));
}

static void pack_command(uint8_t cmd, mavlink_message_t *msg)
{
    (void)mavlink_msg_mec_command_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, msg, 1u, 1u, cmd, 0u);
}

static void pack_setup_signing(uint8_t sys, const uint8_t *key, uint64_t t, mavlink_message_t *msg)
{
    (void)mavlink_msg_setup_signing_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, msg, sys, 1u, key, t);
}

/* 1 when the robot's message carries a valid signature under key (checked by MAVLink's parser
 * on a channel of its own, from a fresh state). */
static int robot_signed_with(const mavlink_message_t *msg, const uint8_t *key)
{
    static mavlink_signing_t check;
    static mavlink_signing_streams_t streams;
    static mavlink_message_t rx;
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    const uint16_t n = to_bytes(msg, b);
    mavlink_status_t st;
    uint8_t framing = 0u;
    uint16_t i;
    memset(&check, 0, sizeof check);
    memset(&streams, 0, sizeof streams);
    memcpy(check.secret_key, key, sizeof check.secret_key);
    mavlink_get_channel_status(MAVLINK_COMM_3)->signing = &check;
    mavlink_get_channel_status(MAVLINK_COMM_3)->signing_streams = &streams;
    for (i = 0u; i < n; ++i) {
        framing = mavlink_frame_char(MAVLINK_COMM_3, b[i], &rx, &st);
    }
    mavlink_get_channel_status(MAVLINK_COMM_3)->signing = NULL;
    return framing == (uint8_t)MAVLINK_FRAMING_OK && (rx.incompat_flags & MAVLINK_IFLAG_SIGNED) != 0u;
}

/* The last message sent is MEC_EVENT(REFUSED, error, value msgid). */
static void assert_refused(uint32_t msgid, uint16_t error)
{
    mavlink_mec_event_t ev;
    assert_true(n_sent > 0u);
    assert_int_equal(sent[n_sent - 1u].msgid, MAVLINK_MSG_ID_MEC_EVENT);
    mavlink_msg_mec_event_decode(&sent[n_sent - 1u], &ev);
    assert_int_equal(ev.kind, MEC_EVENT_KIND_REFUSED);
    assert_int_equal(ev.error, error);
    assert_int_equal(ev.value, (int32_t)msgid);
}

/* An ARM signed as the host now signs (or unsigned) is refused for its signature: still disarmed. */
static void assert_arm_refused_for_signature(void)
{
    mavlink_message_t msg;
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    assert_int_equal(feed(&msg), 0);
    assert_refused(MAVLINK_MSG_ID_MEC_COMMAND, MEC_ERROR_PROTO_SIGNATURE);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
}

/* The host signs with key from now on; an ARM so signed is taken and acknowledged under key. */
static void assert_arm_taken_signed_with(const uint8_t *key)
{
    mavlink_message_t msg;
    host_key(key);
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    assert_true(robot_signed_with(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), key));
}

static int setup_keyed(void **state)
{
    (void)setup(state);
    memset(&host_sign, 0, sizeof host_sign);
    assert_int_equal(mec_app_mav_signing_init(&mav, key_a, (uint64_t)ROBOT_T0), MEC_OK);
    assert_int_equal(mec_app_mav_keyed(&mav), 1);
    return 0;
}

static int setup_unkeyed(void **state)
{
    (void)setup(state);
    memset(&host_sign, 0, sizeof host_sign);
    assert_int_equal(mec_app_mav_signing_init(&mav, NULL, 0u), MEC_OK);
    assert_int_equal(mec_app_mav_keyed(&mav), 0);
    return 0;
}

static void test_signing_init_refusals(void **state)
{
    mavlink_message_t msg;
    (void)state;
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    assert_int_equal(mec_app_mav_accept(NULL, (uint8_t)MAVLINK_FRAMING_OK, &msg), MEC_ERR_NULL);
    assert_int_equal(mec_app_mav_accept(&mav, (uint8_t)MAVLINK_FRAMING_OK, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_app_mav_signing_init(NULL, key_a, 0u), MEC_ERR_NULL);
    assert_int_equal(mec_app_mav_keyed(NULL), 0);
    /* unkeyed from init; an all-zero key is no key */
    assert_int_equal(mec_app_mav_keyed(&mav), 0);
    assert_int_equal(mec_app_mav_signing_init(&mav, key_zero, 0u), MEC_OK);
    assert_int_equal(mec_app_mav_keyed(&mav), 0);
    assert_int_equal(mec_app_mav_accept(&mav, (uint8_t)MAVLINK_FRAMING_OK, &msg), 1);
    /* keyed: a frame the parser did not complete is neither handled nor answered */
    assert_int_equal(mec_app_mav_signing_init(&mav, key_a, 0u), MEC_OK);
    assert_int_equal(mec_app_mav_keyed(&mav), 1);
    assert_int_equal(mec_app_mav_accept(&mav, (uint8_t)MAVLINK_FRAMING_BAD_CRC, &msg), 0);
    assert_int_equal(mec_app_mav_accept(&mav, (uint8_t)MAVLINK_FRAMING_INCOMPLETE, &msg), 0);
    assert_int_equal(n_sent, 0u);
}

static void test_keyed_refuses_unsigned_and_wrong_key(void **state)
{
    mavlink_message_t msg;
    const uint32_t before = n_sent;
    (void)state;
    pack_command((uint8_t)MEC_CMD_ARM, &msg); /* unsigned */
    assert_int_equal(feed(&msg), 0);
    assert_refused(MAVLINK_MSG_ID_MEC_COMMAND, MEC_ERROR_PROTO_SIGNATURE);
    assert_int_equal(n_sent, before + 1u);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), 0u);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    host_key(key_b);
    assert_arm_refused_for_signature();
    /* the refusal itself is signed with the robot's key */
    assert_true(robot_signed_with(&sent[n_sent - 1u], key_a));
    assert_false(robot_signed_with(&sent[n_sent - 1u], key_b));
    /* an unsigned PARAM_SET changes no parameter */
    {
        mavlink_param_set_t p;
        const int32_t rate = app.param[MEC_APP_P_TLM_HB_HZ];
        uint32_t v = mec_f32_from_i32(rate + 1);
        host_key(NULL);
        param_set_int32(&p, "TLM_HB_HZ", v);
        (void)mavlink_msg_param_set_encode_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &msg, &p);
        assert_int_equal(feed(&msg), 0);
        assert_refused(MAVLINK_MSG_ID_PARAM_SET, MEC_ERROR_PROTO_SIGNATURE);
        assert_int_equal(app.param[MEC_APP_P_TLM_HB_HZ], rate);
    }
    /* a message handed to mec_app_mav_receive without the parser's check is refused too */
    host_key(key_a);
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    mec_app_mav_receive(&mav, &msg);
    assert_refused(MAVLINK_MSG_ID_MEC_COMMAND, MEC_ERROR_PROTO_SIGNATURE);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    assert_memory_equal(mav.sign.secret_key, key_a, 32u);
}

static void test_keyed_accepts_signed_and_refuses_replay(void **state)
{
    mavlink_message_t msg;
    uint8_t arm[MAVLINK_MAX_PACKET_LEN];
    uint16_t n_arm;
    mavlink_mec_command_ack_t ack;
    (void)state;
    host_key(key_a);
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    n_arm = to_bytes(&msg, arm);
    assert_int_equal(feed_bytes(arm, n_arm), 1);
    assert_int_equal(app.mode, MEC_APP_IDLE);
    mavlink_msg_mec_command_ack_decode(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), &ack);
    assert_int_equal(ack.error, 0);
    assert_true(robot_signed_with(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), key_a));
    /* the robot's clock follows the host's: its signatures are not older than what it saw */
    assert_true(mav.sign.timestamp > (uint64_t)HOST_T0);
    pack_command((uint8_t)MEC_CMD_DISARM, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    /* the same ARM frame again: a replay */
    assert_int_equal(feed_bytes(arm, n_arm), 0);
    assert_refused(MAVLINK_MSG_ID_MEC_COMMAND, MEC_ERROR_PROTO_SIGNATURE);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK), 2u);
}

static void test_keyed_accepts_allow_listed_unsigned_reads(void **state)
{
    mavlink_message_t msg;
    mavlink_param_value_t v;
    const char no_name[16] = {0};
    (void)state;
    (void)mavlink_msg_param_request_read_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &msg, 1u, 1u, no_name, 0);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 0u);
    assert_int_equal(count_of(MAVLINK_MSG_ID_PARAM_VALUE), 1u);
    mavlink_msg_param_value_decode(last_of(MAVLINK_MSG_ID_PARAM_VALUE), &v);
    assert_int_equal(v.param_index, 0);
    assert_true(robot_signed_with(last_of(MAVLINK_MSG_ID_PARAM_VALUE), key_a));
    (void)mavlink_msg_heartbeat_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &msg, (uint8_t)MAV_TYPE_GCS,
                                          (uint8_t)MAV_AUTOPILOT_INVALID, 0u, 0u, 0u);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 0u);
    /* allow-listed and signed with another key: still only a read, accepted (as MAVLink's
     * accept_unsigned_callback does) */
    host_key(key_b);
    (void)mavlink_msg_param_request_read_pack_chan(255u, 190u, (uint8_t)MAVLINK_COMM_2, &msg, 1u, 1u, no_name, 1);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(count_of(MAVLINK_MSG_ID_PARAM_VALUE), 2u);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 0u);
    /* MEC_COMMAND(IDENTIFY) unsigned: answered (it only reads), signed with the robot's key;
     * the same message with another command is refused */
    host_key(NULL);
    pack_command((uint8_t)MEC_CMD_IDENTIFY, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 0u);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_IDENTITY), 1u);
    assert_true(robot_signed_with(last_of(MAVLINK_MSG_ID_MEC_IDENTITY), key_a));
    pack_command((uint8_t)MEC_CMD_ARM, &msg);
    (void)feed(&msg);
    assert_refused(MAVLINK_MSG_ID_MEC_COMMAND, (uint16_t)MEC_ERROR_PROTO_SIGNATURE);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
}

static void test_setup_signing_when_unkeyed(void **state)
{
    mavlink_message_t msg;
    (void)state;
    /* to another robot: ignored */
    pack_setup_signing(2u, key_a, (uint64_t)ROBOT_T0, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(mec_app_mav_keyed(&mav), 0);
    /* unsigned, to us: the first key is taken */
    pack_setup_signing(1u, key_a, (uint64_t)ROBOT_T0, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(mec_app_mav_keyed(&mav), 1);
    assert_memory_equal(mav.sign.secret_key, key_a, 32u);
    assert_true(mav.sign.timestamp >= (uint64_t)ROBOT_T0);
    assert_int_equal(count_of(MAVLINK_MSG_ID_MEC_EVENT), 0u);
    assert_arm_refused_for_signature();
    assert_arm_taken_signed_with(key_a);
}

static void test_setup_signing_when_keyed(void **state)
{
    mavlink_message_t msg;
    (void)state;
    /* unsigned: refused, the key stays */
    pack_setup_signing(1u, key_b, 0u, &msg);
    assert_int_equal(feed(&msg), 0);
    assert_refused(MAVLINK_MSG_ID_SETUP_SIGNING, MEC_ERROR_PROTO_SIGNATURE);
    assert_memory_equal(mav.sign.secret_key, key_a, 32u);
    /* signed with another key (the one it tries to set): refused */
    host_key(key_b);
    pack_setup_signing(1u, key_b, 0u, &msg);
    assert_int_equal(feed(&msg), 0);
    assert_refused(MAVLINK_MSG_ID_SETUP_SIGNING, MEC_ERROR_PROTO_SIGNATURE);
    assert_memory_equal(mav.sign.secret_key, key_a, 32u);
    /* an unsigned clear: refused */
    host_key(NULL);
    pack_setup_signing(1u, key_zero, 0u, &msg);
    assert_int_equal(feed(&msg), 0);
    assert_int_equal(mec_app_mav_keyed(&mav), 1);
    /* signed with the current key: the new key replaces it */
    host_key(key_a);
    pack_setup_signing(1u, key_b, 0u, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_memory_equal(mav.sign.secret_key, key_b, 32u);
    assert_arm_refused_for_signature();
    assert_arm_taken_signed_with(key_b);
    /* a clear signed with the current key: back to no key, nothing signed */
    pack_setup_signing(1u, key_zero, 0u, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(mec_app_mav_keyed(&mav), 0);
    host_key(NULL);
    pack_command((uint8_t)MEC_CMD_DISARM, &msg);
    assert_int_equal(feed(&msg), 1);
    assert_int_equal(app.mode, MEC_APP_DISARMED);
    assert_int_equal(last_of(MAVLINK_MSG_ID_MEC_COMMAND_ACK)->incompat_flags & MAVLINK_IFLAG_SIGNED, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_init_refuses_null, setup),
        cmocka_unit_test_setup(test_commands_are_acknowledged, setup),
        cmocka_unit_test_setup(test_refused_teleop_gets_an_event, setup),
        cmocka_unit_test_setup(test_application_parameters_by_name, setup),
        cmocka_unit_test_setup(test_telemetry_rates_on_the_link, setup),
        cmocka_unit_test_setup(test_parameter_list_is_both_tables, setup),
        cmocka_unit_test_setup(test_start_refuses_a_trajectory_away_from_the_pose, setup),
        cmocka_unit_test_setup(test_start_tolerance_is_a_parameter, setup),
        cmocka_unit_test_setup(test_signing_init_refusals, setup),
        cmocka_unit_test_setup(test_keyed_refuses_unsigned_and_wrong_key, setup_keyed),
        cmocka_unit_test_setup(test_keyed_accepts_signed_and_refuses_replay, setup_keyed),
        cmocka_unit_test_setup(test_keyed_accepts_allow_listed_unsigned_reads, setup_keyed),
        cmocka_unit_test_setup(test_setup_signing_when_unkeyed, setup_unkeyed),
        cmocka_unit_test_setup(test_setup_signing_when_keyed, setup_keyed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
