/*
 * main_app.c - the image's main loop with the application layer (firmware/app/): modes,
 * commands, command watchdog and telemetry over MAVLink (mec_app_mav), trajectory upload and
 * identity on MAVLink and CAN, the board's outputs following the application's mode.
 *
 * The application is not reentrant and its receive path must not run during its tick, so the
 * timer interrupt only counts ticks and the loop runs them (ticks the loop was too late for
 * are counted in ticks_missed). The motors are armed in the HAL only while the
 * application is in a moving or holding mode (IDLE, RUNNING, PAUSED, STOPPING, TELEOP); in
 * DISARMED, ESTOP and FAULT the HAL outputs are off, whatever the voltages.
 */
#include <stddef.h>
#include <string.h>

#include "board.h"
#include "mec_app.h"
#include "mec_app_mav.h"
#include "mec_hal.h"
#include "mec_link.h"
#include "mec_storage.h"
#include "mecanum_can.h"

enum {
    UPLOAD_RECORDS = 33,                       /* a 32-segment trajectory (the 16 KiB RAM budget) */
    UPLOAD_WORDS = (UPLOAD_RECORDS + 31) / 32
};

static mec_app_t app;
static mec_app_mav_t app_mav;
static mec_ctl_output_t tick_out;
static mec_traj_segment_t upload_buf0[UPLOAD_RECORDS];
static mec_traj_segment_t upload_buf1[UPLOAD_RECORDS];
static uint32_t upload_bits[UPLOAD_WORDS];
static mec_upload_t upload;
static mec_link_can_t can;
static mec_traj_t check_traj;
/* Written by the interrupt only / by the loop only, so neither needs a lock. */
static volatile uint32_t ticks_raised;
static uint32_t ticks_done;
static volatile uint32_t ticks_missed; /* ticks the loop was too late for (monotonic) */

static volatile int32_t boot_board_status;
static volatile int32_t boot_storage_status;
static volatile int32_t boot_app_status;

static void tick_isr(void *ctx)
{
    (void)ctx;
    ticks_raised = ticks_raised + 1u;
}

static mec_status_t check_segments(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                   uint32_t count, uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&check_traj, start, segs, count, bad_index);
}

static void send_mav(void *ctx, const mavlink_message_t *m)
{
    (void)ctx;
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    uint16_t n = mavlink_msg_to_send_buffer(b, m);
    (void)mec_hal_serial_write(b, n);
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

static bool mode_drives(int32_t mode)
{
    return mode == MEC_APP_IDLE || mode == MEC_APP_RUNNING || mode == MEC_APP_PAUSED ||
           mode == MEC_APP_STOPPING || mode == MEC_APP_TELEOP;
}

__attribute__((noinline)) static void run_tick(void)
{
    uint32_t counts[MEC_HAL_MOTORS];
    mec_hal_encoders_read(counts);
    (void)mec_app_tick(&app, counts, &tick_out);
    if (!mode_drives(app.mode)) {
        mec_hal_motors_disarm();
    } else if (!mec_hal_motors_armed() && mec_hal_motors_arm() != MEC_HAL_OK) {
        /* A latched board fault: the application must not believe it drives the wheels. */
        (void)mec_app_command(&app, MEC_APP_CMD_ESTOP, 0u);
    }
    if (mec_hal_motors_armed()) {
        int32_t duty[MEC_HAL_MOTORS];
        int32_t supply = app.ctl.geom.supply_q16 > 0 ? app.ctl.geom.supply_q16 : 1;
        for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
            duty[i] = (int32_t)(((int64_t)tick_out.volt_q16[i] * MEC_HAL_DUTY_FULL) / supply);
        }
        (void)mec_hal_motors_set(duty);
    }
    mec_app_mav_after_tick(&app_mav);
}

__attribute__((noinline)) static int32_t boot(void)
{
    mec_robot_params_t params;
    boot_storage_status = mec_storage_load_params(&params, NULL);
    mec_robot_params_t facts = params;
    facts.encoder_bits = (int32_t)mec_hal_encoder_bits();
    facts.control_period_us = (int32_t)(1000000u / mec_hal_tick_hz());
    static mec_geom_t check_geom;
    if (mec_geom_compute(&facts, &check_geom) == MEC_OK) {
        params = facts;
    }
    const mec_upload_config_t cfg = { 2000u, 16u, check_segments, NULL };
    (void)mec_upload_init(&upload, &cfg, upload_buf0, upload_buf1, UPLOAD_RECORDS, upload_bits, UPLOAD_WORDS);
    uint32_t counts[MEC_HAL_MOTORS];
    mec_hal_encoders_read(counts);
    const mec_pose_t pose0 = { 0, 0, 0 };
    int32_t st = mec_app_init(&app, &params, &pose0, counts, &upload);
    if (st != MEC_OK) {
        return st;
    }
    mec_link_identity_t id;
    id.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    id.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    id.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    id.build_hash = (uint64_t)MEC_BUILD_HASH;
    st = mec_app_mav_init(&app_mav, &app, &id, 1u, 1u, (uint8_t)MAVLINK_COMM_1, send_mav, NULL);
    can.upload = &upload;
    can.params = &app_mav.link_params;
    can.identity = id;
    can.node_id = mec_board.can_node_id;
    return st;
}

int main(void)
{
    boot_board_status = mec_hal_init();
    boot_app_status = boot();
    mec_hal_watchdog_start();
    if (boot_app_status == MEC_OK) {
        (void)mec_hal_tick_start(tick_isr, NULL);
    }
    for (;;) {
        mec_hal_watchdog_kick();
        uint32_t now_ms = (uint32_t)(mec_hal_time_us() / 1000u);
        uint8_t bytes[64];
        int32_t n = mec_hal_serial_read(bytes, sizeof bytes);
        for (int32_t i = 0; i < n && boot_app_status == MEC_OK; i++) {
            static mavlink_message_t rx;
            mavlink_status_t st;
            if (mavlink_frame_char(MAVLINK_COMM_0, bytes[i], &rx, &st) == MAVLINK_FRAMING_OK) {
                mec_app_mav_receive(&app_mav, &rx);
            }
        }
        mec_hal_can_frame_t f;
        while (mec_hal_can_receive(&f) == 1) {
            on_can(&f, now_ms);
        }
        uint32_t pending = ticks_raised - ticks_done;
        if (pending != 0u && boot_app_status == MEC_OK) {
            /* One tick per pass: a late loop skips ticks rather than running a burst of them
             * on stale encoder readings; the application's time then lags, which it tolerates
             * (its clock is its tick count). */
            ticks_done += pending;
            ticks_missed = ticks_missed + (pending - 1u);
            run_tick();
        }
    }
}
