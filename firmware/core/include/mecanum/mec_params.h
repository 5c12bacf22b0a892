/*
 * mec_params.h - the parameter table: name, type, unit, range and default of every field of
 * mec_robot_params_t (mec_geometry.h), for the layers that set parameters from outside
 * (MAVLink PARAM_* by name, CAN by index, flash storage by index).
 *
 * The table is constant data, used as it is: mec_param_table[i] describes parameter index i;
 * indices and names are stable (a parameter is only ever appended, never renumbered or renamed,
 * so stored values and host tools stay valid). Every parameter is an int32_t in the unit given
 * by its name and its unit string ("um" micrometres, "mdeg" millidegrees, "mg" milligrams,
 * "g cm^2", "g mm^2", "mV", "uN m", "mrad/s", "milli", "count", "bit", "us", "uV/(rad/s)",
 * "uV/rad", "enum"), so a value with up to six decimals in SI units is exact.
 *
 * Validation happens in two layers, both on every set: the table range of the parameter alone
 * (MEC_ERR_PARAM_RANGE), then the whole robot through mec_geom_compute (its MEC_ERR_GEOM_*
 * codes: for example a roller angle inside the range but at 0 deg, or a nominal torque above the
 * stall torque). A refused set changes nothing.
 *
 * Names are at most MEC_PARAM_NAME_MAX characters (the MAVLink param_id length), upper case.
 */
#ifndef MECANUM_MEC_PARAMS_H
#define MECANUM_MEC_PARAMS_H

#include <stdint.h>

#include "mecanum/mec_control.h"
#include "mecanum/mec_geometry.h"
#include "mecanum/mec_status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_param_const {
    MEC_PARAM_COUNT = 31,    /* number of parameters = entries of mec_param_table */
    MEC_PARAM_NAME_MAX = 16  /* longest name, characters (without the terminating NUL) */
};

/* Value type of a parameter (the MAVLink MAV_PARAM_TYPE follows from it). */
enum mec_param_type {
    MEC_PARAM_TYPE_INT32 = 0   /* int32_t; the only type used so far */
};

typedef struct mec_param_desc {
    const char *name;        /* e.g. "WHEEL_R_UM"; unique */
    const char *unit;        /* unit of the stored integer, e.g. "um" */
    const char *description; /* one line, for host tools */
    uint32_t index;          /* its index in mec_param_table (stable) */
    uint32_t offset;         /* byte offset of the int32_t field in mec_robot_params_t */
    int32_t type;            /* enum mec_param_type */
    int32_t min;             /* smallest accepted value, inclusive */
    int32_t max;             /* largest accepted value, inclusive */
    int32_t default_value;   /* default; the defaults together form a valid robot */
} mec_param_desc_t;

/* The table, MEC_PARAM_COUNT entries, in index order. Constant; may be read from anywhere. */
extern const mec_param_desc_t mec_param_table[MEC_PARAM_COUNT];

/*
 * The descriptor of parameter index, or NULL when index >= MEC_PARAM_COUNT.
 * Cost: constant. Cannot fail otherwise; may be called from an interrupt.
 */
const mec_param_desc_t *mec_param_info(uint32_t index);

/*
 * Finds a parameter by name (exact, case-sensitive; the name need not be NUL-terminated after
 * MEC_PARAM_NAME_MAX characters, as in a MAVLink param_id). Writes its index to *index.
 * Returns MEC_OK, MEC_ERR_NULL, or MEC_ERR_PARAM_NAME (no such name; *index unchanged).
 * Cost: a linear search, at most MEC_PARAM_COUNT * MEC_PARAM_NAME_MAX comparisons.
 * May be called from an interrupt.
 */
mec_status_t mec_param_find(const char *name, uint32_t *index);

/* Fills every field of *params with its default. Cannot fail (params non-NULL). Constant cost. */
void mec_param_defaults(mec_robot_params_t *params);

/*
 * Reads parameter index of *params into *value.
 * Returns MEC_OK, MEC_ERR_NULL or MEC_ERR_PARAM_INDEX. Constant cost; interrupt-safe.
 */
mec_status_t mec_param_get(const mec_robot_params_t *params, uint32_t index, int32_t *value);

/*
 * Checks value against the table range of parameter index alone.
 * Returns MEC_OK, MEC_ERR_PARAM_INDEX or MEC_ERR_PARAM_RANGE. Constant cost; interrupt-safe.
 */
mec_status_t mec_param_check(uint32_t index, int32_t value);

/*
 * Sets parameter index of *params to value and recomputes *geom from the result, atomically:
 * the range is checked, then the modified copy goes through mec_geom_compute into a temporary;
 * *params and *geom are written only if both succeed.
 * Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_PARAM_INDEX, MEC_ERR_PARAM_RANGE, or a code of
 * mec_geom_compute (MEC_ERR_GEOM_*, MEC_ERR_ARG). Cost: that of mec_geom_compute; uses a
 * mec_geom_t and a mec_robot_params_t of stack. Not for the control tick or an interrupt.
 */
mec_status_t mec_param_set(mec_robot_params_t *params, mec_geom_t *geom, uint32_t index, int32_t value);

/*
 * The same for a running controller: range check, then mec_control_set_params with the
 * modified parameters (geometry and odometry gains recomputed, committed only if all succeed;
 * pose, trajectory and integrators kept). Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_PARAM_INDEX,
 * MEC_ERR_PARAM_RANGE or a code of mec_control_set_params. A refused set changes nothing.
 * Must not run concurrently with mec_control_tick on the same controller (call it between
 * ticks, from the same context). Cost: that of mec_geom_compute.
 */
mec_status_t mec_param_set_control(mec_ctl_t *ctl, uint32_t index, int32_t value);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_PARAMS_H */
