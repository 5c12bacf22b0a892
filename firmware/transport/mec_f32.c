/*
 * mec_f32.c - IEEE 754 single-precision conversions with integer arithmetic only (contract in
 * mec_f32.h), so that parameters can travel as MAVLink floats on parts without an FPU.
 */
#include "mec_f32.h"

uint32_t mec_f32_from_i32(int32_t v)
{
    uint32_t sign = 0u;
    uint32_t mag;
    uint32_t e = 31u;
    uint32_t mant;
    if (v == 0) {
        return 0u;
    }
    if (v < 0) {
        sign = 0x80000000u;
        mag = (uint32_t)(-(v + 1)) + 1u; /* |INT32_MIN| without overflow */
    } else {
        mag = (uint32_t)v;
    }
    while ((mag & ((uint32_t)1u << e)) == 0u) {
        --e;
    }
    if (e <= 23u) {
        mant = mag << (23u - e);
    } else {
        const uint32_t shift = e - 23u;
        const uint32_t rem = mag & (((uint32_t)1u << shift) - 1u);
        const uint32_t half = (uint32_t)1u << (shift - 1u);
        mant = mag >> shift;
        if (rem > half || (rem == half && (mant & 1u) != 0u)) {
            ++mant;
            if (mant == ((uint32_t)1u << 24)) {
                mant >>= 1;
                ++e;
            }
        }
    }
    return sign | ((e + 127u) << 23) | (mant & 0x7FFFFFu);
}

mec_status_t mec_i32_from_f32(uint32_t bits, int32_t *out)
{
    const uint32_t negative = bits >> 31;
    const uint32_t exp = (bits >> 23) & 0xFFu;
    const uint64_t mant = (uint64_t)((bits & 0x7FFFFFu) | 0x800000u);
    uint64_t mag;
    if (exp == 0xFFu) {
        return MEC_ERR_PARAM_TYPE;
    }
    if (exp < 126u) {
        mag = 0u; /* |x| < 0.5, zero and subnormals included */
    } else if (exp >= 150u) {
        if (exp > 158u) {
            return MEC_ERR_PARAM_RANGE;
        }
        mag = mant << (exp - 150u);
    } else {
        const uint32_t shift = 150u - exp; /* 1 .. 24 */
        mag = (mant >> shift) + ((mant >> (shift - 1u)) & 1u); /* ties away from zero */
    }
    if ((negative == 0u && mag > 0x7FFFFFFFu) || (negative != 0u && mag > 0x80000000u)) {
        return MEC_ERR_PARAM_RANGE;
    }
    if (negative != 0u) {
        *out = (mag == 0x80000000u) ? INT32_MIN : -(int32_t)mag;
    } else {
        *out = (int32_t)mag;
    }
    return MEC_OK;
}
