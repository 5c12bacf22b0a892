/*
 * float_tick.h - the control tick written in single-precision float, for comparison only.
 *
 * The same stages and the same algorithms as the fixed-point core's tick (mec_control.h),
 * written the way one would write them for an FPU: the trajectory's quintic Hermite segments
 * (coefficients computed at each segment switch, Horner's rule per tick), world-to-body
 * rotation, inverse kinematics phi_dot = K nu, minimum-energy feedforward torques and the motor
 * law, per-wheel PI rate feedback with anti-windup, the null-space and scaling supply
 * saturation, odometry by least squares over four wheels with midpoint or exact-arc
 * integration and the slip residual. Matrices are precomputed by ft_setup() from the same mec_robot_params_t that
 * the fixed-point core reads, so both ticks run the same robot.
 *
 * This code exists to be counted (firmware/bench, `make bench`); it is not part of the product
 * and its accuracy is not a product claim (a float position loses resolution far from the
 * origin, which is one of the reasons the core is fixed point).
 *
 * Built soft-float for Cortex-M0+ and M3 (every operation a libgcc call) and with the FPU
 * (-mfloat-abi=hard -mfpu=fpv4-sp-d16) for Cortex-M4.
 */
#ifndef MECANUM_BENCH_FLOAT_TICK_H
#define MECANUM_BENCH_FLOAT_TICK_H

#include <stdint.h>

#include "mecanum/mec_geometry.h"
#include "mecanum/mec_traj.h"

#define FT_WHEELS 4

typedef struct ft_geom {
    float k[FT_WHEELS][3];          /* phi_dot = K nu, rad/s per m/s (rad/s) */
    float kinv[3][FT_WHEELS];       /* nu = K^+ phi_dot */
    float null_vec[FT_WHEELS];      /* n, unit, K^T n = 0 */
    float null_abs[FT_WHEELS];      /* |n_i| */
    float sat_inv[FT_WHEELS][FT_WHEELS]; /* 1 / (|n_p| + |n_q|) */
    uint32_t null_uniform;          /* every |n_i| the same (to 1e-6): the closed-form null step */
    float ff_acc[FT_WHEELS][3];     /* N m per (a_x, a_y, omega_dot) */
    float ff_cor[FT_WHEELS][2];     /* N m per (h_x, h_y), h = omega z x v */
    float ff_cen[FT_WHEELS];        /* N m per omega^2 */
    float inv_cu;                   /* V per N m */
    float kv;                       /* V per rad/s */
    float supply_v;
    float kp;                       /* V per rad/s */
    float ki_dt;                    /* V per rad/s per tick */
    float rate_per_count;           /* rad/s per count per tick */
    float odo_disp[3][FT_WHEELS];   /* body displacement (m, m, rad) per count: K^+ 2 pi / cpr */
    float odo_vel[3][FT_WHEELS];    /* body velocity per count per tick */
    float odo_slip[FT_WHEELS];      /* slip residual n . phi_dot per count per tick */
    float slip_threshold;           /* rad/s, 0: off */
    uint32_t period_us;
    uint32_t encoder_bits;          /* 16 or 32 */
    uint32_t odom_exact;            /* 1: exact arc (MEC_ODOM_EXACT), 0: midpoint */
} ft_geom_t;

/* A trajectory state in SI float: position, velocity, acceleration of x, y, psi (world). */
typedef struct ft_state {
    float p[3];
    float v[3];
    float a[3];
} ft_state_t;

typedef struct ft_segment {
    float duration_s;
    uint32_t duration_us;
    ft_state_t end;
} ft_segment_t;

typedef struct ft_traj {
    const ft_segment_t *segs;
    uint32_t count;
    uint32_t index;
    uint32_t elapsed_us;
    float inv_duration_us;          /* tau = elapsed_us * inv_duration_us */
    ft_state_t start;
    float pos[3][6];                /* offset from start, per axis, in tau */
    float vel[3][5];
    float acc[3][4];
} ft_traj_t;

typedef struct ft_ctl {
    ft_geom_t geom;
    ft_traj_t traj;
    float integ_v[FT_WHEELS];       /* PI integrators, V */
    uint32_t enc_last[FT_WHEELS];
    int32_t enc_delta[FT_WHEELS];   /* the last tick's count deltas, for its odometry step */
    float pose[3];                  /* odometry x, y (m), psi (rad) */
    float vel_meas[3];              /* odometry body velocity of the last step */
    uint32_t ticks;
    uint32_t sat_ticks;
} ft_ctl_t;

/* Flag bits: the same values as enum mec_ctl_flags. */
enum ft_flags {
    FT_FLAG_SAT_NULL = 1u,
    FT_FLAG_SAT_SCALED = 2u,
    FT_FLAG_TRAJ_DONE = 4u,
    FT_FLAG_SLIP = 8u,
    FT_FLAG_INTEG_HELD = 64u
};

typedef struct ft_output {
    float volt_v[FT_WHEELS];
    float volt_ff_v[FT_WHEELS];
    float torque_ff_n_m[FT_WHEELS];
    float rate_ref[FT_WHEELS];
    float rate_meas[FT_WHEELS];
    float slip_rad_s;
    uint32_t flags;                 /* enum ft_flags */
    float nu_ref[3];
    float acc_ref[3];
    ft_state_t ref;
} ft_output_t;

/* Precomputes the geometry from params (not timed). Returns 0, or -1 if K^T K is singular. */
int32_t ft_setup(ft_ctl_t *ctl, const mec_robot_params_t *params);

/* Converts segments from the core's wire representation (not timed). */
void ft_segments_from_wire(ft_segment_t *out, const mec_traj_segment_t *in, uint32_t count);
void ft_state_from_wire(ft_state_t *out, const mec_traj_point_t *in);

/* Loads a trajectory (not timed): segs must outlive its use. */
void ft_traj_load(ft_traj_t *traj, const ft_state_t *start, const ft_segment_t *segs,
                  uint32_t count);

/* One control tick: raw encoder counters in, voltages out (mec_control_tick). */
void ft_tick(ft_ctl_t *ctl, const uint32_t enc_counts[FT_WHEELS], ft_output_t *out);

/* The odometry step after it, on its counts (mec_control_odometry): pose, slip and its flag. */
void ft_odometry_step(ft_ctl_t *ctl, ft_output_t *out);

#endif /* MECANUM_BENCH_FLOAT_TICK_H */
