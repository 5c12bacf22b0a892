/*
 * mec_f32.h - int32 <-> IEEE 754 single precision, with integer arithmetic only.
 *
 * MAVLink's parameter protocol carries every value in a float. These give the bits of the
 * float nearest to an int32 (ties to even, as a C cast on an IEEE machine) and the int32
 * nearest to a float given by its bits (ties away from zero). Both cost a few dozen integer
 * operations, are reentrant and may be called from an interrupt.
 */
#ifndef MEC_F32_H
#define MEC_F32_H

#include <stdint.h>

#include "mecanum/mec_status.h"

uint32_t mec_f32_from_i32(int32_t v);

/* Returns MEC_OK, MEC_ERR_PARAM_TYPE (NaN or infinity) or MEC_ERR_PARAM_RANGE (outside
 * int32); *out is unchanged on failure. */
mec_status_t mec_i32_from_f32(uint32_t bits, int32_t *out);

#endif /* MEC_F32_H */
