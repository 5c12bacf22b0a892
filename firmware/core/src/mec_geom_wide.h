/*
 * mec_geom_wide.h - 128-bit two's-complement integers for set-time computations (geometry,
 * trajectory segment coefficients). Internal to the core: not a public API.
 *
 * Nothing here is meant for the control tick: the division is a 128-step shift-subtract loop.
 * All functions are pure and cannot fail except where a status is returned.
 */
#ifndef MECANUM_MEC_GEOM_WIDE_H
#define MECANUM_MEC_GEOM_WIDE_H

#include <stdint.h>

#include "mecanum/mec_status.h"

typedef struct mec_geom_i128 {
    uint64_t hi;
    uint64_t lo;
} mec_geom_i128_t;

mec_geom_i128_t mec_geom_i128_from_s64(int64_t a);
/* a * b exactly. */
mec_geom_i128_t mec_geom_i128_mul_s64(int64_t a, int64_t b);
/* a * b modulo 2^128 (callers keep |a * b| < 2^127). */
mec_geom_i128_t mec_geom_i128_mul(mec_geom_i128_t a, int64_t b);
mec_geom_i128_t mec_geom_i128_add(mec_geom_i128_t a, mec_geom_i128_t b);
mec_geom_i128_t mec_geom_i128_sub(mec_geom_i128_t a, mec_geom_i128_t b);
mec_geom_i128_t mec_geom_i128_neg(mec_geom_i128_t a);
/* a * 2^n modulo 2^128, n in [0, 127]. */
mec_geom_i128_t mec_geom_i128_shl(mec_geom_i128_t a, uint32_t n);
int mec_geom_i128_is_neg(mec_geom_i128_t a);
int mec_geom_i128_is_zero(mec_geom_i128_t a);
/* -1, 0, +1 as a < b, a == b, a > b. */
int mec_geom_i128_cmp(mec_geom_i128_t a, mec_geom_i128_t b);
/*
 * num / den rounded to nearest, ties away from zero. Returns MEC_ERR_OVERFLOW when den is 0 or
 * the quotient does not fit int64_t; MEC_OK otherwise.
 */
mec_status_t mec_geom_i128_div_s64(mec_geom_i128_t num, mec_geom_i128_t den, int64_t *q);
/* round(a / 2^n) (ties away from zero) as int64_t; MEC_ERR_OVERFLOW if it does not fit. */
mec_status_t mec_geom_i128_shr_s64(mec_geom_i128_t a, uint32_t n, int64_t *q);
/* floor(sqrt(a)) for a >= 0 (a negative a gives 0). */
uint64_t mec_geom_i128_isqrt(mec_geom_i128_t a);
/* round(a * b / c) for int64 a, b, c with c != 0; MEC_ERR_OVERFLOW if it does not fit. */
mec_status_t mec_geom_muldiv(int64_t a, int64_t b, int64_t c, int64_t *q);

/* 2 pi * 10^18, rounded: the core's value of 2 pi for set-time conversions. */
#define MEC_GEOM_TWO_PI_E18 INT64_C(6283185307179586477)
#define MEC_GEOM_E18 INT64_C(1000000000000000000)

#endif /* MECANUM_MEC_GEOM_WIDE_H */
