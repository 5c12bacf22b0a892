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
 *
 * Plant link (a board with plant_link, the QEMU machine): a host-side plant serves the motors
 * and encoders over the serial link. Each MEC_PLANT_COUNTS(tick k, counters) runs exactly one
 * tick on those counters, where it stands in the byte stream (so what the host sent before it is
 * handled before the tick, as SITL handles what arrived before its tick), and is answered by
 * MEC_PLANT_DRIVE(k, duties, armed, mode) before the tick's telemetry. From the first of them
 * the tick timer no longer runs ticks: the plant is the clock. A repeated tick number (the host
 * lost the answer and asked again) is answered again without running the tick twice.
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

/* The board ids of board.h are the protocol's MEC_BOARD values (mecanum.xml): MEC_IDENTITY
 * reports the one the image header carries. A mismatch does not compile. */
typedef char board_id_robot_matches_protocol[(MEC_BOARD_ID_ROBOT == (int)MEC_BOARD_STM32F405_ROBOT) ? 1 : -1];
typedef char board_id_qemu_matches_protocol[(MEC_BOARD_ID_QEMU == (int)MEC_BOARD_QEMU_NETDUINOPLUS2) ? 1 : -1];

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
static bool plant_lockstep;             /* a plant has spoken: it alone runs the ticks */
static uint32_t plant_last_tick;
/* The last MEC_PLANT_DRIVE as sent (the bytes, not a mavlink_message_t: 47 B of RAM, not 291). */
static uint8_t plant_drive_frame[MAVLINK_NUM_NON_PAYLOAD_BYTES + MAVLINK_MSG_ID_MEC_PLANT_DRIVE_LEN +
                                 MAVLINK_SIGNATURE_BLOCK_LEN];
static uint16_t plant_drive_len;

static volatile int32_t boot_board_status;
static volatile int32_t boot_storage_status;
static volatile int32_t last_save_status;     /* of the latest parameter save (MEC_OK before one) */
static int32_t stored[MEC_APP_STORED_VALUES]; /* what the newest storage record holds */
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

__attribute__((noinline)) static void run_control(void)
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
}

__attribute__((noinline)) static void run_tick(void)
{
    run_control();
    mec_app_mav_after_tick(&app_mav);
}

/* Packs and sends MEC_PLANT_DRIVE and keeps its bytes; out of on_plant_counts so that the
 * message's buffer is not on the stack during the tick. */
__attribute__((noinline)) static void send_drive(uint32_t tick)
{
    mavlink_message_t m;
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    int32_t duty[MEC_HAL_MOTORS];
    mec_board_plant_duty(duty);
    (void)mavlink_msg_mec_plant_drive_pack_chan(app_mav.link.system_id, app_mav.link.component_id,
                                               app_mav.link.chan, &m, tick, duty[0], duty[1], duty[2], duty[3],
                                               mec_hal_motors_armed() ? 1u : 0u, (uint8_t)app.mode);
    uint16_t n = mavlink_msg_to_send_buffer(b, &m);
    if (n > sizeof plant_drive_frame) {
        n = 0u; /* cannot happen: the frame's largest size is the buffer's */
    }
    memcpy(plant_drive_frame, b, n);
    plant_drive_len = n;
    (void)mec_hal_serial_write(plant_drive_frame, plant_drive_len);
}

/* MEC_PLANT_COUNTS: one lockstep tick (file header). */
__attribute__((noinline)) static void on_plant_counts(const mavlink_message_t *rx)
{
    mavlink_mec_plant_counts_t c;
    mavlink_msg_mec_plant_counts_decode(rx, &c);
    if (c.target_system != app_mav.link.system_id || c.target_component != app_mav.link.component_id) {
        return;
    }
    if (plant_lockstep && c.tick == plant_last_tick) {
        (void)mec_hal_serial_write(plant_drive_frame, plant_drive_len);
        return;
    }
    const uint32_t counts[MEC_HAL_MOTORS] = { c.count_1, c.count_2, c.count_3, c.count_4 };
    plant_lockstep = true;
    plant_last_tick = c.tick;
    mec_board_plant_counts(counts);
    run_control();
    send_drive(c.tick);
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
    if (boot_storage_status == MEC_OK) {
        /* the application's values follow the robot's in the same record (mec_app.h) */
        int32_t defaults[MEC_APP_STORED_VALUES];
        mec_app_stored_values(&app, defaults);
        if (mec_storage_load(stored, defaults, (uint32_t)MEC_APP_STORED_VALUES, NULL) == MEC_OK) {
            mec_app_apply_stored(&app, stored);
        }
    }
    mec_app_stored_values(&app, stored);
    mec_link_identity_t id;
    id.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    id.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    id.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    id.board_id = (uint8_t)mec_board.board_id;
    id.build_hash = (uint64_t)MEC_BUILD_HASH;
    st = mec_app_mav_init(&app_mav, &app, &id, 1u, 1u, (uint8_t)MAVLINK_COMM_1, send_mav, NULL);
    if (st == MEC_OK) {
        /* Unkeyed at boot: SETUP_SIGNING provisions a key, kept in RAM only. No real-time
         * clock, so the signing clock starts at 0 and follows the host's signed messages. */
        st = mec_app_mav_signing_init(&app_mav, NULL, 0u);
    }
    can.upload = &upload;
    can.params = &app_mav.link_params;
    can.identity = id;
    can.node_id = mec_board.can_node_id;
    return st;
}

/* Parameters changed over the link are saved at rest, motors off (an erase stalls the CPU for
 * up to a sector erase time, which the watchdog allows), as SITL does with its emulated flash;
 * a failed save is not retried until the parameters change again. The storage keeps the
 * previous record until the new one is complete (mec_storage.h). */
static void save_changed_params(void)
{
    int32_t now_vals[MEC_APP_STORED_VALUES];
    mec_app_stored_values(&app, now_vals);
    if (memcmp(now_vals, stored, sizeof stored) != 0) {
        mec_hal_watchdog_kick();
        last_save_status = mec_storage_save(now_vals, (uint32_t)MEC_APP_STORED_VALUES);
        memcpy(stored, now_vals, sizeof stored);
    }
}

/* Plant link boards (QEMU) sleep until the next interrupt (a received byte, the tick) when
 * nothing is left to do: a spinning loop would take a host core from the plant's side of the
 * lockstep. The check runs with interrupts masked, and WFI wakes on one that became pending
 * meanwhile, so no byte or tick is slept over. The robot's loop does not sleep: its DMA receive
 * raises no interrupt, so a sleep would delay every message to the next tick. */
static void idle_plant_link(void)
{
    __asm volatile("cpsid i" ::: "memory");
    if (ticks_raised == ticks_done && !mec_board_serial_pending()) {
        __asm volatile("wfi" ::: "memory");
    }
    __asm volatile("cpsie i" ::: "memory");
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
            /* with a key, the plant's MEC_PLANT_COUNTS must be signed like everything else */
            if (mec_app_mav_accept(&app_mav, mavlink_frame_char(MAVLINK_COMM_0, bytes[i], &rx, &st), &rx) == 1) {
                if (mec_board.plant_link != 0u && rx.msgid == MAVLINK_MSG_ID_MEC_PLANT_COUNTS) {
                    on_plant_counts(&rx);
                } else {
                    mec_app_mav_receive(&app_mav, &rx);
                }
            }
        }
        mec_hal_can_frame_t f;
        while (mec_hal_can_receive(&f) == 1) {
            on_can(&f, now_ms);
        }
        uint32_t pending = ticks_raised - ticks_done;
        if (plant_lockstep) {
            ticks_done += pending;
        } else if (pending != 0u && boot_app_status == MEC_OK) {
            /* One tick per pass: a late loop skips ticks rather than running a burst of them
             * on stale encoder readings; the application's time then lags, which it tolerates
             * (its clock is its tick count). */
            ticks_done += pending;
            ticks_missed = ticks_missed + (pending - 1u);
            run_tick();
        }
        if (boot_app_status == MEC_OK && app.mode == MEC_APP_DISARMED) {
            save_changed_params();
        }
        if (mec_board.plant_link != 0u && n == 0) {
            idle_plant_link();
        }
    }
}
