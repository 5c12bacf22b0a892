/*
 * fuzz_upload.c - the upload session (mec_upload.h) with arbitrary record sequences.
 *
 * Input: operations, one op byte each: raw BEGIN / record / END / ABORT / poll / take /
 * release with fuzzer-chosen fields, and a "host upload" that builds a trajectory from the
 * input, computes its CRC-32 with an independent implementation, and sends BEGIN, the records
 * (possibly with one byte damaged after the CRC was computed, possibly out of order) and END.
 * Invariants:
 *  - an END accepted (MEC_OK) means every record arrived, the CRC-32 (reference
 *    implementation) of the latest copies equals the one announced at BEGIN, record 0 has
 *    duration 0 and mec_traj_load accepts the segments; the READY buffer holds exactly those;
 *  - a host upload with a damaged record is never accepted;
 *  - a taken trajectory is one that was accepted, with its CRC; an ACTIVE buffer never changes;
 *  - every refusal is a negative code, slot states stay valid.
 */
#include <string.h>

#include "fuzz_common.h"
#include "fuzz_ref.h"
#include "mecanum/mec_upload.h"

enum { CAP = 9, WORDS = 1 };

static mec_traj_segment_t g_buf0[CAP];
static mec_traj_segment_t g_buf1[CAP];
static uint32_t g_bits[WORDS];
static mec_upload_t g_up;
static mec_traj_t g_check_traj;

/* shadow of the open session as the robot should see it */
static uint16_t s_id;
static uint32_t s_count;     /* records */
static uint32_t s_crc;
static uint32_t s_open;
static uint32_t s_have;      /* bit per seq */
static mec_traj_segment_t s_rec[CAP];
/* accepted trajectories: id and CRC of the two latest */
static uint16_t a_id[2];
static uint32_t a_crc[2];
static uint32_t a_n;
/* the ACTIVE one, to check that it never changes */
static uint16_t t_id;
static mec_traj_segment_t t_rec[CAP];
static uint32_t t_count;

/*
 * Trajectories mec_traj_load accepted, by their exact bytes. mec_traj_load is a function of its
 * start point, segments and count alone, so the harness's own checks (after an accepted END, on
 * a take) reuse the verdict on identical bytes, above all the one the session's check hook
 * obtained for the same trajectory a moment before, instead of loading it again. The hook itself
 * always loads: its verdict is what the session acts on.
 */
enum { GOOD_N = 4 };
typedef struct {
    uint32_t count;
    mec_traj_point_t start;
    mec_traj_segment_t segs[CAP];
} load_key_t;
static load_key_t s_good[GOOD_N];
static uint32_t s_good_n;

static int make_key(load_key_t *k, const mec_traj_point_t *start, const mec_traj_segment_t *segs, uint32_t count)
{
    if (count > CAP) {
        return 0;
    }
    memset(k, 0, sizeof *k);
    k->count = count;
    memcpy(&k->start, start, sizeof *start);
    memcpy(k->segs, segs, count * sizeof segs[0]);
    return 1;
}

static void remember_good(const load_key_t *k)
{
    s_good[s_good_n % GOOD_N] = *k;
    s_good_n++;
}

/* mec_traj_load(...) == MEC_OK, from a remembered verdict on the same bytes when there is one. */
static int load_accepts(const mec_traj_point_t *start, const mec_traj_segment_t *segs, uint32_t count)
{
    load_key_t k;
    uint32_t i;
    if (!make_key(&k, start, segs, count)) {
        return mec_traj_load(&g_check_traj, start, segs, count, NULL) == MEC_OK;
    }
    for (i = 0u; i < GOOD_N && i < s_good_n; ++i) {
        if (memcmp(&s_good[i], &k, sizeof k) == 0) {
            return 1;
        }
    }
    if (mec_traj_load(&g_check_traj, start, segs, count, NULL) != MEC_OK) {
        return 0;
    }
    remember_good(&k);
    return 1;
}

static mec_status_t check_hook(void *ctx, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index)
{
    const mec_status_t st = mec_traj_load(&g_check_traj, start, segs, count, bad_index);
    load_key_t k;
    (void)ctx;
    if (st == MEC_OK && make_key(&k, start, segs, count)) {
        remember_good(&k);
    }
    return st;
}

static uint32_t ref_crc(const mec_traj_segment_t *recs, uint32_t n)
{
    uint8_t w[MEC_UPLOAD_RECORD_BYTES];
    uint32_t crc = 0u;
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        mec_upload_record_to_wire(&recs[i], w);
        crc = fz_ref_crc32(crc, w, sizeof w);
    }
    return crc;
}

static void check_active(void)
{
    uint32_t i;
    for (i = 0u; i < 2u; ++i) {
        uint16_t id = 0u;
        if (mec_upload_slot_state(&g_up, i, &id) == MEC_UPLOAD_SLOT_ACTIVE) {
            FZ_CHECK(t_id != 0u && id == t_id);
            FZ_CHECK(memcmp(g_up.buf[i], t_rec, t_count * sizeof t_rec[0]) == 0);
        }
    }
}

static void do_begin(uint32_t now, uint16_t id, uint16_t nseg, uint32_t crc)
{
    mec_upload_reply_t rep;
    const uint32_t was_open = s_open && mec_upload_session_id(&g_up) == s_id;
    const mec_status_t st = mec_upload_on_begin(&g_up, now, id, nseg, crc, &rep);
    if (st != MEC_OK) {
        FZ_CHECK(st < 0 && rep.kind == MEC_UPLOAD_REPLY_RESULT && rep.result == MEC_UPLOAD_REJECTED);
        return;
    }
    FZ_CHECK(rep.kind == MEC_UPLOAD_REPLY_ACK);
    FZ_CHECK(mec_upload_session_id(&g_up) == id);
    if (!(was_open && id == s_id && (uint32_t)nseg + 1u == s_count && crc == s_crc)) {
        s_have = 0u;
    }
    s_open = 1u;
    s_id = id;
    s_count = (uint32_t)nseg + 1u;
    s_crc = crc;
}

static void do_record(uint32_t now, uint16_t id, uint16_t seq, const mec_traj_segment_t *rec)
{
    mec_upload_reply_t rep;
    const mec_status_t st = mec_upload_on_record(&g_up, now, id, seq, rec, &rep);
    if (st != MEC_OK) {
        FZ_CHECK(st < 0 && rep.kind == MEC_UPLOAD_REPLY_NONE);
        return;
    }
    FZ_CHECK(s_open && id == s_id && seq < s_count);
    s_rec[seq] = *rec;
    s_have |= 1u << seq;
}

static mec_status_t do_end(uint32_t now, uint16_t id)
{
    mec_upload_reply_t rep;
    const uint32_t was_open = s_open && mec_upload_session_id(&g_up) == id && id != 0u;
    const mec_status_t st = mec_upload_on_end(&g_up, now, id, &rep);
    if (mec_upload_session_id(&g_up) == 0u) {
        s_open = 0u;
    }
    if (st == MEC_OK && was_open) {
        uint32_t i;
        uint32_t found = 0u;
        FZ_CHECK(rep.kind == MEC_UPLOAD_REPLY_RESULT && rep.result == MEC_UPLOAD_ACCEPTED);
        FZ_CHECK(s_have == (s_count >= 32u ? 0xFFFFFFFFu : (1u << s_count) - 1u));
        FZ_CHECK(ref_crc(s_rec, s_count) == s_crc);
        FZ_CHECK(s_rec[0].duration_us == 0u);
        FZ_CHECK(load_accepts(&s_rec[0].end, &s_rec[1], s_count - 1u));
        for (i = 0u; i < 2u; ++i) {
            uint16_t sid = 0u;
            if (mec_upload_slot_state(&g_up, i, &sid) == MEC_UPLOAD_SLOT_READY && sid == id) {
                FZ_CHECK(memcmp(g_up.buf[i], s_rec, s_count * sizeof s_rec[0]) == 0);
                found = 1u;
            }
        }
        FZ_CHECK(found);
        a_id[a_n & 1u] = id;
        a_crc[a_n & 1u] = s_crc;
        a_n++;
    } else if (st != MEC_OK) {
        FZ_CHECK(st < 0);
    }
    return st;
}

static void do_take(uint16_t id)
{
    const mec_traj_point_t *start = NULL;
    const mec_traj_segment_t *segs = NULL;
    uint32_t count = 0u;
    uint32_t i;
    uint32_t known = 0u;
    const mec_status_t st = mec_upload_take(&g_up, id, &start, &segs, &count);
    if (st != MEC_OK) {
        FZ_CHECK(st < 0);
        return;
    }
    FZ_CHECK(start != NULL && segs != NULL && count >= 1u && count < CAP);
    FZ_CHECK(load_accepts(start, segs, count));
    {
        /* the record 0 is the one holding *start */
        const mec_traj_segment_t *rec0 = segs - 1;
        const uint32_t crc = ref_crc(rec0, count + 1u);
        for (i = 0u; i < 2u && i < a_n; ++i) {
            known |= (a_id[i] == id && a_crc[i] == crc) ? 1u : 0u;
        }
        FZ_CHECK(known);
        t_id = id;
        t_count = count + 1u;
        memcpy(t_rec, rec0, t_count * sizeof t_rec[0]);
    }
}

/* A small, valid segment from 3 input bytes: a straight move of up to 12.7 mm in x and y. */
static void make_segment(fz_in_t *in, const mec_traj_point_t *from, mec_traj_segment_t *seg)
{
    memset(seg, 0, sizeof *seg);
    seg->duration_us = 100000u + 10000u * (uint32_t)(fz_u8(in) & 0x3Fu);
    seg->end.x_um = from->x_um + 100 * (int32_t)(int8_t)fz_u8(in);
    seg->end.y_um = from->y_um + 100 * (int32_t)(int8_t)fz_u8(in);
}

static void host_upload(fz_in_t *in, uint32_t *now)
{
    mec_traj_segment_t recs[CAP];
    const uint16_t id = (uint16_t)((fz_u8(in) & 3u) + 1u);
    const uint32_t nseg = (uint32_t)(fz_u8(in) % (CAP - 1u)) + 1u;
    const uint8_t damage = fz_u8(in);
    const uint8_t order = fz_u8(in);
    uint32_t crc;
    uint32_t i;
    uint32_t damaged = 0u;
    uint32_t begun;
    mec_status_t st;
    memset(recs, 0, sizeof recs);
    for (i = 1u; i <= nseg; ++i) {
        make_segment(in, &recs[i - 1u].end, &recs[i]);
    }
    crc = ref_crc(recs, nseg + 1u);
    do_begin(*now, id, (uint16_t)nseg, crc);
    begun = s_open && s_id == id && s_crc == crc;
    if ((damage & 0x80u) != 0u) {
        /* one byte of one record changed on the way, after the CRC */
        uint8_t w[MEC_UPLOAD_RECORD_BYTES];
        const uint32_t r = (uint32_t)(damage & 0x7Fu) % (nseg + 1u);
        const uint8_t x = (uint8_t)(fz_u8(in) | 1u);
        mec_upload_record_to_wire(&recs[r], w);
        w[(uint32_t)fz_u8(in) % MEC_UPLOAD_RECORD_BYTES] ^= x;
        mec_upload_record_from_wire(w, &recs[r]);
        damaged = 1u;
    }
    for (i = 0u; i <= nseg; ++i) {
        const uint32_t seq = (order & 1u) != 0u ? nseg - i : i;
        do_record(*now, id, (uint16_t)seq, &recs[seq]);
        *now += (uint32_t)(order >> 1);
    }
    st = do_end(*now, id);
    if (damaged && begun && s_have == ((1u << (nseg + 1u)) - 1u)) {
        /* every stored copy came from this upload, one of them damaged */
        FZ_CHECK(st != MEC_OK);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const mec_upload_config_t cfg = {2000u, 3u, check_hook, NULL};
    fz_in_t in = {data, size};
    uint32_t now = 0u;
    uint32_t ops = 0u;

    FZ_CHECK(mec_upload_init(&g_up, &cfg, g_buf0, g_buf1, CAP, g_bits, WORDS) == MEC_OK);
    s_open = 0u;
    s_have = 0u;
    s_id = 0u;
    a_n = 0u;
    t_id = 0u;
    now = fz_u32(&in);
    while (in.n > 0u && ops < 128u) {
        const uint8_t op = fz_u8(&in);
        mec_upload_reply_t rep;
        ++ops;
        switch (op & 7u) {
        case 0u: {
            const uint16_t id = fz_u16(&in);
            const uint16_t n = fz_u16(&in);
            do_begin(now, id, n, fz_u32(&in));
            break;
        }
        case 1u: {
            uint8_t w[MEC_UPLOAD_RECORD_BYTES];
            mec_traj_segment_t rec;
            const uint16_t id = fz_u16(&in);
            const uint16_t seq = fz_u16(&in);
            fz_bytes(&in, w, sizeof w);
            mec_upload_record_from_wire(w, &rec);
            do_record(now, id, seq, &rec);
            break;
        }
        case 2u:
            (void)do_end(now, fz_u16(&in));
            break;
        case 3u: {
            const uint16_t id = fz_u16(&in);
            const mec_status_t st = mec_upload_on_abort(&g_up, id, &rep);
            FZ_CHECK(st <= 0 && rep.kind == MEC_UPLOAD_REPLY_RESULT);
            if (mec_upload_session_id(&g_up) == 0u) {
                s_open = 0u;
            }
            break;
        }
        case 4u:
            now += fz_u16(&in) * 4u;
            FZ_CHECK(mec_upload_poll(&g_up, now, &rep) == MEC_OK);
            if (mec_upload_session_id(&g_up) == 0u) {
                s_open = 0u;
            }
            break;
        case 5u:
            do_take((uint16_t)((fz_u8(&in) & 3u) + 1u));
            break;
        case 6u: {
            const uint16_t id = (uint16_t)((fz_u8(&in) & 3u) + 1u);
            if (mec_upload_release(&g_up, id) == MEC_OK) {
                FZ_CHECK(id == t_id);
                t_id = 0u;
            }
            break;
        }
        default:
            host_upload(&in, &now);
            break;
        }
        check_active();
    }
#ifdef FZ_TRACE
    fprintf(stderr, "accepted %u rejected %u records %u refused %u\n", (unsigned)g_up.stats.accepted,
            (unsigned)g_up.stats.rejected, (unsigned)g_up.stats.records, (unsigned)g_up.stats.refused);
#endif
    return 0;
}
