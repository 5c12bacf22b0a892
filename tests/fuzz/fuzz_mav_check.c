/*
 * fuzz_mav_check.c - the reference parse of an outgoing MAVLink message for fuzz_mav_app.c.
 *
 * Compiled with the sanitizers but without the fuzzer's coverage instrumentation: it checks
 * what the firmware sent and is not under test itself, and with comparison tracing its byte
 * loop cost as much as the firmware's receive path.
 */
#include <string.h>

#include "fuzz_mav_check.h"

uint32_t fz_mav_parse_back(const mavlink_message_t *m, uint8_t chan)
{
    uint8_t b[MAVLINK_MAX_PACKET_LEN];
    mavlink_message_t back;
    mavlink_status_t st;
    uint32_t good = 0u;
    uint32_t frames = 0u;
    uint16_t i;
    const uint16_t n = mavlink_msg_to_send_buffer(b, m);
    if (n == 0u || n > MAVLINK_MAX_PACKET_LEN) {
        return 0u;
    }
    mavlink_reset_channel_status(chan);
    for (i = 0u; i < n; ++i) {
        if (mavlink_parse_char(chan, b[i], &back, &st) != 0u) {
            frames++;
            if (back.msgid == m->msgid && back.len == m->len &&
                memcmp(_MAV_PAYLOAD(&back), _MAV_PAYLOAD(m), m->len) == 0) {
                good++;
            }
        }
    }
    return frames == 1u ? good : 0u;
}
