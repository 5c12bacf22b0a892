/*
 * mec_odometry.h - pose from encoder counts: least squares over four wheels, midpoint or exact
 * integration, and the redundant wheel's slip residual.
 *
 * Model (docs/conventions.md): the wheel angles advance by dphi_i = 2 pi counts_i / cpr over a
 * step; the body-frame displacement is the least-squares fit over the four wheels,
 * (dx_b, dy_b, dpsi) = K^+ dphi; the world pose advances by
 *   midpoint:  (dx, dy) = Rot(psi + dpsi/2) (dx_b, dy_b)
 *   exact:     (dx, dy) = Rot(psi + dpsi/2) (dx_b, dy_b) * sin(dpsi/2) / (dpsi/2)
 * (the exact arc of a body moving with constant body velocity over the step), psi += dpsi.
 * The slip residual is r = n . phi_dot, with phi_dot = dphi / period: the part of the measured
 * wheel rates that no rigid motion explains.
 *
 * Precision. The per-count gains K^+ 2 pi / cpr are computed once (mec_odom_configure) from the
 * 48-fractional-bit K^+ of mec_geom_t with 128-bit intermediates and kept in 64 bits (Q64 m and
 * Q64 turns per count), so their relative error is below 1e-9 even for 2 mm wheels on 2^24-count
 * encoders; the position accumulates in Q31.32 m and the heading in a 64-bit binary angle
 * (2^-64 turn). Each step rounds once per output (half a unit of 2^-32 m), without bias.
 *
 * Counters. The raw counters wrap at 16 or 32 bits (params->encoder_bits); the delta of one
 * step is the wrapped unsigned difference read as signed, so a counter may wrap any number of
 * times over the run, but not move more than half its range within one step.
 *
 * Ownership: the caller owns mec_odom_t (no allocation, no globals). One instance is not
 * reentrant; distinct instances are independent. Nothing here blocks.
 */
#ifndef MECANUM_MEC_ODOMETRY_H
#define MECANUM_MEC_ODOMETRY_H

#include <stdint.h>

#include "mecanum/mec_fix.h"
#include "mecanum/mec_geometry.h"
#include "mecanum/mec_status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_odom_limits {
    /* Largest |count delta| of one wheel in one step; beyond it the step is refused. */
    MEC_ODOM_MAX_DELTA_COUNTS = 16777216,
    /* Largest body displacement of one step, in Q31.32 m (0.5 m) and heading, binary angle
     * units (1/8 turn); beyond either the step is refused (MEC_ERR_ODOM_STEP). */
    MEC_ODOM_MAX_STEP_Q32_M = 2147483647,
    MEC_ODOM_MAX_STEP_BANGLE = 536870912
};

/* A pose in the world frame. */
typedef struct mec_pose {
    int64_t x_q32_m;          /* x of G, Q31.32 m */
    int64_t y_q32_m;          /* y of G, Q31.32 m */
    mec_bangle64_t heading;   /* psi, 2^64 units per turn; heading >> 32 is a mec_bangle_t */
} mec_pose_t;

/*
 * A gain row in 64 bits, split for signed 32x32->64 products: gain_i = (hi_i 2^32 + lo_i)
 * 2^-frac, both halves signed (lo_i in [-2^31, 2^31)), frac fixed per row (see mec_odom_t).
 */
typedef struct mec_odom_gain_row {
    int32_t hi[MEC_WHEELS];
    int32_t lo[MEC_WHEELS];
} mec_odom_gain_row_t;

/*
 * Odometry state. Configuration fields are written by mec_odom_configure only; state fields by
 * mec_odom_reset and mec_odom_update. The last-step outputs are valid after a successful update.
 */
typedef struct mec_odom {
    /* configuration */
    mec_odom_gain_row_t disp[2];     /* dx_b, dy_b per count: Q64 m (|gain| < 0.5 m) */
    mec_odom_gain_row_t turn;        /* dpsi per count: Q64 turns (|gain| < 0.5 turn) */
    mec_odom_gain_row_t slip;        /* n . phi_dot per count per step: Q48 rad/s (< 32768) */
    int32_t inv_period_q16;          /* 1 / period, Q15.16 1/s */
    int32_t two_pi_inv_period_q15;   /* 2 pi / period, Q16.15 rad/s per turn */
    uint32_t counter_bits;           /* 16 or 32 */
    int32_t integration;             /* enum mec_odom_integration */
    /* state */
    mec_pose_t pose;
    uint32_t last_counts[MEC_WHEELS]; /* raw counter values at the last step */
    uint32_t fault_count;            /* monotonic: refused steps (MEC_ERR_ODOM_*) since reset */
    /* the count deltas of the last successful step (zero after mec_odom_reset): everything
     * mec_odom_velocity and mec_odom_slip need to compute the step's body velocity and slip
     * residual on request with the gains above (telemetry, not needed by the control tick) */
    int32_t step_delta[MEC_WHEELS];
} mec_odom_t;

/*
 * Computes the gains of *odom from the robot parameters and the geometry computed from them
 * (mec_geom_compute), keeping the pose and the counters: call it after every parameter change.
 * Uses params->encoder_cpr, encoder_bits, odom_integration, control_period_us and
 * geom->kinv_q48, null_q30.
 *
 * Returns MEC_OK, or without changing *odom:
 *   MEC_ERR_NULL          a pointer is NULL
 *   MEC_ERR_GEOM_ENCODER  encoder_cpr outside [MEC_GEOM_CPR_MIN, MEC_GEOM_CPR_MAX], or
 *                         encoder_bits not 16 or 32
 *   MEC_ERR_GEOM_PERIOD   control_period_us outside [MEC_GEOM_PERIOD_MIN_US, ..._MAX_US]
 *   MEC_ERR_ODOM_MODE     odom_integration not an enum mec_odom_integration value
 *   MEC_ERR_GEOM_CONDITION a gain does not fit its format: more than 0.5 m or 0.5 turn per
 *                         count, or a slip gain above 32768 rad/s per count per step (a wheel
 *                         of nearly 1 m on a 4-count encoder); such a robot cannot use odometry
 * Cost: about 30 128-bit multiply/divide sequences (64-bit divisions), a few thousand
 * instructions; not for the control tick, not for an interrupt. Reentrant.
 */
mec_status_t mec_odom_configure(mec_odom_t *odom, const mec_robot_params_t *params,
                                const mec_geom_t *geom);

/*
 * Sets the pose and the reference counter values (raw, as read from the encoders; a 16-bit
 * counter is given in the low 16 bits), and clears fault_count and the last-step outputs.
 * Call once after mec_odom_configure and whenever the pose is re-initialised.
 * Returns MEC_OK or MEC_ERR_NULL. Cost: constant, tiny; may be called from an interrupt.
 */
mec_status_t mec_odom_reset(mec_odom_t *odom, const mec_pose_t *pose,
                            const uint32_t counts[MEC_WHEELS]);

/*
 * One odometry step from the raw counter values now (same convention as mec_odom_reset).
 * The step is one control period (the velocity and slip outputs assume it; the pose does not).
 *
 * Returns MEC_OK and advances the pose, or:
 *   MEC_ERR_NULL         a pointer is NULL (nothing changes)
 *   MEC_ERR_ODOM_DELTA   some |count delta| > MEC_ODOM_MAX_DELTA_COUNTS
 *   MEC_ERR_ODOM_STEP    the step's body displacement or heading change exceeds its limit
 * On MEC_ERR_ODOM_* the pose and outputs are unchanged, the reference counters take the new
 * values (so one glitch loses one step instead of every later one) and fault_count increments.
 *
 * The step limits, exactly: refused when a body displacement rounded to Q31.32 m is outside
 * +-MEC_ODOM_MAX_STEP_Q32_M, or when the heading change exceeds MEC_ODOM_MAX_STEP_BANGLE 2^32
 * in 2^-64 turn (1/8 turn) in magnitude.
 * The step's body velocity and slip residual are not computed here: mec_odom_velocity and
 * mec_odom_slip give them from the stored count deltas on request.
 * Cost: 28 signed 32x32->64 multiplies (7 more with MEC_ODOM_EXACT), one sin/cos, no
 * division, no loop; constant time. Counted in emulation (docs/firmware-core.md, "Cost of
 * one tick").
 * May be called from an interrupt if nothing else uses *odom meanwhile.
 */
mec_status_t mec_odom_update(mec_odom_t *odom, const uint32_t counts[MEC_WHEELS]);

/*
 * Refuses the step to the raw counter values now as the caller's decision (the control tick's
 * plausibility check of the measured rates, mec_control.h): the pose and the last-step outputs
 * are unchanged, the reference counters take the new values, fault_count increments, exactly
 * as for a step mec_odom_update refuses. Returns MEC_ERR_ODOM_DELTA (MEC_ERR_NULL, changing
 * nothing, for a NULL pointer). Cost: constant, tiny.
 */
mec_status_t mec_odom_refuse(mec_odom_t *odom, const uint32_t counts[MEC_WHEELS]);

/*
 * Body velocity over the last successful step, Q7.24 m/s and rad/s: the Q32 body displacement
 * (before the arc factor) times inv_period_q16 and the Q64 heading change times
 * two_pi_inv_period_q15 (error below 1.2e-10 m / period + 8e-7 relative: 1.2e-7 m/s and
 * 1e-8 rad/s at 1 kHz); zero after mec_odom_reset. The displacement and the heading change
 * are recomputed from the stored count deltas, the same values as in the step; if the gains
 * changed since (mec_odom_configure), they are the deltas under the new gains, the
 * displacement saturated to 32 bits. Cannot fail (odom non-NULL). Cost: the step's 24
 * products plus three; for telemetry. Reentrant.
 */
void mec_odom_velocity(const mec_odom_t *odom, int32_t vel_q24[MEC_DOF]);

/*
 * Slip residual of the last successful step, n . phi_dot with phi_dot = dphi / period, Q15.16
 * rad/s, from the exact per-count gains (one rounding); zero after mec_odom_reset. Per step it
 * is quantised: one count of one wheel in one period is |n_i| 2 pi / (cpr period) (the control
 * tick's slip flag uses a filtered residual, mec_control.h). Like mec_odom_velocity, it uses
 * the gains of the last mec_odom_configure. Cannot fail (odom non-NULL).
 * Cost: eight products; for telemetry. Reentrant.
 */
int32_t mec_odom_slip(const mec_odom_t *odom);

/* The heading of a pose as a 32-bit binary angle, rounded to nearest. Cannot fail. */
mec_bangle_t mec_pose_heading(const mec_pose_t *pose);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_ODOMETRY_H */
