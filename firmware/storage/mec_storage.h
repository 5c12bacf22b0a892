/*
 * mec_storage.h - parameter storage in two flash sectors, safe against power loss.
 *
 * Format (all words little-endian uint32, sector offsets in bytes):
 *   0   commit   MEC_STORAGE_MAGIC, programmed LAST: a record without it does not exist
 *   4   seq      sequence number of the record; the newer of two valid records is the one with
 *                (int32_t)(seq_a - seq_b) > 0, so the number may wrap through 0xFFFFFFFF -> 0
 *   8   layout   MEC_STORAGE_VERSION << 16 | count (number of values that follow, <= 1024)
 *   12  crc      CRC-32 (zlib's, mec_upload_crc32) over the bytes of words 1, 2 and the values
 *   16  values   count int32_t, value i is parameter index i (mec_params.h indices are stable)
 *
 * Writing (mec_storage_save) never touches the sector holding the newest valid record: it
 * erases the other sector, programs words 1 .. end, reads them back, then programs the commit
 * word. A power loss at any moment therefore leaves either the previous record intact and
 * newest (the new one lacks its commit word or its CRC), or the new record complete. A commit
 * word caught half-programmed has only some of its zero bits cleared, so it differs from the
 * magic; the CRC is the second guard against an erase interrupted at an unlucky moment.
 *
 * Flash access goes through mec_hal.h (mec_hal_flash_*): sectors 0 and 1, word programming.
 * Not reentrant; main loop only (an erase stalls the CPU, see mec_hal.h); motors disarmed.
 */
#ifndef MEC_STORAGE_H
#define MEC_STORAGE_H

#include <stdint.h>

#include "mecanum/mec_params.h"
#include "mecanum/mec_status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_storage_const {
    MEC_STORAGE_MAGIC = 0x5052454Du,   /* "MERP" read as little-endian bytes: M E R P */
    MEC_STORAGE_VERSION = 1u,
    MEC_STORAGE_HEADER_WORDS = 4u,
    MEC_STORAGE_MAX_VALUES = 1024u
};

/* Status codes of the storage layer, -850 .. -899 (stable, see mec_status.h). */
enum mec_storage_error {
    MEC_ERR_STORE_BLANK = -850,    /* load: both sectors erased (new board): defaults used */
    MEC_ERR_STORE_CORRUPT = -851,  /* load: no valid record, some sector not blank: defaults used */
    MEC_ERR_STORE_ARG = -852,      /* count 0 or above MEC_STORAGE_MAX_VALUES or the sector, NULL */
    MEC_ERR_STORE_VERIFY = -853,   /* save: the record read back differs; previous one kept */
    MEC_ERR_STORE_FLASH = -854,    /* save: the HAL refused an erase or program; previous kept */
    MEC_ERR_STORE_PARAMS = -855    /* load_params: the stored robot is refused: defaults used */
};

/* What a load found. */
typedef struct mec_storage_info {
    int32_t sector;        /* sector of the record used, or -1 (defaults) */
    uint32_t seq;          /* its sequence number (0 when none) */
    uint32_t stored_count; /* values in the record (0 when none) */
    uint32_t bad_sectors;  /* sectors neither blank nor holding a valid record (0 .. 2) */
} mec_storage_info_t;

/*
 * Reads the newest valid record into values[0 .. count): values beyond the record's count
 * take defaults[i]; values of the record beyond count are ignored. Returns:
 *   MEC_OK                 a valid record was used (info->bad_sectors says if the other was bad)
 *   MEC_ERR_STORE_BLANK    both sectors blank: values = defaults
 *   MEC_ERR_STORE_CORRUPT  no valid record: values = defaults (a fault to report)
 *   MEC_ERR_STORE_ARG      NULL pointer or count 0 / too large: nothing written
 * info may be NULL. Cost: O(record) reads; no writes.
 */
mec_status_t mec_storage_load(int32_t *values, const int32_t *defaults, uint32_t count,
                              mec_storage_info_t *info);

/*
 * Writes values[0 .. count) as a new record with the next sequence number, into the sector
 * not holding the newest valid record. Returns MEC_OK, MEC_ERR_STORE_ARG, MEC_ERR_STORE_FLASH
 * (the HAL's code is lost; the previous record is intact), MEC_ERR_STORE_VERIFY.
 * Cost: one sector erase (mec_hal_flash_erase_max_ms) and count + 4 word programs.
 */
mec_status_t mec_storage_save(const int32_t *values, uint32_t count);

/*
 * The robot's parameters: loads MEC_PARAM_COUNT values (defaults from mec_param_defaults),
 * then checks each against the table (mec_param_check) and the whole robot (mec_geom_compute).
 * A refused value or robot gives the defaults and MEC_ERR_STORE_PARAMS. Otherwise the codes of
 * mec_storage_load; *params is always a valid robot on return (unless NULL: MEC_ERR_STORE_ARG).
 */
mec_status_t mec_storage_load_params(mec_robot_params_t *params, mec_storage_info_t *info);

/* Saves the MEC_PARAM_COUNT values of *params (codes of mec_storage_save). */
mec_status_t mec_storage_save_params(const mec_robot_params_t *params);

#ifdef __cplusplus
}
#endif

#endif /* MEC_STORAGE_H */
