/*
 * mec_status.h - status and error codes of the Mecanum firmware core.
 *
 * Every core function that can fail returns an int32_t status: MEC_OK (0) on success or one of
 * the negative codes below. Functions that cannot fail say so in their header and return void
 * or a value.
 *
 * The numbers are stable: they travel in telemetry and parameter replies and the host turns
 * them into sentences, so a code is never renumbered, reused or removed once released. Codes
 * are grouped by hundreds; the group tells the host which subsystem refused.
 *
 *   0            MEC_OK
 *   -1 .. -99    general: bad pointer, bad argument, state
 *   -100 .. -199 arithmetic and numeric range
 *   -200 .. -299 geometry (robot description refused: wheels, rollers, masses, motors)
 *   -300 .. -399 parameters (table index, name, type, range)
 *   -400 .. -499 trajectory (segments, durations, values, buffer)
 *   -500 .. -599 odometry (encoders, count deltas)
 *   -600 .. -699 kinematics, allocation and control
 *   -700 .. -999 later layers; the core's own modules never return them. Taken so far, each
 *                defined beside its layer:
 *                -700 .. -709  upload session and protocol   mecanum/mec_upload.h (checked
 *                              against enum MEC_ERROR of shared/protocol/mecanum.xml, as are
 *                              all codes above, by tests/protocol/test_agreement.py)
 *                -800 .. -808  board HAL                     firmware/hal/mec_hal.h
 *                -850 .. -855  parameter storage             firmware/storage/mec_storage.h
 *                -870 .. -881  board tables (STM32F4)        firmware/boards/stm32f4/board.h
 *                A new layer takes a free block here and lists it in this table.
 *
 * Adding a code: take the next free number of its group (the list of each group is in
 * increasing magnitude, so the next number is one beyond the last one listed), give it a name
 * MEC_ERR_<GROUP>_<WHAT>, and document on the same line what triggers it and which argument or
 * parameter controls it. Never insert a code in the middle or change a number.
 */
#ifndef MECANUM_MEC_STATUS_H
#define MECANUM_MEC_STATUS_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A status: MEC_OK or a negative enum mec_error value. */
typedef int32_t mec_status_t;

enum mec_error {
    MEC_OK = 0,

    /* ---- general -1 .. -99 ---- */
    MEC_ERR_NULL = -1,          /* a required pointer argument is NULL */
    MEC_ERR_ARG = -2,           /* an argument is out of its documented range */
    MEC_ERR_STATE = -3,         /* the object is not initialised or in the wrong state */
    MEC_ERR_UNSUPPORTED = -4,   /* a mode or option this build does not implement */

    /* ---- arithmetic -100 .. -199 ---- */
    MEC_ERR_OVERFLOW = -100,    /* a result would not fit its Q-format */

    /* ---- geometry -200 .. -299 (raised when parameters are set or geometry is computed) ---- */
    MEC_ERR_GEOM_WHEEL_RADIUS = -200, /* wheel radius R <= 0 or out of its range */
    MEC_ERR_GEOM_ROLLER_ANGLE = -201, /* sin(delta_i) = 0 or roller angle out of range */
    MEC_ERR_GEOM_RANK = -202,         /* rank(K) < 3: wheels/rollers cannot control all of nu */
    MEC_ERR_GEOM_POSITION = -203,     /* a wheel position out of range */
    MEC_ERR_GEOM_MASS = -204,         /* a mass <= 0 or out of range */
    MEC_ERR_GEOM_INERTIA = -205,      /* an inertia < 0 or out of range */
    MEC_ERR_GEOM_MOTOR = -206,        /* motor constants (C_u <= 0, C_v < 0, gear ratio) */
    MEC_ERR_GEOM_SUPPLY = -207,       /* supply voltage limit <= 0 or out of range */
    MEC_ERR_GEOM_ENCODER = -208,      /* encoder counts per revolution 0 or out of range */
    MEC_ERR_GEOM_PERIOD = -209,       /* control period out of range */
    MEC_ERR_GEOM_CONDITION = -210,    /* matrices do not fit their Q-formats (ill-conditioned) */

    /* ---- parameters -300 .. -399 ---- */
    MEC_ERR_PARAM_INDEX = -300,       /* parameter index >= MEC_PARAM_COUNT */
    MEC_ERR_PARAM_NAME = -301,        /* no parameter has this name */
    MEC_ERR_PARAM_TYPE = -302,        /* value given with the wrong type */
    MEC_ERR_PARAM_RANGE = -303,       /* value outside the parameter's [min, max] */
    MEC_ERR_PARAM_READ_ONLY = -304,   /* parameter cannot be set */

    /* ---- trajectory -400 .. -499 ---- */
    MEC_ERR_TRAJ_DURATION = -400,     /* segment duration zero or above the maximum */
    MEC_ERR_TRAJ_VALUE = -401,        /* a segment state value outside its Q-format range */
    MEC_ERR_TRAJ_FULL = -402,         /* no room for another segment */
    MEC_ERR_TRAJ_EMPTY = -403,        /* no segment loaded */
    MEC_ERR_TRAJ_SEQUENCE = -404,     /* segment out of order or trajectory not complete */
    MEC_ERR_TRAJ_START = -405,        /* trajectory starts away from the robot's pose */

    /* ---- odometry -500 .. -599 ---- */
    MEC_ERR_ODOM_DELTA = -500,        /* a count delta beyond MEC_ODOM_MAX_DELTA_COUNTS, or a rate beyond rate_plaus_q16 */
    MEC_ERR_ODOM_STEP = -501,         /* one update would move more than the per-step limit */
    MEC_ERR_ODOM_MODE = -502,         /* unknown integration mode or counter width */

    /* ---- kinematics, allocation, control -600 .. -699 ---- */
    MEC_ERR_CTRL_INPUT = -600         /* a control input outside its Q-format range */
};

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_STATUS_H */
