/*
 * fuzz_mav_check.h - serialises a MAVLink message and parses the bytes back on channel chan.
 */
#ifndef MEC_FUZZ_MAV_CHECK_H
#define MEC_FUZZ_MAV_CHECK_H

#include <stdint.h>

#include "mec_link.h"

/* 1 when the message serialises to exactly one frame that parses back with the same id,
 * length and payload; else 0. */
uint32_t fz_mav_parse_back(const mavlink_message_t *m, uint8_t chan);

#endif /* MEC_FUZZ_MAV_CHECK_H */
