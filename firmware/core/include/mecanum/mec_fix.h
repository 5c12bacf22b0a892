/*
 * mec_fix.h - fixed-point formats and arithmetic of the Mecanum firmware core.
 *
 * The whole core computes in two's-complement integers. This header is the one place where the
 * Q-formats are defined; every other header names its quantities in these formats.
 *
 * Notation: "Qm.n" is a signed integer holding value * 2^n with m integer bits (m+n+1 bits in
 * all, the sign included). "Qn" alone gives only the fractional bits.
 *
 * ---- Q-formats per quantity --------------------------------------------------------------
 *
 *  quantity                     C type    format        range                resolution
 *  position x, y (world)        int64_t   Q31.32 m      +-2.1e9 m            2.3e-10 m
 *  length (geometry, per tick)  int32_t   Q7.24 m       +-128 m              6.0e-8 m
 *  heading                      uint32_t  binary angle  wraps at one turn    1.46e-9 rad
 *  heading accumulator          uint64_t  binary angle  wraps at one turn    3.4e-19 rad
 *  small angle in radians       int32_t   Q2.29 rad     +-4 rad              1.9e-9 rad
 *  sin, cos, unit-vector parts  int32_t   Q1.30         [-1, +1]             9.3e-10
 *  body velocity v_x, v_y       int32_t   Q7.24 m/s     +-128 m/s            6.0e-8 m/s
 *  yaw rate omega               int32_t   Q7.24 rad/s   +-128 rad/s          6.0e-8 rad/s
 *  wheel rate phi_dot           int32_t   Q15.16 rad/s  +-32768 rad/s        1.5e-5 rad/s
 *  linear acceleration          int32_t   Q11.20 m/s^2  +-2048 m/s^2         9.5e-7 m/s^2
 *  angular acceleration         int32_t   Q11.20 rad/s^2 +-2048 rad/s^2      9.5e-7 rad/s^2
 *  voltage                      int32_t   Q15.16 V      +-32768 V            1.5e-5 V
 *  torque                       int32_t   Q15.16 N m    +-32768 N m          1.5e-5 N m
 *  force                        int32_t   Q15.16 N      +-32768 N            1.5e-5 N
 *  time stamp                   uint32_t  microseconds  wraps after 71.6 min 1 us
 *  encoder count                uint16_t or uint32_t, raw counter, wraps (see mec_odometry.h)
 *
 * Why these: a wheel rate is (velocity) / R with R down to 10 mm, so the velocity needs about
 * 7 more fractional bits than the wheel rate for the rounding of the velocity not to dominate the
 * 1e-4 rad/s accuracy target; Q7.24 gives 6e-8 m/s, which maps to 6e-6 rad/s at R = 10 mm.
 * Positions need 1 km with sub-micrometre steps, so 64 bits. The heading is a binary angle:
 * 2^32 units per turn, so adding and subtracting angles wraps modulo one turn by the rules of
 * unsigned arithmetic, with no branch and no undefined behaviour; the odometry keeps a 64-bit
 * accumulator whose top 32 bits are the heading, so that 3.6 million steps of rounding do not
 * drift.
 *
 * Module-specific formats (matrix coefficients, gains) are declared by the module, in terms of
 * the fractional-bit constants below; MEC_FRAC_* names the fractional bits of each format.
 *
 * ---- Arithmetic contract ------------------------------------------------------------------
 *
 * - No function here invokes undefined behaviour for any argument: no signed overflow, no
 *   left shift of a negative value, no shift by the width or more. Right shifts of negative
 *   values are written in a form whose result the C standard defines (floor division), so the
 *   results are bit-identical on every compiler and target.
 * - "rshr" rounds to nearest with ties toward +infinity (floor(x / 2^n + 1/2)); "asr" is the
 *   floor (arithmetic shift). Rounding matters where a result is accumulated or compared with a
 *   reference; truncation would add a bias of half a unit per operation.
 * - "sat" saturates to the type's range instead of wrapping.
 * - Shift counts are in [0, 31] for 32-bit and [0, 63] for 64-bit operations; larger counts are
 *   clamped to the maximum (which gives 0 or -1 for asr), never undefined.
 * - Every function here cannot fail, costs a few instructions (constant time, no loop, no
 *   division) and may be called from an interrupt; none keeps state.
 *
 * Inside the core, these functions are C99 inline definitions (mec_fix_inline.h, enabled by
 * MEC_FIX_INLINE); elsewhere (tests, cffi) this header declares them as ordinary functions,
 * defined once in mec_fix.c. Both are the same code.
 */
#ifndef MECANUM_MEC_FIX_H
#define MECANUM_MEC_FIX_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- fractional bits per format ---------------------------------------------------------- */
enum mec_frac_bits {
    MEC_FRAC_POS = 32,     /* position, int64_t Q31.32 m */
    MEC_FRAC_LEN = 24,     /* geometry length, int32_t Q7.24 m */
    MEC_FRAC_ANGLE = 29,   /* small angle, int32_t Q2.29 rad */
    MEC_FRAC_UNIT = 30,    /* sin, cos, unit vectors, int32_t Q1.30 */
    MEC_FRAC_VEL = 24,     /* body velocity, int32_t Q7.24 m/s and rad/s */
    MEC_FRAC_RATE = 16,    /* wheel rate, int32_t Q15.16 rad/s */
    MEC_FRAC_ACC = 20,     /* acceleration, int32_t Q11.20 m/s^2 and rad/s^2 */
    MEC_FRAC_VOLT = 16,    /* voltage, int32_t Q15.16 V */
    MEC_FRAC_TORQUE = 16,  /* torque, int32_t Q15.16 N m */
    MEC_FRAC_FORCE = 16    /* force, int32_t Q15.16 N */
};

/* One in Q1.30: sin(90 deg) = MEC_UNIT_ONE. */
enum mec_unit_const { MEC_UNIT_ONE = 1073741824 };

/* ---- generic Q typedefs (the name gives the fractional bits) ------------------------------ */
typedef int32_t mec_q16_t;   /* Q15.16 */
typedef int32_t mec_q20_t;   /* Q11.20 */
typedef int32_t mec_q24_t;   /* Q7.24  */
typedef int32_t mec_q29_t;   /* Q2.29  */
typedef int32_t mec_q30_t;   /* Q1.30  */
typedef int64_t mec_q32_64_t; /* Q31.32 in 64 bits */

/*
 * Binary angle: one turn is 2^32 units; 0 is 0 rad, 2^30 is +90 deg, 2^31 is 180 deg,
 * 3*2^30 is -90 deg. Sums and differences wrap modulo one turn (unsigned arithmetic).
 */
typedef uint32_t mec_bangle_t;
/* Wide binary angle: one turn is 2^64 units; the top 32 bits are a mec_bangle_t. */
typedef uint64_t mec_bangle64_t;

enum mec_bangle_const {
    MEC_BANGLE_90_DEG = 1073741824   /* 2^30 */
};

/*
 * The small helpers below are declared as ordinary functions except inside the core, where
 * mec_fix_inline.h supplies their C99 inline definitions instead (an inline definition must not
 * be preceded by a non-inline declaration, or every file would emit its own external copy).
 */
#if defined(MEC_FIX_INLINE) && !defined(__cplusplus)
#include "../../src/mec_fix_inline.h"
#else

/* ---- conversions between signed and unsigned (well defined, two's complement) ------------ */

/* The int32_t whose two's-complement bits are u (u - 2^32 when u >= 2^31). */
int32_t mec_s32_from_u32(uint32_t u);
/* The int64_t whose two's-complement bits are u. */
int64_t mec_s64_from_u64(uint64_t u);
/* The int16_t value of a 16-bit pattern, widened to int32_t (u - 2^16 when u >= 2^15). */
int32_t mec_s32_from_u16(uint16_t u);

/* ---- saturation --------------------------------------------------------------------------- */

/* x clamped to [INT32_MIN, INT32_MAX]. */
int32_t mec_sat_s32(int64_t x);
/* a + b, a - b, -a, |a| saturated to int32_t (so -INT32_MIN gives INT32_MAX). */
int32_t mec_add_sat_s32(int32_t a, int32_t b);
int32_t mec_sub_sat_s32(int32_t a, int32_t b);
int32_t mec_neg_sat_s32(int32_t a);
int32_t mec_abs_sat_s32(int32_t a);
/* a + b, a - b saturated to int64_t. */
int64_t mec_add_sat_s64(int64_t a, int64_t b);
int64_t mec_sub_sat_s64(int64_t a, int64_t b);
/* x clamped to [lo, hi]; requires lo <= hi (otherwise returns lo). */
int32_t mec_clamp_s32(int32_t x, int32_t lo, int32_t hi);

/* ---- shifts ------------------------------------------------------------------------------- */

/* floor(x / 2^n). */
int32_t mec_asr_s32(int32_t x, uint32_t n);
int64_t mec_asr_s64(int64_t x, uint32_t n);
/* floor(x / 2^n + 1/2): rounding right shift; never overflows (n = 0 returns x). */
int32_t mec_rshr_s32(int32_t x, uint32_t n);
int64_t mec_rshr_s64(int64_t x, uint32_t n);
/* x * 2^n saturated to the type's range (x may be negative). */
int32_t mec_shl_sat_s32(int32_t x, uint32_t n);
int64_t mec_shl_sat_s64(int64_t x, uint32_t n);

/* ---- multiplication ----------------------------------------------------------------------- */

/*
 * Exact widening products (cannot overflow): a * b as int64_t / uint64_t. One SMULL/UMULL on
 * Cortex-M3/M4; on Cortex-M0+ four 16x16 multiplies (about 20 instructions instead of a libgcc
 * call). Use these rather than a cast-and-multiply wherever the core multiplies per tick.
 */
int64_t mec_mul_s32_s64(int32_t a, int32_t b);
uint64_t mec_mul_u32_u64(uint32_t a, uint32_t b);
int64_t mec_mul_s32_u32_s64(int32_t a, uint32_t b);
/*
 * Rounded, saturated Q multiply: sat_s32(rshr(a * b, n)). With a in Qa and b in Qb the result
 * is in Q(a+b-n). Example: velocity Q24 times a coefficient in Q24 with n = 32 gives Q16.
 */
int32_t mec_mul_q_s32(int32_t a, int32_t b, uint32_t n);
#endif /* MEC_FIX_INLINE */

/*
 * Rounded multiply-accumulate into 64 bits is written by the caller as
 * acc += mec_mul_s32_s64(a, b) and one mec_rshr_s64 at the end: rounding once, at the end,
 * is both cheaper and more accurate than rounding each product.
 */
/*
 * Rounded product of a 64-bit and a 32-bit value: rshr(a * b, n) saturated to int64_t, with
 * n in [0, 63]. The full 96-bit product is formed, so nothing is lost before the rounding.
 * Cost: three 32x32 multiplies. Used for positions (Q32) times unit vectors (Q30).
 */
int64_t mec_mul_s64_s32_rshr(int64_t a, int32_t b, uint32_t n);

/* ---- Q-format conversion ------------------------------------------------------------------ */

/*
 * x in Q(from) to Q(to), rounded to nearest (ties up) when fractional bits are dropped and
 * saturated when integer bits are dropped. from, to in [0, 62].
 */
int32_t mec_q_convert_s32(int32_t x, uint32_t from, uint32_t to);
/* The same for a 64-bit value, saturated to int64_t. */
int64_t mec_q_convert_s64(int64_t x, uint32_t from, uint32_t to);

/* ---- binary angles ------------------------------------------------------------------------ */

/* a - b as a signed angle in [-1/2, 1/2) turn, in binary-angle units (INT32_MIN is -180 deg). */
int32_t mec_bangle_diff(mec_bangle_t a, mec_bangle_t b);
/*
 * Radians in Q2.29 (any int32_t, so |x| < 4 rad) to a binary angle, within 0.75 unit of the
 * exact value (rounded magnitude, so the result is odd-symmetric); negative angles wrap
 * (-90 deg gives 3 * 2^30).
 */
mec_bangle_t mec_bangle_from_rad_q29(int32_t rad_q29);
/* A binary angle to radians in Q2.29 in [-pi, pi), within 0.6 unit of the exact value. */
int32_t mec_bangle_to_rad_q29(mec_bangle_t angle);

/*
 * sin and cos of a binary angle, in Q1.30, with |error| <= 1e-8 over the whole circle
 * (the exhaustive sweep in tests/firmware/test_trig.c measures it; see docs/firmware-core.md).
 * Exact at multiples of 90 deg (sin 0 = 0, sin 90 deg = 2^30, cos 180 deg = -2^30).
 * Method: the quadrant is taken from the top two bits (exact), the rest from a 1025-entry
 * quarter-wave table and a second-order Taylor step. Output range [-2^30, 2^30].
 * Cost: five 32x32->64 multiplies, no division, no loop; about 46 instructions executed on
 * Cortex-M3/M4, 296 on Cortex-M0+; table 4100 bytes of flash.
 * Cannot fail; may be called from an interrupt (reentrant, no state).
 * mec_sincos writes both results; either pointer may not be NULL.
 */
void mec_sincos(mec_bangle_t angle, int32_t *sin_q30, int32_t *cos_q30);
int32_t mec_sin_q30(mec_bangle_t angle);
int32_t mec_cos_q30(mec_bangle_t angle);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_FIX_H */
