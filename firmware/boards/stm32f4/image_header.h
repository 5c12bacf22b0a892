/*
 * image_header.h - the image header: what the host reads from a firmware file or from the
 * robot's flash before and after flashing (firmware/boards/stm32f4/tools/mec_image.py).
 *
 * Placed at the fixed address 0x08000200 (offset 0x200 of the image, right after the vector
 * table) by the linker script. Little-endian; layout version MEC_IMAGE_HEADER_VERSION; fields
 * are only ever appended before crc32, which stays the last word (header_bytes tells where).
 *
 * crc32 is zlib's CRC-32 over, in this order: the image bytes from 0x08000000 up to (not
 * including) the crc32 field, then the bytes [main_start, main_end) of the main region (code,
 * constants and the initial values of .data). It is filled in after linking by the build
 * (mec_image.py patch); a header whose crc32 does not match is refused by the host.
 */
#ifndef MEC_IMAGE_HEADER_H
#define MEC_IMAGE_HEADER_H

#include <stdint.h>

#define MEC_IMAGE_MAGIC 0x4943454Du /* "MECI" */
#define MEC_IMAGE_HEADER_VERSION 1u
#define MEC_IMAGE_HEADER_ADDR 0x08000200u

typedef struct mec_image_header {
    uint32_t magic;             /* MEC_IMAGE_MAGIC */
    uint16_t header_version;    /* MEC_IMAGE_HEADER_VERSION */
    uint16_t header_bytes;      /* sizeof(mec_image_header_t) */
    uint8_t version_major;      /* firmware version (host/pyproject.toml) */
    uint8_t version_minor;
    uint8_t version_patch;
    uint8_t board_id;           /* MEC_BOARD_ID_* of board.h */
    uint32_t protocol_hash32;   /* MEC_PROTOCOL_HASH32 of build/gen/mec_protocol_hash.h */
    uint32_t build_hash_lo;     /* first 64 bits of the source commit (0 outside git), */
    uint32_t build_hash_hi;     /*   as two words: the header has no 8-byte alignment */
    const void *vector_table;   /* 0x08000000 */
    const void *main_start;     /* first byte of the main region */
    const void *main_end;       /* one past its last byte */
    char board_name[24];        /* NUL-padded */
    uint32_t crc32;             /* see above; last */
} mec_image_header_t;

/* The layout is 64 bytes (C99 has no _Static_assert: a negative array size fails instead). */
typedef char mec_image_header_size_check[(sizeof(mec_image_header_t) == 64u) ? 1 : -1];

#endif /* MEC_IMAGE_HEADER_H */
