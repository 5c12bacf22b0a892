/*
 * fuzz_ref.c - the reference checksums (fuzz_ref.h).
 *
 * Compiled with the sanitizers but without the fuzzer's coverage instrumentation: it checks
 * what the firmware computed and is not under test itself, and with comparison tracing its bit
 * loop was a quarter of the upload target's time.
 */
#include <stdlib.h>

#include "fuzz_ref.h"

/* One byte of the reflected CRC-32 shift register, bit by bit from the definition. */
static uint32_t crc32_byte_bits(uint32_t r)
{
    int b;
    for (b = 0; b < 8; ++b) {
        r = (r & 1u) != 0u ? (r >> 1) ^ 0xEDB88320u : r >> 1;
    }
    return r;
}

/* The 256 results of crc32_byte_bits, computed once: the bitwise rule applied a byte at a
 * time, identical results in an eighth of the steps. */
static uint32_t s_crc32_table[256];
static int s_crc32_ready;

uint32_t fz_ref_crc32(uint32_t crc, const uint8_t *data, size_t n)
{
    size_t i;
    if (!s_crc32_ready) {
        uint32_t v;
        for (v = 0u; v < 256u; ++v) {
            s_crc32_table[v] = crc32_byte_bits(v);
        }
        s_crc32_ready = 1;
        /* the catalogue's check value of CRC-32: "123456789" -> 0xCBF43926 */
        if (fz_ref_crc32(0u, (const uint8_t *)"123456789", 9u) != 0xCBF43926u) {
            abort();
        }
    }
    crc = ~crc;
    for (i = 0u; i < n; ++i) {
        crc = (crc >> 8) ^ s_crc32_table[(crc ^ data[i]) & 0xFFu];
    }
    return ~crc;
}
