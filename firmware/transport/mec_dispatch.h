/*
 * mec_dispatch.h - decode and re-encode any application message with the generated code.
 *
 * The definitions are generated at build time (build/gen/transport/mec_dispatch.c, written by
 * gen_dispatch.py from shared/protocol/), one case per message, so that every message of the
 * dialect and of the DBC goes through its own generated decoder and encoder.
 */
#ifndef MEC_DISPATCH_H
#define MEC_DISPATCH_H

#include <stddef.h>
#include <stdint.h>

/*
 * One set of MAVLink channel states for the whole program. MAVLink's default keeps them in a
 * static array inside an inline function, which gives every translation unit its own copy:
 * signing set up in one file would then not sign what another file encodes.
 * mec_mavlink_status.c defines the array.
 */
#define MAVLINK_EXTERNAL_RX_STATUS 1
#include "mavlink_types.h"
extern mavlink_status_t m_mavlink_status[MAVLINK_COMM_NUM_BUFFERS];
#include "mecanum/mavlink.h"

/* Number of node-id bits at the bottom of every CAN identifier of the DBC. */
#define MEC_CAN_NODE_BITS 7u
#define MEC_CAN_NODE_MASK 0x7Fu

/*
 * Decodes *in (a message of the mecanum dialect) into its generated struct and encodes that
 * struct again into *out on channel chan, with the sequence number, system and component id
 * of *in. Returns 0, or -1 for a message id outside the dialect.
 */
int mec_dispatch_mavlink_echo(const mavlink_message_t *in, mavlink_message_t *out, uint8_t chan);

/*
 * Unpacks a CAN frame (identifier without the node id) into its generated struct and packs it
 * again into out. *in_range receives 1 when every signal is inside the DBC's [min, max].
 * Returns the packed length, -1 for an unknown identifier, -2 for a frame of the wrong length.
 */
int mec_dispatch_can_echo(uint32_t base_id, const uint8_t *data, size_t len, uint8_t *out,
                          size_t out_size, int *in_range);

/* Name of the message with this MAVLink id or CAN base identifier, NULL if unknown. */
const char *mec_dispatch_mavlink_name(uint32_t msgid);
const char *mec_dispatch_can_name(uint32_t base_id);

#endif /* MEC_DISPATCH_H */
