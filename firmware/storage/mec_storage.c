/*
 * mec_storage.c - the two-sector parameter record (format and argument in mec_storage.h).
 */
#include "mec_storage.h"

#include <stddef.h>
#include <string.h>

#include "mec_hal.h"
#include "mecanum/mec_upload.h"

// ---- record inspection ----------------------------------------------------------------------

enum rec_state { REC_BLANK = 0, REC_VALID = 1, REC_BAD = 2 };

typedef struct rec_head {
    uint32_t commit;
    uint32_t seq;
    uint32_t layout;
    uint32_t crc;
} rec_head_t;

static uint32_t le32(const uint8_t b[4])
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

static void put_le32(uint8_t b[4], uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static uint32_t max_values_in_sector(void)
{
    uint32_t words = mec_hal_flash_sector_size() / MEC_HAL_FLASH_WORD;
    uint32_t n = words > MEC_STORAGE_HEADER_WORDS ? words - MEC_STORAGE_HEADER_WORDS : 0u;
    return n < MEC_STORAGE_MAX_VALUES ? n : MEC_STORAGE_MAX_VALUES;
}

/* CRC over words 1, 2 (as bytes) and the values, read from flash in small pieces so that the
 * check needs no buffer of the record's size. */
static int32_t rec_crc(uint32_t sector, const rec_head_t *h, uint32_t count, uint32_t *crc_out)
{
    uint8_t buf[64];
    put_le32(&buf[0], h->seq);
    put_le32(&buf[4], h->layout);
    uint32_t crc = mec_upload_crc32(0u, buf, 8u);
    uint32_t off = MEC_STORAGE_HEADER_WORDS * 4u;
    uint32_t left = count * 4u;
    while (left > 0u) {
        uint32_t n = left < sizeof buf ? left : (uint32_t)sizeof buf;
        int32_t st = mec_hal_flash_read(sector, off, buf, n);
        if (st != MEC_HAL_OK) {
            return st;
        }
        crc = mec_upload_crc32(crc, buf, n);
        off += n;
        left -= n;
    }
    *crc_out = crc;
    return MEC_HAL_OK;
}

static int rec_blank(uint32_t sector)
{
    uint8_t buf[64];
    uint32_t size = mec_hal_flash_sector_size();
    for (uint32_t off = 0; off < size; off += (uint32_t)sizeof buf) {
        uint32_t n = size - off < sizeof buf ? size - off : (uint32_t)sizeof buf;
        if (mec_hal_flash_read(sector, off, buf, n) != MEC_HAL_OK) {
            return 0;
        }
        for (uint32_t i = 0; i < n; i++) {
            if (buf[i] != 0xFFu) {
                return 0;
            }
        }
    }
    return 1;
}

static enum rec_state rec_inspect(uint32_t sector, rec_head_t *h)
{
    uint8_t raw[16];
    if (mec_hal_flash_read(sector, 0u, raw, sizeof raw) != MEC_HAL_OK) {
        return REC_BAD;
    }
    h->commit = le32(&raw[0]);
    h->seq = le32(&raw[4]);
    h->layout = le32(&raw[8]);
    h->crc = le32(&raw[12]);
    uint32_t count = h->layout & 0xFFFFu;
    if (h->commit != MEC_STORAGE_MAGIC || (h->layout >> 16) != MEC_STORAGE_VERSION || count == 0u ||
        count > max_values_in_sector()) {
        return rec_blank(sector) ? REC_BLANK : REC_BAD;
    }
    uint32_t crc = 0u;
    if (rec_crc(sector, h, count, &crc) != MEC_HAL_OK || crc != h->crc) {
        return REC_BAD;
    }
    return REC_VALID;
}

/* The sector of the newest valid record, or -1; *bad counts sectors neither blank nor valid,
 * *blank those erased. */
static int32_t newest(rec_head_t heads[2], uint32_t *bad, uint32_t *blank)
{
    enum rec_state s0 = rec_inspect(0u, &heads[0]);
    enum rec_state s1 = rec_inspect(1u, &heads[1]);
    *bad = (uint32_t)(s0 == REC_BAD) + (uint32_t)(s1 == REC_BAD);
    *blank = (uint32_t)(s0 == REC_BLANK) + (uint32_t)(s1 == REC_BLANK);
    if (s0 == REC_VALID && s1 == REC_VALID) {
        /* Serial-number comparison, so that seq may wrap; equal numbers cannot come from
         * mec_storage_save, and sector 0 wins then. */
        return (int32_t)(heads[1].seq - heads[0].seq) > 0 ? 1 : 0;
    }
    if (s0 == REC_VALID) {
        return 0;
    }
    if (s1 == REC_VALID) {
        return 1;
    }
    return -1;
}

// ---- load and save --------------------------------------------------------------------------

mec_status_t mec_storage_load(int32_t *values, const int32_t *defaults, uint32_t count,
                              mec_storage_info_t *info)
{
    if (values == NULL || defaults == NULL || count == 0u || count > MEC_STORAGE_MAX_VALUES) {
        return MEC_ERR_STORE_ARG;
    }
    rec_head_t heads[2];
    uint32_t bad = 0u;
    uint32_t blank = 0u;
    int32_t s = newest(heads, &bad, &blank);
    mec_storage_info_t local = { -1, 0u, 0u, bad };
    memcpy(values, defaults, (size_t)count * sizeof values[0]);
    mec_status_t st = blank == 2u ? MEC_ERR_STORE_BLANK : MEC_ERR_STORE_CORRUPT;
    if (s >= 0) {
        const rec_head_t *h = &heads[s];
        uint32_t stored = h->layout & 0xFFFFu;
        uint32_t n = stored < count ? stored : count;
        uint8_t raw[4];
        st = MEC_OK;
        for (uint32_t i = 0; i < n; i++) {
            if (mec_hal_flash_read((uint32_t)s, (MEC_STORAGE_HEADER_WORDS + i) * 4u, raw, 4u) != MEC_HAL_OK) {
                memcpy(values, defaults, (size_t)count * sizeof values[0]);
                st = MEC_ERR_STORE_CORRUPT;
                break;
            }
            values[i] = (int32_t)le32(raw);
        }
        if (st == MEC_OK) {
            local.sector = s;
            local.seq = h->seq;
            local.stored_count = stored;
        }
    }
    if (info != NULL) {
        *info = local;
    }
    return st;
}

mec_status_t mec_storage_save(const int32_t *values, uint32_t count)
{
    if (values == NULL || count == 0u || count > max_values_in_sector()) {
        return MEC_ERR_STORE_ARG;
    }
    rec_head_t heads[2];
    uint32_t bad = 0u;
    uint32_t blank = 0u;
    int32_t s = newest(heads, &bad, &blank);
    uint32_t target = s == 0 ? 1u : 0u;
    rec_head_t h;
    h.commit = MEC_STORAGE_MAGIC;
    h.seq = s >= 0 ? heads[s].seq + 1u : 1u;
    h.layout = (MEC_STORAGE_VERSION << 16) | count;

    /* The CRC is computed from the values in RAM the same way rec_crc reads them back. */
    uint8_t buf[8];
    put_le32(&buf[0], h.seq);
    put_le32(&buf[4], h.layout);
    uint32_t crc = mec_upload_crc32(0u, buf, 8u);
    for (uint32_t i = 0; i < count; i++) {
        put_le32(buf, (uint32_t)values[i]);
        crc = mec_upload_crc32(crc, buf, 4u);
    }
    h.crc = crc;

    if (mec_hal_flash_erase(target) != MEC_HAL_OK) {
        return MEC_ERR_STORE_FLASH;
    }
    const uint32_t head_rest[3] = { h.seq, h.layout, h.crc };
    if (mec_hal_flash_program(target, 4u, head_rest, 3u) != MEC_HAL_OK) {
        return MEC_ERR_STORE_FLASH;
    }
    for (uint32_t i = 0; i < count; i++) {
        /* One word at a time: the values are int32_t and the HAL takes uint32_t words; the
         * conversion is the identity on the bit pattern. */
        const uint32_t w = (uint32_t)values[i];
        if (mec_hal_flash_program(target, (MEC_STORAGE_HEADER_WORDS + i) * 4u, &w, 1u) != MEC_HAL_OK) {
            return MEC_ERR_STORE_FLASH;
        }
    }
    uint32_t check = 0u;
    if (rec_crc(target, &h, count, &check) != MEC_HAL_OK || check != h.crc) {
        return MEC_ERR_STORE_VERIFY;
    }
    const uint32_t commit = MEC_STORAGE_MAGIC;
    if (mec_hal_flash_program(target, 0u, &commit, 1u) != MEC_HAL_OK) {
        return MEC_ERR_STORE_FLASH;
    }
    rec_head_t back;
    return rec_inspect(target, &back) == REC_VALID && back.seq == h.seq ? MEC_OK : MEC_ERR_STORE_VERIFY;
}

// ---- the robot's parameters -----------------------------------------------------------------

mec_status_t mec_storage_load_params(mec_robot_params_t *params, mec_storage_info_t *info)
{
    if (params == NULL) {
        return MEC_ERR_STORE_ARG;
    }
    mec_robot_params_t defaults;
    mec_param_defaults(&defaults);
    int32_t def[MEC_PARAM_COUNT];
    int32_t val[MEC_PARAM_COUNT];
    for (uint32_t i = 0; i < MEC_PARAM_COUNT; i++) {
        if (mec_param_get(&defaults, i, &def[i]) != MEC_OK) {
            def[i] = 0;
        }
    }
    mec_status_t st = mec_storage_load(val, def, MEC_PARAM_COUNT, info);
    mec_robot_params_t loaded = defaults;
    for (uint32_t i = 0; i < MEC_PARAM_COUNT && st == MEC_OK; i++) {
        const mec_param_desc_t *d = mec_param_info(i);
        if (d == NULL || mec_param_check(i, val[i]) != MEC_OK) {
            st = MEC_ERR_STORE_PARAMS;
            break;
        }
        memcpy((uint8_t *)&loaded + d->offset, &val[i], sizeof val[i]);
    }
    if (st == MEC_OK) {
        static mec_geom_t geom; /* about 1 kB: kept off the stack of the boot path */
        if (mec_geom_compute(&loaded, &geom) != MEC_OK) {
            st = MEC_ERR_STORE_PARAMS;
        }
    }
    *params = st == MEC_OK ? loaded : defaults;
    return st;
}

mec_status_t mec_storage_save_params(const mec_robot_params_t *params)
{
    if (params == NULL) {
        return MEC_ERR_STORE_ARG;
    }
    int32_t val[MEC_PARAM_COUNT];
    for (uint32_t i = 0; i < MEC_PARAM_COUNT; i++) {
        if (mec_param_get(params, i, &val[i]) != MEC_OK) {
            return MEC_ERR_STORE_ARG;
        }
    }
    return mec_storage_save(val, MEC_PARAM_COUNT);
}
