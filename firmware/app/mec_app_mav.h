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
} mec_app_mav_t;

/*
 * Sets up *m for app (already initialised, with its upload session), with the identity, the
 * robot's system and component ids and the MAVLink channel used for encoding. send must not be
 * NULL. Returns MEC_OK or MEC_ERR_NULL.
 */
mec_status_t mec_app_mav_init(mec_app_mav_t *m, mec_app_t *app, const mec_link_identity_t *identity,
                              uint8_t system_id, uint8_t component_id, uint8_t chan, mec_app_send_fn send,
                              void *send_ctx);

/* Handles one received message; replies go out through send. Cannot fail (refusals are
 * answered on the link). */
void mec_app_mav_receive(mec_app_mav_t *m, const mavlink_message_t *in);

/* After each mec_app_tick: telemetry that is due, queued events, upload timeouts. */
void mec_app_mav_after_tick(mec_app_mav_t *m);

#endif /* MEC_APP_MAV_H */
