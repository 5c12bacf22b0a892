/*
 * mec_app_can.h - the application behind CAN: commands, teleop, parameters and telemetry as
 * shared/protocol/mecanum.dbc defines them, on top of the transport adapter
 * (firmware/transport/mec_link.h: upload session, robot parameters by index, identity). The
 * CAN counterpart of mec_app_mav.h, with the same meaning for every message.
 *
 * Frames carry `code << 7 | node_id`; frames for another node id are ignored (counted in
 * other_node). What it adds to mec_link:
 *  - MEC_COMMAND (all but MEC_CMD_IDENTIFY, which mec_link answers with MEC_IDENTITY, then
 *    MEC_BUILD_ID) -> mec_app_command, answered with MEC_COMMAND_ACK (error 0 or the refusal's
 *    code, mode after the command);
 *  - MEC_TELEOP -> mec_app_teleop; a refused one is answered with MEC_EVENT (REFUSED, its code,
 *    value = the frame's identifier without the node id);
 *  - MEC_PARAM_GET / MEC_PARAM_SET of the application's parameters at indices
 *    MEC_PARAM_COUNT + i, answered with MEC_PARAM_VALUE; the robot's parameters (indices below
 *    MEC_PARAM_COUNT) through mec_link, applied to the controller with mec_app_set_robot_params;
 *    a set while the robot moves (not DISARMED or IDLE) is answered with the unchanged value and
 *    MEC_ERROR_STATE, a change the controller refuses is undone and reported with MEC_EVENT;
 *  - a frame of a known host-to-robot message with the wrong length: MEC_EVENT (REFUSED,
 *    MEC_ERROR_ARG, value = its identifier without the node id), counted in malformed; for the
 *    upload frames mec_link's session recovers by itself (a dropped record is asked again);
 *  - after each tick (mec_app_can_after_tick): MEC_STATUS (at TLM_HB_HZ: CAN has no heartbeat),
 *    MEC_POSE and MEC_HEADING_VEL, per wheel MEC_WHEEL_STATE and MEC_WHEEL_COUNT, MEC_SLIP,
 *    MEC_TRAJ_PROGRESS and MEC_TRACKING_ERROR at the rates of the TLM_*_HZ parameters, with the
 *    values mec_app_mav sends; MEC_EVENT for every queued event; the timeout RESULT of an upload
 *    session opened over CAN.
 * Frames go out through a send callback, in order. Not reentrant; same context as mec_app_tick.
 * No allocation, no floating point.
 *
 * With another transport on the same application (SITL: MAVLink and CAN), the schedule of the
 * telemetry and the event queue belong to one of them: call mec_app_can_after_tick(c, 0) before
 * the other's after-tick function, which consumes them (the CAN side reads what is due and
 * queued without taking it); alone, call it with consume 1. Parameters set over either transport
 * are seen by the other: the shadow copy mec_link works on is refreshed from the application
 * before each parameter frame (the other transport must do likewise, or refresh its own copy
 * after each CAN frame).
 */
#ifndef MEC_APP_CAN_H
#define MEC_APP_CAN_H

#include <stdint.h>

#include "mec_app.h"
#include "mec_link.h"

typedef void (*mec_app_can_send_fn)(void *ctx, const mec_can_frame_t *frame);

typedef struct mec_app_can {
    mec_app_t *app;
    mec_link_can_t link;
    mec_robot_params_t params;     /* shadow of app->ctl.params for mec_link */
    mec_geom_t geom;
    mec_link_params_t link_params;
    mec_app_can_send_fn send;
    void *send_ctx;
    uint16_t session_id;           /* upload session opened over CAN (timeouts reported here) */
    uint32_t rx_frames;            /* monotonic counters */
    uint32_t other_node;
    uint32_t malformed;
    uint32_t refused;
} mec_app_can_t;

/*
 * Sets up *c for app (already initialised, with its upload session) with the identity and the
 * robot's node id (1 .. 127). send must not be NULL. Returns MEC_OK, MEC_ERR_NULL or MEC_ERR_ARG
 * (node id out of range).
 */
mec_status_t mec_app_can_init(mec_app_can_t *c, mec_app_t *app, const mec_link_identity_t *identity,
                              uint8_t node_id, mec_app_can_send_fn send, void *send_ctx);

/* Handles one received frame; replies go out through send. Cannot fail (refusals are answered on
 * the bus, or counted). */
void mec_app_can_receive(mec_app_can_t *c, const mec_can_frame_t *in);

/* After each mec_app_tick: telemetry that is due, queued events, upload timeouts (see the file
 * comment for consume). */
void mec_app_can_after_tick(mec_app_can_t *c, int consume);

#endif /* MEC_APP_CAN_H */
