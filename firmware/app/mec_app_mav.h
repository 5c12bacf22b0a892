/*
 * mec_app_mav.h - the application behind MAVLink: commands, teleop, telemetry and events on top
 * of the transport adapter (firmware/transport/mec_link.h), which keeps the upload session, the
 * parameter protocol and the identity.
 *
 * What it adds to mec_link:
 *  - MEC_COMMAND (all but MEC_CMD_IDENTIFY, which mec_link answers) -> mec_app_command, answered
 *    with MEC_COMMAND_ACK (error 0 or the refusal's code, mode after the command);
 *  - MEC_TELEOP -> mec_app_teleop; a refused one is answered with MEC_EVENT (REFUSED, its code);
 *  - the application's parameters (mec_app.h) in the standard parameter protocol by name
 *    (PARAM_SET, PARAM_REQUEST_READ) with indices MEC_PARAM_COUNT + i, and in MEC_PARAM_GET /
 *    MEC_PARAM_SET by the same indices. PARAM_REQUEST_LIST lists both tables, the core's
 *    (streamed by mec_link) then the application's; every PARAM_VALUE, whichever table it
 *    comes from, carries param_count MEC_PARAM_COUNT + MEC_APP_PARAM_COUNT. PARAM_SET takes
 *    param_type MAV_PARAM_TYPE_INT32 or MAV_PARAM_TYPE_REAL32 (what MAVProxy sends to a robot
 *    it does not know as PX4): the value is the float itself either way, and must be an
 *    integer (else MEC_ERROR_PARAM_TYPE);
 *  - robot parameters set through mec_link (a shadow copy) are applied to the controller with
 *    mec_app_set_robot_params after each message; a change refused there (robot moving, or the
 *    odometry refusing it) is undone in the shadow and reported with MEC_EVENT (REFUSED);
 *  - after each tick: HEARTBEAT (type ground rover, custom_mode = mode, armed flag) with
 *    MEC_STATUS, MEC_POSE and MEC_HEADING_VEL, per wheel MEC_WHEEL_STATE and MEC_WHEEL_COUNT,
 *    MEC_SLIP, MEC_TRAJ_PROGRESS and MEC_TRACKING_ERROR at the rates of the TLM_*_HZ parameters;
 *    MEC_EVENT for every queued fault or limit event; upload session timeouts.
 * Messages go out through a send callback, in order, encoded on channel chan.
 *
 * Signing (MAVLink 2, docs/protocol.md "Message signing"): each message the parser completes is
 * passed through mec_app_mav_accept before mec_app_mav_receive. With a key, a message that is
 * unsigned (and not on mec_link_mav_accept_unsigned's allow-list: HEARTBEAT and the parameter
 * reads), wrongly signed or replayed (a timestamp not newer than the last of its stream) is
 * refused there with MEC_EVENT(REFUSED, MEC_ERROR_PROTO_SIGNATURE, value = msgid) and changes
 * nothing, and everything the robot sends is signed (link id 0). Without a key, signed and
 * unsigned messages are accepted alike and nothing is signed. mec_app_mav_receive, given a
 * message that did not come verified out of mec_app_mav_accept, refuses it in the same way while
 * a key is set (unless allow-listed).
 * SETUP_SIGNING (common.xml, id 256) addressed to the robot provisions the key: an all-zero key
 * clears it, any other key replaces it and the streams start anew; the signing clock becomes
 * max(clock, initial_timestamp). It is accepted only while no key is set, or when it is itself
 * signed with the current key, so a key cannot be replaced by someone who lacks it. The standard
 * has no answer to it (the robot's next messages are signed, or no longer). The key is kept in
 * RAM: a reset forgets a key provisioned this way.
 * Not reentrant; same context as mec_app_tick. No allocation, no floating point.
 */
#ifndef MEC_APP_MAV_H
#define MEC_APP_MAV_H

#include <stdint.h>

#include "mec_app.h"
#include "mec_link.h"

typedef void (*mec_app_send_fn)(void *ctx, const mavlink_message_t *msg);

typedef struct mec_app_mav {
    mec_app_t *app;
    mec_link_mav_t link;
    mec_robot_params_t params;     /* shadow of app->ctl.params for mec_link */
    mec_geom_t geom;
    mec_link_params_t link_params;
    mec_app_send_fn send;
    void *send_ctx;
    uint32_t rx_messages;          /* monotonic counters */
    uint32_t refused;
    /* Signing: one state for both directions, so the robot, which has no real-time clock,
     * signs with the newest timestamp it has verified (or its own, when newer). */
    mavlink_signing_t sign;         /* key, clock (10 us since 2015-01-01), flags */
    mavlink_signing_streams_t sign_streams; /* newest timestamp per (link, system, component) */
    uint8_t keyed;                  /* a key is set */
    uint8_t verified;               /* the message accept just passed had a valid signature */
} mec_app_mav_t;

/*
 * Sets up *m for app (already initialised, with its upload session), with the identity, the
 * robot's system and component ids and the MAVLink channel used for encoding (below
 * MAVLINK_COMM_NUM_BUFFERS), with no signing key. send must not be NULL. Returns MEC_OK,
 * MEC_ERR_NULL, or MEC_ERR_ARG (chan).
 */
mec_status_t mec_app_mav_init(mec_app_mav_t *m, mec_app_t *app, const mec_link_identity_t *identity,
                              uint8_t system_id, uint8_t component_id, uint8_t chan, mec_app_send_fn send,
                              void *send_ctx);

/* Handles one received message; replies go out through send. Cannot fail (refusals are
 * answered on the link). */
void mec_app_mav_receive(mec_app_mav_t *m, const mavlink_message_t *in);

/*
 * Sets the key: NULL or 32 zero bytes for none, else key[0 .. 32), and the signing clock's start
 * timestamp_10us (10 us units since 2015-01-01 00:00 UTC; 0 for a robot without a clock: its
 * first signatures then look old to a keyed host until it has verified a signed message).
 * Without this call the robot starts with no key. Returns MEC_OK or MEC_ERR_NULL.
 */
mec_status_t mec_app_mav_signing_init(mec_app_mav_t *m, const uint8_t *key, uint64_t timestamp_10us);

/*
 * The signing check of a message the parser (mavlink_parse_char or mavlink_frame_char, on a
 * channel without signing state of its own) returned with result framing. Returns 1 when msg is to be handled: pass it to
 * mec_app_mav_receive (or handle it) before the next call, which forgets its verification;
 * 0 when framing is not MAVLINK_FRAMING_OK or the message was refused (answered here with
 * MEC_EVENT); MEC_ERR_NULL.
 */
int mec_app_mav_accept(mec_app_mav_t *m, uint8_t framing, const mavlink_message_t *msg);

/* 1 while a key is set, else 0 (also for NULL). */
int mec_app_mav_keyed(const mec_app_mav_t *m);

/* After each mec_app_tick: telemetry that is due, queued events, upload timeouts. */
void mec_app_mav_after_tick(mec_app_mav_t *m);

#endif /* MEC_APP_MAV_H */
