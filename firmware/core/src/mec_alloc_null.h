/*
 * mec_alloc_null.h - the closed form of the supply saturation's null step for a robot whose
 * |n_i| are all the same (mec_geom_t.null_uniform), and the final scaling. Internal to the
 * core: mec_alloc_saturate uses it, and so does the control tick, which finds the extremes in
 * its PI pass and steps the command and the anti-windup in one pass over the wheels
 * (mec_control.c). One definition, so that both give the same bits.
 *
 * With w_i = sign(n_i) U_i and a = |n_i|, |U_i + alpha n_i| = |w_i + t| for t = alpha a, so the
 * min-max over alpha is the t that centres the extremes of w: t = -(max w + min w) / 2, where
 * max |w_i + t| = (max w - min w) / 2. Here t is the floor of that quotient negated, so that
 * the largest |w_i + t| is ceil((max w - min w) / 2), within half a unit of the exact optimum.
 */
#ifndef MECANUM_MEC_ALLOC_NULL_H
#define MECANUM_MEC_ALLOC_NULL_H

#include <stdint.h>

#include "mecanum/mec_geometry.h"
#include "mec_ctl_fast.h"

/* The closed form's domain: |U_i| < 2^30 (the control tick's commands, in practice). There
 * |w| < 2^30, |max w + min w| < 2^31 and |U_i + sign(n_i) t| < 2^31: nothing overflows. */
#define MEC_ALLOC_NULL_UNIFORM_MAX_Q16 0x3FFFFFFF

/*
 * The step t from hi = max w and lo = min w (both inside +-MEC_ALLOC_NULL_UNIFORM_MAX_Q16),
 * with *m = max |w| = max(hi, -lo) on entry. If the step lowers the largest magnitude, *m
 * becomes the new one (hi + t) and t is returned; otherwise (rounding: max w + min w is 0, 1
 * or -1) *m is kept and 0 is returned, and the command is left as it is. t != 0 exactly when
 * the step is taken. The caller adds sign(n_i) t to every U_i.
 */
static inline int32_t mec_alloc_null_uniform_step(int32_t hi, int32_t lo, int32_t *m)
{
    const int32_t t = -mec_asr_s32(hi + lo, 1u);
    const int32_t m2 = hi + t;
    if (m2 < *m) {
        *m = m2;
        return t;
    }
    return 0;
}

/* Scales the command so that max |U_i| = m comes to the limit (m > limit > 0): scale =
 * limit / m < 1 in Q31, rounded down, and magnitudes rounded down, so the result never exceeds
 * the limit. The one division of the tick. */
void mec_alloc_scale_to_limit(int32_t volt_q16[MEC_WHEELS], int32_t m, int32_t limit_q16);

#endif /* MECANUM_MEC_ALLOC_NULL_H */
