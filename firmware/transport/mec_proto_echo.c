/*
 * mec_proto_echo.c - the firmware side of the cross-language protocol tests.
 *
 * Reads commands from stdin, one per line, and answers one line each on stdout:
 *   M <hex>              a MAVLink 2 frame: parsed, decoded with the generated struct of its
 *                        message, encoded again -> "M <hex>", or "E <reason> <detail>"
 *   C <id> <hex>         a CAN frame (identifier with node id, hex): unpacked and packed again
 *                        with the generated CAN code -> "C <id> <hex> <in_range>", or "E ..."
 *   L                    layout of mec_traj_segment_t and of the MAVLink segment struct:
 *                        "L <struct> <field> <offset> <size>" lines, then "L end"
 *   H                    "H <MEC_PROTOCOL_HASH32> <sha256>" from the generated header
 *   F <int32>            "F <hex bits>": mec_f32_from_i32
 *   I <hex bits>         "I <int32>" or "I E <status>": mec_i32_from_f32
 *   K <hex>              "K <crc32>": the core's mec_upload_crc32 over the bytes
 *   W <hex>              one 40-byte record through mec_upload_record_from_wire and back:
 *                        "W <duration_us> <x_um> ... <alpha_urad_s2> <hex>"
 * Exit status 0 at end of input; 2 for a malformed command line (after an "E syntax" line).
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mec_dispatch.h"
#include "mec_f32.h"
#include "mec_hexline.h"
#include "mec_protocol_hash.h"
#include "mecanum/mec_traj.h"
#include "mecanum/mec_upload.h"

enum { LINE_MAX_CHARS = 2048, FRAME_MAX_BYTES = 300 };

static void do_mavlink(const char *hex)
{
    uint8_t bytes[FRAME_MAX_BYTES];
    const int n = mec_hexline_parse(hex, bytes, sizeof bytes);
    mavlink_message_t in;
    mavlink_message_t out;
    mavlink_status_t status;
    int i;
    int got = 0;
    if (n <= 0) {
        printf("E syntax hex\n");
        return;
    }
    memset(&in, 0, sizeof in);
    memset(&status, 0, sizeof status);
    mavlink_reset_channel_status(MAVLINK_COMM_0);
    for (i = 0; i < n && got == 0; ++i) {
        const uint8_t r = mavlink_frame_char(MAVLINK_COMM_0, bytes[i], &in, &status);
        if (r == MAVLINK_FRAMING_BAD_CRC) {
            printf("E crc %u\n", (unsigned)in.msgid);
            return;
        }
        if (r == MAVLINK_FRAMING_OK) {
            got = 1;
        }
    }
    if (got == 0) {
        printf("E incomplete %d\n", n);
        return;
    }
    memset(&out, 0, sizeof out);
    if (mec_dispatch_mavlink_echo(&in, &out, (uint8_t)MAVLINK_COMM_1) != 0) {
        printf("E unknown %u\n", (unsigned)in.msgid);
        return;
    }
    {
        uint8_t buf[MAVLINK_MAX_PACKET_LEN];
        const uint16_t len = mavlink_msg_to_send_buffer(buf, &out);
        printf("M ");
        mec_hexline_print(buf, len);
        printf("\n");
    }
}

static void do_can(const char *args)
{
    unsigned long id = 0ul;
    uint8_t data[64];
    uint8_t out[8];
    int n;
    int in_range = 0;
    int len;
    char *end = NULL;
    id = strtoul(args, &end, 16);
    if (end == args || end[0] != ' ') {
        printf("E syntax id\n");
        return;
    }
    n = mec_hexline_parse(end + 1, data, sizeof data);
    if (n < 0) {
        printf("E syntax hex\n");
        return;
    }
    len = mec_dispatch_can_echo((uint32_t)id & ~(uint32_t)MEC_CAN_NODE_MASK, data, (size_t)n, out,
                                sizeof out, &in_range);
    if (len == -1) {
        printf("E unknown %lx\n", id);
        return;
    }
    if (len < 0) {
        printf("E length %d\n", n);
        return;
    }
    printf("C %lx ", id);
    mec_hexline_print(out, (size_t)len);
    printf(" %d\n", in_range);
}

#define LAYOUT(st, type, field) \
    printf("L %s %s %u %u\n", st, #field, (unsigned)offsetof(type, field), \
           (unsigned)sizeof(((type *)NULL)->field))

static void do_layout(void)
{
    /* The core's record: the point's fields sit after duration_us. */
    printf("L seg duration_us %u %u\n", (unsigned)offsetof(mec_traj_segment_t, duration_us),
           (unsigned)sizeof(uint32_t));
#define SEG_END(field) \
    printf("L seg %s %u %u\n", #field, \
           (unsigned)(offsetof(mec_traj_segment_t, end) + offsetof(mec_traj_point_t, field)), \
           (unsigned)sizeof(((mec_traj_point_t *)NULL)->field))
    SEG_END(x_um);
    SEG_END(y_um);
    SEG_END(psi_urad);
    SEG_END(vx_um_s);
    SEG_END(vy_um_s);
    SEG_END(omega_urad_s);
    SEG_END(ax_um_s2);
    SEG_END(ay_um_s2);
    SEG_END(alpha_urad_s2);
#undef SEG_END
    printf("L seg sizeof %u 0\n", (unsigned)sizeof(mec_traj_segment_t));
    LAYOUT("mav", mavlink_mec_traj_segment_t, duration_us);
    LAYOUT("mav", mavlink_mec_traj_segment_t, x_um);
    LAYOUT("mav", mavlink_mec_traj_segment_t, y_um);
    LAYOUT("mav", mavlink_mec_traj_segment_t, psi_urad);
    LAYOUT("mav", mavlink_mec_traj_segment_t, vx_um_s);
    LAYOUT("mav", mavlink_mec_traj_segment_t, vy_um_s);
    LAYOUT("mav", mavlink_mec_traj_segment_t, omega_urad_s);
    LAYOUT("mav", mavlink_mec_traj_segment_t, ax_um_s2);
    LAYOUT("mav", mavlink_mec_traj_segment_t, ay_um_s2);
    LAYOUT("mav", mavlink_mec_traj_segment_t, alpha_urad_s2);
    printf("L end\n");
}

static void do_crc(const char *hex)
{
    static uint8_t bytes[LINE_MAX_CHARS / 2];
    const int n = mec_hexline_parse(hex, bytes, sizeof bytes);
    if (n < 0) {
        printf("E syntax hex\n");
        return;
    }
    printf("K %08x\n", (unsigned)mec_upload_crc32(0u, bytes, (uint32_t)n));
}

static void do_record(const char *hex)
{
    uint8_t bytes[MEC_UPLOAD_RECORD_BYTES + 1];
    uint8_t back[MEC_UPLOAD_RECORD_BYTES];
    mec_traj_segment_t r;
    const int n = mec_hexline_parse(hex, bytes, sizeof bytes);
    if (n != (int)MEC_UPLOAD_RECORD_BYTES) {
        printf("E length %d\n", n);
        return;
    }
    mec_upload_record_from_wire(bytes, &r);
    mec_upload_record_to_wire(&r, back);
    printf("W %lu %ld %ld %ld %ld %ld %ld %ld %ld %ld ", (unsigned long)r.duration_us,
           (long)r.end.x_um, (long)r.end.y_um, (long)r.end.psi_urad, (long)r.end.vx_um_s,
           (long)r.end.vy_um_s, (long)r.end.omega_urad_s, (long)r.end.ax_um_s2,
           (long)r.end.ay_um_s2, (long)r.end.alpha_urad_s2);
    mec_hexline_print(back, sizeof back);
    printf("\n");
}

int main(void)
{
    static char line[LINE_MAX_CHARS];
    while (fgets(line, (int)sizeof line, stdin) != NULL) {
        if (line[0] == 'M' && line[1] == ' ') {
            do_mavlink(&line[2]);
        } else if (line[0] == 'C' && line[1] == ' ') {
            do_can(&line[2]);
        } else if (line[0] == 'L') {
            do_layout();
        } else if (line[0] == 'K' && line[1] == ' ') {
            do_crc(&line[2]);
        } else if (line[0] == 'W' && line[1] == ' ') {
            do_record(&line[2]);
        } else if (line[0] == 'F' && line[1] == ' ') {
            printf("F %08lx\n", (unsigned long)mec_f32_from_i32((int32_t)strtol(&line[2], NULL, 10)));
        } else if (line[0] == 'I' && line[1] == ' ') {
            int32_t v = 0;
            const mec_status_t st = mec_i32_from_f32((uint32_t)strtoul(&line[2], NULL, 16), &v);
            if (st == MEC_OK) {
                printf("I %ld\n", (long)v);
            } else {
                printf("I E %ld\n", (long)st);
            }
        } else if (line[0] == 'H') {
            printf("H %08x %s\n", (unsigned)MEC_PROTOCOL_HASH32, MEC_PROTOCOL_SHA256);
        } else {
            printf("E syntax command\n");
            fflush(stdout);
            return 2;
        }
        fflush(stdout);
    }
    return 0;
}
