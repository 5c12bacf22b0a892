/*
 * fuzz_ref16.c - the reference CRC-16 (fuzz_ref16.h), as fuzz_ref.c: compiled with the
 * sanitizers but without the fuzzer's coverage instrumentation (it checks what the firmware
 * computed and is not under test itself), a byte at a time through a table that the bitwise
 * rule fills on first use, checked against its catalogue value.
 */
#include <stdlib.h>

#include "fuzz_ref16.h"

/* One byte of the CRC-16/CCITT-FALSE shift register (byte in the high bits), bit by bit. */
static uint16_t crc16_byte_bits(uint16_t r)
{
    int b;
    for (b = 0; b < 8; ++b) {
        r = (r & 0x8000u) != 0u ? (uint16_t)(((uint32_t)r << 1) ^ 0x1021u) : (uint16_t)((uint32_t)r << 1);
    }
    return r;
}

static uint16_t s_crc16_table[256];
static int s_crc16_ready;

uint16_t fz_ref_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFFu;
    size_t i;
    if (!s_crc16_ready) {
        uint32_t v;
        for (v = 0u; v < 256u; ++v) {
            s_crc16_table[v] = crc16_byte_bits((uint16_t)(v << 8));
        }
        s_crc16_ready = 1;
        /* the catalogue's check value of CRC-16/CCITT-FALSE: "123456789" -> 0x29B1 */
        if (fz_ref_crc16((const uint8_t *)"123456789", 9u) != 0x29B1u) {
            abort();
        }
    }
    for (i = 0u; i < n; ++i) {
        crc = (uint16_t)((uint32_t)(crc << 8) ^ s_crc16_table[((uint32_t)(crc >> 8) ^ data[i]) & 0xFFu]);
    }
    return crc;
}
