/*
 * fuzz_app_check.h - checks shared by the harnesses that drive the upload session and the
 * application (fuzz_mav_app.c, fuzz_can_app.c, fuzz_can.c). Each check is a function of the
 * bytes it looks at alone, so the last bytes found good are kept and equal bytes (the usual case
 * from one input step to the next) are not checked twice.
 */
#ifndef MEC_FUZZ_APP_CHECK_H
#define MEC_FUZZ_APP_CHECK_H

#include <string.h>

#include "fuzz_common.h"
#include "mec_app.h"
#include "mecanum/mec_params.h"
#include "mecanum/mec_traj.h"
#include "mecanum/mec_upload.h"

enum { FZ_SLOT_CAP = 9 }; /* records per upload buffer in every harness */

/* Slot `slot` of *up holds n records (start + segments) that mec_traj_load must accept. */
typedef struct fz_load_cache {
    mec_traj_segment_t seen[2][FZ_SLOT_CAP];
    uint32_t n[2];
    mec_traj_t scratch;
} fz_load_cache_t;

static inline void fz_check_slot_loads(fz_load_cache_t *c, const mec_upload_t *up, uint32_t slot, uint32_t n)
{
    const size_t bytes = (size_t)n * sizeof up->buf[slot][0];
    FZ_CHECK(n >= 2u && n <= (uint32_t)FZ_SLOT_CAP);
    if (c->n[slot] == n && memcmp(c->seen[slot], up->buf[slot], bytes) == 0) {
        return;
    }
    FZ_CHECK(mec_traj_load(&c->scratch, &up->buf[slot][0].end, &up->buf[slot][1], n - 1u, NULL) == MEC_OK);
    memcpy(c->seen[slot], up->buf[slot], bytes);
    c->n[slot] = n;
}

/* Every robot parameter of a->ctl.params and every application parameter lies in its range. */
typedef struct fz_range_cache {
    mec_robot_params_t params;
    int32_t app[MEC_APP_PARAM_COUNT];
    int valid;
} fz_range_cache_t;

static inline void fz_check_app_ranges(fz_range_cache_t *c, const mec_app_t *a)
{
    uint32_t i;
    if (c->valid && memcmp(&c->params, &a->ctl.params, sizeof c->params) == 0 &&
        memcmp(c->app, a->param, sizeof c->app) == 0) {
        return;
    }
    for (i = 0u; i < (uint32_t)MEC_PARAM_COUNT; ++i) {
        int32_t v = 0;
        FZ_CHECK(mec_param_get(&a->ctl.params, i, &v) == MEC_OK);
        FZ_CHECK(v >= mec_param_table[i].min && v <= mec_param_table[i].max);
    }
    for (i = 0u; i < (uint32_t)MEC_APP_PARAM_COUNT; ++i) {
        FZ_CHECK(a->param[i] >= mec_app_param_table[i].min && a->param[i] <= mec_app_param_table[i].max);
    }
    c->params = a->ctl.params;
    memcpy(c->app, a->param, sizeof c->app);
    c->valid = 1;
}

#endif /* MEC_FUZZ_APP_CHECK_H */
