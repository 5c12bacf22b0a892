/*
 * image_header.c - the header instance (layout in image_header.h). Version, build hash and
 * board come from the build (board.mk), the protocol hash from the generated header.
 */
#include "image_header.h"

#include "mec_protocol_hash.h"

extern const uint8_t __vectors_start[], __main_start[], __main_end[];

#ifndef MEC_FW_VERSION_MAJOR
#error "MEC_FW_VERSION_MAJOR, _MINOR, _PATCH, MEC_BUILD_HASH and MEC_BOARD_ID are set by board.mk"
#endif

__attribute__((section(".image_header"), used)) const mec_image_header_t mec_image_header = {
    .magic = MEC_IMAGE_MAGIC,
    .header_version = MEC_IMAGE_HEADER_VERSION,
    .header_bytes = (uint16_t)sizeof(mec_image_header_t),
    .version_major = (uint8_t)MEC_FW_VERSION_MAJOR,
    .version_minor = (uint8_t)MEC_FW_VERSION_MINOR,
    .version_patch = (uint8_t)MEC_FW_VERSION_PATCH,
    .board_id = (uint8_t)MEC_BOARD_ID,
    .protocol_hash32 = (uint32_t)MEC_PROTOCOL_HASH32,
    .build_hash_lo = (uint32_t)((uint64_t)MEC_BUILD_HASH & 0xFFFFFFFFu),
    .build_hash_hi = (uint32_t)((uint64_t)MEC_BUILD_HASH >> 32),
    .vector_table = __vectors_start,
    .main_start = __main_start,
    .main_end = __main_end,
    .board_name = MEC_BOARD_NAME,
    .crc32 = 0u,
};
