/*
 * sitl_main.c - the robot as a Linux process: the firmware's core, application and protocol
 * (the same sources as the robot's image) against the double-precision plant, reached over
 * MAVLink on TCP and UDP as a robot is reached over its serial link.
 *
 *   mecanum-sitl [--tcp PORT] [--udp PORT] [--speedup X | --lockstep] [--duration S]
 *                [--sysid N] [--noise COUNTS] [--seed N] [--traction N]
 *
 *   --tcp PORT    listen on tcp:127.0.0.1:PORT (default 5760; 0: no TCP)
 *   --udp PORT    listen on udp:127.0.0.1:PORT and answer the last sender (default: no UDP)
 *   --speedup X   simulated seconds per wall-clock second (default 1: real time)
 *   --lockstep    while a trajectory runs, as fast as the machine allows; otherwise real time
 *                 (so the host's upload and watchdog timing hold). Each tick steps the plant once
 *                 and a run receives nothing it did not ask for, so the same trajectory started
 *                 from rest gives bit-for-bit the same run
 *   --duration S  exit after S simulated seconds (default: run until SIGINT/SIGTERM)
 *   --sysid N     MAVLink system id (default 1; component 1)
 *   --noise C     standard deviation of the encoder count noise (default 0), --seed N its seed
 *   --traction F  largest contact force per wheel, N (default 0: the wheels never slip)
 * On exit it prints one line: "sitl: ticks <n> sim_s <t> wall_s <w> rtf <sim/wall>".
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mec_app_mav.h"
#include "mecanum/mec_params.h"
#include "plant_params.h"
#include "sitl_hal.h"

#ifndef MEC_FW_VERSION_MAJOR
#error "MEC_FW_VERSION_MAJOR, _MINOR, _PATCH and MEC_BUILD_HASH are set by the build"
#endif

enum { UPLOAD_CAP = 2049, UPLOAD_WORDS = (UPLOAD_CAP + 31) / 32, POLL_UNPACED = 10 };

static mec_traj_segment_t g_buf0[UPLOAD_CAP];
static mec_traj_segment_t g_buf1[UPLOAD_CAP];
static uint32_t g_bits[UPLOAD_WORDS];
static mec_upload_t g_upload;
static mec_traj_t g_check_traj;
static mec_app_t g_app;
static mec_app_mav_t g_mav;
static plant_t g_plant;
static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static mec_status_t check_segments(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                   uint32_t count, uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&g_check_traj, start, segs, count, bad_index);
}

static void send_msg(void *ctx, const mavlink_message_t *m)
{
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    const uint16_t n = mavlink_msg_to_send_buffer(b, m);
    (void)ctx;
    (void)mec_hal_serial_write(b, n);
}

static double wall_s(void)
{
    struct timespec t;
    (void)clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int parse_u(const char *s, unsigned long max, unsigned long *out)
{
    char *end = NULL;
    unsigned long v;
    errno = 0;
    v = strtoul(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0' || v > max) {
        return -1;
    }
    *out = v;
    return 0;
}

static int parse_d(const char *s, double *out)
{
    char *end = NULL;
    double v;
    errno = 0;
    v = strtod(s, &end);
    if (errno != 0 || end == s || *end != '\0' || !(v >= 0.0) || v > 1e9) {
        return -1;
    }
    *out = v;
    return 0;
}

static int usage(const char *why, const char *arg)
{
    fprintf(stderr, "mecanum-sitl: %s%s%s\n", why, arg != NULL ? ": " : "", arg != NULL ? arg : "");
    fprintf(stderr, "usage: mecanum-sitl [--tcp PORT] [--udp PORT] [--speedup X | --lockstep] "
                    "[--duration S] [--sysid N] [--noise COUNTS] [--seed N] [--traction N]\n");
    return 2;
}

int main(int argc, char **argv)
{
    sitl_hal_config_t hc;
    const mec_upload_config_t ucfg = {2000u, 16u, check_segments, NULL};
    mec_robot_params_t params;
    plant_config_t pc;
    mec_link_identity_t id;
    mec_pose_t pose;
    uint32_t counts[MEC_WHEELS];
    unsigned long sysid = 1u;
    unsigned long seed = 1u;
    double speedup = 1.0;
    double duration_s = 0.0;
    double noise = 0.0;
    double traction = 0.0;
    double t0;
    double pace_wall0 = 0.0;
    uint64_t pace_sim0 = 0u;
    int paced = 0;
    uint64_t ticks = 0u;
    uint64_t max_ticks;
    int i;
    mavlink_message_t rx_msg;
    mavlink_status_t rx_status;

    memset(&hc, 0, sizeof hc);
    hc.tcp_port = 5760u;
    for (i = 1; i < argc; ++i) {
        unsigned long v = 0u;
        const char *a = argv[i];
        const char *next = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (strcmp(a, "--lockstep") == 0) {
            speedup = 0.0;
            continue;
        }
        if (next == NULL) {
            return usage("missing value or unknown option", a);
        }
        ++i;
        if (strcmp(a, "--tcp") == 0 && parse_u(next, 65535u, &v) == 0) {
            hc.tcp_port = (uint16_t)v;
        } else if (strcmp(a, "--udp") == 0 && parse_u(next, 65535u, &v) == 0) {
            hc.udp_port = (uint16_t)v;
        } else if (strcmp(a, "--speedup") == 0 && parse_d(next, &speedup) == 0) {
        } else if (strcmp(a, "--duration") == 0 && parse_d(next, &duration_s) == 0) {
        } else if (strcmp(a, "--sysid") == 0 && parse_u(next, 255u, &sysid) == 0 && sysid >= 1u) {
        } else if (strcmp(a, "--noise") == 0 && parse_d(next, &noise) == 0) {
        } else if (strcmp(a, "--traction") == 0 && parse_d(next, &traction) == 0) {
        } else if (strcmp(a, "--seed") == 0 && parse_u(next, 0xFFFFFFFFul, &seed) == 0) {
        } else {
            return usage("bad option or value", a);
        }
    }
    if (hc.tcp_port == 0u && hc.udp_port == 0u) {
        return usage("no link: give --tcp or --udp a port", NULL);
    }

    mec_param_defaults(&params);
    plant_config_from_params(&params, &pc);
    pc.count_noise = noise;
    pc.seed = (uint64_t)seed;
    pc.traction_n = traction;
    if (plant_init(&g_plant, &pc) != PLANT_OK) {
        fprintf(stderr, "mecanum-sitl: the plant refused the robot parameters\n");
        return 1;
    }
    hc.period_us = (uint32_t)params.control_period_us;
    if (sitl_hal_init(&hc, &g_plant) != 0) {
        return 1;
    }
    if (mec_upload_init(&g_upload, &ucfg, g_buf0, g_buf1, UPLOAD_CAP, g_bits, UPLOAD_WORDS) != MEC_OK) {
        return 1;
    }
    memset(&pose, 0, sizeof pose);
    mec_hal_encoders_read(counts);
    if (mec_app_init(&g_app, &params, &pose, counts, &g_upload) != MEC_OK) {
        fprintf(stderr, "mecanum-sitl: the firmware refused the default parameters\n");
        return 1;
    }
    id.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    id.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    id.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    id.build_hash = (uint64_t)MEC_BUILD_HASH;
    (void)mec_app_mav_init(&g_mav, &g_app, &id, (uint8_t)sysid, 1u, (uint8_t)MAVLINK_COMM_1, send_msg, NULL);
    memset(&rx_status, 0, sizeof rx_status);

    (void)signal(SIGINT, on_signal);
    (void)signal(SIGTERM, on_signal);
    (void)signal(SIGPIPE, SIG_IGN);
    max_ticks = duration_s > 0.0 ? (uint64_t)(duration_s * 1e6 / (double)hc.period_us + 0.5) : 0u;
    printf("sitl: tcp %u udp %u speedup %g\n", (unsigned)hc.tcp_port, (unsigned)hc.udp_port, speedup);
    fflush(stdout);
    t0 = wall_s();
    while (!g_stop && (max_ticks == 0u || ticks < max_ticks)) {
        uint8_t buf[512];
        int32_t n;
        mec_ctl_output_t out;
        int32_t duty[MEC_WHEELS];
        int armed;
        /* Unpaced, the sockets are polled every POLL_UNPACED ticks: the system calls would
         * otherwise cost more than the tick and the plant together. */
        if (paced || ticks % POLL_UNPACED == 0u) {
            sitl_hal_poll_io();
        }
        while ((n = mec_hal_serial_read(buf, (uint32_t)sizeof buf)) > 0) {
            int32_t k;
            for (k = 0; k < n; ++k) {
                if (mavlink_parse_char(MAVLINK_COMM_0, buf[k], &rx_msg, &rx_status) == MAVLINK_FRAMING_OK) {
                    mec_app_mav_receive(&g_mav, &rx_msg);
                }
            }
        }
        mec_hal_encoders_read(counts);
        (void)mec_app_tick(&g_app, counts, &out);
        armed = g_app.mode != MEC_APP_DISARMED && g_app.mode != MEC_APP_ESTOP &&
                !(g_app.mode == MEC_APP_FAULT && g_app.ctl.mode != (int32_t)MEC_CTL_RUN);
        if (armed && !mec_hal_motors_armed()) {
            (void)mec_hal_motors_arm();
        } else if (!armed && mec_hal_motors_armed()) {
            mec_hal_motors_disarm();
        }
        for (i = 0; i < MEC_WHEELS; ++i) {
            duty[i] = (int32_t)(((int64_t)out.volt_q16[i] * MEC_HAL_DUTY_FULL) / (int64_t)g_app.ctl.geom.supply_q16);
        }
        (void)mec_hal_motors_set(duty);
        sitl_hal_advance();
        mec_app_mav_after_tick(&g_mav);
        ++ticks;
        {
            /* Lockstep runs a trajectory unpaced and everything else in real time, so that the
             * host's sessions (upload timeouts, the teleop watchdog) keep their wall-clock
             * meaning while the run itself goes as fast as the machine allows. */
            const int pace = speedup > 0.0 || g_app.mode != MEC_APP_RUNNING;
            if (pace) {
                double due;
                double ahead;
                if (!paced) {
                    pace_wall0 = wall_s();
                    pace_sim0 = mec_hal_time_us();
                }
                due = pace_wall0 + (double)(mec_hal_time_us() - pace_sim0) * 1e-6 / (speedup > 0.0 ? speedup : 1.0);
                ahead = due - wall_s();
                if (ahead > 0.0) {
                    struct timespec ts;
                    ts.tv_sec = (time_t)ahead;
                    ts.tv_nsec = (long)((ahead - (double)ts.tv_sec) * 1e9);
                    (void)nanosleep(&ts, NULL);
                }
            }
            paced = pace;
        }
    }
    {
        const double w = wall_s() - t0;
        const double sim = (double)mec_hal_time_us() * 1e-6;
        printf("sitl: ticks %llu sim_s %.3f wall_s %.3f rtf %.1f\n", (unsigned long long)ticks, sim, w,
               w > 0.0 ? sim / w : 0.0);
    }
    sitl_hal_close();
    return 0;
}
