/*
 * mec_ctl_fast.h - the few arithmetic primitives of the per-tick path, written for the
 * instruction budget. Internal to the core (kinematics, allocation, trajectory evaluation,
 * control); the general, fully saturating arithmetic is mec_fix.h.
 *
 * Why not mec_fix.h here: its helpers guard every argument (shift counts, saturation, the
 * sign of a shifted value) and cost 10-20 instructions each; the tick has ~150 products and
 * the callers already know their bounds (enforced once by mec_geom_compute and
 * mec_traj_segment_check). These keep the same definitions (exact products, round to nearest
 * with ties up) and are equally free of undefined and implementation-defined behaviour: the
 * rounding shift works in uint64_t, where the shift is defined, and the result is taken modulo
 * 2^32, which equals the signed result whenever that fits in int32_t (the caller's bound).
 *
 * Cortex-M0+ has no 32x32->64 multiply; the compiler calls a generic 64x64 helper (about 45
 * instructions) for every product. mec_ctl_mul64 builds the exact product from four 16x16
 * multiplies there instead (about 17 instructions); elsewhere it is one SMULL. Both give the
 * same bits.
 */
#ifndef MECANUM_MEC_CTL_FAST_H
#define MECANUM_MEC_CTL_FAST_H

#include <stdint.h>

#include "mecanum/mec_fix.h"

/* Before a loop over the four wheels on the per-tick path: unrolled completely, so that the
 * loop counter, the branch and the pointer increments go and the wheels' values stay in
 * registers (gcc at -O2 keeps a four-pass loop when the body is long). Other compilers ignore
 * it, or unroll on their own. */
#if defined(__GNUC__)
#define MEC_CTL_UNROLL_WHEELS _Pragma("GCC unroll 4")
#else
#define MEC_CTL_UNROLL_WHEELS
#endif

/* Before a set-up or telemetry function in a file of the tick (trajectory loading, odometry
 * configuration, controller start, snapshots): optimised for size where the build asks for it
 * with MEC_CORE_SETUP_FOR_SIZE (the board images, which build the set-up-only files with -Os as
 * well, to stay inside their flash). Nothing the tick runs every period is marked. The same
 * results either way: integer code without undefined behaviour. */
#if defined(__GNUC__) && defined(MEC_CORE_SETUP_FOR_SIZE)
#define MEC_SETUP_FN __attribute__((cold))
#else
#define MEC_SETUP_FN
#endif

/* Before a function of the tick that runs only for rare inputs (the supply saturation's pair
 * search: a robot whose |n_i| differ, on a saturated tick, or a command beyond 16384 V; the
 * rotation of a reference beyond 32 m/s; a segment switch): never inlined, so that the board
 * images carry one copy, and there (MEC_CORE_SETUP_FOR_SIZE) cold and optimised for size
 * (gcc: "cold" alone keeps most of -O2's code growth). The benchmark images count it at
 * -O2. */
#if defined(__GNUC__) && !defined(__clang__) && defined(MEC_CORE_SETUP_FOR_SIZE)
#define MEC_RARE_FN __attribute__((cold, noinline, optimize("Os")))
#elif defined(__GNUC__) && defined(MEC_CORE_SETUP_FOR_SIZE)
#define MEC_RARE_FN __attribute__((cold, noinline))
#elif defined(__GNUC__)
#define MEC_RARE_FN __attribute__((noinline))
#else
#define MEC_RARE_FN
#endif

/* floor(x / 2^16): mec_asr_s32(x, 16), one ASRS on ARMv6-M, where gcc keeps the portable
 * form's branch */
static inline int32_t mec_ctl_asr16(int32_t x)
{
#if defined(__GNUC__) && defined(__ARM_ARCH_6M__)
    int32_t r;
    __asm__("asr %0, %1, #16" : "=l"(r) : "l"(x) : "cc"); /* divided syntax: ASRS */
    return r;
#else
    return mec_asr_s32(x, 16u);
#endif
}

/* The exact product from four 16x16 multiplies (the ARMv6-M form; tested on every host). */
static inline int64_t mec_ctl_mul64_parts(int32_t a, int32_t b)
{
    /* a = ah 2^16 + al with ah signed, al in [0, 2^16): the three cross terms fit int32/uint32 */
    const int32_t ah = mec_ctl_asr16(a);
    const int32_t bh = mec_ctl_asr16(b);
    const uint32_t al = (uint32_t)a & 0xFFFFu;
    const uint32_t bl = (uint32_t)b & 0xFFFFu;
    const int64_t mid = (int64_t)(ah * (int32_t)bl) + (int64_t)((int32_t)al * bh);
    return (int64_t)(ah * bh) * 4294967296 + mid * 65536 + (int64_t)(al * bl);
}

static inline int64_t mec_ctl_mul64(int32_t a, int32_t b)
{
#if defined(__ARM_ARCH_6M__)
    return mec_ctl_mul64_parts(a, b);
#else
    return (int64_t)a * (int64_t)b;
#endif
}

#if defined(__GNUC__)
#define MEC_CTL_NOINLINE __attribute__((noinline, unused))
#else
#define MEC_CTL_NOINLINE
#endif

/*
 * sum_{i<n} a[i] b[i], exact whenever the sum fits int64_t (the words wrap modulo 2^64, so
 * partial sums may not fit), from 16-bit limbs: per term four 32-bit multiplies and carries
 * kept by hand in two 32-bit words. The ARMv6-M form of the per-tick dot products: there
 * gcc spills every 64-bit accumulator of an unrolled chain of mec_ctl_mul64 (about 70
 * instructions per product); this loop keeps its state in registers. Out of line for the
 * same reason. Gives the same value as the plain sum of mec_ctl_mul64 on every target (tested
 * on the host).
 */
static MEC_CTL_NOINLINE int64_t mec_ctl_dot_parts(const int32_t *a, const int32_t *b, uint32_t n)
{
    uint32_t lo = 0u;
    uint32_t hi = 0u;
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        /* a = ah 2^16 + al, ah signed, al in [0, 2^16): a b = ah bh 2^32 + (ah bl + al bh) 2^16
         * + al bl, with |ah bh| <= 2^30, |ah bl|, |al bh| < 2^31, al bl < 2^32 */
        const int32_t ah = mec_ctl_asr16(a[i]);
        const int32_t bh = mec_ctl_asr16(b[i]);
        const uint32_t al = (uint32_t)a[i] & 0xFFFFu;
        const uint32_t bl = (uint32_t)b[i] & 0xFFFFu;
        const uint32_t p0 = al * bl;
        const int32_t m1 = ah * (int32_t)bl;
        const int32_t m2 = (int32_t)al * bh;
        uint32_t t;
        hi += (uint32_t)(ah * bh);
        t = lo + p0;
        hi += (t < p0) ? 1u : 0u;
        lo = t;
        /* m 2^16 = (m >> 16) 2^32 + (m mod 2^16) 2^16 */
        t = lo + ((uint32_t)m1 << 16);
        hi += (uint32_t)mec_ctl_asr16(m1) + ((t < lo) ? 1u : 0u);
        lo = t;
        t = lo + ((uint32_t)m2 << 16);
        hi += (uint32_t)mec_ctl_asr16(m2) + ((t < lo) ? 1u : 0u);
        lo = t;
    }
    return mec_s64_from_u64(((uint64_t)hi << 32) | lo);
}

/*
 * round(x / 2^n) for n in [1, 63], when the caller knows the result fits int32_t.
 * With u = x + 2^(n-1) taken modulo 2^64, u >> n is floor(u / 2^n) plus 2^(64-n) when u is
 * negative; for n <= 32 that term vanishes modulo 2^32, above it is taken off.
 */
static inline int32_t mec_ctl_rshr32(int64_t x, uint32_t n)
{
    const uint64_t u = (uint64_t)x + ((uint64_t)1u << (n - 1u));
    uint32_t r = (uint32_t)(u >> n);
    if (n > 32u) {
        r -= (uint32_t)((u >> 63) << (64u - n));
    }
    return mec_s32_from_u32(r);
}

/*
 * round(x / 2^n) saturated to int32_t, n in [1, 63], for |x| < 2^62 (every caller's sums are
 * below that by the bounds of mec_geom_compute). For n < 32 the result fits exactly when bits
 * 31 + n .. 63 of x + 2^(n-1) are all equal, which the high word shows; from n = 32 on every
 * such x fits.
 */
static inline int32_t mec_ctl_rshr32_sat(int64_t x, uint32_t n)
{
    /* the bits are chosen as uint32_t and converted once, so that the compiler keeps a single
     * 32-bit value (a select of int32_t constants is otherwise widened to 64 bits when the
     * result feeds a 64-bit product) */
    if (n < 32u) {
        const uint64_t y = (uint64_t)x + ((uint64_t)1u << (n - 1u));
        const uint32_t hi = (uint32_t)(y >> 32);
        const uint32_t top = hi >> (n - 1u);
        uint32_t r = (uint32_t)(y >> n);
        if ((top != 0u) && (top != (0xFFFFFFFFu >> (n - 1u)))) {
            r = 0x7FFFFFFFu + (hi >> 31); /* INT32_MAX, or INT32_MIN when negative */
        }
        return mec_s32_from_u32(r);
    }
    return mec_ctl_rshr32(x, n);
}

/*
 * round(x / 2^n) clamped to [-2^b, 2^b - 1], for n in [1, 31], b in [1, 30] with n + b >= 32
 * and |x| < 2^62. The quotient fits exactly when bits n + b .. 63 of x + 2^(n-1) are all equal,
 * which the high word shows; the same cost as mec_ctl_rshr32_sat, and the consumer needs no
 * clamp of its own.
 */
static inline int32_t mec_ctl_rshr32_clamp(int64_t x, uint32_t n, uint32_t b)
{
    const uint64_t y = (uint64_t)x + ((uint64_t)1u << (n - 1u));
    const uint32_t hi = (uint32_t)(y >> 32);
    const uint32_t top = hi >> (n + b - 32u);
    uint32_t r = (uint32_t)(y >> n);
    if ((top != 0u) && (top != (0xFFFFFFFFu >> (n + b - 32u)))) {
        r = ((hi >> 31) != 0u) ? (0u - (1u << b)) : ((1u << b) - 1u);
    }
    return mec_s32_from_u32(r);
}

/*
 * round(x / 2^n) of an int32_t, n in [1, 31], in 32-bit arithmetic: floor(x / 2^n) is
 * (x + 2^31) / 2^n - 2^(31-n) with x + 2^31 in [0, 2^32), plus the bit below the cut.
 */
static inline int32_t mec_ctl_rshr_s32(int32_t x, uint32_t n)
{
    const uint32_t u = (((uint32_t)x + 0x80000000u) >> n) - (0x80000000u >> n) + (((uint32_t)x >> (n - 1u)) & 1u);
    return mec_s32_from_u32(u);
}

/*
 * The same value as mec_ctl_rshr_s32 when x + 2^(n-1) < 2^31 (the caller's bound): the
 * rounding half is added with the offset, which leaves the floor of the sum.
 */
static inline int32_t mec_ctl_rshr_s32_inside(int32_t x, uint32_t n)
{
#if defined(__GNUC__) && defined(__thumb2__)
    /* ARMv7-M: the floor of the sum is one ASR (the portable form's constant 2^31 + 2^(n-1)
     * is no Thumb-2 immediate, so it would cost two additions and a subtraction) */
    int32_t r;
    __asm__("asr %0, %1, %2" : "=r"(r) : "r"(x + (int32_t)(1u << (n - 1u))), "I"(n));
    return r;
#else
    const uint32_t u = (((uint32_t)x + 0x80000000u + (1u << (n - 1u))) >> n) - (0x80000000u >> n);
    return mec_s32_from_u32(u);
#endif
}

/* x saturated to int32_t, from the two words (no 64-bit compare). */
static inline int32_t mec_ctl_sat32(int64_t x)
{
    const uint64_t u = (uint64_t)x;
    const uint32_t lo = (uint32_t)u;
    const uint32_t hi = (uint32_t)(u >> 32);
    if (hi != (0u - (lo >> 31))) {
        return ((hi >> 31) != 0u) ? INT32_MIN : INT32_MAX;
    }
    return mec_s32_from_u32(lo);
}

/* x clamped to [-2^b, 2^b - 1], b in [1, 30] (one SSAT on Cortex-M3/M4). */
static inline int32_t mec_ctl_clamp_bits(int32_t x, uint32_t b)
{
    /* in range  <=>  x + 2^b in [0, 2^(b+1)), one unsigned compare on the common path */
    const int32_t hi = (int32_t)((1u << b) - 1u);
    if ((uint32_t)x + (1u << b) > (2u << b) - 1u) {
        return (x < 0) ? (-hi - 1) : hi;
    }
    return x;
}

/* a * b / 2^n rounded, result known to fit int32_t. */
static inline int32_t mec_ctl_mulr(int32_t a, int32_t b, uint32_t n)
{
#if defined(__GNUC__) && defined(__ARM_FEATURE_DSP) && defined(__thumb2__)
    /* Cortex-M4: for n = 32 SMMULR is exactly (a b + 2^31) >> 32, without setting the rounding
     * constant for an SMLAL first (n is a constant at every call, so the test folds away) */
    if (n == 32u) {
        int32_t r;
        __asm__("smmulr %0, %1, %2" : "=r"(r) : "r"(a), "r"(b));
        return r;
    }
#endif
    return mec_ctl_rshr32(mec_ctl_mul64(a, b), n);
}

#endif /* MECANUM_MEC_CTL_FAST_H */
