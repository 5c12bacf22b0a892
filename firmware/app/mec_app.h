/*
 * mec_app.h - the application every firmware image runs: the mode state machine, the commands,
 * the command watchdog, the telemetry schedule and the control tick that ties them together.
 *
 * Pure C99 on top of the fixed-point core: no floating point, no allocation, no hardware, no
 * clock of its own. The application's time is the number of control ticks it has run times the
 * control period (mec_app_now_us), so a run driven by a simulated plant is deterministic.
 *
 * ---- Modes (values of MEC_MODE in shared/protocol/mecanum.xml; a static check in
 *      mec_app_mav.c keeps them equal) ------------------------------------------------------
 *   DISARMED  controller idle, voltages zero. ARM -> IDLE.
 *   IDLE      armed, holding still: the reference holds the pose where the robot stopped and
 *             the wheel-rate loop holds zero rates. START -> RUNNING, TELEOP -> TELEOP,
 *             DISARM -> DISARMED. START is refused with MEC_ERR_STATE (the robot does not
 *             move; the trajectory is released, as for any refused START) when the odometry
 *             pose is farther than START_TOL_MM from the trajectory's start position, or its
 *             heading farther than START_TOL_MRAD from the start heading (modulo one turn): the
 *             reference would otherwise jump and the controller lunge at the first tick.
 *   RUNNING   following a verified trajectory taken from the upload session. PAUSE -> PAUSED,
 *             STOP -> STOPPING, end of the trajectory -> IDLE (the trajectory is released).
 *   PAUSED    a controlled stop from the reference state of the moment (as STOP), the trajectory
 *             kept taken. RESUME -> RUNNING: a join segment brings the robot from rest back onto
 *             the trajectory at the place and speed it would have had (mec_app.c: plan_rejoin),
 *             and the trajectory continues from there; the reference stays C2 throughout.
 *             STOP -> STOPPING.
 *   STOPPING  a controlled deceleration from the current reference state to a standstill at the
 *             parameters STOP_DECEL_MM_S2 / STOP_DECEL_MRAD_S2 (see mec_app_plan_stop below);
 *             at its end -> IDLE, or -> FAULT when a watchdog timeout started it.
 *   TELEOP    following body-velocity commands (mec_app_teleop). Each command plans a ramp of
 *             TELEOP_RAMP_MS to the commanded body velocity, then cruises at it; the command
 *             watchdog runs. STOP -> STOPPING.
 *   ESTOP     emergency stop: voltages zero at once (controller idle), the upload's active
 *             trajectory released, fault ESTOP latched. Only CLEAR leaves it (-> DISARMED).
 *   FAULT     a latched fault stopped the robot. After a watchdog stop with WDG_ACTION STOP the
 *             rate loop holds the wheels at zero rate; after an encoder fault or WDG_ACTION OFF
 *             the voltages are zero. CLEAR -> DISARMED.
 * ESTOP is accepted in every mode. CLEAR in any other mode than ESTOP and FAULT is refused.
 * After CLEAR the robot is disarmed on purpose: moving again takes an explicit ARM.
 *
 * ---- Command watchdog ------------------------------------------------------------------------
 * In TELEOP, when no teleop command has arrived for WDG_TIMEOUT_MS, the tick that sees the
 * timeout (at most one control period late) raises the latched fault WATCHDOG and applies
 * WDG_ACTION: MEC_APP_WDG_STOP decelerates under control (mode STOPPING, then FAULT, the wheels
 * reach zero rate after the stop duration); MEC_APP_WDG_OFF zeroes the voltages at once (mode
 * FAULT). The fault latches until CLEAR.
 *
 * ---- Parameters of the application ---------------------------------------------------------
 * A small table of its own (mec_app_param_*), separate from the core's robot parameters
 * (mec_params.h), int32 values with a range each; names are at most 16 characters.
 *
 * ---- Contract --------------------------------------------------------------------------------
 * Functions return MEC_OK or a negative status (mec_status.h, mec_upload.h); a refused command
 * changes nothing. None allocates; none is reentrant (one application object per context); all
 * run in the main loop or in the tick's context, never concurrently with mec_app_tick.
 * Costs: mec_app_tick is one control tick plus constant work, except at a mode change that plans
 * a trajectory (one or two mec_traj_segment_check, about 80,000 instructions each on
 * Cortex-M3/M4); mec_app_command(START/RESUME) costs a mec_traj_load of the whole trajectory.
 */
#ifndef MEC_APP_H
#define MEC_APP_H

#include <stdint.h>

#include "mecanum/mec_params.h"
#include "mecanum/mec_control.h"
#include "mecanum/mec_upload.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_app_mode {
    MEC_APP_DISARMED = 0,
    MEC_APP_IDLE = 1,
    MEC_APP_RUNNING = 2,
    MEC_APP_PAUSED = 3,
    MEC_APP_STOPPING = 4,
    MEC_APP_TELEOP = 5,
    MEC_APP_ESTOP = 6,
    MEC_APP_FAULT = 7
};

/* Commands: the values of MEC_CMD of the dialect. */
enum mec_app_cmd {
    MEC_APP_CMD_ARM = 1,
    MEC_APP_CMD_DISARM = 2,
    MEC_APP_CMD_START = 3,
    MEC_APP_CMD_PAUSE = 4,
    MEC_APP_CMD_RESUME = 5,
    MEC_APP_CMD_STOP = 6,
    MEC_APP_CMD_ESTOP = 7,
    MEC_APP_CMD_CLEAR = 8
};

/* Fault and limit flags: the values of MEC_FAULT of the dialect. */
enum mec_app_fault {
    MEC_APP_FAULT_WATCHDOG = 1u,
    MEC_APP_FAULT_ESTOP = 2u,
    MEC_APP_FAULT_SUPPLY = 4u,
    MEC_APP_FAULT_ENCODER = 8u,
    MEC_APP_FAULT_SLIP = 16u,
    MEC_APP_FAULT_SATURATION = 32u,
    MEC_APP_FAULT_TRACKING = 64u
};
/* Flags that latch (and stop the robot); the others are limit events reported on their edges. */
#define MEC_APP_FAULTS_LATCHING (MEC_APP_FAULT_WATCHDOG | MEC_APP_FAULT_ESTOP | MEC_APP_FAULT_ENCODER)

/* Event kinds: the values of MEC_EVENT_KIND of the dialect. */
enum mec_app_event_kind {
    MEC_APP_EVENT_FAULT_SET = 1,
    MEC_APP_EVENT_FAULT_CLEARED = 2,
    MEC_APP_EVENT_LIMIT = 3,
    MEC_APP_EVENT_REFUSED = 4
};

enum mec_app_wdg_action {
    MEC_APP_WDG_STOP = 0,   /* controlled deceleration, then FAULT */
    MEC_APP_WDG_OFF = 1     /* voltages zero at once, FAULT */
};

/* Telemetry groups; mec_app_telemetry_due returns a mask of (1 << group). */
enum mec_app_tlm_group {
    MEC_APP_TLM_HEARTBEAT = 0,   /* HEARTBEAT + MEC_STATUS */
    MEC_APP_TLM_POSE = 1,        /* MEC_POSE + MEC_HEADING_VEL */
    MEC_APP_TLM_WHEELS = 2,      /* MEC_WHEEL_STATE x4, MEC_WHEEL_COUNT x4, MEC_SLIP */
    MEC_APP_TLM_TRAJ = 3,        /* MEC_TRAJ_PROGRESS + MEC_TRACKING_ERROR */
    MEC_APP_TLM_GROUPS = 4
};

/* Indices of the application's parameters (stable; appended only). */
enum mec_app_param_index {
    MEC_APP_P_WDG_TIMEOUT_MS = 0,   /* command watchdog timeout, ms, [10, 60000] */
    MEC_APP_P_WDG_ACTION = 1,       /* enum mec_app_wdg_action */
    MEC_APP_P_STOP_DECEL_MM_S2 = 2, /* linear deceleration of a controlled stop */
    MEC_APP_P_STOP_DECEL_MRAD_S2 = 3,
    MEC_APP_P_TELEOP_RAMP_MS = 4,   /* time to reach a commanded teleop velocity */
    MEC_APP_P_TELEOP_MAX_MM_S = 5,  /* largest accepted |vx|, |vy| of a teleop command */
    MEC_APP_P_TELEOP_MAX_MRAD_S = 6,
    MEC_APP_P_TLM_HB_HZ = 7,        /* rates of the telemetry groups, Hz, 0 = off */
    MEC_APP_P_TLM_POSE_HZ = 8,
    MEC_APP_P_TLM_WHEEL_HZ = 9,
    MEC_APP_P_TLM_TRAJ_HZ = 10,
    MEC_APP_P_TRACK_ERR_MM = 11,    /* tracking error above this raises the TRACKING limit event */
    MEC_APP_P_START_TOL_MM = 12,    /* START: largest distance of the odometry pose from the */
    MEC_APP_P_START_TOL_MRAD = 13,  /* trajectory's start position / heading (see START) */
    MEC_APP_PARAM_COUNT = 14
};

typedef struct mec_app_param_desc {
    const char *name;
    int32_t min;
    int32_t max;
    int32_t default_value;
    const char *unit;   /* the unit the name carries ("ms", "Hz", "enum"), for host tools */
} mec_app_param_desc_t;

extern const mec_app_param_desc_t mec_app_param_table[MEC_APP_PARAM_COUNT];

typedef struct mec_app_event {
    int32_t value;     /* triggering value (unit of the limit), or the refused message id */
    uint16_t error;    /* magnitude of a refusal's status, else 0 */
    uint8_t kind;      /* enum mec_app_event_kind */
    uint8_t flag;      /* enum mec_app_fault, 0 for a refusal */
} mec_app_event_t;

enum { MEC_APP_EVENTS = 16, MEC_APP_SYNTH_SEGS = 2 };

/* The application. Fields are private except for reading (telemetry, tests). */
typedef struct mec_app {
    mec_ctl_t ctl;
    mec_upload_t *upload;              /* may be NULL: then START is refused */
    int32_t param[MEC_APP_PARAM_COUNT];
    int32_t mode;                      /* enum mec_app_mode */
    uint32_t faults;                   /* latched fault flags */
    uint32_t limits;                   /* limit flags active at the last tick (edge detection) */
    uint64_t now_us;                   /* ticks run times the control period */
    uint64_t teleop_last_us;           /* arrival of the last teleop command */
    int32_t teleop_cmd[3];             /* last command: mm/s, mm/s, mrad/s */
    uint16_t active_id;                /* trajectory taken from the upload (RUNNING, PAUSED) */
    uint16_t run_id;                   /* id shown in progress telemetry */
    uint64_t pause_time_us;            /* trajectory time at the pause */
    mec_traj_point_t paused_first;     /* the paused trajectory, to reload at RESUME */
    const mec_traj_segment_t *paused_segs;
    uint32_t paused_count;
    uint32_t pause_stop_us;            /* duration of the pause's stop */
    uint32_t rejoin;                   /* 1 while a RESUME's join segment runs */
    uint64_t rejoin_time_us;           /* trajectory time the join ends at */
    uint32_t rejoin_dur_us;
    mec_traj_t resume_traj;            /* the paused trajectory, evaluated to plan the join */
    uint32_t synth_slot;               /* which synthetic buffer the controller uses */
    mec_traj_point_t synth_start[2];
    mec_traj_segment_t synth[2][MEC_APP_SYNTH_SEGS];
    uint64_t tlm_next_us[MEC_APP_TLM_GROUPS];
    int32_t track_err_mm[2];           /* reference minus odometry pose, world, last tick */
    int32_t track_err_mrad;
    uint32_t counts[MEC_WHEELS];       /* encoder counts of the last tick */
    mec_ctl_output_t out;              /* outputs of the last tick */
    mec_app_event_t events[MEC_APP_EVENTS];
    uint32_t ev_head;
    uint32_t ev_count;
    uint32_t ev_dropped;               /* monotonic: events lost to a full queue */
} mec_app_t;

/*
 * Initialises *app: controller from *params with pose *pose and reference counts counts (as
 * mec_control_init), application parameters at their defaults, mode DISARMED, no faults.
 * upload may be NULL. Returns MEC_OK, MEC_ERR_NULL or a code of mec_control_init.
 */
mec_status_t mec_app_init(mec_app_t *app, const mec_robot_params_t *params, const mec_pose_t *pose,
                          const uint32_t counts[MEC_WHEELS], mec_upload_t *upload);

/*
 * Executes a command (enum mec_app_cmd); traj_id is used by START only. Returns MEC_OK, or
 * MEC_ERR_NULL, MEC_ERR_ARG (unknown command), MEC_ERR_STATE (not allowed in this mode, or a
 * START whose trajectory begins away from the robot's pose: START_TOL_MM / START_TOL_MRAD),
 * MEC_ERR_PROTO_NOT_READY / MEC_ERR_STATE from mec_upload_take (START), or a trajectory code
 * (START of a trajectory the controller refuses; the trajectory is released). A refusal changes
 * nothing. Repeating the command of the mode one is in (ARM when IDLE, DISARM when DISARMED,
 * STOP when IDLE) succeeds and changes nothing.
 */
mec_status_t mec_app_command(mec_app_t *app, int32_t cmd, uint16_t traj_id);

/*
 * A teleop command: body velocity vx, vy (mm/s) and omega (mrad/s). Accepted in IDLE and TELEOP
 * (enters TELEOP, feeds the watchdog). Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_STATE (other mode),
 * MEC_ERR_ARG (|vx| or |vy| above TELEOP_MAX_MM_S, |omega| above TELEOP_MAX_MRAD_S), or a
 * trajectory code when the planned ramp is refused (the robot is then at the edge of the
 * trajectory limits); a refusal changes nothing, and does not feed the watchdog.
 */
mec_status_t mec_app_teleop(mec_app_t *app, int32_t vx_mm_s, int32_t vy_mm_s, int32_t omega_mrad_s);

/*
 * One control tick with the encoder counts read now: watchdog, control tick, mode transitions
 * (end of trajectory, end of a stop, encoder faults), events, tracking error; time advances by
 * one control period. *out receives the tick's outputs (also kept in app->out). Voltages are zero
 * in DISARMED, ESTOP and (but for a watchdog stop) FAULT. Returns MEC_OK, MEC_ERR_NULL, or the control tick's odometry
 * code (the fault ENCODER is then latched and the mode is FAULT).
 */
mec_status_t mec_app_tick(mec_app_t *app, const uint32_t counts[MEC_WHEELS], mec_ctl_output_t *out);

/* Application time, microseconds and milliseconds (wraps at 2^32 ms). Cannot fail. */
uint64_t mec_app_now_us(const mec_app_t *app);
uint32_t mec_app_now_ms(const mec_app_t *app);

/* Progress of the uploaded trajectory (RUNNING or PAUSED, also while stopping for a pause or
 * joining after a resume): its time since start and its active segment, 1 .. N. Returns 1, or
 * 0 in the other modes (outputs untouched). O(segments) while paused or joining, else O(1). */
uint32_t mec_app_progress(const mec_app_t *app, uint64_t *time_us, uint16_t *segment);

/* Mask of telemetry groups due at the last tick (each at its rate); call once after each tick,
 * it advances the schedule. Cannot fail. */
uint32_t mec_app_telemetry_due(mec_app_t *app);

/* Takes the oldest event into *ev: returns 1, or 0 when none is queued. */
int32_t mec_app_event_pop(mec_app_t *app, mec_app_event_t *ev);

/* Queues a refusal event (a transport refused message msgid with status st). Cannot fail. */
void mec_app_event_refused(mec_app_t *app, uint32_t msgid, mec_status_t st);

/*
 * The application's parameters. get: MEC_OK or MEC_ERR_PARAM_INDEX. set: MEC_OK,
 * MEC_ERR_PARAM_INDEX, MEC_ERR_PARAM_RANGE (outside the table's range, or a telemetry rate above
 * the control rate); a refused set changes nothing. find: MEC_OK or MEC_ERR_PARAM_NAME, by exact
 * name of at most 16 characters (need not be NUL-terminated at 16, as a MAVLink param_id).
 */
mec_status_t mec_app_param_get(const mec_app_t *app, uint32_t index, int32_t *value);
mec_status_t mec_app_param_set(mec_app_t *app, uint32_t index, int32_t value);
mec_status_t mec_app_param_find(const char *name, uint32_t *index);

/*
 * Replaces the robot parameters (mec_control_set_params: atomic, pose and trajectory kept).
 * Refused with MEC_ERR_STATE unless DISARMED or IDLE, since the period and the gains of a
 * running motion must not change under it. Returns MEC_OK or the codes of mec_control_set_params.
 */
mec_status_t mec_app_set_robot_params(mec_app_t *app, const mec_robot_params_t *params);

/*
 * What the parameter storage keeps (firmware/storage/: one record of values by index), the
 * same on every board: the robot's parameters (mec_params.h indices), then the application's.
 * stored_values fills vals[0 .. MEC_APP_STORED_VALUES) from the running values; apply_stored
 * sets the application's parameters from such a record (a value the table refuses keeps the
 * current one; the robot's part is loaded with mec_storage_load_params, before mec_app_init).
 */
enum { MEC_APP_STORED_VALUES = (int)MEC_PARAM_COUNT + (int)MEC_APP_PARAM_COUNT };
void mec_app_stored_values(const mec_app_t *app, int32_t vals[MEC_APP_STORED_VALUES]);
void mec_app_apply_stored(mec_app_t *app, const int32_t vals[MEC_APP_STORED_VALUES]);

#ifdef __cplusplus
}
#endif

#endif /* MEC_APP_H */
