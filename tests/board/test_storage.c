/*
 * test_storage.c - the two-sector parameter record (firmware/storage/) on a simulated flash
 * that behaves as mec_hal.h says real flash does: programming only clears bits, and a power
 * loss tears the operation in progress and stops everything after it.
 *
 * The central test cuts the power after every flash operation of a save (the erase and each
 * programmed word), tears that operation with random bits, "reboots" and checks that the load
 * gives the previous values or the new ones, never anything else, and that the next save works.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "mec_hal.h"
#include "mec_storage.h"
#include "mecanum/mec_upload.h"

// ---- simulated flash ------------------------------------------------------------------------

enum { SIM_SECTOR_BYTES = 1024 };

static uint8_t sim_mem[2][SIM_SECTOR_BYTES];
static long sim_ops_left;     /* operations until the power fails; < 0: never */
static int sim_dead;          /* power is off: nothing changes any more */
static uint32_t sim_rng = 1u;
static uint32_t sim_erases;
static uint32_t sim_programs;

static uint32_t rng(void)
{
    sim_rng ^= sim_rng << 13;
    sim_rng ^= sim_rng >> 17;
    sim_rng ^= sim_rng << 5;
    return sim_rng;
}

static int sim_power_tick(void)
{
    if (sim_dead) {
        return 0;
    }
    if (sim_ops_left == 0) {
        sim_dead = 1;
        return 0;
    }
    if (sim_ops_left > 0) {
        sim_ops_left--;
    }
    return 1;
}

uint32_t mec_hal_flash_sector_size(void) { return SIM_SECTOR_BYTES; }
uint32_t mec_hal_flash_erase_max_ms(void) { return 500u; }

int32_t mec_hal_flash_erase(uint32_t sector)
{
    if (sector > 1u) {
        return MEC_ERR_HAL_ARG;
    }
    if (sim_dead) {
        return MEC_ERR_HAL_FLASH_ERASE;
    }
    if (!sim_power_tick()) {
        /* Torn erase: a random prefix is erased, the rest keeps old bits with random bits set
         * (erasing sets bits), which is what an interrupted erase may leave. */
        uint32_t cut = rng() % SIM_SECTOR_BYTES;
        for (uint32_t i = 0; i < SIM_SECTOR_BYTES; i++) {
            sim_mem[sector][i] = i < cut ? 0xFFu : (uint8_t)(sim_mem[sector][i] | (uint8_t)rng());
        }
        return MEC_ERR_HAL_FLASH_ERASE;
    }
    memset(sim_mem[sector], 0xFF, SIM_SECTOR_BYTES);
    sim_erases++;
    return MEC_HAL_OK;
}

int32_t mec_hal_flash_program(uint32_t sector, uint32_t offset, const uint32_t *words, uint32_t n_words)
{
    if (sector > 1u || words == NULL || offset > SIM_SECTOR_BYTES ||
        n_words > (SIM_SECTOR_BYTES - offset) / 4u) {
        return MEC_ERR_HAL_ARG;
    }
    if (offset % 4u != 0u) {
        return MEC_ERR_HAL_FLASH_ALIGN;
    }
    for (uint32_t k = 0; k < n_words; k++) {
        if (sim_dead) {
            return MEC_ERR_HAL_FLASH_PROGRAM;
        }
        uint8_t *p = &sim_mem[sector][offset + 4u * k];
        uint32_t old = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
        uint32_t want = words[k];
        uint32_t now;
        if (!sim_power_tick()) {
            /* Torn program: only some of the bits to be cleared are cleared. */
            now = old & (want | rng());
        } else {
            now = old & want;
            sim_programs++;
        }
        p[0] = (uint8_t)now;
        p[1] = (uint8_t)(now >> 8);
        p[2] = (uint8_t)(now >> 16);
        p[3] = (uint8_t)(now >> 24);
        if (sim_dead || now != want) {
            return MEC_ERR_HAL_FLASH_PROGRAM;
        }
    }
    return MEC_HAL_OK;
}

int32_t mec_hal_flash_read(uint32_t sector, uint32_t offset, void *dst, uint32_t len)
{
    if (sector > 1u || dst == NULL || offset > SIM_SECTOR_BYTES || len > SIM_SECTOR_BYTES - offset) {
        return MEC_ERR_HAL_ARG;
    }
    memcpy(dst, &sim_mem[sector][offset], len);
    return MEC_HAL_OK;
}

static void sim_reset(void)
{
    memset(sim_mem, 0xFF, sizeof sim_mem);
    sim_ops_left = -1;
    sim_dead = 0;
    sim_erases = 0u;
    sim_programs = 0u;
}

static void sim_reboot(void)
{
    sim_ops_left = -1;
    sim_dead = 0;
}

// ---- an independent encoder of the format ---------------------------------------------------

/* Bitwise CRC-32 (reflected 0xEDB88320, init and final xor 0xFFFFFFFF), written apart from the
 * core's table-driven mec_upload_crc32 so that the two check each other. */
static uint32_t ref_crc32(const uint8_t *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int b = 0; b < 8; b++) {
            c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
        }
    }
    return c ^ 0xFFFFFFFFu;
}

static void put32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static void ref_write(uint32_t sector, uint32_t seq, const int32_t *values, uint32_t count)
{
    uint8_t *s = sim_mem[sector];
    memset(s, 0xFF, SIM_SECTOR_BYTES);
    put32(&s[0], 0x5052454Du);
    put32(&s[4], seq);
    put32(&s[8], (1u << 16) | count);
    for (uint32_t i = 0; i < count; i++) {
        put32(&s[16 + 4 * i], (uint32_t)values[i]);
    }
    uint8_t tmp[8 + 4 * 64];
    memcpy(tmp, &s[4], 8);
    memcpy(&tmp[8], &s[16], 4 * count);
    put32(&s[12], ref_crc32(tmp, 8 + 4 * (size_t)count));
}

// ---- tests ----------------------------------------------------------------------------------

enum { N = 31 };

static void fill(int32_t *v, int32_t base)
{
    for (int32_t i = 0; i < N; i++) {
        v[i] = base * 1000 + i - 15;
    }
}

static void test_crc_check_value(void **state)
{
    (void)state;
    const uint8_t check[] = "123456789";
    assert_int_equal(ref_crc32(check, 9), 0xCBF43926u);
    assert_int_equal(mec_upload_crc32(0u, check, 9), 0xCBF43926u);
}

static void test_blank_gives_defaults(void **state)
{
    (void)state;
    sim_reset();
    int32_t def[N], got[N];
    fill(def, 7);
    mec_storage_info_t info;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_ERR_STORE_BLANK);
    assert_memory_equal(got, def, sizeof def);
    assert_int_equal(info.sector, -1);
    assert_int_equal(info.bad_sectors, 0);
}

static void test_roundtrip_alternates_sectors(void **state)
{
    (void)state;
    sim_reset();
    int32_t def[N], v[N], got[N];
    fill(def, 0);
    for (int32_t k = 1; k <= 5; k++) {
        fill(v, k);
        assert_int_equal(mec_storage_save(v, N), MEC_OK);
        mec_storage_info_t info;
        assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
        assert_memory_equal(got, v, sizeof v);
        assert_int_equal(info.seq, (uint32_t)k);
        assert_int_equal(info.sector, (k - 1) % 2 == 0 ? 0 : 1);
        assert_int_equal(info.bad_sectors, 0);
    }
    /* The record the save wrote is byte for byte the independent encoder's. */
    uint8_t expect[SIM_SECTOR_BYTES];
    memcpy(expect, sim_mem[0], sizeof expect);
    fill(v, 5);
    ref_write(0, 5, v, N);
    assert_memory_equal(expect, sim_mem[0], sizeof expect);
}

static void test_reads_independent_encoding(void **state)
{
    (void)state;
    sim_reset();
    int32_t def[N], v[N], got[N];
    fill(def, 0);
    fill(v, 3);
    ref_write(1, 42, v, N);
    mec_storage_info_t info;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
    assert_memory_equal(got, v, sizeof v);
    assert_int_equal(info.sector, 1);
    assert_int_equal(info.seq, 42);
}

static void check_newest(uint32_t seq0, uint32_t seq1, int expect_sector)
{
    sim_reset();
    int32_t def[N], a[N], b[N], got[N];
    fill(def, 0);
    fill(a, 1);
    fill(b, 2);
    ref_write(0, seq0, a, N);
    ref_write(1, seq1, b, N);
    mec_storage_info_t info;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
    assert_int_equal(info.sector, expect_sector);
    assert_memory_equal(got, expect_sector == 0 ? a : b, sizeof a);
}

static void test_sequence_wrap(void **state)
{
    (void)state;
    check_newest(5u, 3u, 0);
    check_newest(3u, 5u, 1);
    check_newest(0xFFFFFFFFu, 0u, 1);
    check_newest(0u, 0xFFFFFFFFu, 0);
    check_newest(0xFFFFFFF0u, 0x00000010u, 1);

    /* A save after 0xFFFFFFFF writes 0 into the other sector, and that one is then newest. */
    sim_reset();
    int32_t def[N], a[N], b[N], got[N];
    fill(def, 0);
    fill(a, 1);
    fill(b, 2);
    ref_write(0, 0xFFFFFFFFu, a, N);
    assert_int_equal(mec_storage_save(b, N), MEC_OK);
    mec_storage_info_t info;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
    assert_int_equal(info.sector, 1);
    assert_int_equal(info.seq, 0u);
    assert_memory_equal(got, b, sizeof b);
}

static void test_corruption(void **state)
{
    (void)state;
    int32_t def[N], a[N], b[N], got[N];
    fill(def, 0);
    fill(a, 1);
    fill(b, 2);
    mec_storage_info_t info;

    /* A flipped value bit in the newer record: the older one is used, one sector bad. */
    sim_reset();
    ref_write(0, 1, a, N);
    ref_write(1, 2, b, N);
    sim_mem[1][16 + 4 * 7] ^= 0x10u;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
    assert_memory_equal(got, a, sizeof a);
    assert_int_equal(info.sector, 0);
    assert_int_equal(info.bad_sectors, 1);

    /* Both corrupt (a header bit, a CRC bit): defaults and the fault code. */
    sim_mem[0][8] ^= 0x01u;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_ERR_STORE_CORRUPT);
    assert_memory_equal(got, def, sizeof def);
    assert_int_equal(info.sector, -1);
    assert_int_equal(info.bad_sectors, 2);

    /* Garbage after the end of an otherwise blank sector is not blank. */
    sim_reset();
    sim_mem[0][SIM_SECTOR_BYTES - 1] = 0x00u;
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_ERR_STORE_CORRUPT);
    assert_int_equal(info.bad_sectors, 1);

    /* A record without its commit word does not exist. */
    sim_reset();
    ref_write(0, 9, a, N);
    memset(sim_mem[0], 0xFF, 4);
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_ERR_STORE_CORRUPT);
}

static void test_count_mismatch(void **state)
{
    (void)state;
    sim_reset();
    int32_t def[N], a[N], got[N];
    fill(def, 0);
    fill(a, 4);
    ref_write(0, 1, a, 5);
    mec_storage_info_t info;
    /* A record with fewer values (older firmware): the rest are defaults. */
    assert_int_equal(mec_storage_load(got, def, N, &info), MEC_OK);
    assert_memory_equal(got, a, 5 * sizeof a[0]);
    assert_memory_equal(&got[5], &def[5], (N - 5) * sizeof a[0]);
    assert_int_equal(info.stored_count, 5);
    /* More values stored than asked for: the extra ones are ignored. */
    ref_write(0, 1, a, N);
    assert_int_equal(mec_storage_load(got, def, 3, &info), MEC_OK);
    assert_memory_equal(got, a, 3 * sizeof a[0]);
}

static void test_bad_arguments(void **state)
{
    (void)state;
    sim_reset();
    int32_t v[N];
    fill(v, 1);
    assert_int_equal(mec_storage_load(NULL, v, N, NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_load(v, NULL, N, NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_load(v, v, 0, NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_load(v, v, MEC_STORAGE_MAX_VALUES + 1u, NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_save(NULL, N), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_save(v, 0), MEC_ERR_STORE_ARG);
    /* More values than fit a sector (1024 bytes: 252 values after the header). */
    assert_int_equal(mec_storage_save(v, 253), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_load_params(NULL, NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(mec_storage_save_params(NULL), MEC_ERR_STORE_ARG);
    assert_int_equal(sim_erases + sim_programs, 0);
}

static void test_flash_refusal_keeps_previous(void **state)
{
    (void)state;
    sim_reset();
    int32_t def[N], a[N], b[N], got[N];
    fill(def, 0);
    fill(a, 1);
    fill(b, 2);
    assert_int_equal(mec_storage_save(a, N), MEC_OK);
    sim_ops_left = 3;       /* the HAL refuses from the fourth operation on */
    assert_int_equal(mec_storage_save(b, N), MEC_ERR_STORE_FLASH);
    sim_reboot();
    assert_int_equal(mec_storage_load(got, def, N, NULL), MEC_OK);
    assert_memory_equal(got, a, sizeof a);
}

/* Power loss after every operation of a save, from three starting states, each with several
 * random tears. */
static void test_power_loss_at_every_word(void **state)
{
    (void)state;
    int32_t def[N], old[N], nw[N], got[N], next[N];
    fill(def, 0);
    fill(old, 1);
    fill(nw, 2);
    fill(next, 3);
    const long ops_per_save = 1 + 3 + N + 1; /* erase, header words 1..3, values, commit */
    unsigned cases = 0;
    for (int start = 0; start < 3; start++) {
        for (long cut = 0; cut <= ops_per_save + 1; cut++) {
            for (uint32_t seed = 1; seed <= 6; seed++) {
                sim_reset();
                sim_rng = seed * 2654435761u;
                int have_old = 1;
                if (start == 0) {
                    have_old = 0;                   /* new board */
                } else if (start == 1) {
                    ref_write(0, 10, old, N);       /* old in sector 0, sector 1 blank */
                } else {
                    ref_write(0, 9, def, N);        /* two valid records; old is the newer */
                    ref_write(1, 10, old, N);
                }
                sim_ops_left = cut;
                mec_status_t st = mec_storage_save(nw, N);
                sim_reboot();
                mec_storage_info_t info;
                mec_status_t lst = mec_storage_load(got, def, N, &info);
                if (cut >= ops_per_save) {
                    assert_int_equal(st, MEC_OK);
                }
                if (st == MEC_OK) {
                    assert_int_equal(lst, MEC_OK);
                    assert_memory_equal(got, nw, sizeof nw);
                } else if (memcmp(got, nw, sizeof nw) != 0) {
                    /* Not the new values: then exactly the previous ones. */
                    if (have_old) {
                        assert_int_equal(lst, MEC_OK);
                        assert_memory_equal(got, old, sizeof old);
                    } else {
                        assert_true(lst == MEC_ERR_STORE_BLANK || lst == MEC_ERR_STORE_CORRUPT);
                        assert_memory_equal(got, def, sizeof def);
                    }
                } else {
                    assert_int_equal(lst, MEC_OK);
                }
                /* Whatever happened, the next save succeeds and wins. */
                assert_int_equal(mec_storage_save(next, N), MEC_OK);
                assert_int_equal(mec_storage_load(got, def, N, NULL), MEC_OK);
                assert_memory_equal(got, next, sizeof next);
                cases++;
            }
        }
    }
    assert_int_equal(cases, 3u * (unsigned)(ops_per_save + 2) * 6u);
}

static void test_params_roundtrip_and_refusal(void **state)
{
    (void)state;
    sim_reset();
    mec_robot_params_t p, got, def;
    mec_param_defaults(&def);
    mec_storage_info_t info;
    assert_int_equal(mec_storage_load_params(&got, &info), MEC_ERR_STORE_BLANK);
    assert_memory_equal(&got, &def, sizeof def);

    /* A changed but valid parameter survives the round trip. */
    p = def;
    const mec_param_desc_t *d = mec_param_info(0);
    assert_non_null(d);
    int32_t v0 = d->default_value == d->max ? d->max - 1 : d->default_value + 1;
    static mec_geom_t geom;
    assert_int_equal(mec_geom_compute(&p, &geom), MEC_OK);
    assert_int_equal(mec_param_set(&p, &geom, 0, v0), MEC_OK);
    assert_int_equal(mec_storage_save_params(&p), MEC_OK);
    assert_int_equal(mec_storage_load_params(&got, &info), MEC_OK);
    int32_t back = 0;
    assert_int_equal(mec_param_get(&got, 0, &back), MEC_OK);
    assert_int_equal(back, v0);

    /* A stored value outside its table range: defaults and MEC_ERR_STORE_PARAMS. */
    int32_t vals[MEC_PARAM_COUNT];
    for (uint32_t i = 0; i < MEC_PARAM_COUNT; i++) {
        assert_int_equal(mec_param_get(&def, i, &vals[i]), MEC_OK);
    }
    vals[0] = d->max == INT32_MAX ? d->max : d->max + 1;
    if (d->max != INT32_MAX) {
        assert_int_equal(mec_storage_save(vals, MEC_PARAM_COUNT), MEC_OK);
        assert_int_equal(mec_storage_load_params(&got, &info), MEC_ERR_STORE_PARAMS);
        assert_memory_equal(&got, &def, sizeof def);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_blank_gives_defaults),
        cmocka_unit_test(test_roundtrip_alternates_sectors),
        cmocka_unit_test(test_reads_independent_encoding),
        cmocka_unit_test(test_sequence_wrap),
        cmocka_unit_test(test_corruption),
        cmocka_unit_test(test_count_mismatch),
        cmocka_unit_test(test_bad_arguments),
        cmocka_unit_test(test_flash_refusal_keeps_previous),
        cmocka_unit_test(test_power_loss_at_every_word),
        cmocka_unit_test(test_params_roundtrip_and_refusal),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
