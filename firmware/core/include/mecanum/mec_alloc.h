/*
 * mec_alloc.h - feedforward allocation: minimum-energy wheel torques and motor voltages, and
 * supply saturation that keeps the motion's direction.
 *
 * Torques (docs/conventions.md, "Dynamics" and "Motor and allocation"): the generalized body
 * force F_b needed for the reference body velocity nu and body acceleration is met by the
 * minimum-energy torques M = K (K^T K)^-1 F_b; voltages follow from the motor law,
 * U = (M + C_v phi_dot) / C_u, with phi_dot = K nu. For identical motors these are also the
 * minimum-energy voltages. All matrices are precomputed in mec_geom_t.
 *
 * Formats: body acceleration a_x, a_y in Q11.20 m/s^2, omega_dot in Q11.20 rad/s^2
 * (MEC_FRAC_ACC); voltage Q15.16 V; wheel rate Q15.16 rad/s. Feedforward torques are in
 * Q11.20 N m (MEC_FRAC_TORQUE_FF, range +-2048 N m), finer than the core's general Q15.16
 * torque: the voltage is torque / C_u, and with a small geared motor (C_u = 0.008 N m/V)
 * one unit of Q16 torque would already be 2 mV.
 */
#ifndef MECANUM_MEC_ALLOC_H
#define MECANUM_MEC_ALLOC_H

#include <stdint.h>

#include "mecanum/mec_geometry.h"
#include "mecanum/mec_kinematics.h"

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Body-frame acceleration: (a_x, a_y) = Rot(-psi) (x_ddot, y_ddot), the world acceleration of
 * G expressed in body axes (not the derivative of v_x, v_y), and omega_dot.
 */
typedef struct mec_body_acc {
    int32_t ax_q20_m_s2;          /* Q11.20 m/s^2 */
    int32_t ay_q20_m_s2;          /* Q11.20 m/s^2 */
    int32_t alpha_q20_rad_s2;     /* omega_dot, Q11.20 rad/s^2 */
} mec_body_acc_t;

enum mec_alloc_const {
    MEC_FRAC_TORQUE_FF = 20
};

/* Saturation report bits (mec_alloc_saturate return value; also in mec_ctl_output_t.flags). */
enum mec_alloc_flags {
    MEC_ALLOC_SAT_NULL = 1u,      /* the null vector n was used to lower the largest |U_i| */
    MEC_ALLOC_SAT_SCALED = 2u     /* the whole command was scaled down to the supply limit */
};

/*
 * Minimum-energy wheel torques for body velocity nu and body acceleration acc:
 * torque_q20[i] = (ff_acc (a, omega_dot) - ff_cor (h) - ff_cen omega^2)_i, Q11.20 N m,
 * h = omega z x v. Rounded once per wheel, saturated to int32_t.
 * Cannot fail. Cost: 6 32x32->64 multiplies per wheel plus 3. Reentrant, ISR-safe.
 */
void mec_alloc_torques(const mec_geom_t *geom, const mec_body_vel_t *nu, const mec_body_acc_t *acc,
                       int32_t torque_q20[MEC_WHEELS]);

/*
 * Motor law: volt_q16[i] = torque_q20[i] / C_u + (C_v / C_u) rate_q16[i], Q15.16 V, rounded,
 * saturated. rate_q16 are the wheel rates the torques are applied at (K nu for feedforward).
 * Cannot fail. Cost: 8 multiplies. Reentrant, ISR-safe.
 */
void mec_alloc_voltages(const mec_geom_t *geom, const int32_t torque_q20[MEC_WHEELS],
                        const int32_t rate_q16[MEC_WHEELS], int32_t volt_q16[MEC_WHEELS]);

/*
 * Feedforward voltages in one pass, the torques and the motor law fused (mec_geom_t, ffv_*):
 * volt_q16[i] = (V_a (a_x, a_y, omega_dot) + V_q (omega v_y, -omega v_x, -omega^2))_i
 *               + (C_v / C_u) rate_q16[i],
 * with every term in Q40 V and one rounding to Q15.16, clamped to [-2^29, 2^29 - 1] (+-8192 V,
 * so that the control tick's PI sum needs no clamp of its own). rate_q16 are the wheel rates
 * K nu (the tick's reference rates). Mathematically mec_alloc_voltages of mec_alloc_torques;
 * the rounding differs (no intermediate torque), within 1 mV of the reference model over the
 * envelope (test_alloc.c). Only for a geometry with ffv_fused = 1 (otherwise its matrices are
 * zero). Cannot fail. Cost: 25 multiplies plus 3. Reentrant, ISR-safe.
 */
void mec_alloc_ff_voltages(const mec_geom_t *geom, const mec_body_vel_t *nu, const mec_body_acc_t *acc,
                           const int32_t rate_q16[MEC_WHEELS], int32_t volt_q16[MEC_WHEELS]);

/*
 * Supply saturation, in place. If max |U_i| <= limit_q16, nothing changes and 0 is returned.
 * Otherwise:
 *  1. U += alpha n with the alpha that minimises max_i |U_i + alpha n_i| (exact min-max over
 *     the crossings of the wheels' lines, six pairs of wheels, using the precomputed
 *     1/(|n_p| + |n_q|); in closed form, from the largest and the smallest sign(n_i) U_i, for a
 *     symmetric robot (mec_geom_t.null_uniform) and commands below 16384 V). Since K^T n = 0 this
 *     changes no body force: the motion is unchanged. Sets MEC_ALLOC_SAT_NULL.
 *  2. If still max |U_i| > limit_q16, every U_i is multiplied by limit / max |U_i| (one
 *     division), so the voltage vector keeps its direction; at steady state U is proportional
 *     to K nu, so the commanded body velocity keeps its direction. Sets MEC_ALLOC_SAT_SCALED.
 * After the call max |U_i| <= limit_q16 holds exactly.
 * limit_q16: Q15.16 V, > 0 (a limit <= 0 gives all-zero voltages and both flags).
 * Returns the MEC_ALLOC_SAT_* bits (0 when no saturation). Cannot fail.
 * Cost: nothing beyond 4 compares when not saturated; about 30 multiplies and one 64/32
 * division when saturated. Reentrant, ISR-safe.
 */
uint32_t mec_alloc_saturate(const mec_geom_t *geom, int32_t volt_q16[MEC_WHEELS], int32_t limit_q16);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_ALLOC_H */
