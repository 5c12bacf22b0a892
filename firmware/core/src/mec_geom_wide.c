/*
 * mec_geom_wide.c - 128-bit integers for set-time arithmetic (contracts in mec_geom_wide.h).
 *
 * Geometry and trajectory coefficients mix quantities of very different scale (micrometres,
 * 2^48 fractions, squared durations); doing them in 128 bits with one rounding at the end
 * keeps them exact to the last bit of their output format without any floating point.
 */
#include "mec_geom_wide.h"

static mec_geom_i128_t mk(uint64_t hi, uint64_t lo)
{
    mec_geom_i128_t r;
    r.hi = hi;
    r.lo = lo;
    return r;
}

static uint64_t mag_s64(int64_t a)
{
    return (a < 0) ? (uint64_t)0u - (uint64_t)a : (uint64_t)a;
}

static mec_geom_i128_t mul_u64(uint64_t a, uint64_t b)
{
    const uint64_t a0 = a & 0xFFFFFFFFu;
    const uint64_t a1 = a >> 32;
    const uint64_t b0 = b & 0xFFFFFFFFu;
    const uint64_t b1 = b >> 32;
    const uint64_t p00 = a0 * b0;
    const uint64_t p01 = a0 * b1;
    const uint64_t p10 = a1 * b0;
    const uint64_t p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
    return mk(p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32), (mid << 32) | (p00 & 0xFFFFFFFFu));
}

mec_geom_i128_t mec_geom_i128_from_s64(int64_t a)
{
    return mk((a < 0) ? UINT64_MAX : 0u, (uint64_t)a);
}

int mec_geom_i128_is_neg(mec_geom_i128_t a)
{
    return (a.hi >> 63) != 0u;
}

int mec_geom_i128_is_zero(mec_geom_i128_t a)
{
    return (a.hi == 0u) && (a.lo == 0u);
}

mec_geom_i128_t mec_geom_i128_neg(mec_geom_i128_t a)
{
    const uint64_t lo = (uint64_t)0u - a.lo;
    return mk(~a.hi + ((a.lo == 0u) ? 1u : 0u), lo);
}

mec_geom_i128_t mec_geom_i128_add(mec_geom_i128_t a, mec_geom_i128_t b)
{
    const uint64_t lo = a.lo + b.lo;
    return mk(a.hi + b.hi + ((lo < a.lo) ? 1u : 0u), lo);
}

mec_geom_i128_t mec_geom_i128_sub(mec_geom_i128_t a, mec_geom_i128_t b)
{
    return mec_geom_i128_add(a, mec_geom_i128_neg(b));
}

static mec_geom_i128_t abs128(mec_geom_i128_t a)
{
    return mec_geom_i128_is_neg(a) ? mec_geom_i128_neg(a) : a;
}

mec_geom_i128_t mec_geom_i128_mul_s64(int64_t a, int64_t b)
{
    const mec_geom_i128_t m = mul_u64(mag_s64(a), mag_s64(b));
    return ((a < 0) != (b < 0)) ? mec_geom_i128_neg(m) : m;
}

mec_geom_i128_t mec_geom_i128_mul(mec_geom_i128_t a, int64_t b)
{
    const int neg = mec_geom_i128_is_neg(a) != (b < 0);
    const mec_geom_i128_t ma = abs128(a);
    const uint64_t mb = mag_s64(b);
    mec_geom_i128_t r = mul_u64(ma.lo, mb);
    r.hi += ma.hi * mb;
    return neg ? mec_geom_i128_neg(r) : r;
}

mec_geom_i128_t mec_geom_i128_shl(mec_geom_i128_t a, uint32_t n)
{
    if (n == 0u) {
        return a;
    }
    if (n >= 64u) {
        return mk(a.lo << (n - 64u), 0u);
    }
    return mk((a.hi << n) | (a.lo >> (64u - n)), a.lo << n);
}

int mec_geom_i128_cmp(mec_geom_i128_t a, mec_geom_i128_t b)
{
    const mec_geom_i128_t d = mec_geom_i128_sub(a, b);
    /* callers compare values far from the 2^127 wrap, so the difference's sign decides */
    if (mec_geom_i128_is_zero(d)) {
        return 0;
    }
    return mec_geom_i128_is_neg(d) ? -1 : 1;
}

static int ucmp(mec_geom_i128_t a, mec_geom_i128_t b)
{
    if (a.hi != b.hi) {
        return (a.hi < b.hi) ? -1 : 1;
    }
    if (a.lo != b.lo) {
        return (a.lo < b.lo) ? -1 : 1;
    }
    return 0;
}

static uint32_t bitlen64(uint64_t v)
{
    uint32_t n = 0u;
    while (v != 0u) {
        ++n;
        v >>= 1;
    }
    return n;
}

/*
 * Unsigned restoring division: q = n / d, r = n % d. Native 64-bit division when both fit,
 * else one step per significant bit of n (a segment switch runs about fifty of these, so the
 * loop works on the words directly).
 */
static void udivmod(mec_geom_i128_t n, mec_geom_i128_t d, mec_geom_i128_t *q, mec_geom_i128_t *r)
{
    uint64_t rh = 0u;
    uint64_t rl = 0u;
    uint64_t qh = 0u;
    uint64_t ql = 0u;
    uint32_t i;
    if ((n.hi == 0u) && (d.hi == 0u)) {
        *q = mk(0u, n.lo / d.lo);
        *r = mk(0u, n.lo % d.lo);
        return;
    }
    if ((d.hi == 0u) && (d.lo < ((uint64_t)1u << 63)) && (n.hi < d.lo)) {
        /* the common case: a divisor below 2^63 and a quotient below 2^64. The remainder stays
         * below the divisor, so it lives in one word and each step is a word shift. */
        uint64_t rem = n.hi;
        uint64_t quo = 0u;
        for (i = 64u; i-- > 0u;) {
            rem = (rem << 1) | ((n.lo >> i) & 1u);
            quo <<= 1;
            if (rem >= d.lo) {
                rem -= d.lo;
                quo |= 1u;
            }
        }
        *q = mk(0u, quo);
        *r = mk(0u, rem);
        return;
    }
    for (i = (n.hi != 0u) ? 64u + bitlen64(n.hi) : bitlen64(n.lo); i-- > 0u;) {
        const uint64_t bit = (i >= 64u) ? (n.hi >> (i - 64u)) & 1u : (n.lo >> i) & 1u;
        rh = (rh << 1) | (rl >> 63);
        rl = (rl << 1) | bit;
        /* rem < 2 d <= 2^128 holds throughout (d < 2^127), so nothing is lost above */
        if ((rh > d.hi) || ((rh == d.hi) && (rl >= d.lo))) {
            const uint64_t borrow = (rl < d.lo) ? 1u : 0u;
            rl -= d.lo;
            rh -= d.hi + borrow;
            if (i >= 64u) {
                qh |= (uint64_t)1u << (i - 64u);
            } else {
                ql |= (uint64_t)1u << i;
            }
        }
    }
    *q = mk(qh, ql);
    *r = mk(rh, rl);
}

static mec_status_t to_s64(mec_geom_i128_t mag, int neg, int64_t *out)
{
    if (mag.hi != 0u) {
        return MEC_ERR_OVERFLOW;
    }
    if (neg) {
        if (mag.lo > (uint64_t)INT64_MAX + 1u) {
            return MEC_ERR_OVERFLOW;
        }
        *out = (mag.lo == (uint64_t)INT64_MAX + 1u) ? INT64_MIN : -(int64_t)mag.lo;
    } else {
        if (mag.lo > (uint64_t)INT64_MAX) {
            return MEC_ERR_OVERFLOW;
        }
        *out = (int64_t)mag.lo;
    }
    return MEC_OK;
}

mec_status_t mec_geom_i128_div_s64(mec_geom_i128_t num, mec_geom_i128_t den, int64_t *q)
{
    const int neg = mec_geom_i128_is_neg(num) != mec_geom_i128_is_neg(den);
    const mec_geom_i128_t n = abs128(num);
    const mec_geom_i128_t d = abs128(den);
    mec_geom_i128_t quo;
    mec_geom_i128_t rem;
    if (mec_geom_i128_is_zero(d)) {
        return MEC_ERR_OVERFLOW;
    }
    udivmod(n, d, &quo, &rem);
    /* round half away from zero: 2 rem >= d */
    if (ucmp(mec_geom_i128_shl(rem, 1u), d) >= 0) {
        quo = mec_geom_i128_add(quo, mk(0u, 1u));
    }
    return to_s64(quo, neg, q);
}

mec_status_t mec_geom_i128_shr_s64(mec_geom_i128_t a, uint32_t n, int64_t *q)
{
    return mec_geom_i128_div_s64(a, mec_geom_i128_shl(mk(0u, 1u), n), q);
}

uint64_t mec_geom_i128_isqrt(mec_geom_i128_t a)
{
    uint64_t r = 0u;
    int bit;
    if (mec_geom_i128_is_neg(a)) {
        return 0u;
    }
    /* bitwise: keep the largest r with r^2 <= a */
    for (bit = 63; bit >= 0; --bit) {
        const uint64_t cand = r | ((uint64_t)1u << (uint32_t)bit);
        if (ucmp(mul_u64(cand, cand), a) <= 0) {
            r = cand;
        }
    }
    return r;
}

mec_status_t mec_geom_muldiv(int64_t a, int64_t b, int64_t c, int64_t *q)
{
    return mec_geom_i128_div_s64(mec_geom_i128_mul_s64(a, b), mec_geom_i128_from_s64(c), q);
}
