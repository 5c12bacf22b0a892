/*
 * mec_app_wire.h - the conversions both transport adapters of the application (mec_app_mav.c,
 * mec_app_can.c) apply to what they put on the wire, so that a value reads the same on MAVLink
 * and CAN.
 */
#ifndef MEC_APP_WIRE_H
#define MEC_APP_WIRE_H

#include <stdint.h>

#include "mecanum/mec_fix.h"
#include "mecanum/mec_status.h"

/* A status as the MEC_ERROR field carries it: the magnitude of a negative code, 0 otherwise. */
static inline uint16_t mec_wire_error(mec_status_t st)
{
    return (st < 0 && st > -65536) ? (uint16_t)(-st) : (uint16_t)0u;
}

/* v clamped to an int16 field. */
static inline int16_t mec_wire_sat16(int64_t v)
{
    return (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
}

/* round(v * 1000 / 2^frac): a Q value in milli-units (m to mm, rad to mrad, V to mV). */
static inline int64_t mec_wire_milli(int64_t v, uint32_t frac)
{
    return mec_rshr_s64(v * 1000, frac);
}

#endif /* MEC_APP_WIRE_H */
