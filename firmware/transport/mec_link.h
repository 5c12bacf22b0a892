/*
 * mec_link.h - transport adapters of the upload session: MAVLink 2 and CAN.
 *
 * Each adapter turns one received message into calls of mec_upload.h and the session's reply
 * into one message to send, field by field, with the code generated from shared/protocol/.
 * Neither keeps a clock: the caller passes now_ms and calls mec_upload_poll itself.
 *
 * Handled: MEC_TRAJ_BEGIN, _SEGMENT (CAN: its six frames), _END, _ABORT; MEC_PARAM_GET and
 * MEC_PARAM_SET (answered with MEC_PARAM_VALUE: the value after the request and 0 or the
 * refusal's code); on MAVLink also the standard parameter protocol (PARAM_REQUEST_LIST,
 * PARAM_REQUEST_READ, PARAM_SET, answered with PARAM_VALUE; values are MAV_PARAM_TYPE_INT32
 * carried "C-cast" as the nearest float, as ArduPilot does, which MAVProxy and
 * QGroundControl read; a refused PARAM_SET is answered with the unchanged PARAM_VALUE and a
 * MEC_EVENT giving the reason); and MEC_COMMAND with MEC_CMD_IDENTIFY, answered with MEC_IDENTITY (then call the *_build_id function for
 * MEC_BUILD_ID). The other commands belong to the control layer and are not handled here.
 *
 * Return values of the handle functions: 1 when *reply holds a message to send, 0 when there
 * is nothing to send, or a negative status: MEC_ERR_UNSUPPORTED for a message these adapters
 * do not handle (other commands, telemetry), MEC_ERR_ARG for a message addressed to another robot
 * or of the wrong length, MEC_ERR_PROTO_* / MEC_ERR_TRAJ_* passed through from the session
 * (the reply, when there is one, is still filled). Nothing changes on a refusal.
 * Cost: that of the session call (O(1), or O(records) for END). Not reentrant.
 */
#ifndef MEC_LINK_H
#define MEC_LINK_H

#include <stdbool.h>
#include <stdint.h>

#include "mec_dispatch.h"
#include "mecanum/mec_params.h"
#include "mecanum/mec_upload.h"

/* What MEC_IDENTITY and MEC_BUILD_ID report (the protocol hash comes from the generated
 * mec_protocol_hash.h). */
typedef struct mec_link_identity {
    uint8_t version_major;
    uint8_t version_minor;
    uint8_t version_patch;
    uint8_t board_id;            /* MEC_BOARD (mecanum.xml): 0 SITL, else the image header's */
    uint64_t build_hash;
} mec_link_identity_t;

/* The robot's parameters, set through mec_param_set (table range, then the whole geometry).
 * Both pointers owned by the caller; a link without them refuses parameter messages. */
typedef struct mec_link_params {
    mec_robot_params_t *params;
    mec_geom_t *geom;
} mec_link_params_t;

typedef struct mec_link_mav {
    mec_upload_t *upload;
    mec_link_params_t *params;      /* may be NULL */
    mec_link_identity_t identity;
    /* Messages still to send after a handle call (mec_link_mav_poll): a parameter list being
     * streamed and the MEC_EVENT that explains a refused PARAM_SET. */
    uint32_t list_next;
    uint32_t list_end;
    uint32_t refused_pending;
    uint16_t refused_index;
    mec_status_t refused_status;
    uint8_t system_id;      /* ours: messages must target it */
    uint8_t component_id;
    uint8_t chan;           /* MAVLink channel used to encode replies */
} mec_link_mav_t;

int mec_link_mav_handle(mec_link_mav_t *l, uint32_t now_ms, const mavlink_message_t *in,
                        mavlink_message_t *reply);

/* The next message still to send after mec_link_mav_handle (see list_next above): returns 1
 * with *out filled, 0 when nothing is left. Call it until it returns 0. */
int mec_link_mav_poll(mec_link_mav_t *l, mavlink_message_t *out);

/* Encodes a session reply (from mec_upload_poll, for instance) as MEC_TRAJ_ACK/RESULT.
 * Returns 1, or 0 for a reply of kind NONE. */
int mec_link_mav_reply(const mec_link_mav_t *l, const mec_upload_reply_t *r, mavlink_message_t *out);

/*
 * Message signing policy, for mavlink_signing_t.accept_unsigned_callback once a key is
 * provisioned: an unsigned message is accepted only if it can neither move the robot nor
 * change its state (HEARTBEAT and the parameter reads); everything else must be signed.
 */
bool mec_link_mav_accept_unsigned(const mavlink_status_t *status, uint32_t msgid);

/* MEC_EVENT saying that message msgid was refused with status st (for instance
 * MEC_ERR_PROTO_SIGNATURE when the parser reports MAVLINK_FRAMING_BAD_SIGNATURE). */
void mec_link_mav_refused(const mec_link_mav_t *l, uint32_t msgid, mec_status_t st,
                          mavlink_message_t *out);

/* MEC_BUILD_ID of l's identity. Cannot fail. */
void mec_link_mav_build_id(const mec_link_mav_t *l, mavlink_message_t *out);

/* A CAN frame: identifier without flags (29 bits), up to 8 data bytes. */
typedef struct mec_can_frame {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} mec_can_frame_t;

typedef struct mec_link_can {
    mec_upload_t *upload;
    mec_link_params_t *params;      /* may be NULL */
    mec_link_identity_t identity;
    uint8_t node_id;             /* 1 .. 127 */
    /* Reassembly of the six frames of one record (MEC_TRAJ_SEG_HEAD, P1 .. P5). */
    uint32_t next_part;          /* 0: waiting for a head */
    uint16_t seq;
    uint16_t check;
    mec_traj_segment_t record;
    uint32_t dropped_records;    /* incomplete, out of order or failing the check */
} mec_link_can_t;

int mec_link_can_handle(mec_link_can_t *l, uint32_t now_ms, const mec_can_frame_t *in,
                        mec_can_frame_t *reply);

int mec_link_can_reply(const mec_link_can_t *l, const mec_upload_reply_t *r, mec_can_frame_t *out);

void mec_link_can_build_id(const mec_link_can_t *l, mec_can_frame_t *out);

/* CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection) over traj_id,
 * seq (little-endian) and the record's 40-byte wire form: MEC_TRAJ_SEG_HEAD.check. */
uint16_t mec_link_segment_check(uint16_t traj_id, uint16_t seq, const mec_traj_segment_t *record);

#endif /* MEC_LINK_H */
