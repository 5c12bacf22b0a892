/*
 * sitl_main.c - the robot as a Linux process: the firmware's core, application and protocol
 * (the same sources as the robot's image) against the double-precision plant, reached over
 * MAVLink on TCP and UDP as a robot is reached over its serial link.
 *
 *   mecanum-sitl [--tcp PORT] [--udp PORT] [--speedup X | --lockstep] [--duration S]
 *                [--sysid N] [--noise COUNTS] [--seed N] [--traction N] [--trailer L]
 *                [--param NAME=VALUE]... [--params FILE] [--flash FILE] [--flash-cut N]
 *                [--fault WHEN:KIND[:ARG[:ARG]]]...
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
 *   --trailer L   the plant pulls its passive trailer (plant.h) on a rod of L m hitched at G,
 *                 and prints "sitl: trailer theta_rad T hitch_rad H x_m X y_m Y" on exit
 *   --param NAME=VALUE  a robot (mec_params.h) or application (mec_app.h) parameter by name, in
 *                 its integer unit. The robot parameters describe the robot that is simulated:
 *                 the plant is built from them, and they are the firmware's parameters when the
 *                 flash holds none (a profile: `python -m mecanum.sitl.process --profile`)
 *   --params FILE lines "NAME VALUE" or "NAME=VALUE" ('#' starts a comment), as --param
 *   --flash FILE  the emulated flash (firmware/storage/ format, 2 x 16 KiB raw image, created
 *                 erased when missing): the firmware loads its parameters from it at start, as
 *                 the robot does, and saves them whenever they changed and the robot is DISARMED
 *   --flash-cut N power loss during flash operation N (erases and program calls from start):
 *                 the operation is left half done and the process exits with status 4
 *   --fault WHEN:KIND[:ARG...]  a plant fault at simulated time WHEN seconds (or run+S: S seconds
 *                 after the first START): encoder:W:COUNTS (wheel W's counter jumps),
 *                 stall:W (wheel W's driver output held at 0 V), sag:F (supply at F times nominal)
 *   --inject      accept MAVLink's COMMAND_LONG MAV_CMD_INJECT_FAILURE (see inject_failure);
 *                 without it the command is denied
 *   --can-slcan PORT  the CAN bus as slcan adapters on tcp:127.0.0.1:PORT (sitl_slcan.h; python-can
 *                 interface slcan, channel socket://127.0.0.1:PORT), the application behind it
 *                 (mec_app_can.h) beside MAVLink
 *   --can-if NAME the CAN bus on SocketCAN interface NAME (vcan0), where the platform has one
 *   --can-node N  the robot's CAN node id (default 1)
 *   --signing-key HEX  MAVLink 2 signing with this key (64 hex digits): the robot refuses
 *                 unsigned, wrongly signed and replayed messages that are not on the allow-list
 *                 and signs what it sends (mec_app_mav.h); its signing clock starts at the wall
 *                 clock. Without it the robot starts unkeyed (SETUP_SIGNING may provision a key)
 * On exit it prints one line: "sitl: ticks <n> sim_s <t> wall_s <w> rtf <sim/wall>".
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mec_app_can.h"
#include "mec_app_mav.h"
#include "mecanum/mec_params.h"
#include "mec_storage.h"
#include "plant_params.h"
#include "sitl_hal.h"
#include "sitl_slcan.h"

#ifndef MEC_FW_VERSION_MAJOR
#error "MEC_FW_VERSION_MAJOR, _MINOR, _PATCH and MEC_BUILD_HASH are set by the build"
#endif

enum {
    UPLOAD_CAP = 2049,
    UPLOAD_WORDS = (UPLOAD_CAP + 31) / 32,
    POLL_UNPACED = 10,
    STORED_VALUES = (int)MEC_APP_STORED_VALUES,
    MAX_FAULTS = 16
};

/* A scheduled plant fault. */
typedef struct sitl_fault {
    int kind;          /* FAULT_* */
    int after_run;     /* 1: at_s counts from the first START */
    double at_s;
    uint32_t wheel;
    double value;      /* counts (encoder), factor (sag) */
    int done;
} sitl_fault_t;
enum { FAULT_ENCODER = 1, FAULT_STALL = 2, FAULT_SAG = 3 };

static mec_traj_segment_t g_buf0[UPLOAD_CAP];
static mec_traj_segment_t g_buf1[UPLOAD_CAP];
static uint32_t g_bits[UPLOAD_WORDS];
static mec_upload_t g_upload;
static mec_traj_t g_check_traj;
static mec_app_t g_app;
static mec_app_mav_t g_mav;
/* CAN: the application behind it and the buses it is served on (either or both). */
static mec_app_can_t g_can;
static sitl_slcan_bus_t g_can_bus;
static sitl_socketcan_t g_socketcan;
static int g_can_on;
static plant_t g_plant;
static volatile sig_atomic_t g_stop;
static sitl_fault_t g_faults[MAX_FAULTS];
static int g_n_faults;
/* Parameter overrides of the command line: robot values (all of them, from the defaults) and the
 * application's, with a flag for each application value given. */
static mec_robot_params_t g_robot;
static int32_t g_app_override[MEC_APP_PARAM_COUNT];
static int g_app_given[MEC_APP_PARAM_COUNT];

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

static void can_send(void *ctx, const mec_can_frame_t *f)
{
    (void)ctx;
    (void)sitl_slcan_bus_send(&g_can_bus, f);
    if (g_socketcan.fd >= 0) {
        (void)sitl_socketcan_send(&g_socketcan, f);
    }
}

static void can_to_robot(void *ctx, const mec_can_frame_t *f)
{
    (void)ctx;
    mec_app_can_receive(&g_can, f);
    /* The MAVLink side's copy of the robot parameters follows what CAN set (mec_app_can.h). */
    g_mav.params = g_app.ctl.params;
    g_mav.geom = g_app.ctl.geom;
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

/* NAME=VALUE (or NAME and VALUE apart): a robot or application parameter. Returns 0 or -1 with
 * the reason on stderr. */
static int set_override(const char *name, const char *value)
{
    char nm[MEC_PARAM_NAME_MAX + 1];
    char *end = NULL;
    long v;
    uint32_t idx = 0u;
    const size_t len = strlen(name);
    if (len == 0u || len > (size_t)MEC_PARAM_NAME_MAX) {
        fprintf(stderr, "mecanum-sitl: parameter name '%s' must have 1 .. %d characters\n", name,
                (int)MEC_PARAM_NAME_MAX);
        return -1;
    }
    memcpy(nm, name, len + 1u);
    errno = 0;
    v = strtol(value, &end, 10);
    if (errno != 0 || end == value || *end != '\0' || v < (long)INT32_MIN || v > (long)INT32_MAX) {
        fprintf(stderr, "mecanum-sitl: parameter %s: value '%s' is not an int32\n", nm, value);
        return -1;
    }
    if (mec_param_find(nm, &idx) == MEC_OK) {
        const mec_param_desc_t *d = mec_param_info(idx);
        const int32_t iv = (int32_t)v;
        if (d == NULL || mec_param_check(idx, iv) != MEC_OK) {
            fprintf(stderr, "mecanum-sitl: parameter %s = %ld is outside its range [%ld, %ld]\n", nm, v,
                    d != NULL ? (long)d->min : 0L, d != NULL ? (long)d->max : 0L);
            return -1;
        }
        memcpy((uint8_t *)&g_robot + d->offset, &iv, sizeof iv);
        return 0;
    }
    if (mec_app_param_find(nm, &idx) == MEC_OK) {
        const mec_app_param_desc_t *d = &mec_app_param_table[idx];
        if (v < (long)d->min || v > (long)d->max) {
            fprintf(stderr, "mecanum-sitl: parameter %s = %ld is outside its range [%ld, %ld]\n", nm, v,
                    (long)d->min, (long)d->max);
            return -1;
        }
        g_app_override[idx] = (int32_t)v;
        g_app_given[idx] = 1;
        return 0;
    }
    fprintf(stderr, "mecanum-sitl: no parameter is named %s\n", nm);
    return -1;
}

static int param_arg(const char *arg)
{
    char buf[128];
    char *eq;
    if (strlen(arg) >= sizeof buf || (eq = strchr(strcpy(buf, arg), '=')) == NULL) {
        fprintf(stderr, "mecanum-sitl: --param wants NAME=VALUE, got '%s'\n", arg);
        return -1;
    }
    *eq = '\0';
    return set_override(buf, eq + 1);
}

static int params_file(const char *path)
{
    char line[256];
    int lineno = 0;
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "mecanum-sitl: cannot read the parameter file %s: %s\n", path, strerror(errno));
        return -1;
    }
    while (fgets(line, (int)sizeof line, f) != NULL) {
        char *name;
        char *value;
        char *extra;
        char *hash = strchr(line, '#');
        ++lineno;
        if (hash != NULL) {
            *hash = '\0';
        }
        for (hash = line; *hash != '\0'; ++hash) {
            if (*hash == '=') {
                *hash = ' ';
            }
        }
        name = strtok(line, " \t\r\n");
        if (name == NULL) {
            continue;
        }
        value = strtok(NULL, " \t\r\n");
        extra = strtok(NULL, " \t\r\n");
        if (value == NULL || extra != NULL || set_override(name, value) != 0) {
            fprintf(stderr, "mecanum-sitl: %s:%d: expected NAME VALUE\n", path, lineno);
            (void)fclose(f);
            return -1;
        }
    }
    (void)fclose(f);
    return 0;
}

/* WHEN:KIND[:ARG[:ARG]] -> g_faults. Returns 0 or -1 with the reason on stderr. */
static int fault_arg(const char *arg)
{
    char buf[128];
    char *tok[4] = {NULL, NULL, NULL, NULL};
    char *save = NULL;
    char *end = NULL;
    int n = 0;
    sitl_fault_t f;
    const char *when;
    memset(&f, 0, sizeof f);
    if (g_n_faults >= MAX_FAULTS || strlen(arg) >= sizeof buf) {
        fprintf(stderr, "mecanum-sitl: --fault: at most %d faults of at most %d characters\n", MAX_FAULTS,
                (int)sizeof buf - 1);
        return -1;
    }
    strcpy(buf, arg);
    for (char *t = strtok_r(buf, ":", &save); t != NULL && n < 4; t = strtok_r(NULL, ":", &save)) {
        tok[n++] = t;
    }
    when = tok[0];
    if (n < 2 || strtok_r(NULL, ":", &save) != NULL) {
        goto bad;
    }
    if (strncmp(when, "run+", 4) == 0) {
        f.after_run = 1;
        when += 4;
    }
    if (parse_d(when, &f.at_s) != 0) {
        goto bad;
    }
    if (strcmp(tok[1], "encoder") == 0 && n == 4) {
        unsigned long w = 0u;
        long counts;
        errno = 0;
        counts = strtol(tok[3], &end, 10);
        if (parse_u(tok[2], 4u, &w) != 0 || w < 1u || errno != 0 || *end != '\0' || end == tok[3] ||
            counts < -1000000000L || counts > 1000000000L) {
            goto bad;
        }
        f.kind = FAULT_ENCODER;
        f.wheel = (uint32_t)w - 1u;
        f.value = (double)counts;
    } else if (strcmp(tok[1], "stall") == 0 && n == 3) {
        unsigned long w = 0u;
        if (parse_u(tok[2], 4u, &w) != 0 || w < 1u) {
            goto bad;
        }
        f.kind = FAULT_STALL;
        f.wheel = (uint32_t)w - 1u;
    } else if (strcmp(tok[1], "sag") == 0 && n == 3) {
        if (parse_d(tok[2], &f.value) != 0 || f.value > 1.0) {
            goto bad;
        }
        f.kind = FAULT_SAG;
    } else {
        goto bad;
    }
    g_faults[g_n_faults++] = f;
    return 0;
bad:
    fprintf(stderr, "mecanum-sitl: --fault wants WHEN:encoder:WHEEL:COUNTS, WHEN:stall:WHEEL or WHEN:sag:FACTOR "
                    "(WHEN seconds or run+seconds, WHEEL 1..4, FACTOR 0..1), got '%s'\n", arg);
    return -1;
}

static void apply_faults(double sim_s, double run_start_s)
{
    int k;
    for (k = 0; k < g_n_faults; ++k) {
        sitl_fault_t *f = &g_faults[k];
        const double at = f->after_run ? run_start_s + f->at_s : f->at_s;
        if (f->done || (f->after_run && run_start_s < 0.0) || sim_s < at) {
            continue;
        }
        f->done = 1;
        if (f->kind == FAULT_ENCODER) {
            (void)sitl_hal_fault_encoder_jump(f->wheel, (int32_t)f->value);
        } else if (f->kind == FAULT_STALL) {
            (void)sitl_hal_fault_motor_stall(f->wheel, 1);
        } else {
            (void)sitl_hal_fault_supply_scale(f->value);
        }
    }
}

static const char *storage_word(mec_status_t st)
{
    switch (st) {
    case MEC_OK:
        return "ok";
    case MEC_ERR_STORE_BLANK:
        return "blank";
    case MEC_ERR_STORE_CORRUPT:
        return "corrupt";
    case MEC_ERR_STORE_PARAMS:
        return "refused";
    default:
        return "error";
    }
}

/*
 * MAV_CMD_INJECT_FAILURE (common.xml), SITL only: param1 the unit, param2 the type, param3 the
 * wheel (1 .. 4, 0: all), param4 the value.
 *   FAILURE_UNIT_SYSTEM_MOTOR   FAILURE_TYPE_OFF: the motor stalls (driver output 0 V);
 *                               FAILURE_TYPE_OK: released; FAILURE_TYPE_GARBAGE: its encoder
 *                               jumps by param4 counts
 *   FAILURE_UNIT_SYSTEM_BATTERY FAILURE_TYPE_WRONG: the supply at param4 (0 .. 1) times nominal;
 *                               FAILURE_TYPE_OK: nominal again
 * Returns the MAV_RESULT of the COMMAND_ACK.
 */
static uint8_t inject_failure(const mavlink_command_long_t *c)
{
    const int unit = (int)c->param1;
    const int type = (int)c->param2;
    const int inst = (int)c->param3;
    const float v = c->param4;
    uint32_t w;
    if (unit == (int)FAILURE_UNIT_SYSTEM_BATTERY) {
        if (type == (int)FAILURE_TYPE_OK) {
            (void)sitl_hal_fault_supply_scale(1.0);
            return (uint8_t)MAV_RESULT_ACCEPTED;
        }
        if (type == (int)FAILURE_TYPE_WRONG) {
            return sitl_hal_fault_supply_scale((double)v) == 0 ? (uint8_t)MAV_RESULT_ACCEPTED
                                                               : (uint8_t)MAV_RESULT_DENIED;
        }
        return (uint8_t)MAV_RESULT_UNSUPPORTED;
    }
    if (unit != (int)FAILURE_UNIT_SYSTEM_MOTOR) {
        return (uint8_t)MAV_RESULT_UNSUPPORTED;
    }
    if (inst < 0 || inst > 4 || (type == (int)FAILURE_TYPE_GARBAGE && !(v >= -1e9f && v <= 1e9f))) {
        return (uint8_t)MAV_RESULT_DENIED;
    }
    if (type != (int)FAILURE_TYPE_OK && type != (int)FAILURE_TYPE_OFF && type != (int)FAILURE_TYPE_GARBAGE) {
        return (uint8_t)MAV_RESULT_UNSUPPORTED;
    }
    for (w = 0u; w < 4u; ++w) {
        if (inst != 0 && (uint32_t)(inst - 1) != w) {
            continue;
        }
        if (type == (int)FAILURE_TYPE_GARBAGE) {
            (void)sitl_hal_fault_encoder_jump(w, (int32_t)v);
        } else {
            (void)sitl_hal_fault_motor_stall(w, type == (int)FAILURE_TYPE_OFF);
        }
    }
    return (uint8_t)MAV_RESULT_ACCEPTED;
}

/* 1 when msg was MAV_CMD_INJECT_FAILURE for this robot (answered here), else 0. */
static int handle_injection(const mavlink_message_t *msg, uint8_t sysid, int enabled)
{
    mavlink_command_long_t c;
    mavlink_message_t ack;
    uint8_t result;
    if (msg->msgid != MAVLINK_MSG_ID_COMMAND_LONG) {
        return 0;
    }
    mavlink_msg_command_long_decode(msg, &c);
    if (c.command != (uint16_t)MAV_CMD_INJECT_FAILURE || (c.target_system != sysid && c.target_system != 0u)) {
        return 0;
    }
    result = enabled ? inject_failure(&c) : (uint8_t)MAV_RESULT_DENIED;
    (void)mavlink_msg_command_ack_pack_chan(sysid, 1u, (uint8_t)MAVLINK_COMM_1, &ack, c.command, result, 0u, 0,
                                            msg->sysid, msg->compid);
    send_msg(NULL, &ack);
    return 1;
}

/* 64 hex digits -> 32 bytes. Returns 0, or -1 for anything else. */
static int parse_key(const char *hex, uint8_t key[32])
{
    size_t k;
    if (strlen(hex) != 64u) {
        return -1;
    }
    for (k = 0u; k < 64u; ++k) {
        const char c = hex[k];
        const int d = (c >= '0' && c <= '9') ? c - '0'
                      : (c >= 'a' && c <= 'f') ? c - 'a' + 10
                      : (c >= 'A' && c <= 'F') ? c - 'A' + 10 : -1;
        if (d < 0) {
            return -1;
        }
        key[k / 2u] = (uint8_t)((k % 2u == 0u) ? (d << 4) : (key[k / 2u] | d));
    }
    return 0;
}

static int usage(const char *why, const char *arg)
{
    fprintf(stderr, "mecanum-sitl: %s%s%s\n", why, arg != NULL ? ": " : "", arg != NULL ? arg : "");
    fprintf(stderr, "usage: mecanum-sitl [--tcp PORT] [--udp PORT] [--speedup X | --lockstep] "
                    "[--duration S] [--sysid N] [--noise COUNTS] [--seed N] [--traction N] [--trailer L] "
                    "[--param NAME=VALUE]... [--params FILE] [--flash FILE] [--flash-cut N] "
                    "[--fault WHEN:KIND[:ARG...]]... [--inject] [--can-slcan PORT] [--can-if NAME] [--can-node N] "
                    "[--signing-key HEX]\n");
    return 2;
}

int main(int argc, char **argv)
{
    sitl_hal_config_t hc;
    const mec_upload_config_t ucfg = {2000u, 16u, check_segments, NULL};
    mec_robot_params_t params;
    static mec_geom_t geom; /* about 1 kB: the check of the command line's robot */
    plant_config_t pc;
    mec_link_identity_t id;
    mec_pose_t pose;
    uint32_t counts[MEC_WHEELS];
    unsigned long sysid = 1u;
    unsigned long seed = 1u;
    unsigned long flash_cut = 0u;
    const char *flash_path = NULL;
    mec_status_t storage_st = MEC_ERR_STORE_BLANK;
    mec_storage_info_t sinfo;
    int32_t saved[STORED_VALUES];
    int32_t now_vals[STORED_VALUES];
    double run_start_s = -1.0;
    double speedup = 1.0;
    double duration_s = 0.0;
    double noise = 0.0;
    double traction = 0.0;
    double trailer_m = 0.0;
    double t0;
    double pace_wall0 = 0.0;
    uint64_t pace_sim0 = 0u;
    int paced = 0;
    int inject = 0;
    uint64_t ticks = 0u;
    uint64_t max_ticks;
    int i;
    mavlink_message_t rx_msg;
    unsigned long can_slcan_port = 0u;
    unsigned long can_node = 1u;
    const char *can_if = NULL;
    uint8_t sign_key[32];
    int signing = 0;

    memset(&hc, 0, sizeof hc);
    memset(&sinfo, 0, sizeof sinfo);
    hc.tcp_port = 5760u;
    mec_param_defaults(&g_robot);
    for (i = 1; i < argc; ++i) {
        unsigned long v = 0u;
        const char *a = argv[i];
        const char *next = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (strcmp(a, "--lockstep") == 0) {
            speedup = 0.0;
            continue;
        }
        if (strcmp(a, "--inject") == 0) {
            inject = 1;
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
        } else if (strcmp(a, "--trailer") == 0 && parse_d(next, &trailer_m) == 0 && trailer_m > 0.0) {
        } else if (strcmp(a, "--seed") == 0 && parse_u(next, 0xFFFFFFFFul, &seed) == 0) {
        } else if (strcmp(a, "--flash") == 0 && next[0] != '\0') {
            flash_path = next;
        } else if (strcmp(a, "--flash-cut") == 0 && parse_u(next, 0xFFFFFFFFul, &flash_cut) == 0) {
        } else if (strcmp(a, "--can-slcan") == 0 && parse_u(next, 65535u, &can_slcan_port) == 0 &&
                   can_slcan_port >= 1u) {
        } else if (strcmp(a, "--can-if") == 0 && next[0] != '\0') {
            can_if = next;
        } else if (strcmp(a, "--can-node") == 0 && parse_u(next, 127u, &can_node) == 0 && can_node >= 1u) {
        } else if (strcmp(a, "--signing-key") == 0) {
            if (parse_key(next, sign_key) != 0) {
                return usage("--signing-key wants 64 hex digits", NULL);
            }
            signing = 1;
        } else if (strcmp(a, "--param") == 0) {
            if (param_arg(next) != 0) {
                return usage("bad parameter", next);
            }
        } else if (strcmp(a, "--params") == 0) {
            if (params_file(next) != 0) {
                return usage("bad parameter file", next);
            }
        } else if (strcmp(a, "--fault") == 0) {
            if (fault_arg(next) != 0) {
                return usage("bad fault", next);
            }
        } else {
            return usage("bad option or value", a);
        }
    }
    if (hc.tcp_port == 0u && hc.udp_port == 0u && can_slcan_port == 0u && can_if == NULL) {
        return usage("no link: give --tcp, --udp, --can-slcan or --can-if", NULL);
    }
    if (flash_cut != 0u && flash_path == NULL) {
        return usage("--flash-cut needs --flash FILE", NULL);
    }
    {
        const mec_status_t gst = mec_geom_compute(&g_robot, &geom);
        if (gst != MEC_OK) {
            fprintf(stderr, "mecanum-sitl: the robot of the parameters is refused (status %ld)\n", (long)gst);
            return 2;
        }
    }

    /* The plant is the robot of the command line, whatever its firmware has stored. */
    plant_config_from_params(&g_robot, &pc);
    pc.count_noise = noise;
    pc.seed = (uint64_t)seed;
    pc.traction_n = traction;
    pc.trailer_enable = trailer_m > 0.0 ? 1u : 0u;
    pc.trailer_length_m = trailer_m;
    if (plant_init(&g_plant, &pc) != PLANT_OK) {
        fprintf(stderr, "mecanum-sitl: the plant refused the robot parameters\n");
        return 1;
    }
    hc.period_us = (uint32_t)g_robot.control_period_us;
    if (sitl_hal_init(&hc, &g_plant) != 0) {
        return 1;
    }
    if (flash_path != NULL && sitl_hal_flash_open(flash_path) != 0) {
        return 1;
    }
    sitl_hal_flash_cut_at((uint64_t)flash_cut);

    /* The firmware's parameters: the stored ones, as the robot boots, else the command line's.
     * The counter width and the tick period are facts of the board (as on the robot). */
    params = g_robot;
    if (flash_path != NULL) {
        mec_robot_params_t stored;
        storage_st = mec_storage_load_params(&stored, &sinfo);
        if (storage_st == MEC_OK) {
            params = stored;
            params.encoder_bits = g_robot.encoder_bits;
            params.control_period_us = g_robot.control_period_us;
            if (mec_geom_compute(&params, &geom) != MEC_OK) {
                params = g_robot;
                storage_st = MEC_ERR_STORE_PARAMS;
            }
        }
    }
    if (mec_upload_init(&g_upload, &ucfg, g_buf0, g_buf1, UPLOAD_CAP, g_bits, UPLOAD_WORDS) != MEC_OK) {
        return 1;
    }
    memset(&pose, 0, sizeof pose);
    mec_hal_encoders_read(counts);
    if (mec_app_init(&g_app, &params, &pose, counts, &g_upload) != MEC_OK) {
        fprintf(stderr, "mecanum-sitl: the firmware refused the parameters\n");
        return 1;
    }
    for (i = 0; i < (int)MEC_APP_PARAM_COUNT; ++i) {
        if (g_app_given[i] && mec_app_param_set(&g_app, (uint32_t)i, g_app_override[i]) != MEC_OK) {
            fprintf(stderr, "mecanum-sitl: the application refused %s = %ld\n", mec_app_param_table[i].name,
                    (long)g_app_override[i]);
            return 2;
        }
    }
    if (storage_st == MEC_OK) {
        /* The application's values follow the robot's in the same record. */
        int32_t defaults[STORED_VALUES];
        int32_t vals[STORED_VALUES];
        mec_app_stored_values(&g_app, defaults);
        if (mec_storage_load(vals, defaults, (uint32_t)STORED_VALUES, NULL) == MEC_OK) {
            mec_app_apply_stored(&g_app, vals); /* a value the table refuses keeps the default */
        }
    }
    mec_app_stored_values(&g_app, saved);
    id.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    id.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    id.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    id.board_id = (uint8_t)MEC_BOARD_SITL;
    id.build_hash = (uint64_t)MEC_BUILD_HASH;
    (void)mec_app_mav_init(&g_mav, &g_app, &id, (uint8_t)sysid, 1u, (uint8_t)MAVLINK_COMM_1, send_msg, NULL);
    {
        /* MAVLink's signing clock: 10 us units since 2015-01-01 00:00 UTC */
        struct timespec now;
        uint64_t t_10us = 0u;
        if (clock_gettime(CLOCK_REALTIME, &now) == 0 && now.tv_sec > 1420070400) {
            t_10us = (uint64_t)(now.tv_sec - 1420070400) * 100000u + (uint64_t)(now.tv_nsec / 10000);
        }
        (void)mec_app_mav_signing_init(&g_mav, signing ? sign_key : NULL, t_10us);
    }
    g_socketcan.fd = -1;
    g_can_bus.listen_fd = -1;
    if (can_slcan_port != 0u || can_if != NULL) {
        g_can_on = 1;
        (void)mec_app_can_init(&g_can, &g_app, &id, (uint8_t)can_node, can_send, NULL);
        if (can_slcan_port != 0u &&
            sitl_slcan_bus_open(&g_can_bus, (uint16_t)can_slcan_port, can_to_robot, NULL) != SITL_CAN_OK) {
            fprintf(stderr, "mecanum-sitl: --can-slcan: cannot listen on tcp:127.0.0.1:%lu: %s\n", can_slcan_port,
                    strerror(errno));
            return 1;
        }
        if (can_if != NULL) {
            const int cst = sitl_socketcan_open(&g_socketcan, can_if);
            if (cst != SITL_CAN_OK) {
                fprintf(stderr, "mecanum-sitl: --can-if: %s: %s\n", can_if,
                        cst == SITL_CAN_ERR_ABSENT ? "no such CAN interface (SocketCAN absent, or no vcan module)"
                                                   : (cst == SITL_CAN_ERR_ARG ? "bad interface name" : strerror(errno)));
                return 2;
            }
        }
    }

    (void)signal(SIGINT, on_signal);
    (void)signal(SIGTERM, on_signal);
    (void)signal(SIGPIPE, SIG_IGN);
    max_ticks = duration_s > 0.0 ? (uint64_t)(duration_s * 1e6 / (double)hc.period_us + 0.5) : 0u;
    printf("sitl: tcp %u udp %u speedup %g storage %s seq %lu\n", (unsigned)hc.tcp_port, (unsigned)hc.udp_port,
           speedup, flash_path != NULL ? storage_word(storage_st) : "none", (unsigned long)sinfo.seq);
    if (g_can_on) {
        printf("sitl: can slcan %lu socketcan %s node %lu\n", can_slcan_port, can_if != NULL ? can_if : "-", can_node);
    }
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
            if (g_can_on) {
                sitl_slcan_bus_poll(&g_can_bus);
                sitl_socketcan_poll(&g_socketcan, can_to_robot, NULL);
            }
        }
        while ((n = mec_hal_serial_read(buf, (uint32_t)sizeof buf)) > 0) {
            int32_t k;
            for (k = 0; k < n; ++k) {
                if (mec_app_mav_accept(&g_mav, mavlink_parse_char(MAVLINK_COMM_0, buf[k], &rx_msg, NULL), &rx_msg) == 1 &&
                    !handle_injection(&rx_msg, (uint8_t)sysid, inject)) {
                    mec_app_mav_receive(&g_mav, &rx_msg);
                }
            }
        }
        if (flash_path != NULL && g_app.mode == MEC_APP_DISARMED) {
            /* Parameters are saved at rest with the motors off (an erase stalls the robot's CPU),
             * whenever they differ from the stored ones. A failed save is not retried until the
             * parameters change again. */
            mec_app_stored_values(&g_app, now_vals);
            if (memcmp(now_vals, saved, sizeof saved) != 0) {
                const mec_status_t sst = mec_storage_save(now_vals, (uint32_t)STORED_VALUES);
                if (sst != MEC_OK) {
                    fprintf(stderr, "mecanum-sitl: parameter save failed (status %ld)\n", (long)sst);
                }
                memcpy(saved, now_vals, sizeof saved);
            }
        }
        if (run_start_s < 0.0 && g_app.mode == MEC_APP_RUNNING) {
            run_start_s = (double)mec_hal_time_us() * 1e-6;
        }
        if (g_n_faults > 0) {
            apply_faults((double)mec_hal_time_us() * 1e-6, run_start_s);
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
        if (g_can_on) {
            mec_app_can_after_tick(&g_can, 0); /* before MAVLink's, which consumes (mec_app_can.h) */
        }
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
    if (pc.trailer_enable != 0u) {
        double th;
        double hitch;
        double c[2];
        (void)plant_trailer_state(&g_plant, &th, &hitch, c);
        printf("sitl: trailer theta_rad %.12f hitch_rad %.12f x_m %.12f y_m %.12f\n", th, hitch, c[0], c[1]);
    }
    sitl_slcan_bus_close(&g_can_bus);
    sitl_socketcan_close(&g_socketcan);
    sitl_hal_close();
    return 0;
}
