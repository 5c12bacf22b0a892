/*
 * mec_geometry.h - the robot's description (parameters) and the matrices derived from it.
 *
 * Two structs:
 *  - mec_robot_params_t: what a user sets. Every field is an int32_t in a decimal SI-prefixed
 *    unit (micrometres, milligrams, millidegrees, ...), so that a value written in a robot profile
 *    with up to six decimals is represented exactly and the parameter table (mec_params.h) can
 *    point at each field with one type. The layout is stable: the parameter table refers to the
 *    fields by offset, storage keeps them by index.
 *  - mec_geom_t: everything the control tick needs, precomputed in fixed point by
 *    mec_geom_compute() when a parameter changes: the kinematic matrix K, its pseudo-inverse K^+,
 *    the null vector n of K^T, the feedforward (inverse dynamics + minimum-energy allocation)
 *    matrices, the motor constants, the controller gains per tick and the saturation tables.
 *    Nothing here is recomputed per tick.
 *
 * Frames and equations: docs/conventions.md. Wheel i sits at body position (a_i, b_i) relative
 * to G (centre of mass of the body without wheels); the roller angle delta_i is measured as in
 * thesis Fig. 2.2. K[i] = (1, -cot(delta_i), -c_i / sin(delta_i)) / R with
 * c_i = a_i cos(delta_i) + b_i sin(delta_i).
 *
 * Wheels are numbered 0..3 in C arrays for thesis wheels 1..4 (front-left, front-right,
 * rear-left, rear-right).
 */
#ifndef MECANUM_MEC_GEOMETRY_H
#define MECANUM_MEC_GEOMETRY_H

#include <stdint.h>

#include "mecanum/mec_fix.h"
#include "mecanum/mec_status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_geom_const {
    MEC_WHEELS = 4,
    MEC_DOF = 3,
    /* Fractional bits of the derived formats below. */
    MEC_FRAC_K = 20,        /* K: rad/s per m/s and per rad/s, Q11.20 */
    MEC_FRAC_KINV = 30,     /* K^+: m/s (rad/s) per rad/s, Q1.30 */
    MEC_FRAC_KINV_HI = 48,  /* K^+ in 64 bits, Q15.48, for odometry that integrates for hours */
    MEC_FRAC_NULL = 30,     /* n: unit vector, Q1.30 */
    MEC_FRAC_FF = 24,       /* feedforward: N m per m/s^2 (rad/s^2), Q7.24 */
    MEC_FRAC_FF_CEN = 30,   /* centripetal feedforward: N m per (rad/s)^2, Q1.30 */
    MEC_FRAC_INV_CU = 20,   /* 1/C_u: V per N m, Q11.20 */
    MEC_FRAC_KV = 24,       /* C_v/C_u: V per rad/s, Q7.24 */
    MEC_FRAC_CU = 24,       /* C_u N m/V and C_v N m s/rad, Q7.24 */
    MEC_FRAC_GAIN = 24,     /* kp: V per rad/s, Q7.24 */
    MEC_FRAC_GAIN_I = 30,   /* ki * period: V per rad/s per tick, Q1.30 */
    MEC_FRAC_SAT_INV = 24,  /* 1 / (|n_p| + |n_q|), Q7.24 */
    /* The control tick's slip filter: y += (r - y) / 2^shift (MEC_CTL_SLIP_FILTER_SHIFT of
     * mec_control.h is this value) */
    MEC_CTL_SLIP_FLOOR_SHIFT = 4,
    MEC_FFV_COLS = 7,       /* columns of the fused feedforward rows (ffv_q) */
    /* PI gains below which the per-term limits of the tick's PI cannot act (mec_control.c):
     * 0.25 V per rad/s, and ki * period 2^-11 V per rad/s per tick */
    MEC_GEOM_RATE_MARGIN = 4,               /* rate_plaus = margin x no-load rate (mec_geom_t) */
    MEC_GEOM_PI_FAST_KP_Q24 = 4194304,
    MEC_GEOM_PI_FAST_KI_Q30 = 524288
};

/* The limits enforced by mec_geom_compute(); a value outside gives the code named. */
enum mec_geom_limits {
    MEC_GEOM_POS_MAX_UM = 5000000,          /* |a_i|, |b_i| <= 5 m (MEC_ERR_GEOM_POSITION) */
    MEC_GEOM_RADIUS_MIN_UM = 2000,          /* 2 mm <= R (MEC_ERR_GEOM_WHEEL_RADIUS) */
    MEC_GEOM_RADIUS_MAX_UM = 1000000,       /* R <= 1 m */
    MEC_GEOM_ROLLER_MAX_MDEG = 180000,      /* -180 deg < delta_i <= 180 deg (..._ROLLER_ANGLE) */
    MEC_GEOM_ROLLER_MIN_MDEG = 5000,        /* delta_i at least 5 deg away from 0 and 180 deg */
    MEC_GEOM_MASS_MAX_MG = 1000000000,      /* m_G, m_w <= 1000 kg (MEC_ERR_GEOM_MASS) */
    MEC_GEOM_SUPPLY_MAX_MV = 100000,        /* 0 < supply <= 100 V (MEC_ERR_GEOM_SUPPLY) */
    MEC_GEOM_CPR_MAX = 16777216,            /* 4 <= counts per rev <= 2^24 (..._ENCODER) */
    MEC_GEOM_CPR_MIN = 4,
    MEC_GEOM_PERIOD_MIN_US = 100,           /* 100 us <= period <= 100 ms (..._PERIOD) */
    MEC_GEOM_PERIOD_MAX_US = 100000
};

/* Odometry integration of the pose over one step (consumed by mec_odometry.h). */
enum mec_odom_integration {
    MEC_ODOM_MIDPOINT = 0,  /* heading at the middle of the step */
    MEC_ODOM_EXACT = 1      /* exact arc for constant body velocity over the step */
};

/*
 * The robot's parameters. All int32_t, units in the names. The centre-of-mass offset is
 * expressed by the wheel positions themselves (they are relative to G); a robot described by
 * l1, l2, d1, d2 has (a, b) = (l1, d1), (l1, -d2), (-l2, d1), (-l2, -d2).
 * Motor values are datasheet values at the motor shaft; the gearbox ratio N (efficiency 1)
 * maps them to the wheel: C_u = N M_stall / U_n, C_v = N^2 (M_stall - M_n) / omega_n.
 */
typedef struct mec_robot_params {
    int32_t wheel_x_um[MEC_WHEELS];          /* a_i, body x of wheel i relative to G, um */
    int32_t wheel_y_um[MEC_WHEELS];          /* b_i, body y of wheel i relative to G, um */
    int32_t roller_angle_mdeg[MEC_WHEELS];   /* delta_i, millidegrees, (-180000, 180000] */
    int32_t wheel_radius_um;                 /* R, um */
    int32_t mass_body_mg;                    /* m_G, body without wheels, mg (> 0) */
    int32_t mass_wheel_mg;                   /* m_w, one wheel, mg (>= 0) */
    int32_t inertia_body_gcm2;               /* J_Gzz about G, g cm^2 = 1e-7 kg m^2 (>= 0) */
    int32_t inertia_wheel_z_gmm2;            /* J_w22, wheel about vertical, g mm^2 = 1e-9 kg m^2 */
    int32_t inertia_wheel_spin_gmm2;         /* J_w33, wheel about its axle, g mm^2 */
    int32_t motor_voltage_nom_mv;            /* U_n, mV (> 0) */
    int32_t motor_torque_stall_unm;          /* M_stall at the motor shaft, uN m (> 0) */
    int32_t motor_torque_nom_unm;            /* M_n at the motor shaft, uN m, [0, M_stall) */
    int32_t motor_speed_nom_mrad_s;          /* omega_n at the motor shaft at M_n, mrad/s (> 0) */
    int32_t gear_ratio_milli;                /* N * 1000 (motor turns per wheel turn), > 0 */
    int32_t supply_limit_mv;                 /* largest |U_i| the drivers can apply, mV */
    int32_t encoder_cpr;                     /* encoder counts per wheel revolution */
    int32_t encoder_bits;                    /* counter width: 16 or 32 (mec_odometry.h) */
    int32_t odom_integration;                /* enum mec_odom_integration */
    int32_t control_period_us;               /* control tick period, us */
    int32_t rate_kp_uv_per_rad_s;            /* wheel-rate PI: proportional gain, uV per rad/s */
    int32_t rate_ki_uv_per_rad;              /* wheel-rate PI: integral gain, uV per rad */
    int32_t slip_threshold_mrad_s;           /* |n . phi_dot| above this sets the slip flag; 0: off */
} mec_robot_params_t;

/*
 * The derived geometry. Written only by mec_geom_compute(); read by kinematics, allocation,
 * odometry and control. Units: per wheel rate in rad/s at the wheel; body velocity
 * nu = (v_x, v_y, omega); body acceleration (a_x, a_y, omega_dot) with a = Rot(-psi) (x_ddot,
 * y_ddot). Every entry is rounded to nearest from an exact rational computation.
 */
typedef struct mec_geom {
    /* The control tick's scalars first: on Cortex-M0+ a load reaches only the first 128 bytes
     * of a structure in one instruction (mec_ctl_t puts the geometry right after its per-tick
     * state). */
    int32_t ffv_fused;                          /* 1 when the fused matrices are in use */
    int32_t supply_q16;                         /* supply limit, V, Q15.16 */
    int32_t kp_q24;                             /* PI proportional gain, V per rad/s */
    int32_t ki_dt_q30;                          /* ki * period, V per rad/s per tick */
    int32_t pi_fast;                            /* 1: kp_q24 < MEC_GEOM_PI_FAST_KP_Q24 and
                                                 * ki_dt_q30 < MEC_GEOM_PI_FAST_KI_Q30 */
    int32_t rate_per_count_q16;                 /* 2 pi / (cpr * period): rad/s per count/tick */
    /* Plausibility limit of a measured wheel rate: MEC_GEOM_RATE_MARGIN times the no-load rate
     * at the supply limit, supply / kv (U_lim C_u / C_v), capped at 2^30 (16,384 rad/s, where
     * it cannot act). A motor turns its wheel faster only when something outside drives it;
     * a count change beyond it in one tick is an encoder glitch (mec_control.h, step 5). */
    int32_t rate_plaus_q16;
    int32_t slip_flag_q16;                      /* threshold in use: max(slip_threshold, floor); 0 off */
    uint32_t period_us;                         /* control period, us */
    /* Supply saturation (mec_alloc_saturate): sign of n_i, and whether the closed form applies */
    int32_t null_sign[MEC_WHEELS];              /* -1 where n_i < 0, else 1 */
    /* 1 when every |n_i| is the same (the symmetric robots: n = (1, -1, -1, 1) / 2): the
     * saturation's null step then has a closed form (mec_alloc.c) */
    int32_t null_uniform;
    /* the rest (an even number of words before kinv_q48: no padding inside the structure) */
    int32_t cu_q24;                             /* C_u, N m per V (wheel side) */
    int32_t cv_q24;                             /* C_v, N m s per rad (wheel side) */
    int32_t inv_cu_q20;                         /* 1 / C_u, V per N m */
    int32_t kv_q24;                             /* C_v / C_u, V per rad/s */
    int32_t rad_per_count_q30;                  /* 2 pi / cpr: wheel angle per count, rad */
    int32_t slip_threshold_q16;                 /* rad/s, the parameter; 0 disables the slip flag */
    int32_t k_q20[MEC_WHEELS][MEC_DOF];         /* K: phi_dot = K nu; |entries| < 512 */
    int32_t kinv_q30[MEC_DOF][MEC_WHEELS];      /* K^+ = (K^T K)^-1 K^T: nu = K^+ phi_dot; |.| < 1 */
    int64_t kinv_q48[MEC_DOF][MEC_WHEELS];      /* K^+ with 48 fractional bits */
    int32_t null_q30[MEC_WHEELS];               /* n: |n| = 1, K^T n = 0, first nonzero > 0 */
    /*
     * Minimum-energy feedforward torques M = K (K^T K)^-1 F_b (conventions.md, "Dynamics"),
     * split so that the tick needs no matrix product at run time:
     *   M = ff_acc (a_x, a_y, omega_dot) - ff_cor (h_x, h_y) - ff_cen omega^2,
     * with h = omega z x v = (-omega v_y, omega v_x). ff_acc = A M_rigid + J_w33 K,
     * ff_cor = J_w33 K[:, 0:2], ff_cen = A (c_x, c_y, 0), A = K (K^T K)^-1.
     */
    int32_t ff_acc_q24[MEC_WHEELS][MEC_DOF];    /* N m per m/s^2, m/s^2, rad/s^2 */
    int32_t ff_cor_q24[MEC_WHEELS][2];          /* N m per m/s^2 */
    int32_t ff_cen_q30[MEC_WHEELS];             /* N m per (rad/s)^2 */
    /*
     * The same feedforward fused with the motor law, for the control tick
     * (mec_alloc_ff_voltages): U = V_a (a_x, a_y, omega_dot) + V_q q(nu) + (C_v / C_u) K nu,
     * q(nu) = (omega v_y, -omega v_x, -omega^2), V_a = ff_acc / C_u, V_q = (ff_cor, ff_cen) / C_u.
     * Valid only when ffv_fused is 1 (every |V_a|, |V_q[:, 0:2]| < 256 V per m/s^2 and
     * |V_q[:, 2]| < 16 V per (rad/s)^2); otherwise zero, and the tick computes the torques
     * and the motor law one after the other.
     */
    /* one row per wheel, in the order the tick multiplies them: V_a (Q11.20 V per m/s^2,
     * m/s^2, rad/s^2), V_q[:, 0:2] (Q11.20 V per m/s^2), V_q[:, 2] (Q5.26 V per (rad/s)^2),
     * and C_v / C_u again (Q7.24 V per rad/s, = kv_q24), so that a wheel is one dot product */
    int32_t ffv_q[MEC_WHEELS][MEC_FFV_COLS];
    /* Quantisation floor of the control tick's filtered slip residual (mec_control.h):
     * sum |n_i| rate_per_count / 2^MEC_CTL_SLIP_FLOOR_SHIFT plus 12 units of rounding, the
     * largest |filtered residual| quantised counts of a rigid motion can give. */
    int32_t slip_floor_q16;
    /* the general robot's saturation: |n_i| and 1/(|n_p| + |n_q|) */
    int32_t null_abs_q30[MEC_WHEELS];
    int32_t sat_inv_q24[MEC_WHEELS][MEC_WHEELS];
} mec_geom_t;

/*
 * Validates params and computes every field of *geom from it.
 *
 * Returns MEC_OK, or without touching *geom:
 *   MEC_ERR_NULL               a pointer is NULL
 *   MEC_ERR_GEOM_POSITION      |wheel_x_um|, |wheel_y_um| > MEC_GEOM_POS_MAX_UM
 *   MEC_ERR_GEOM_WHEEL_RADIUS  R outside [MEC_GEOM_RADIUS_MIN_UM, MEC_GEOM_RADIUS_MAX_UM]
 *   MEC_ERR_GEOM_ROLLER_ANGLE  delta_i outside (-180, 180] deg, or |sin(delta_i)| < sin(5 deg)
 *                              (a roller parallel to the wheel's direction of motion)
 *   MEC_ERR_GEOM_RANK          rank(K) < 3 (det(K^T K) too small to invert; for example all
 *                              rollers at the same angle)
 *   MEC_ERR_GEOM_MASS          m_G <= 0, m_w < 0, or above MEC_GEOM_MASS_MAX_MG
 *   MEC_ERR_GEOM_INERTIA       an inertia < 0
 *   MEC_ERR_GEOM_MOTOR         U_n <= 0, M_stall <= 0, M_n < 0 or >= M_stall, omega_n <= 0,
 *                              N <= 0, or C_u, C_v, 1/C_u, C_v/C_u outside their Q-formats
 *   MEC_ERR_GEOM_SUPPLY        supply_limit_mv <= 0 or > MEC_GEOM_SUPPLY_MAX_MV
 *   MEC_ERR_GEOM_ENCODER       cpr outside [MEC_GEOM_CPR_MIN, MEC_GEOM_CPR_MAX], bits not 16/32
 *   MEC_ERR_GEOM_PERIOD        period outside [MEC_GEOM_PERIOD_MIN_US, MEC_GEOM_PERIOD_MAX_US]
 *   MEC_ERR_ARG                odom_integration unknown, a gain or the slip threshold < 0, or
 *                              a gain outside its Q-format
 *   MEC_ERR_GEOM_CONDITION     a derived matrix entry does not fit its Q-format: |K| >= 512
 *                              rad/m, |K^+| >= 1, a feedforward entry >= 16 N m per m/s^2
 *                              (ff_acc, ff_cor) or >= 1 N m per (rad/s)^2 (ff_cen)
 * Checks run in the order listed, so the first failing group is reported.
 *
 * Cost: about 270,000 instructions on Cortex-M4 and 750,000 on Cortex-M0+ (128-bit
 * arithmetic, about a hundred 128-bit divisions, square roots); not for the control tick. Not for interrupts (it is slow), but reentrant: no state.
 */
mec_status_t mec_geom_compute(const mec_robot_params_t *params, mec_geom_t *geom);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_GEOMETRY_H */
