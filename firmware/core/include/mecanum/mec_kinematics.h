/*
 * mec_kinematics.h - inverse and forward kinematics of the four-wheel Mecanum robot.
 *
 * phi_dot = K nu (inverse), nu = K^+ phi_dot (least squares over four wheels), and the slip
 * residual r = n . phi_dot: the part of measured wheel rates that no rigid motion explains.
 * K, K^+ and n come from mec_geom_compute() (mec_geometry.h); nothing here builds a matrix.
 *
 * Formats: body velocity v_x, v_y in Q7.24 m/s, omega in Q7.24 rad/s (MEC_FRAC_VEL); wheel rates
 * in Q15.16 rad/s (MEC_FRAC_RATE). Each output is one rounding of an exact 64-bit sum.
 */
#ifndef MECANUM_MEC_KINEMATICS_H
#define MECANUM_MEC_KINEMATICS_H

#include <stdint.h>

#include "mecanum/mec_geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Body-frame velocity of G: nu = (v_x, v_y, omega). */
typedef struct mec_body_vel {
    int32_t vx_q24_m_s;       /* forward, Q7.24 m/s */
    int32_t vy_q24_m_s;       /* left, Q7.24 m/s */
    int32_t omega_q24_rad_s;  /* counter-clockwise, Q7.24 rad/s */
} mec_body_vel_t;

/*
 * Inverse kinematics: rate_q16[i] = (K nu)_i, Q15.16 rad/s, rounded to nearest, clamped to
 * [-2^30, 2^30 - 1] (+-16384 rad/s, the range of the control tick's measured rates; only
 * reachable for body speeds far beyond any robot).
 * Error against exact arithmetic on the same K: below 1e-5 rad/s for |K| entries < 512.
 * Cannot fail (geom must come from a successful mec_geom_compute; pointers non-NULL).
 * Cost: 12 32x32->64 multiplies. Reentrant, may be called from an interrupt.
 */
void mec_kin_inverse(const mec_geom_t *geom, const mec_body_vel_t *nu, int32_t rate_q16[MEC_WHEELS]);

/*
 * Forward kinematics, least squares over the four wheels: nu = K^+ phi_dot, rounded, saturated.
 * rate_q16: wheel rates, Q15.16 rad/s. Cannot fail. Cost: 12 multiplies. Reentrant, ISR-safe.
 */
void mec_kin_forward(const mec_geom_t *geom, const int32_t rate_q16[MEC_WHEELS], mec_body_vel_t *nu);

/*
 * Slip residual r = n . phi_dot in Q15.16 rad/s (0 for any rigid motion without slip).
 * Cannot fail. Cost: 4 multiplies. Reentrant, ISR-safe.
 */
int32_t mec_kin_residual(const mec_geom_t *geom, const int32_t rate_q16[MEC_WHEELS]);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_KINEMATICS_H */
