/*
 * test_upload.c - the trajectory upload session (mec_upload.h) driven by scripted frame
 * sequences: clean, lost, duplicated, reordered and corrupted records, timeouts, aborts, a
 * second BEGIN in the middle of a session, double buffering, and a randomised channel. The
 * CRC reference is an independent bit-at-a-time CRC-32 checked against the standard's check
 * value; the property throughout: a trajectory with any damaged record never becomes READY.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec_upload.h"

enum { CAP = 1100, WORDS = (CAP + 31) / 32, TIMEOUT_MS = 500, ACK_EVERY = 8 };

static mec_traj_segment_t buf_a[CAP];
static mec_traj_segment_t buf_b[CAP];
static uint32_t bits[WORDS];
static mec_upload_t up;

static uint64_t rng_state = 0x2545F4914F6CDD1Du;
static uint32_t rng_next(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 2685821657736338717u) >> 32);
}

// ---- host side of the script ----------------------------------------------------------------

/* Bit-at-a-time CRC-32 (IEEE 802.3, reflected), independent of the table in the core. */
static uint32_t ref_crc32(uint32_t crc, const uint8_t *p, size_t n)
{
    uint32_t c = ~crc;
    size_t i;
    for (i = 0; i < n; ++i) {
        int k;
        c ^= p[i];
        for (k = 0; k < 8; ++k) {
            c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
        }
    }
    return ~c;
}

/* Little-endian wire form written field by field with memcpy-free shifts. */
static void ref_wire(const mec_traj_segment_t *r, uint8_t out[40])
{
    const uint32_t v[10] = {r->duration_us, (uint32_t)r->end.x_um, (uint32_t)r->end.y_um,
                            (uint32_t)r->end.psi_urad, (uint32_t)r->end.vx_um_s,
                            (uint32_t)r->end.vy_um_s, (uint32_t)r->end.omega_urad_s,
                            (uint32_t)r->end.ax_um_s2, (uint32_t)r->end.ay_um_s2,
                            (uint32_t)r->end.alpha_urad_s2};
    int i;
    for (i = 0; i < 10; ++i) {
        out[4 * i + 0] = (uint8_t)(v[i] & 0xFFu);
        out[4 * i + 1] = (uint8_t)((v[i] >> 8) & 0xFFu);
        out[4 * i + 2] = (uint8_t)((v[i] >> 16) & 0xFFu);
        out[4 * i + 3] = (uint8_t)(v[i] >> 24);
    }
}

typedef struct traj {
    mec_traj_segment_t rec[CAP];
    uint32_t n_records;
    uint32_t crc;
    uint16_t id;
} traj_t;

static traj_t ta, tb;

static uint32_t traj_crc(const traj_t *t)
{
    uint32_t crc = 0u;
    uint32_t i;
    for (i = 0; i < t->n_records; ++i) {
        uint8_t w[40];
        ref_wire(&t->rec[i], w);
        crc = ref_crc32(crc, w, 40);
    }
    return crc;
}

static void make_traj(traj_t *t, uint16_t id, uint32_t segments)
{
    uint32_t i;
    t->id = id;
    t->n_records = segments + 1u;
    for (i = 0; i < t->n_records; ++i) {
        mec_traj_segment_t *r = &t->rec[i];
        r->duration_us = (i == 0u) ? 0u : 20000u + (rng_next() % 1000u);
        r->end.x_um = (int32_t)(rng_next() % 2000001u) - 1000000;
        r->end.y_um = (int32_t)(rng_next() % 2000001u) - 1000000;
        r->end.psi_urad = (int32_t)(rng_next() % 20000001u) - 10000000;
        r->end.vx_um_s = (int32_t)(rng_next() % 200001u) - 100000;
        r->end.vy_um_s = (int32_t)(rng_next() % 200001u) - 100000;
        r->end.omega_urad_s = (int32_t)(rng_next() % 200001u) - 100000;
        r->end.ax_um_s2 = (int32_t)(rng_next() % 200001u) - 100000;
        r->end.ay_um_s2 = (int32_t)(rng_next() % 200001u) - 100000;
        r->end.alpha_urad_s2 = -(int32_t)(rng_next() % 1000000u);
    }
    t->crc = traj_crc(t);
}

static int setup(void **state)
{
    const mec_upload_config_t cfg = {TIMEOUT_MS, ACK_EVERY, NULL, NULL};
    (void)state;
    assert_int_equal(mec_upload_init(&up, &cfg, buf_a, buf_b, CAP, bits, WORDS), MEC_OK);
    return 0;
}

static mec_status_t send_begin(const traj_t *t, uint32_t now, mec_upload_reply_t *r)
{
    return mec_upload_on_begin(&up, now, t->id, (uint16_t)(t->n_records - 1u), t->crc, r);
}

/* A new trajectory of the given segments in *t, and its BEGIN at time now, which must be taken. */
static void begin_new_traj(traj_t *t, uint16_t id, uint32_t segments, uint32_t now, mec_upload_reply_t *r)
{
    make_traj(t, id, segments);
    assert_int_equal(send_begin(t, now, r), MEC_OK);
}

static mec_status_t send_rec(const traj_t *t, uint32_t now, uint32_t seq, mec_upload_reply_t *r)
{
    return mec_upload_on_record(&up, now, t->id, (uint16_t)seq, &t->rec[seq], r);
}

/* Resends what the ACK reports missing in its window and below, then END, until a RESULT. */
static mec_status_t finish(const traj_t *t, uint32_t now, mec_upload_reply_t *r)
{
    int rounds;
    mec_status_t st = mec_upload_on_end(&up, now, t->id, r);
    for (rounds = 0; rounds < 100 && r->kind == MEC_UPLOAD_REPLY_ACK; ++rounds) {
        const uint32_t base = r->base_seq;
        const uint32_t mask = r->received_mask;
        uint32_t i;
        mec_upload_reply_t rr;
        assert_int_equal(st, MEC_ERR_TRAJ_SEQUENCE);
        for (i = 0; i <= 32u && base + i < t->n_records; ++i) {
            if (i == 0u || ((mask >> (i - 1u)) & 1u) == 0u) {
                assert_int_equal(send_rec(t, now, base + i, &rr), MEC_OK);
            }
        }
        st = mec_upload_on_end(&up, now, t->id, r);
    }
    assert_int_equal(r->kind, MEC_UPLOAD_REPLY_RESULT);
    return st;
}

static void assert_ready_equals(const traj_t *t)
{
    const mec_traj_point_t *start = NULL;
    const mec_traj_segment_t *segs = NULL;
    uint32_t count = 0u;
    assert_int_equal(mec_upload_take(&up, t->id, &start, &segs, &count), MEC_OK);
    assert_int_equal(count, t->n_records - 1u);
    assert_memory_equal(start, &t->rec[0].end, sizeof *start);
    assert_memory_equal(segs, &t->rec[1], sizeof(mec_traj_segment_t) * count);
    assert_int_equal(mec_upload_release(&up, t->id), MEC_OK);
}

static void assert_not_runnable(uint16_t id)
{
    const mec_traj_point_t *start = NULL;
    const mec_traj_segment_t *segs = NULL;
    uint32_t count = 0u;
    uint16_t sid;
    uint32_t i;
    assert_int_equal(mec_upload_take(&up, id, &start, &segs, &count), MEC_ERR_PROTO_NOT_READY);
    assert_null(segs);
    for (i = 0; i < 2u; ++i) {
        const mec_upload_slot_state_t s = mec_upload_slot_state(&up, i, &sid);
        assert_false(sid == id && (s == MEC_UPLOAD_SLOT_READY || s == MEC_UPLOAD_SLOT_ACTIVE));
    }
}

// ---- tests ------------------------------------------------------------------------------------

static void test_init_refuses(void **state)
{
    mec_upload_t u;
    mec_upload_config_t cfg = {TIMEOUT_MS, ACK_EVERY, NULL, NULL};
    (void)state;
    assert_int_equal(mec_upload_init(NULL, &cfg, buf_a, buf_b, CAP, bits, WORDS), MEC_ERR_NULL);
    assert_int_equal(mec_upload_init(&u, NULL, buf_a, buf_b, CAP, bits, WORDS), MEC_ERR_NULL);
    assert_int_equal(mec_upload_init(&u, &cfg, NULL, buf_b, CAP, bits, WORDS), MEC_ERR_NULL);
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, CAP, NULL, WORDS), MEC_ERR_NULL);
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, 1u, bits, WORDS), MEC_ERR_ARG);
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, 65536u, bits, 2048u), MEC_ERR_ARG);
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, CAP, bits, WORDS - 1u), MEC_ERR_ARG);
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_a, CAP, bits, WORDS), MEC_ERR_ARG);
    cfg.timeout_ms = 0u;
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, CAP, bits, WORDS), MEC_ERR_ARG);
    cfg.timeout_ms = 1u;
    cfg.ack_every = 0u;
    assert_int_equal(mec_upload_init(&u, &cfg, buf_a, buf_b, CAP, bits, WORDS), MEC_ERR_ARG);
}

static void test_crc_and_wire(void **state)
{
    static const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    uint8_t data[257];
    uint8_t w1[40];
    uint8_t w2[40];
    mec_traj_segment_t back;
    size_t i;
    (void)state;
    /* The check value of CRC-32/ISO-HDLC in the CRC catalogue. */
    assert_int_equal(ref_crc32(0u, check, 9), 0xCBF43926u);
    assert_int_equal(mec_upload_crc32(0u, check, 9u), 0xCBF43926u);
    for (i = 0; i < sizeof data; ++i) {
        data[i] = (uint8_t)rng_next();
    }
    assert_int_equal(mec_upload_crc32(0u, data, (uint32_t)sizeof data), ref_crc32(0u, data, sizeof data));
    /* Chaining equals one pass. */
    assert_int_equal(mec_upload_crc32(mec_upload_crc32(0u, data, 100u), data + 100, 157u),
                     ref_crc32(0u, data, sizeof data));
    make_traj(&ta, 1u, 4u);
    ta.rec[2].end.x_um = INT32_MIN;
    ta.rec[2].end.alpha_urad_s2 = -1;
    ta.rec[2].duration_us = 0xFFFFFFFFu;
    for (i = 0; i < 5u; ++i) {
        mec_upload_record_to_wire(&ta.rec[i], w1);
        ref_wire(&ta.rec[i], w2);
        assert_memory_equal(w1, w2, 40);
        mec_upload_record_from_wire(w1, &back);
        assert_memory_equal(&back, &ta.rec[i], sizeof back);
    }
}

static void test_clean_upload_in_order(void **state)
{
    mec_upload_reply_t r;
    uint32_t i;
    uint32_t acks = 0u;
    (void)state;
    begin_new_traj(&ta, 7u, 100u, 10u, &r);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_ACK);
    assert_int_equal(r.base_seq, 0);
    assert_int_equal(r.received_mask, 0u);
    for (i = 0; i < ta.n_records; ++i) {
        assert_int_equal(send_rec(&ta, 11u, i, &r), MEC_OK);
        if (r.kind == MEC_UPLOAD_REPLY_ACK) {
            ++acks;
            assert_int_equal(r.traj_id, 7);
            assert_int_equal(r.base_seq, i + 1u);
            assert_int_equal(r.received_mask, 0u);
        }
    }
    /* 101 records: one ACK per 8 new records plus one when the last arrives. */
    assert_int_equal(acks, ta.n_records / ACK_EVERY + 1u);
    assert_int_equal(mec_upload_on_end(&up, 12u, 7u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_RESULT);
    assert_int_equal(r.result, MEC_UPLOAD_ACCEPTED);
    assert_int_equal(r.error, 0);
    assert_int_equal(r.detail, MEC_UPLOAD_DETAIL_NONE);
    assert_int_equal(mec_upload_stats(&up)->accepted, 1u);
    assert_ready_equals(&ta);
}

static void test_loss_selective_ack(void **state)
{
    mec_upload_reply_t r;
    uint32_t i;
    (void)state;
    begin_new_traj(&ta, 9u, 60u, 0u, &r);
    for (i = 0; i < ta.n_records; ++i) {
        if (i != 3u && i != 5u && i != 40u) {
            assert_int_equal(send_rec(&ta, 1u, i, &r), MEC_OK);
        }
    }
    assert_int_equal(mec_upload_on_end(&up, 2u, 9u, &r), MEC_ERR_TRAJ_SEQUENCE);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_ACK);
    assert_int_equal(r.base_seq, 3);
    /* Bit i is record 4 + i: 5 missing (bit 1), 6 .. 35 present; 36 is bit 32, outside. */
    assert_int_equal(r.received_mask, 0xFFFFFFFDu);
    assert_int_equal(send_rec(&ta, 3u, 3u, &r), MEC_OK);
    assert_int_equal(send_rec(&ta, 3u, 5u, &r), MEC_OK);
    assert_int_equal(mec_upload_on_end(&up, 4u, 9u, &r), MEC_ERR_TRAJ_SEQUENCE);
    assert_int_equal(r.base_seq, 40);
    assert_int_equal(r.received_mask, (1u << 20) - 1u); /* 41 .. 60 present */
    assert_not_runnable(9u);
    assert_int_equal(finish(&ta, 5u, &r), MEC_OK);
    assert_int_equal(r.result, MEC_UPLOAD_ACCEPTED);
    assert_ready_equals(&ta);
}

static void test_duplicates_and_reordering(void **state)
{
    mec_upload_reply_t r;
    uint32_t order[CAP];
    uint32_t i;
    (void)state;
    make_traj(&ta, 11u, 300u);
    for (i = 0; i < ta.n_records; ++i) {
        order[i] = i;
    }
    for (i = ta.n_records - 1u; i > 0u; --i) {
        const uint32_t j = rng_next() % (i + 1u);
        const uint32_t t = order[i];
        order[i] = order[j];
        order[j] = t;
    }
    assert_int_equal(send_begin(&ta, 0u, &r), MEC_OK);
    for (i = 0; i < ta.n_records; ++i) {
        assert_int_equal(send_rec(&ta, 1u, order[i], &r), MEC_OK);
        assert_int_equal(send_rec(&ta, 1u, order[i], &r), MEC_OK);
        assert_true(r.kind == MEC_UPLOAD_REPLY_NONE); /* a duplicate never triggers an ACK */
    }
    assert_int_equal(mec_upload_stats(&up)->duplicates, ta.n_records);
    assert_int_equal(mec_upload_stats(&up)->records, ta.n_records);
    assert_int_equal(mec_upload_on_end(&up, 2u, 11u, &r), MEC_OK);
    assert_int_equal(r.result, MEC_UPLOAD_ACCEPTED);
    assert_ready_equals(&ta);
}

static void test_corrupted_record_never_runs(void **state)
{
    mec_upload_reply_t r;
    mec_traj_segment_t bad;
    uint32_t i;
    (void)state;
    begin_new_traj(&ta, 12u, 50u, 0u, &r);
    for (i = 0; i < ta.n_records; ++i) {
        if (i == 17u) {
            bad = ta.rec[i];
            bad.end.vy_um_s ^= 0x100; /* one bit flipped on the way */
            assert_int_equal(mec_upload_on_record(&up, 1u, 12u, 17u, &bad, &r), MEC_OK);
        } else {
            assert_int_equal(send_rec(&ta, 1u, i, &r), MEC_OK);
        }
    }
    assert_int_equal(mec_upload_on_end(&up, 2u, 12u, &r), MEC_ERR_PROTO_CRC);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_RESULT);
    assert_int_equal(r.result, MEC_UPLOAD_REJECTED);
    assert_int_equal(r.error, -MEC_ERR_PROTO_CRC);
    assert_not_runnable(12u);
    /* The host missed the RESULT and asks again: same answer, still nothing runnable. */
    assert_int_equal(mec_upload_on_end(&up, 3u, 12u, &r), MEC_ERR_PROTO_CRC);
    assert_int_equal(r.error, -MEC_ERR_PROTO_CRC);
    assert_not_runnable(12u);
    /* Records after the session closed are refused. */
    assert_int_equal(send_rec(&ta, 4u, 1u, &r), MEC_ERR_PROTO_SESSION);

    /* A damaged copy followed by a good retransmission: the latest copy is judged. */
    assert_int_equal(send_begin(&ta, 10u, &r), MEC_OK);
    for (i = 0; i < ta.n_records; ++i) {
        if (i == 30u) {
            bad = ta.rec[i];
            bad.duration_us += 1u;
            assert_int_equal(mec_upload_on_record(&up, 11u, 12u, 30u, &bad, &r), MEC_OK);
        }
        assert_int_equal(send_rec(&ta, 11u, i, &r), MEC_OK);
    }
    assert_int_equal(mec_upload_on_end(&up, 12u, 12u, &r), MEC_OK);
    assert_ready_equals(&ta);
}

static mec_status_t check_durations(void *ctx, const mec_traj_point_t *start,
                                    const mec_traj_segment_t *segs, uint32_t count,
                                    uint32_t *bad_index)
{
    uint32_t i;
    int *calls = (int *)ctx;
    (void)start;
    ++*calls;
    for (i = 0; i < count; ++i) {
        if (segs[i].duration_us < (uint32_t)MEC_TRAJ_DURATION_MIN_US ||
            segs[i].duration_us > (uint32_t)MEC_TRAJ_DURATION_MAX_US) {
            *bad_index = i;
            return MEC_ERR_TRAJ_DURATION;
        }
    }
    return MEC_OK;
}

static void upload_all(const traj_t *t, uint32_t now)
{
    mec_upload_reply_t r;
    uint32_t i;
    assert_int_equal(send_begin(t, now, &r), MEC_OK);
    for (i = 0; i < t->n_records; ++i) {
        assert_int_equal(send_rec(t, now, i, &r), MEC_OK);
    }
}

static void test_invalid_segment_with_matching_crc(void **state)
{
    int calls = 0;
    const mec_upload_config_t cfg = {TIMEOUT_MS, ACK_EVERY, check_durations, &calls};
    mec_upload_reply_t r;
    (void)state;
    assert_int_equal(mec_upload_init(&up, &cfg, buf_a, buf_b, CAP, bits, WORDS), MEC_OK);
    make_traj(&ta, 21u, 40u);
    ta.rec[25].duration_us = 5u; /* below the minimum, and the host's CRC covers it */
    ta.crc = traj_crc(&ta);
    upload_all(&ta, 0u);
    assert_int_equal(mec_upload_on_end(&up, 1u, 21u, &r), MEC_ERR_TRAJ_DURATION);
    assert_int_equal(calls, 1);
    assert_int_equal(r.result, MEC_UPLOAD_REJECTED);
    assert_int_equal(r.error, -MEC_ERR_TRAJ_DURATION);
    assert_int_equal(r.detail, 25);
    assert_not_runnable(21u);

    /* The start record must carry duration 0; the hook is not even asked. */
    make_traj(&ta, 22u, 10u);
    ta.rec[0].duration_us = 1000u;
    ta.crc = traj_crc(&ta);
    upload_all(&ta, 2u);
    assert_int_equal(mec_upload_on_end(&up, 3u, 22u, &r), MEC_ERR_TRAJ_DURATION);
    assert_int_equal(r.detail, 0);
    assert_int_equal(calls, 1);
    assert_not_runnable(22u);

    make_traj(&ta, 23u, 10u);
    upload_all(&ta, 4u);
    assert_int_equal(mec_upload_on_end(&up, 5u, 23u, &r), MEC_OK);
    assert_int_equal(calls, 2);
    assert_ready_equals(&ta);
}

static void test_timeouts(void **state)
{
    mec_upload_reply_t r;
    const uint32_t t0 = 0xFFFFFF00u; /* the session spans the wrap of the clock */
    (void)state;
    begin_new_traj(&ta, 31u, 20u, t0, &r);
    assert_int_equal(send_rec(&ta, t0 + 100u, 0u, &r), MEC_OK);
    assert_int_equal(mec_upload_poll(&up, t0 + 100u + TIMEOUT_MS - 1u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_NONE);
    assert_int_equal(send_rec(&ta, t0 + 400u, 1u, &r), MEC_OK); /* activity restarts the clock */
    assert_int_equal(mec_upload_poll(&up, t0 + 400u + TIMEOUT_MS - 1u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_NONE);
    assert_int_equal(mec_upload_poll(&up, t0 + 400u + TIMEOUT_MS, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_RESULT);
    assert_int_equal(r.traj_id, 31);
    assert_int_equal(r.error, -MEC_ERR_PROTO_TIMEOUT);
    assert_int_equal(mec_upload_stats(&up)->timeouts, 1u);
    assert_int_equal(send_rec(&ta, t0 + 1000u, 2u, &r), MEC_ERR_PROTO_SESSION);
    assert_int_equal(mec_upload_on_end(&up, t0 + 1000u, 31u, &r), MEC_ERR_PROTO_TIMEOUT);
    assert_int_equal(r.error, -MEC_ERR_PROTO_TIMEOUT);
    assert_int_equal(mec_upload_poll(&up, t0 + 5000u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_NONE);
    assert_not_runnable(31u);
}

static void test_second_begin(void **state)
{
    mec_upload_reply_t r;
    uint32_t i;
    (void)state;
    make_traj(&ta, 41u, 30u);
    make_traj(&tb, 42u, 25u);
    assert_int_equal(send_begin(&ta, 0u, &r), MEC_OK);
    for (i = 0; i < 12u; ++i) {
        assert_int_equal(send_rec(&ta, 1u, i, &r), MEC_OK);
    }
    /* The same BEGIN again (our ACK was lost): progress is kept. */
    assert_int_equal(send_begin(&ta, 2u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_ACK);
    assert_int_equal(r.base_seq, 12);
    assert_int_equal(mec_upload_stats(&up)->begins, 1u);
    assert_int_equal(mec_upload_session_id(&up), 41);
    /* Same id, other CRC: a different trajectory, supersedes. */
    assert_int_equal(mec_upload_on_begin(&up, 3u, 41u, 30u, ta.crc ^ 1u, &r), MEC_OK);
    assert_int_equal(r.base_seq, 0);
    assert_int_equal(mec_upload_stats(&up)->superseded, 1u);
    /* Another trajectory begins in the middle: the first is gone. */
    assert_int_equal(send_begin(&tb, 4u, &r), MEC_OK);
    assert_int_equal(mec_upload_stats(&up)->superseded, 2u);
    for (i = 12u; i < ta.n_records; ++i) {
        assert_int_equal(send_rec(&ta, 5u, i, &r), MEC_ERR_PROTO_SESSION);
        assert_int_equal(r.kind, MEC_UPLOAD_REPLY_NONE);
    }
    assert_int_equal(mec_upload_on_end(&up, 6u, 41u, &r), MEC_ERR_PROTO_SESSION);
    assert_int_equal(r.error, -MEC_ERR_PROTO_SESSION);
    for (i = 0; i < tb.n_records; ++i) {
        assert_int_equal(send_rec(&tb, 7u, i, &r), MEC_OK);
    }
    assert_int_equal(mec_upload_on_end(&up, 8u, 42u, &r), MEC_OK);
    assert_int_equal(mec_upload_session_id(&up), 0);
    assert_int_equal(mec_upload_session_id(NULL), 0);
    assert_not_runnable(41u);
    assert_ready_equals(&tb);
}

static void test_refusals_change_nothing(void **state)
{
    mec_upload_reply_t r;
    mec_upload_stats_t before;
    (void)state;
    begin_new_traj(&ta, 51u, 10u, 0u, &r);
    assert_int_equal(send_rec(&ta, 0u, 0u, &r), MEC_OK);
    before = *mec_upload_stats(&up);
    assert_int_equal(mec_upload_on_begin(&up, 1u, 0u, 10u, 0u, &r), MEC_ERR_ARG);
    assert_int_equal(r.result, MEC_UPLOAD_REJECTED);
    assert_int_equal(r.error, -MEC_ERR_ARG);
    assert_int_equal(mec_upload_on_begin(&up, 1u, 52u, 0u, 0u, &r), MEC_ERR_TRAJ_EMPTY);
    assert_int_equal(mec_upload_on_begin(&up, 1u, 52u, CAP, 0u, &r), MEC_ERR_TRAJ_FULL);
    assert_int_equal(r.traj_id, 52);
    assert_int_equal(mec_upload_on_record(&up, 1u, 51u, 11u, &ta.rec[0], &r), MEC_ERR_PROTO_SEQ);
    assert_int_equal(mec_upload_on_record(&up, 1u, 50u, 1u, &ta.rec[1], &r), MEC_ERR_PROTO_SESSION);
    assert_int_equal(mec_upload_on_abort(&up, 50u, &r), MEC_ERR_PROTO_SESSION);
    assert_int_equal(mec_upload_on_record(&up, 1u, 51u, 1u, NULL, &r), MEC_ERR_NULL);
    assert_int_equal(mec_upload_on_end(&up, 1u, 51u, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_upload_stats(&up)->refused, before.refused + 6u);
    assert_int_equal(mec_upload_stats(&up)->begins, before.begins);
    /* The session is intact: the rest completes it. */
    {
        uint32_t i;
        for (i = 1u; i < ta.n_records; ++i) {
            assert_int_equal(send_rec(&ta, 2u, i, &r), MEC_OK);
        }
    }
    assert_int_equal(mec_upload_on_end(&up, 3u, 51u, &r), MEC_OK);
    assert_ready_equals(&ta);
}

static void test_abort(void **state)
{
    mec_upload_reply_t r;
    (void)state;
    begin_new_traj(&ta, 61u, 10u, 0u, &r);
    assert_int_equal(send_rec(&ta, 0u, 0u, &r), MEC_OK);
    assert_int_equal(mec_upload_on_abort(&up, 61u, &r), MEC_OK);
    assert_int_equal(r.kind, MEC_UPLOAD_REPLY_RESULT);
    assert_int_equal(r.error, -MEC_ERR_PROTO_ABORTED);
    assert_int_equal(send_rec(&ta, 0u, 1u, &r), MEC_ERR_PROTO_SESSION);
    assert_int_equal(mec_upload_on_end(&up, 1u, 61u, &r), MEC_ERR_PROTO_ABORTED);
    assert_not_runnable(61u);
}

static void test_double_buffering(void **state)
{
    mec_upload_reply_t r;
    const mec_traj_point_t *start;
    const mec_traj_segment_t *segs;
    const mec_traj_segment_t *segs_b;
    uint32_t count;
    uint16_t id;
    (void)state;
    make_traj(&ta, 71u, 200u);
    make_traj(&tb, 72u, 150u);
    upload_all(&ta, 0u);
    assert_int_equal(mec_upload_on_end(&up, 1u, 71u, &r), MEC_OK);
    assert_int_equal(mec_upload_take(&up, 71u, &start, &segs, &count), MEC_OK);
    /* While A runs, an upload with A's id is refused and B stages in the other buffer. */
    assert_int_equal(mec_upload_on_begin(&up, 2u, 71u, 5u, 0u, &r), MEC_ERR_PROTO_BUSY);
    assert_int_equal(r.error, -MEC_ERR_PROTO_BUSY);
    upload_all(&tb, 3u);
    assert_int_equal(mec_upload_slot_state(&up, 0u, &id), MEC_UPLOAD_SLOT_ACTIVE);
    assert_int_equal(id, 71);
    assert_int_equal(mec_upload_slot_state(&up, 1u, &id), MEC_UPLOAD_SLOT_STAGING);
    assert_int_equal(mec_upload_on_end(&up, 4u, 72u, &r), MEC_OK);
    assert_memory_equal(segs, &ta.rec[1], sizeof(mec_traj_segment_t) * count); /* A untouched */
    assert_int_equal(mec_upload_take(&up, 72u, &start, &segs_b, &count), MEC_ERR_STATE);
    /* A third upload while A runs and B is ready: B is superseded, A still untouched. */
    make_traj(&tb, 73u, 20u);
    upload_all(&tb, 5u);
    assert_int_equal(mec_upload_on_end(&up, 6u, 73u, &r), MEC_OK);
    assert_memory_equal(segs, &ta.rec[1], sizeof(mec_traj_segment_t) * 200u);
    assert_int_equal(mec_upload_release(&up, 71u), MEC_OK);
    assert_int_equal(mec_upload_release(&up, 71u), MEC_ERR_STATE);
    assert_not_runnable(72u);
    assert_ready_equals(&tb);
    /* Once released, a new upload may reuse A's id; a READY one is kept while another stages. */
    make_traj(&ta, 71u, 30u);
    upload_all(&ta, 7u);
    assert_int_equal(mec_upload_on_end(&up, 8u, 71u, &r), MEC_OK);
    begin_new_traj(&tb, 74u, 30u, 9u, &r);
    assert_ready_equals(&ta);
}

/*
 * A randomised channel: each record is lost, duplicated, delayed (reordered) or corrupted with
 * some probability; the host answers ACKs and ENDs as a real sender would. Whatever happens,
 * an accepted trajectory equals what the host sent, and a rejected one is not runnable.
 */
static void test_random_channel(void **state)
{
    int trial;
    int accepted = 0;
    int rejected = 0;
    (void)state;
    for (trial = 0; trial < 60; ++trial) {
        const uint32_t loss = rng_next() % 30u;     /* percent */
        const uint32_t corrupt = (trial % 3 == 0) ? rng_next() % 3u : 0u;
        mec_upload_reply_t r;
        mec_status_t st;
        uint32_t delayed[CAP];
        uint32_t n_delayed = 0u;
        uint32_t i;
        uint32_t now = (uint32_t)trial * 1000u;
        int rounds;
        make_traj(&ta, (uint16_t)(100 + trial), 50u + rng_next() % 150u);
        assert_int_equal(send_begin(&ta, now, &r), MEC_OK);
        st = MEC_ERR_TRAJ_SEQUENCE;
        r.kind = MEC_UPLOAD_REPLY_ACK;
        r.base_seq = 0u;
        r.received_mask = 0u;
        for (rounds = 0; rounds < 200 && st == MEC_ERR_TRAJ_SEQUENCE; ++rounds) {
            const uint32_t base = r.base_seq;
            const uint32_t mask = r.received_mask;
            const uint32_t upto = (rounds == 0) ? ta.n_records : base + 33u;
            mec_upload_reply_t rr;
            for (i = base; i < upto && i < ta.n_records; ++i) {
                const uint32_t roll = rng_next() % 100u;
                if (rounds != 0 && i != base && ((mask >> (i - base - 1u)) & 1u) != 0u) {
                    continue;
                }
                if (roll < loss) {
                    continue;
                }
                if (roll < loss + corrupt) {
                    mec_traj_segment_t bad = ta.rec[i];
                    bad.end.psi_urad ^= (int32_t)(1u << (rng_next() % 31u));
                    (void)mec_upload_on_record(&up, now, ta.id, (uint16_t)i, &bad, &rr);
                } else if (roll < loss + corrupt + 10u) {
                    delayed[n_delayed++] = i;
                } else {
                    assert_int_equal(send_rec(&ta, now, i, &rr), MEC_OK);
                    if (roll % 7u == 0u) {
                        assert_int_equal(send_rec(&ta, now, i, &rr), MEC_OK);
                    }
                }
            }
            while (n_delayed > 0u) {
                assert_int_equal(send_rec(&ta, now, delayed[--n_delayed], &rr), MEC_OK);
            }
            now += 10u;
            st = mec_upload_on_end(&up, now, ta.id, &r);
        }
        assert_int_equal(r.kind, MEC_UPLOAD_REPLY_RESULT);
        if (st == MEC_OK) {
            ++accepted;
            assert_ready_equals(&ta);
        } else {
            ++rejected;
            assert_int_equal(st, MEC_ERR_PROTO_CRC);
            assert_not_runnable(ta.id);
        }
    }
    /* Both outcomes occurred, so the property was exercised both ways. */
    assert_true(accepted > 10);
    assert_true(rejected > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_refuses),
        cmocka_unit_test(test_crc_and_wire),
        cmocka_unit_test_setup(test_clean_upload_in_order, setup),
        cmocka_unit_test_setup(test_loss_selective_ack, setup),
        cmocka_unit_test_setup(test_duplicates_and_reordering, setup),
        cmocka_unit_test_setup(test_corrupted_record_never_runs, setup),
        cmocka_unit_test_setup(test_invalid_segment_with_matching_crc, setup),
        cmocka_unit_test_setup(test_timeouts, setup),
        cmocka_unit_test_setup(test_second_begin, setup),
        cmocka_unit_test_setup(test_refusals_change_nothing, setup),
        cmocka_unit_test_setup(test_abort, setup),
        cmocka_unit_test_setup(test_double_buffering, setup),
        cmocka_unit_test_setup(test_random_channel, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
