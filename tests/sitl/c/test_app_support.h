/*
 * test_app_support.h - what the application tests share: a trajectory loaded through a whole
 * upload session, and the number of telemetry messages the default rates give on a link. Include it after
 * <cmocka.h> (its checks are CMocka assertions).
 */
#ifndef TEST_APP_SUPPORT_H
#define TEST_APP_SUPPORT_H

#include <stddef.h>
#include <stdint.h>

#include "mec_app.h"
#include "mecanum/mec_upload.h"

/*
 * Trajectory id from the n records rec (the start, then n - 1 segments) through a verified
 * session on link 0 at time 0: BEGIN with the records' CRC, every record in order, END. BEGIN and
 * END must succeed; what the records answer is left to END.
 */
static inline void upload_records(mec_upload_t *u, uint16_t id, const mec_traj_segment_t *rec, uint16_t n)
{
    uint8_t w[MEC_UPLOAD_RECORD_BYTES];
    uint32_t crc = 0u;
    mec_upload_reply_t rep;
    uint16_t i;
    for (i = 0u; i < n; ++i) {
        mec_upload_record_to_wire(&rec[i], w);
        crc = mec_upload_crc32(crc, w, (uint32_t)sizeof w);
    }
    assert_int_equal(mec_upload_on_begin(u, 0u, id, (uint16_t)(n - 1u), crc, &rep), MEC_OK);
    for (i = 0u; i < n; ++i) {
        (void)mec_upload_on_record(u, 0u, id, i, &rec[i], &rep);
    }
    assert_int_equal(mec_upload_on_end(u, 0u, id, &rep), MEC_OK);
}

/* Messages of a telemetry group at its default rate over ticks 1 .. ms: due at 0, 1/hz, 2/hz, ... */
static inline uint32_t expected(uint32_t group, uint32_t ms)
{
    const uint32_t hz = (uint32_t)mec_app_param_table[MEC_APP_P_TLM_HB_HZ + group].default_value;
    return hz == 0u ? 0u : ms / (1000u / hz) + 1u;
}

/* A kind of telemetry message: its id on the link, its group, and how many go out per sample. */
typedef struct tlm_kind {
    uint32_t id;
    uint32_t group;
    uint32_t per_sample;
} tlm_kind_t;

/* Each of the n kinds was sent per_sample times for each time its group was due over ticks
 * 1 .. ms, as count_of_id (the number the link sent of an id) tells. */
static inline void assert_sent_at_rates(const tlm_kind_t *kinds, size_t n, uint32_t (*count_of_id)(uint32_t),
                                        uint32_t ms)
{
    size_t k;
    for (k = 0u; k < n; ++k) {
        const uint32_t want = kinds[k].per_sample * expected(kinds[k].group, ms);
        const uint32_t got = count_of_id(kinds[k].id);
        if (got != want) {
            fail_msg("id 0x%lx (group %lu): %lu sent over %lu ms, %lu due", (unsigned long)kinds[k].id,
                     (unsigned long)kinds[k].group, (unsigned long)got, (unsigned long)ms, (unsigned long)want);
        }
    }
}

#endif /* TEST_APP_SUPPORT_H */
