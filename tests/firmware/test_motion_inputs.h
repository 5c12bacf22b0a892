/*
 * test_motion_inputs.h - random motions over the operating envelope and their conversion to the
 * core's fixed-point formats, for the tests that compare the core with test_geometry_model.h.
 * Each test keeps its own generator state, so its sequence of inputs does not depend on another.
 */
#ifndef TEST_MOTION_INPUTS_H
#define TEST_MOTION_INPUTS_H

#include <math.h>
#include <stdint.h>

#include "mecanum/mec_geometry.h"
#include "mecanum/mec_kinematics.h"

typedef void (*robot_fn)(mec_robot_params_t *);

/* Uniform in [-lim, lim) from the xorshift64* generator whose state is *rng. */
static inline double urand_from(uint64_t *rng, double lim)
{
    *rng ^= *rng >> 12;
    *rng ^= *rng << 25;
    *rng ^= *rng >> 27;
    return ((double)((*rng * 2685821657736338717u) >> 11) / 9007199254740992.0 * 2.0 - 1.0) * lim;
}

/* v in Q(frac), rounded to nearest. */
static inline int32_t q(double v, int frac)
{
    return (int32_t)lround(ldexp(v, frac));
}

/* A body velocity in the envelope: speed up to 3 m/s in any direction, yaw rate up to 10 rad/s. */
static inline void random_nu(uint64_t *rng, double nu[3])
{
    const double sp = fabs(urand_from(rng, 3.0));
    const double dir = urand_from(rng, 3.14159265358979323846);
    nu[0] = sp * cos(dir);
    nu[1] = sp * sin(dir);
    nu[2] = urand_from(rng, 10.0);
}

/* nu in the core's Q24 format; nu itself becomes the quantised value, so a reference computed
 * from it sees the same input as the core. */
static inline void quantise_nu(double nu[3], mec_body_vel_t *v)
{
    v->vx_q24_m_s = q(nu[0], 24);
    v->vy_q24_m_s = q(nu[1], 24);
    v->omega_q24_rad_s = q(nu[2], 24);
    nu[0] = v->vx_q24_m_s / 16777216.0;
    nu[1] = v->vy_q24_m_s / 16777216.0;
    nu[2] = v->omega_q24_rad_s / 16777216.0;
}

#endif /* TEST_MOTION_INPUTS_H */
