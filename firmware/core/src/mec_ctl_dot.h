/*
 * mec_ctl_dot.h - the exact dot products of the per-tick path where a 64-bit product needs
 * 16-bit limbs (MEC_FIX_MUL_16X16: Cortex-M0+, and the host build that forces that path).
 * Internal to the core: inverse kinematics, the fused feedforward, the world-to-body rotation
 * and the slip residual of the tick, and the odometry step's products.
 *
 * mec_ctl_dotN(a, b) is sum_{i<N} a[i] b[i] modulo 2^64, the bits of mec_ctl_dot_parts(a, b, N)
 * (and of the plain sum of exact products whenever that fits int64_t, as every caller's bounds
 * make it); mec_ctl_mac(acc, x, y) is acc + x y modulo 2^64.
 *
 * On ARMv6-M with gcc the terms are written out in assembly. The only multiply there is MULS
 * (the low 32 bits of a 32x32 product), so each exact product is four 16x16 partial products:
 * with a = ah 2^16 + al and b = bh 2^16 + bl (ah, bh signed, al, bl in [0, 2^16)),
 *   a b = ah bh 2^32 + al bl + (ah bl) 2^16 + (al bh) 2^16,
 * where al bl < 2^32 is added to the low word and ah bh (|.| <= 2^30) to the high word with its
 * carry, and each middle term m (|m| < 2^31) as m << 16 to the low word and m >> 16
 * (arithmetic) to the high word, with the carry. That is 22 instructions a term (21 for the
 * first, which starts the sum), where gcc's code for the C loop of mec_ctl_dot_parts takes about
 * 50: it moves values through the high registers and makes each carry from a compare. The
 * term needs all eight low registers, so b[i] is loaded a second time for its high half
 * instead of being copied.
 *
 * Tested against the host build on wild inputs (the extremes of int32_t included) by
 * tests/cross/test_arm_bitexact.py on the Cortex-M0+ image.
 */
#ifndef MECANUM_MEC_CTL_DOT_H
#define MECANUM_MEC_CTL_DOT_H

#include <stdint.h>

#include "mec_ctl_fast.h"

#if defined(__GNUC__) && !defined(__clang__) && defined(__ARM_ARCH_6M__)
#define MEC_CTL_DOT_ASM 1

/* The partial products of term i (byte offset off): t3 = ah bh, t1 = ah bl, t2 = al bl, t0 = al. */
#define MEC_CTL_DOT_PARTS(off)                                                                               \
    "ldr %[t0], [%[a], #" off "]\n\t"                                                                        \
    "ldr %[t2], [%[b], #" off "]\n\t"                                                                        \
    "asrs %[t1], %[t0], #16\n\t"                                                                             \
    "uxth %[t0], %[t0]\n\t"                                                                                  \
    "asrs %[t3], %[t2], #16\n\t"                                                                             \
    "uxth %[t2], %[t2]\n\t"                                                                                  \
    "muls %[t3], %[t1], %[t3]\n\t"                                                                           \
    "muls %[t1], %[t2], %[t1]\n\t"                                                                           \
    "muls %[t2], %[t0], %[t2]\n\t"

/* The middle terms ah bl (in t1) and al bh (bh from b[i] again), each added at 2^16. */
#define MEC_CTL_DOT_MIDDLE(off)                                                                              \
    "lsls %[t2], %[t1], #16\n\t"                                                                             \
    "asrs %[t1], %[t1], #16\n\t"                                                                             \
    "adds %[lo], %[lo], %[t2]\n\t"                                                                           \
    "adcs %[hi], %[hi], %[t1]\n\t"                                                                           \
    "ldr %[t3], [%[b], #" off "]\n\t"                                                                        \
    "asrs %[t3], %[t3], #16\n\t"                                                                             \
    "muls %[t3], %[t0], %[t3]\n\t"                                                                           \
    "lsls %[t2], %[t3], #16\n\t"                                                                             \
    "asrs %[t3], %[t3], #16\n\t"                                                                             \
    "adds %[lo], %[lo], %[t2]\n\t"                                                                           \
    "adcs %[hi], %[hi], %[t3]\n\t"

/* The first term starts the sum with al bl and ah bh; every later one adds them with the carry. */
#define MEC_CTL_DOT_FIRST MEC_CTL_DOT_PARTS("0") "movs %[lo], %[t2]\n\tmovs %[hi], %[t3]\n\t" MEC_CTL_DOT_MIDDLE("0")
#define MEC_CTL_DOT_NEXT(off)                                                                                \
    MEC_CTL_DOT_PARTS(off) "adds %[lo], %[lo], %[t2]\n\tadcs %[hi], %[hi], %[t3]\n\t" MEC_CTL_DOT_MIDDLE(off)

/* One function per length; the asm reads a[0..n-1] and b[0..n-1] (the "m" operands). */
#define MEC_CTL_DOT_FN(n, terms)                                                                             \
    static inline int64_t mec_ctl_dot##n(const int32_t *a, const int32_t *b)                                 \
    {                                                                                                        \
        uint32_t lo;                                                                                         \
        uint32_t hi;                                                                                         \
        uint32_t t0;                                                                                         \
        uint32_t t1;                                                                                         \
        uint32_t t2;                                                                                         \
        uint32_t t3;                                                                                         \
        __asm__(".syntax unified\n\t" terms ".syntax divided"                                                \
                : [lo] "=&l"(lo), [hi] "=&l"(hi), [t0] "=&l"(t0), [t1] "=&l"(t1), [t2] "=&l"(t2),            \
                  [t3] "=&l"(t3)                                                                             \
                : [a] "l"(a), [b] "l"(b), "m"(*(const int32_t(*)[n])a), "m"(*(const int32_t(*)[n])b)         \
                : "cc");                                                                                     \
        return mec_s64_from_u64(((uint64_t)hi << 32) | lo);                                                  \
    }

MEC_CTL_DOT_FN(2, MEC_CTL_DOT_FIRST MEC_CTL_DOT_NEXT("4"))
MEC_CTL_DOT_FN(3, MEC_CTL_DOT_FIRST MEC_CTL_DOT_NEXT("4") MEC_CTL_DOT_NEXT("8"))
MEC_CTL_DOT_FN(4, MEC_CTL_DOT_FIRST MEC_CTL_DOT_NEXT("4") MEC_CTL_DOT_NEXT("8") MEC_CTL_DOT_NEXT("12"))
MEC_CTL_DOT_FN(7, MEC_CTL_DOT_FIRST MEC_CTL_DOT_NEXT("4") MEC_CTL_DOT_NEXT("8") MEC_CTL_DOT_NEXT("12")
                      MEC_CTL_DOT_NEXT("16") MEC_CTL_DOT_NEXT("20") MEC_CTL_DOT_NEXT("24"))

/* acc + x y modulo 2^64 for values in registers: the same partial products, with x and y kept
 * in their own registers (so bh is taken from y again, not reloaded). 19 instructions. */
static inline uint64_t mec_ctl_mac(uint64_t acc, int32_t x, int32_t y)
{
    uint32_t lo = (uint32_t)acc;
    uint32_t hi = (uint32_t)(acc >> 32);
    uint32_t t0;
    uint32_t t1;
    uint32_t t2;
    uint32_t t3;
    __asm__(".syntax unified\n\t"
            "asrs %[t1], %[x], #16\n\t"
            "uxth %[t0], %[x]\n\t"
            "asrs %[t3], %[y], #16\n\t"
            "uxth %[t2], %[y]\n\t"
            "muls %[t3], %[t1], %[t3]\n\t"
            "muls %[t1], %[t2], %[t1]\n\t"
            "muls %[t2], %[t0], %[t2]\n\t"
            "adds %[lo], %[lo], %[t2]\n\t"
            "adcs %[hi], %[hi], %[t3]\n\t"
            "lsls %[t2], %[t1], #16\n\t"
            "asrs %[t1], %[t1], #16\n\t"
            "adds %[lo], %[lo], %[t2]\n\t"
            "adcs %[hi], %[hi], %[t1]\n\t"
            "asrs %[t3], %[y], #16\n\t"
            "muls %[t3], %[t0], %[t3]\n\t"
            "lsls %[t2], %[t3], #16\n\t"
            "asrs %[t3], %[t3], #16\n\t"
            "adds %[lo], %[lo], %[t2]\n\t"
            "adcs %[hi], %[hi], %[t3]\n\t"
            ".syntax divided"
            : [lo] "+l"(lo), [hi] "+l"(hi), [t0] "=&l"(t0), [t1] "=&l"(t1), [t2] "=&l"(t2), [t3] "=&l"(t3)
            : [x] "l"(x), [y] "l"(y)
            : "cc");
    return ((uint64_t)hi << 32) | lo;
}

#else
#define MEC_CTL_DOT_ASM 0

static inline uint64_t mec_ctl_mac(uint64_t acc, int32_t x, int32_t y)
{
    return acc + (uint64_t)mec_ctl_mul64(x, y);
}

static inline int64_t mec_ctl_dot2(const int32_t *a, const int32_t *b)
{
    return mec_ctl_dot_parts(a, b, 2u);
}

static inline int64_t mec_ctl_dot3(const int32_t *a, const int32_t *b)
{
    return mec_ctl_dot_parts(a, b, 3u);
}

static inline int64_t mec_ctl_dot4(const int32_t *a, const int32_t *b)
{
    return mec_ctl_dot_parts(a, b, 4u);
}

static inline int64_t mec_ctl_dot7(const int32_t *a, const int32_t *b)
{
    return mec_ctl_dot_parts(a, b, 7u);
}
#endif

/* The exact product a b: mec_ctl_mac's 19 instructions (and two to start) on ARMv6-M, where
 * gcc's code for mec_ctl_mul64 takes about 50; mec_ctl_mul64 itself elsewhere. */
static inline int64_t mec_ctl_mul64_tick(int32_t a, int32_t b)
{
#if MEC_CTL_DOT_ASM
    return mec_s64_from_u64(mec_ctl_mac(0u, a, b));
#else
    return mec_ctl_mul64(a, b);
#endif
}

/* a b / 2^n rounded, the value of mec_ctl_mulr (n a constant in [1, 63]; the caller knows the
 * result fits int32_t), with mec_ctl_mac's product on ARMv6-M. */
static inline int32_t mec_ctl_mulr_tick(int32_t a, int32_t b, uint32_t n)
{
#if MEC_CTL_DOT_ASM
    const uint64_t u = mec_ctl_mac((uint64_t)1u << (n - 1u), a, b);
    uint32_t r = (uint32_t)(u >> n);
    if (n > 32u) {
        r -= (uint32_t)((u >> 63) << (64u - n));
    }
    return mec_s32_from_u32(r);
#else
    return mec_ctl_mulr(a, b, n);
#endif
}

#endif /* MECANUM_MEC_CTL_DOT_H */
