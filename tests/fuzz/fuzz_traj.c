/*
 * fuzz_traj.c - trajectory load and evaluation of hostile segments.
 *
 * Input: a 40-byte start record (its end state is the start state, as record 0 of an upload),
 * then up to 8 segment records in the wire form of mec_traj.h, then 4-byte evaluation times.
 * Invariants: a segment refused by mec_traj_segment_check makes mec_traj_load refuse (and leave
 * the trajectory untouched); every accepted trajectory evaluates at any time without undefined
 * behaviour (the sanitizers) and with: the start state at time 0 and at every segment start
 * (within the rounding bound of the coefficient formats), the final position held with zero
 * velocity and acceleration after the end, finished exactly from the total duration on, and
 * mec_traj_advance in steps landing on the same state as mec_traj_seek.
 */
#include <string.h>

#include "fuzz_common.h"
#include "mecanum/mec_traj.h"
#include "mecanum/mec_upload.h"

enum { MAX_SEGS = 8 };

static int64_t abs64(int64_t v)
{
    return v < 0 ? -v : v;
}

/* Field by field: the struct has tail padding, which memcmp would compare. */
static int ref_equal(const mec_traj_ref_t *a, const mec_traj_ref_t *b)
{
    return a->x_q32_m == b->x_q32_m && a->y_q32_m == b->y_q32_m && a->psi == b->psi &&
           a->vx_q24_m_s == b->vx_q24_m_s && a->vy_q24_m_s == b->vy_q24_m_s &&
           a->omega_q24_rad_s == b->omega_q24_rad_s && a->ax_q20_m_s2 == b->ax_q20_m_s2 &&
           a->ay_q20_m_s2 == b->ay_q20_m_s2 && a->alpha_q20_rad_s2 == b->alpha_q20_rad_s2;
}

/* um -> Q32 m and um/s -> Q24 m/s, um/s^2 -> Q20 m/s^2, rounded to nearest. */
static int64_t um_to_q(int64_t um, uint32_t frac)
{
    const int64_t num = um * ((int64_t)1 << frac);
    return num >= 0 ? (num + 500000) / 1000000 : -((-num + 500000) / 1000000);
}

/* The reference at the start of a segment must equal the state it starts from. */
static void check_knot(const mec_traj_t *t, const mec_traj_ref_t *r, const mec_traj_point_t *p)
{
    const mec_traj_coef_t *c = t->cache != NULL ? &t->cache[t->index] : &t->coef;
    uint32_t a;
    const int64_t want_pos[2] = {um_to_q(p->x_um, 32u), um_to_q(p->y_um, 32u)};
    const int64_t got_pos[2] = {r->x_q32_m, r->y_q32_m};
    const int64_t want_vel[3] = {um_to_q(p->vx_um_s, 24u), um_to_q(p->vy_um_s, 24u), um_to_q(p->omega_urad_s, 24u)};
    const int64_t got_vel[3] = {r->vx_q24_m_s, r->vy_q24_m_s, r->omega_q24_rad_s};
    const int64_t want_acc[3] = {um_to_q(p->ax_um_s2, 20u), um_to_q(p->ay_um_s2, 20u), um_to_q(p->alpha_urad_s2, 20u)};
    const int64_t got_acc[3] = {r->ax_q20_m_s2, r->ay_q20_m_s2, r->alpha_q20_rad_s2};
    for (a = 0u; a < 2u; ++a) {
        /* Horner at v = -1/2 over six coefficients: a few ulps of the segment's format. */
        const int64_t tol = ((int64_t)16 << c->pos_shl[a]) + 8192;
        FZ_CHECK(abs64(got_pos[a] - want_pos[a]) <= tol);
    }
    for (a = 0u; a < 3u; ++a) {
        /* velocity and acceleration have at least the output's fractional bits (vel_shr and
         * acc_shr are never negative): a few ulps of the output */
        const int64_t tol_v = (int64_t)16 + 2;
        const int64_t tol_a = (int64_t)16 + 2;
        FZ_CHECK(abs64(got_vel[a] - want_vel[a]) <= tol_v);
        FZ_CHECK(abs64(got_acc[a] - want_acc[a]) <= tol_a);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static mec_traj_segment_t segs[MAX_SEGS];
    static mec_traj_coef_t cache[MAX_SEGS];
    static mec_traj_t traj;
    static mec_traj_t traj_c;
    static mec_traj_t before;
    fz_in_t in = {data, size};
    uint8_t wire[MEC_UPLOAD_RECORD_BYTES];
    mec_traj_segment_t rec0;
    mec_traj_point_t from;
    mec_traj_ref_t r;
    mec_traj_ref_t r2;
    uint32_t count;
    uint32_t i;
    uint32_t bad = 0xFFFFFFFFu;
    uint32_t first_bad = 0xFFFFFFFFu;
    uint64_t total_us = 0u;
    mec_status_t st;

    if (size < 1u + MEC_UPLOAD_RECORD_BYTES) {
        return 0;
    }
    count = (uint32_t)(fz_u8(&in) % MAX_SEGS) + 1u;
    fz_bytes(&in, wire, sizeof wire);
    mec_upload_record_from_wire(wire, &rec0);
    for (i = 0u; i < count; ++i) {
        fz_bytes(&in, wire, sizeof wire);
        mec_upload_record_from_wire(wire, &segs[i]);
    }
    /* The reference: each segment alone, from the end of the previous one. */
    from = rec0.end;
    for (i = 0u; i < count; ++i) {
        if (mec_traj_segment_check(&from, &segs[i], NULL) != MEC_OK && first_bad == 0xFFFFFFFFu) {
            first_bad = i;
        }
        from = segs[i].end;
        total_us += segs[i].duration_us;
    }
    memset(&traj, 0xA5, sizeof traj);
    before = traj;
    st = mec_traj_load(&traj, &rec0.end, segs, count, &bad);
    if (st != MEC_OK) {
        FZ_CHECK(st < 0);
        FZ_CHECK(memcmp(&before, &traj, sizeof traj) == 0);
        /* a bad start state is reported as count, else the first refused segment */
        FZ_CHECK(bad == count || bad == first_bad);
        FZ_CHECK(first_bad != 0xFFFFFFFFu || bad == count);
        return 0;
    }
    FZ_CHECK(first_bad == 0xFFFFFFFFu);
    FZ_CHECK(mec_traj_load_cached(&traj_c, &rec0.end, segs, count, cache, NULL) == MEC_OK);

    /* time 0 and every segment start */
    {
        uint64_t t0 = 0u;
        const mec_traj_point_t *p = &rec0.end;
        for (i = 0u; i < count; ++i) {
            mec_traj_seek(&traj, t0);
            FZ_CHECK(traj.index == i && traj.elapsed_us == 0u);
            FZ_CHECK(mec_traj_finished(&traj) == 0u);
            mec_traj_eval(&traj, &r);
            check_knot(&traj, &r, p);
            mec_traj_seek(&traj_c, t0);
            mec_traj_eval(&traj_c, &r2);
            FZ_CHECK(ref_equal(&r, &r2));
            t0 += segs[i].duration_us;
            p = &segs[i].end;
        }
    }
    /* the end and beyond: final position, zero velocity and acceleration */
    mec_traj_seek(&traj, total_us);
    FZ_CHECK(mec_traj_finished(&traj) == 1u);
    mec_traj_eval(&traj, &r);
    FZ_CHECK(abs64(r.x_q32_m - um_to_q(segs[count - 1u].end.x_um, 32u)) <= 1);
    FZ_CHECK(abs64(r.y_q32_m - um_to_q(segs[count - 1u].end.y_um, 32u)) <= 1);
    FZ_CHECK(r.vx_q24_m_s == 0 && r.vy_q24_m_s == 0 && r.omega_q24_rad_s == 0);
    FZ_CHECK(r.ax_q20_m_s2 == 0 && r.ay_q20_m_s2 == 0 && r.alpha_q20_rad_s2 == 0);
    mec_traj_seek(&traj, total_us - 1u);
    FZ_CHECK(mec_traj_finished(&traj) == 0u);

    /* hostile times from the input, and advance vs seek */
    while (in.n >= 4u) {
        const uint32_t t_us = fz_u32(&in);
        const uint32_t dt_us = (t_us & 0xFFFFu) + 1u;
        const uint64_t t = (uint64_t)t_us % (total_us + 2000000u);
        uint32_t done;
        mec_traj_seek(&traj, t);
        mec_traj_eval(&traj, &r);
        FZ_CHECK(mec_traj_finished(&traj) == (t >= total_us ? 1u : 0u));
        done = mec_traj_advance(&traj, dt_us);
        FZ_CHECK(done == (t + dt_us >= total_us ? 1u : 0u));
        mec_traj_eval(&traj, &r);
        mec_traj_seek(&traj_c, t + dt_us);
        mec_traj_eval(&traj_c, &r2);
        FZ_CHECK(ref_equal(&r, &r2));
    }
    return 0;
}
