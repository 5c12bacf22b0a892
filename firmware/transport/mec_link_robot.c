/*
 * mec_link_robot.c - the robot's side of an upload, over stdin/stdout, for host-side tests and
 * the upload benchmark: the core's session (mec_upload.c) behind the MAVLink and CAN adapters.
 *
 * Input lines, each answered by zero or more lines and then a line "."; node id 1 on CAN,
 * system 1 / component 1 on MAVLink:
 *   M <hex>        bytes of a MAVLink 2 stream (any number of frames) -> "M <hex>" per reply
 *   C <id> <hex>   one CAN frame (hex identifier with node id) -> "C <id> <hex>" per reply
 *   T <ms>         the clock jumps to ms; session timeouts are polled -> replies as above
 *   Q <traj_id>    takes the READY trajectory and releases it again ->
 *                  "Q <status> <segment count> <crc32 of its records>"
 *   (MEC_PARAM_GET / MEC_PARAM_SET and MAVLink's PARAM_* work on the default parameters of
 *   mec_params.h; a streamed parameter list is sent in full after the request;
 *   MEC_COMMAND with MEC_CMD_IDENTIFY is answered with MEC_IDENTITY and MEC_BUILD_ID; the
 *   version and build hash come from MEC_FW_VERSION_MAJOR/_MINOR/_PATCH and MEC_BUILD_HASH,
 *   set by transport.mk)
 *   With a key (mec_link_robot <64 hex digits>), MAVLink 2 signing is on: the robot signs its
 *   replies and refuses unsigned (except mec_link_mav_accept_unsigned's list), wrongly signed
 *   and replayed messages, answering each with MEC_EVENT (REFUSED, MEC_ERROR_PROTO_SIGNATURE).
 *   S              "S <begins> <superseded> <records> <duplicates> <refused> <accepted>
 *                  <rejected> <timeouts> <can_dropped>"
 * Replies are sent on the transport the request came from. A complete, CRC-verified
 * trajectory is accepted only if mec_traj_load accepts every segment (the session's check
 * hook), as on the robot.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mec_hexline.h"
#include "mec_link.h"
#include "mecanum_can.h"

#ifndef MEC_FW_VERSION_MAJOR
#error "MEC_FW_VERSION_MAJOR, _MINOR, _PATCH and MEC_BUILD_HASH are set by the build"
#endif

enum { CAPACITY = 2049, WORDS = (CAPACITY + 31) / 32, LINE_CHARS = 8192 };

static mec_traj_segment_t buf0[CAPACITY];
static mec_traj_segment_t buf1[CAPACITY];
static uint32_t bits[WORDS];
static mec_upload_t upload;
static mec_link_mav_t mav;
static mec_link_can_t can;
static uint32_t now_ms;
static mec_traj_t check_traj;
static mec_robot_params_t params;
static mec_geom_t geom;
static mec_link_params_t link_params = {&params, &geom};
static mavlink_signing_t sign_rx;
static mavlink_signing_t sign_tx;
static mavlink_signing_streams_t sign_streams;
static int last_transport; /* 0 MAVLink, 1 CAN: where timeout replies go */

static void send_mav(const mavlink_message_t *m)
{
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    const uint16_t n = mavlink_msg_to_send_buffer(b, m);
    printf("M ");
    mec_hexline_print(b, n);
    printf("\n");
}

static void send_can(const mec_can_frame_t *f)
{
    printf("C %lx ", (unsigned long)f->id);
    mec_hexline_print(f->data, f->len);
    printf("\n");
}

static void on_mavlink(const char *hex)
{
    static uint8_t bytes[LINE_CHARS / 2];
    const int n = mec_hexline_parse(hex, bytes, sizeof bytes);
    int i;
    last_transport = 0;
    for (i = 0; i < n; ++i) {
        static mavlink_message_t in;
        mavlink_status_t st;
        const uint8_t framing = mavlink_frame_char(MAVLINK_COMM_0, bytes[i], &in, &st);
        if (framing == MAVLINK_FRAMING_BAD_SIGNATURE) {
            mavlink_message_t out;
            if (sign_rx.timestamp > sign_tx.timestamp) {
                sign_tx.timestamp = sign_rx.timestamp;
            }
            mec_link_mav_refused(&mav, in.msgid, MEC_ERR_PROTO_SIGNATURE, &out);
            send_mav(&out);
        } else if (framing == MAVLINK_FRAMING_OK) {
            /* A robot without a real-time clock signs with the newest timestamp it has seen,
             * so its replies are never older than the host's own clock. */
            if (sign_rx.timestamp > sign_tx.timestamp) {
                sign_tx.timestamp = sign_rx.timestamp;
            }
            mavlink_message_t out;
            if (mec_link_mav_handle(&mav, now_ms, &in, &out) == 1) {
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
    }
}

static void on_can(const char *args)
{
    char *end = NULL;
    mec_can_frame_t in;
    mec_can_frame_t out;
    int n;
    last_transport = 1;
    in.id = (uint32_t)strtoul(args, &end, 16);
    if (end == args || end[0] != ' ') {
        return;
    }
    n = mec_hexline_parse(end + 1, in.data, sizeof in.data);
    if (n < 0) {
        return;
    }
    in.len = (uint8_t)n;
    if (mec_link_can_handle(&can, now_ms, &in, &out) == 1) {
        send_can(&out);
        if ((out.id & ~(uint32_t)MEC_CAN_NODE_MASK) == (uint32_t)MECANUM_CAN_MEC_IDENTITY_FRAME_ID) {
            mec_link_can_build_id(&can, &out);
            send_can(&out);
        }
    }
}

static void on_time(const char *arg)
{
    mec_upload_reply_t r;
    now_ms = (uint32_t)strtoul(arg, NULL, 10);
    (void)mec_upload_poll(&upload, now_ms, &r);
    if (last_transport == 0) {
        mavlink_message_t out;
        if (mec_link_mav_reply(&mav, &r, &out) == 1) {
            send_mav(&out);
        }
    } else {
        mec_can_frame_t out;
        if (mec_link_can_reply(&can, &r, &out) == 1) {
            send_can(&out);
        }
    }
}

static void on_query(const char *arg)
{
    const mec_traj_point_t *start = NULL;
    const mec_traj_segment_t *segs = NULL;
    uint32_t count = 0u;
    uint32_t crc = 0u;
    const uint16_t id = (uint16_t)strtoul(arg, NULL, 10);
    const mec_status_t st = mec_upload_take(&upload, id, &start, &segs, &count);
    if (st == MEC_OK) {
        uint8_t w[MEC_UPLOAD_RECORD_BYTES];
        uint32_t i;
        /* The start record is rebuilt from the start state: duration 0 by the session rules. */
        mec_traj_segment_t first;
        first.duration_us = 0u;
        first.end = *start;
        mec_upload_record_to_wire(&first, w);
        crc = mec_upload_crc32(crc, w, (uint32_t)sizeof w);
        for (i = 0u; i < count; ++i) {
            mec_upload_record_to_wire(&segs[i], w);
            crc = mec_upload_crc32(crc, w, (uint32_t)sizeof w);
        }
        (void)mec_upload_release(&upload, id);
    }
    printf("Q %ld %lu %08lx\n", (long)st, (unsigned long)count, (unsigned long)crc);
}

static mec_status_t check_segments(void *ctx, const mec_traj_point_t *start,
                                   const mec_traj_segment_t *segs, uint32_t count,
                                   uint32_t *bad_index)
{
    (void)ctx;
    return mec_traj_load(&check_traj, start, segs, count, bad_index);
}

static int setup_signing(const char *hex)
{
    if (mec_hexline_parse(hex, sign_rx.secret_key, sizeof sign_rx.secret_key) != 32) {
        return -1;
    }
    memcpy(sign_tx.secret_key, sign_rx.secret_key, sizeof sign_tx.secret_key);
    sign_rx.accept_unsigned_callback = mec_link_mav_accept_unsigned;
    sign_tx.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    sign_tx.link_id = 0u;
    mavlink_get_channel_status(MAVLINK_COMM_0)->signing = &sign_rx;
    mavlink_get_channel_status(MAVLINK_COMM_0)->signing_streams = &sign_streams;
    mavlink_get_channel_status(MAVLINK_COMM_1)->signing = &sign_tx;
    return 0;
}

int main(int argc, char **argv)
{
    static char line[LINE_CHARS];
    const mec_upload_config_t cfg = {2000u, 16u, check_segments, NULL};
    if (mec_upload_init(&upload, &cfg, buf0, buf1, CAPACITY, bits, WORDS) != MEC_OK) {
        return 1;
    }
    if (argc > 1 && setup_signing(argv[1]) != 0) {
        fprintf(stderr, "mec_link_robot: the key must be 64 hex digits\n");
        return 1;
    }
    mec_param_defaults(&params);
    if (mec_geom_compute(&params, &geom) != MEC_OK) {
        return 1;
    }
    mav.upload = &upload;
    mav.params = &link_params;
    mav.identity.version_major = (uint8_t)MEC_FW_VERSION_MAJOR;
    mav.identity.version_minor = (uint8_t)MEC_FW_VERSION_MINOR;
    mav.identity.version_patch = (uint8_t)MEC_FW_VERSION_PATCH;
    mav.identity.board_id = (uint8_t)MEC_BOARD_SITL; /* a host program, like SITL */
    mav.identity.build_hash = (uint64_t)MEC_BUILD_HASH;
    mav.system_id = 1u;
    mav.component_id = 1u;
    mav.chan = (uint8_t)MAVLINK_COMM_1;
    memset(&can, 0, sizeof can);
    can.upload = &upload;
    can.params = &link_params;
    can.identity = mav.identity;
    can.node_id = 1u;
    while (fgets(line, (int)sizeof line, stdin) != NULL) {
        if (line[0] == 'M' && line[1] == ' ') {
            on_mavlink(&line[2]);
        } else if (line[0] == 'C' && line[1] == ' ') {
            on_can(&line[2]);
        } else if (line[0] == 'T' && line[1] == ' ') {
            on_time(&line[2]);
        } else if (line[0] == 'Q' && line[1] == ' ') {
            on_query(&line[2]);
        } else if (line[0] == 'S') {
            const mec_upload_stats_t *s = mec_upload_stats(&upload);
            printf("S %lu %lu %lu %lu %lu %lu %lu %lu %lu\n", (unsigned long)s->begins,
                   (unsigned long)s->superseded, (unsigned long)s->records,
                   (unsigned long)s->duplicates, (unsigned long)s->refused,
                   (unsigned long)s->accepted, (unsigned long)s->rejected,
                   (unsigned long)s->timeouts, (unsigned long)can.dropped_records);
        } else {
            return 2;
        }
        printf(".\n");
        fflush(stdout);
    }
    return 0;
}
