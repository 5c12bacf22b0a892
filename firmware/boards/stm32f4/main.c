/*
 * main.c - the image's main loop while the application layer (firmware/app/) is not linked:
 * the core's control tick from the timer interrupt, and the transport's MAVLink and CAN
 * adapters (identity, parameters, trajectory upload) in the loop.
 *
 * What this loop does not do, because it belongs to the application layer: arming (the
 * motors stay off: nothing here calls mec_hal_motors_arm), starting an uploaded trajectory,
 * the command watchdog, telemetry, saving parameters. Parameter changes over the link are
 * applied to the link's copy (mec_link_params_t) and take effect in the controller at the
 * next boot after the application layer has saved them.
 *
 * Boot: the board (clocks, pins with outputs off, timers, serial, CAN), the parameters from
 * flash (defaults with a fault code when both sectors are bad), the board's own facts over
 * the stored ones (encoder width, tick period), the controller, the watchdog, the tick.
 */
#include <stddef.h>
#include <string.h>

#include "board.h"
#include "mec_hal.h"
#include "mec_link.h"
#include "mecanum_can.h"
#include "mec_storage.h"

enum {
    UPLOAD_RECORDS = 33,                       /* a 32-segment trajectory (the 16 KiB RAM budget) */
    UPLOAD_WORDS = (UPLOAD_RECORDS + 31) / 32,
    HEARTBEAT_MS = 1000
};

static mec_ctl_t ctl;
static mec_ctl_output_t ctl_out;
static mec_robot_params_t link_params_v;
static mec_geom_t link_geom;
static mec_link_params_t link_params = { &link_params_v, &link_geom };
static mec_traj_segment_t upload_buf0[UPLOAD_RECORDS];
static mec_traj_segment_t upload_buf1[UPLOAD_RECORDS];
static uint32_t upload_bits[UPLOAD_WORDS];
static mec_upload_t upload;
static mec_link_mav_t mav;
static mec_link_can_t can;
static mec_traj_t check_traj;

/* Boot results, kept for telemetry once the application layer reports them. */
static volatile int32_t boot_board_status;
static volatile int32_t boot_storage_status;
static volatile int32_t boot_control_status;

// ---- control tick (interrupt) ---------------------------------------------------------------

static void control_tick(void *ctx)
{
    (void)ctx;
    mec_ctl_input_t in;
    mec_hal_encoders_read(in.enc_counts);
    (void)mec_control_tick(&ctl, &in, &ctl_out);
    if (mec_hal_motors_armed()) {
        int32_t duty[MEC_HAL_MOTORS];
        int32_t supply = ctl.geom.supply_q16 > 0 ? ctl.geom.supply_q16 : 1;
        for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
            duty[i] = (int32_t)(((int64_t)ctl_out.volt_q16[i] * MEC_HAL_DUTY_FULL) / supply);
        }
        (void)mec_hal_motors_set(duty);
    }
}

// ---- link -----------------------------------------------------------------------------------

/* The session's check hook: a trajectory is accepted only if the core would load it. */
static mec_status_t check_segments(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                   uint32_t count, uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&check_traj, start, segs, count, bad_index);
}

__attribute__((noinline)) static void send_mav(const mavlink_message_t *m)
{
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    uint16_t n = mavlink_msg_to_send_buffer(b, m);
    /* A full queue drops the message; the host's retries and the session's acknowledgements
     * are what make the link reliable, not this queue. */
    (void)mec_hal_serial_write(b, n);
}

/* Not inlined: its message buffers must not add to main's frame. */
__attribute__((noinline)) static void on_mavlink(const mavlink_message_t *in, uint32_t now_ms)
{
    mavlink_message_t out;
    if (mec_link_mav_handle(&mav, now_ms, in, &out) == 1) {
        send_mav(&out);
        if (out.msgid == MAVLINK_MSG_ID_MEC_IDENTITY) {
            mec_link_mav_build_id(&mav, &out);
            send_mav(&out);
        }
    }
    while (mec_link_mav_poll(&mav, &out) == 1) {
        send_mav(&out);
    }
}

static void send_can(const mec_can_frame_t *f)
{
    mec_hal_can_frame_t h;
    h.id = f->id;
    h.len = f->len;
    memcpy(h.data, f->data, sizeof h.data);
    (void)mec_hal_can_send(&h);
}

__attribute__((noinline)) static void on_can(const mec_hal_can_frame_t *f, uint32_t now_ms)
{
    mec_can_frame_t in;
    mec_can_frame_t out;
    in.id = f->id;
    in.len = f->len;
    memcpy(in.data, f->data, sizeof in.data);
    if (mec_link_can_handle(&can, now_ms, &in, &out) == 1) {
        send_can(&out);
        if ((out.id & ~(uint32_t)MEC_CAN_NODE_MASK) == (uint32_t)MECANUM_CAN_MEC_IDENTITY_FRAME_ID) {
            mec_link_can_build_id(&can, &out);
            send_can(&out);
        }
    }
}

__attribute__((noinline)) static void heartbeat(void)
{
    mavlink_message_t hb;
    mavlink_msg_heartbeat_pack_chan(mav.system_id, mav.component_id, mav.chan, &hb, MAV_TYPE_GROUND_ROVER,
                                    MAV_AUTOPILOT_GENERIC, 0u, 0u,
                                    mec_hal_fault_latched() ? MAV_STATE_CRITICAL : MAV_STATE_STANDBY);
    send_mav(&hb);
}

// ---- boot and loop --------------------------------------------------------------------------

__attribute__((noinline)) static void boot_params(mec_robot_params_t *p)
{
    boot_storage_status = mec_storage_load_params(p, NULL);
    /* Facts of the board, not settings: they override whatever was stored. */
    mec_robot_params_t board_facts = *p;
    board_facts.encoder_bits = (int32_t)mec_hal_encoder_bits();
    board_facts.control_period_us = (int32_t)(1000000u / mec_hal_tick_hz());
    if (mec_geom_compute(&board_facts, &link_geom) == MEC_OK) {
        *p = board_facts;
    }
}

int main(void)
{
    boot_board_status = mec_hal_init();

    mec_robot_params_t params;
    boot_params(&params);
    uint32_t counts[MEC_HAL_MOTORS];
    mec_hal_encoders_read(counts);
    const mec_pose_t pose0 = { 0, 0, 0 };
    boot_control_status = mec_control_init(&ctl, &params, &pose0, counts);
    link_params_v = params;
    (void)mec_geom_compute(&link_params_v, &link_geom);

    const mec_upload_config_t cfg = { 2000u, 16u, check_segments, NULL };
    (void)mec_upload_init(&upload, &cfg, upload_buf0, upload_buf1, UPLOAD_RECORDS, upload_bits, UPLOAD_WORDS);
    mav.upload = &upload;
    mav.params = &link_params;
    mav.identity.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    mav.identity.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    mav.identity.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    mav.identity.build_hash = (uint64_t)MEC_BUILD_HASH;
    mav.system_id = 1u;
    mav.component_id = 1u;
    mav.chan = (uint8_t)MAVLINK_COMM_1;
    can.upload = &upload;
    can.params = &link_params;
    can.identity = mav.identity;
    can.node_id = mec_board.can_node_id;

    mec_hal_watchdog_start();
    if (boot_control_status == MEC_OK) {
        (void)mec_hal_tick_start(control_tick, NULL);
    }

    uint64_t next_beat_us = 0u;
    for (;;) {
        mec_hal_watchdog_kick();
        uint64_t now_us = mec_hal_time_us();
        uint32_t now_ms = (uint32_t)(now_us / 1000u);
        uint8_t bytes[64];
        int32_t n = mec_hal_serial_read(bytes, sizeof bytes);
        for (int32_t i = 0; i < n; i++) {
            static mavlink_message_t rx;
            mavlink_status_t st;
            if (mavlink_frame_char(MAVLINK_COMM_0, bytes[i], &rx, &st) == MAVLINK_FRAMING_OK) {
                on_mavlink(&rx, now_ms);
            }
        }
        mec_hal_can_frame_t f;
        while (mec_hal_can_receive(&f) == 1) {
            on_can(&f, now_ms);
        }
        mec_upload_reply_t r;
        (void)mec_upload_poll(&upload, now_ms, &r);
        mavlink_message_t out;
        if (mec_link_mav_reply(&mav, &r, &out) == 1) {
            send_mav(&out);
        }
        if (now_us >= next_beat_us) {
            next_beat_us = now_us + HEARTBEAT_MS * 1000u;
            heartbeat();
        }
    }
}
