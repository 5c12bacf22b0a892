/*
 * fuzz_common.h - helpers shared by the libFuzzer targets: a bounded little-endian reader over
 * the input, an invariant check that aborts (so libFuzzer records the input as a crash), and a
 * bitwise CRC-32 written from the IEEE 802.3 definition as a reference independent of the core's.
 */
#ifndef MEC_FUZZ_COMMON_H
#define MEC_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct fz_in {
    const uint8_t *p;
    size_t n;
} fz_in_t;

static inline uint8_t fz_u8(fz_in_t *in)
{
    uint8_t v = 0u;
    if (in->n > 0u) {
        v = in->p[0];
        in->p++;
        in->n--;
    }
    return v;
}

static inline uint16_t fz_u16(fz_in_t *in)
{
    const uint16_t lo = fz_u8(in);
    return (uint16_t)(lo | (uint16_t)(fz_u8(in) << 8));
}

static inline uint32_t fz_u32(fz_in_t *in)
{
    const uint32_t lo = fz_u16(in);
    return lo | ((uint32_t)fz_u16(in) << 16);
}

static inline int32_t fz_i32(fz_in_t *in)
{
    return (int32_t)fz_u32(in);
}

/* Copies up to n bytes (zero-filled past the end of the input). */
static inline void fz_bytes(fz_in_t *in, uint8_t *out, size_t n)
{
    size_t i;
    for (i = 0u; i < n; ++i) {
        out[i] = fz_u8(in);
    }
}

/* An invariant of the firmware's contract; abort() makes libFuzzer save the input. */
#define FZ_CHECK(cond)                                                                      \
    do {                                                                                    \
        if (!(cond)) {                                                                      \
            fprintf(stderr, "fuzz invariant failed: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
            abort();                                                                        \
        }                                                                                   \
    } while (0)

/* CRC-32 (IEEE 802.3, reflected 0xEDB88320, init and final xor 0xFFFFFFFF), bit by bit. */
static inline uint32_t fz_crc32(uint32_t crc, const uint8_t *data, size_t n)
{
    size_t i;
    int b;
    crc = ~crc;
    for (i = 0u; i < n; ++i) {
        crc ^= data[i];
        for (b = 0; b < 8; ++b) {
            crc = (crc & 1u) != 0u ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
        }
    }
    return ~crc;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#endif /* MEC_FUZZ_COMMON_H */
