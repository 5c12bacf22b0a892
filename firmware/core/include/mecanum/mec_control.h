/*
 * mec_control.h - the control tick: reference, world-to-body, inverse kinematics, feedforward
 * allocation, per-wheel rate PI with anti-windup, supply saturation, outputs; and the
 * odometry step that follows it in each period.
 *
 * The controller is one struct owned by the caller (no globals, no allocation). A period is
 * two calls on the same encoder counts: mec_control_tick, which turns the reference and the
 * measured wheel rates into the voltages to apply, then mec_control_odometry, which turns the
 * count deltas into the pose and the slip signal (mec_control_cycle makes both calls). The
 * split lets the board write the voltages before the pose bookkeeping, and makes each part's
 * cost visible on its own. Stages of one period:
 *  1. reference: the trajectory evaluated at the current time (held when finished; zero
 *     motion when idle), then time advances by one period;
 *  2. world to body: nu = (Rot(-psi_ref) (x_dot, y_dot), psi_dot), body acceleration
 *     a = Rot(-psi_ref) (x_ddot, y_ddot), omega_dot = psi_ddot;
 *  3. inverse kinematics: rate_ref = K nu;
 *  4. feedforward: minimum-energy torques and voltages (mec_alloc.h);
 *  5. measured wheel rates from the count deltas of this period (against the counts of the
 *     last odometry step), and their plausibility: a rate beyond mec_geom_t.rate_plaus_q16
 *     (MEC_GEOM_RATE_MARGIN times the wheel's no-load rate at the supply limit) is an encoder
 *     glitch: the tick's voltages are zero and the odometry step that follows refuses the
 *     counts (mec_odom_refuse: MEC_ERR_ODOM_DELTA);
 *  6. PI per wheel on rate_ref - rate_meas, added to the feedforward voltage;
 *  7. supply saturation (null vector first, then one common scale), flags;
 *  8. anti-windup by conditional integration: a wheel's integrator advances only when the
 *     command was not saturated, or when its error drives the command back from the limit;
 *     integrators are also clamped to the supply limit;
 *  9. outputs (mec_ctl_output_t: what the servo loop needs); end of mec_control_tick;
 * 10. mec_control_odometry: the odometry update (mec_odometry.h) and the slip flag: the
 *     residual n . rate_meas of the tick's measured rates, low-pass filtered (enum
 *     mec_ctl_slip).
 * Telemetry (world reference position, body-frame reference, feedforward torques, the
 * odometry step's body velocity and unfiltered slip) is not computed per tick:
 * mec_control_snapshot gives it for the last tick, with the same bits, at the telemetry rate.
 * When idle (no trajectory loaded, or after mec_control_stop) the voltages are zero and the
 * integrators stay cleared; odometry still runs.
 *
 * Formats as in mec_fix.h: voltages Q15.16 V, wheel rates Q15.16 rad/s.
 */
#ifndef MECANUM_MEC_CONTROL_H
#define MECANUM_MEC_CONTROL_H

#include <stdint.h>

#include "mecanum/mec_alloc.h"
#include "mecanum/mec_geometry.h"
#include "mecanum/mec_kinematics.h"
#include "mecanum/mec_odometry.h"
#include "mecanum/mec_status.h"
#include "mecanum/mec_traj.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Bits of mec_ctl_output_t.flags. */
enum mec_ctl_flags {
    MEC_CTL_FLAG_SAT_NULL = 1u,      /* = MEC_ALLOC_SAT_NULL: null vector used against the limit */
    MEC_CTL_FLAG_SAT_SCALED = 2u,    /* = MEC_ALLOC_SAT_SCALED: command scaled to the limit */
    MEC_CTL_FLAG_TRAJ_DONE = 4u,     /* the trajectory has finished; the reference holds */
    MEC_CTL_FLAG_SLIP = 8u,          /* |slip residual| above the slip threshold */
    MEC_CTL_FLAG_ODOM_FAULT = 16u,   /* this period's counts were refused (implausible rate, a
                                      * step odometry refused, or the last period's odometry
                                      * step missing); voltages zeroed */
    MEC_CTL_FLAG_IDLE = 32u,         /* no trajectory running: voltages zero */
    MEC_CTL_FLAG_INTEG_HELD = 64u    /* anti-windup held at least one integrator */
};

enum mec_ctl_mode {
    MEC_CTL_IDLE = 0,
    MEC_CTL_RUN = 1
};

/* Inputs of one tick: raw encoder counters (a 16-bit counter in the low 16 bits). */
typedef struct mec_ctl_input {
    uint32_t enc_counts[MEC_WHEELS];
} mec_ctl_input_t;

/* Outputs of one tick: what the servo loop needs. Telemetry is mec_control_snapshot. */
typedef struct mec_ctl_output {
    int32_t volt_q16[MEC_WHEELS];        /* motor voltages to apply, |.| <= supply limit */
    int32_t volt_ff_q16[MEC_WHEELS];     /* feedforward voltages (before feedback, saturation) */
    int32_t rate_ref_q16[MEC_WHEELS];    /* reference wheel rates */
    int32_t rate_meas_q16[MEC_WHEELS];   /* measured rates (count delta / period), +-16384 rad/s */
    int32_t slip_q16_rad_s;              /* filtered slip residual (MEC_CTL_SLIP_FILTER_SHIFT),
                                          * as of the period's odometry step */
    uint32_t flags;                      /* enum mec_ctl_flags (SLIP from the odometry step) */
    mec_status_t status;                 /* the period's status: the tick's, or the odometry
                                          * step's when the tick's was MEC_OK */
} mec_ctl_output_t;

/*
 * Telemetry of the last tick (mec_control_snapshot): everything the tick no longer computes
 * itself, with the same bits the tick computed before these moved out of it.
 */
typedef struct mec_ctl_snapshot {
    mec_traj_ref_t ref;                  /* world-frame reference of the tick (idle: the pose at
                                          * the tick's start, zero motion) */
    mec_body_vel_t nu_ref;               /* body-frame reference velocity */
    mec_body_acc_t acc_ref;              /* body-frame reference acceleration */
    int32_t torque_ff_q20[MEC_WHEELS];   /* feedforward torques, Q11.20 N m (mec_alloc_torques) */
    int32_t odom_vel_q24[MEC_DOF];       /* measured body velocity of the last odometry step */
    int32_t slip_step_q16_rad_s;         /* unfiltered slip residual of the tick's step (0 when
                                          * odometry refused it) */
    uint32_t tick;                       /* ctl->ticks after the tick described */
} mec_ctl_snapshot_t;

/*
 * The slip flag. The per-tick residual r = n . phi_dot of quantised counts is not a slip
 * signal: one count of one wheel in one period is already |n_i| 2 pi / (cpr T) (3 rad/s on a
 * 2048-count encoder at 1 kHz), so the tick filters it, y += (r - y) / 2^MEC_CTL_SLIP_FILTER_SHIFT
 * (a first-order low-pass with a time constant of about 16 periods), and flags |y| above the
 * effective threshold of mec_geom_t (slip_flag_q16), which is never below the quantisation
 * floor of the filtered residual (mec_geometry.h). A clean run of quantised counts therefore
 * never raises the flag; a wheel whose counts run off by more than the threshold does.
 */
enum mec_ctl_slip {
    MEC_CTL_SLIP_FILTER_SHIFT = MEC_CTL_SLIP_FLOOR_SHIFT
};

/*
 * The controller. All fields are owned by the mec_control_* functions; read them freely
 * (telemetry), write them only through the functions. Size: about 1.4 kB (1,360 B on 32-bit ARM).
 */
typedef struct mec_ctl {
    /* the per-tick state first, then the geometry (whose tick scalars come first): on
     * Cortex-M0+ a load or store reaches only the first 128 bytes of a structure in one
     * instruction */
    int32_t integ_q24[MEC_WHEELS];   /* PI integrators, Q7.24 V */
    int32_t mode;                    /* enum mec_ctl_mode */
    uint32_t ticks;                  /* ticks since init (wraps) */
    uint32_t sat_ticks;              /* monotonic: ticks with supply saturation */
    uint32_t odom_faults;            /* monotonic: periods whose counts odometry refused */
    uint32_t odom_seq;               /* ticks at the last odometry step (= ticks between periods) */
    mec_status_t meas_status;        /* the last tick's verdict on its counts, for odometry */
    int32_t slip_filt_q16;           /* filtered slip residual, Q15.16 rad/s */
    /* what mec_control_snapshot needs of the last tick */
    int32_t last_tick;               /* 0 none since init/start/stop/set_params; else 1 + mode */
    mec_status_t last_status;        /* the last odometry step's status */
    uint32_t ref_index;              /* trajectory segment and time of the last tick's reference */
    uint32_t ref_elapsed_us;
    mec_geom_t geom;
    mec_robot_params_t params;
    mec_odom_t odom;
    mec_traj_t traj;
    mec_pose_t ref_hold;             /* idle: the pose at the last tick's start */
} mec_ctl_t;

/*
 * Initialises *ctl from params: computes the geometry (mec_geom_compute), configures odometry
 * and resets its pose to *pose (x, y in Q31.32 m, heading) with reference counts counts; mode
 * idle. Returns MEC_OK, MEC_ERR_NULL, or a code of mec_geom_compute / mec_odom_configure
 * (then *ctl is unchanged). Cost: that of mec_geom_compute; not for the tick or an interrupt.
 */
mec_status_t mec_control_init(mec_ctl_t *ctl, const mec_robot_params_t *params, const mec_pose_t *pose,
                              const uint32_t counts[MEC_WHEELS]);

/*
 * Replaces the parameters atomically: the geometry and the odometry gains are recomputed into
 * temporaries and committed only if both succeed; a refused set changes nothing. The pose, the
 * trajectory and the integrators are kept. Same codes and cost as mec_control_init.
 */
mec_status_t mec_control_set_params(mec_ctl_t *ctl, const mec_robot_params_t *params);

/*
 * Loads a trajectory (mec_traj_load; the segment buffer must outlive the run) and starts it at
 * the next tick; clears the integrators. On failure the controller keeps its previous mode and
 * trajectory. Returns MEC_OK, MEC_ERR_NULL or a mec_traj_load code (*bad_index as there).
 * Cost: that of mec_traj_load. Not for an interrupt.
 */
mec_status_t mec_control_start(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index);

/*
 * As mec_control_start, with the per-segment coefficients computed at load into cache
 * (mec_traj_load_cached), so that no tick pays for a segment switch.
 */
mec_status_t mec_control_start_cached(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                      uint32_t count, mec_traj_coef_t *cache, uint32_t *bad_index);

/* Idle: zero voltages from the next tick on, integrators cleared. Cannot fail (ctl non-NULL). */
void mec_control_stop(mec_ctl_t *ctl);

/*
 * The control tick of one period: stages 1-9 above. Fills *out completely (slip_q16_rad_s
 * with the filter's value before this period's odometry step) and returns MEC_OK, or:
 *   MEC_ERR_NULL          a pointer is NULL (nothing changes)
 *   MEC_ERR_ODOM_DELTA    a measured rate is implausible (stage 5): the voltages are zero for
 *                         this period, the integrators hold, MEC_CTL_FLAG_ODOM_FAULT is set,
 *                         and the odometry step that follows refuses these counts;
 *   MEC_ERR_STATE         the last tick was not followed by its odometry step, so the deltas
 *                         span more than one period: voltages zero, integrators hold,
 *                         MEC_CTL_FLAG_ODOM_FAULT set; the odometry step that follows
 *                         integrates the counts as usual (nothing of the pose is lost).
 * Either way the tick is otherwise complete (time advances), so the loop can continue. The
 * voltages may be applied as soon as it returns; mec_control_odometry zeroes them only when it
 * refuses the step, which needs a displacement of more than 0.5 m in one period.
 * Cost: constant except at a segment switch (one segment computation); one sin/cos and, only
 * when the null step leaves a saturated command above the limit, one 64/32 division. Measured:
 * docs/firmware-core.md, "Cost of one tick"; a segment switch adds about 55,000 instructions
 * (M3/M4) and 230,000 (M0+) unless the trajectory was started with mec_control_start_cached.
 * May be called from the timer interrupt, provided nothing else uses *ctl meanwhile.
 */
mec_status_t mec_control_tick(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out);

/*
 * The odometry step of the period, after its tick, on the same counts and with the output the
 * tick filled (it reads out->rate_meas_q16): the pose update (mec_odom_update, or
 * mec_odom_refuse when the tick found the counts implausible), the slip residual of the
 * measured rates into the filter, and out->slip_q16_rad_s, MEC_CTL_FLAG_SLIP and, when the
 * tick's status was MEC_OK, out->status. Returns MEC_OK, or:
 *   MEC_ERR_NULL          a pointer is NULL (nothing changes)
 *   MEC_ERR_STATE         no tick since the last odometry step (nothing changes)
 *   MEC_ERR_ODOM_DELTA, MEC_ERR_ODOM_STEP  the step is refused: the pose and the slip filter
 *                         hold, out->volt_q16 is zeroed, MEC_CTL_FLAG_ODOM_FAULT is set and
 *                         odom_faults increments.
 * Cost: constant (three rows of products over the four wheels, one sin/cos, the slip
 * residual); measured in docs/firmware-core.md. Same context rules as mec_control_tick.
 */
mec_status_t mec_control_odometry(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out);

/*
 * One whole period: mec_control_tick then mec_control_odometry (the latter skipped only when
 * the tick returns MEC_ERR_NULL). Returns the tick's status if it is not MEC_OK, else the
 * odometry step's; *out as both leave it.
 */
mec_status_t mec_control_cycle(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out);

/*
 * The world-frame reference of the last tick (positions evaluated here, not in the tick):
 * equal, bit for bit, to what mec_traj_eval gave at that tick's time; when the last tick was
 * idle, the pose at its start with zero motion. Valid until the next mec_control_start, _stop
 * or _set_params.
 * Returns MEC_OK, MEC_ERR_NULL, or MEC_ERR_STATE (no tick since init, start, stop or
 * set_params; or the trajectory's segment buffer changed). Cost: about 20 products; after a
 * segment switch of a trajectory started without a cache, one segment computation (about
 * 55,000 instructions on M3/M4). Reentrant for a const *ctl; not inside the tick's interrupt.
 */
mec_status_t mec_control_reference(const mec_ctl_t *ctl, mec_traj_ref_t *ref);

/*
 * Telemetry of the last tick (mec_ctl_snapshot_t), computed from the stored state with the
 * same functions and bits as the tick used to: the reference (mec_control_reference), its
 * rotation to body axes, the feedforward torques, the odometry step's velocity and slip.
 * Returns as mec_control_reference. Cost: measured in docs/firmware-core.md ("Cost of one
 * tick"); at a 50 Hz telemetry rate it is a small fraction of a 1 kHz tick's budget. Not for
 * the tick's interrupt (call it from the main loop, between ticks).
 */
mec_status_t mec_control_snapshot(const mec_ctl_t *ctl, mec_ctl_snapshot_t *snap);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_CONTROL_H */
