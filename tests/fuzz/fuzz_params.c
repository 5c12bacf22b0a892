/*
 * fuzz_params.c - parameter set by index and by name with arbitrary values, on the robot's
 * parameter table (mec_param_set), on a running controller (mec_param_set_control) and on the
 * application's own table (mec_app_param_set).
 *
 * Input: records of 1 op byte, 4 index bytes, 4 value bytes and, for a set by name, 16 name
 * bytes (not NUL-terminated, as a MAVLink param_id).
 * Invariants after every call: a refused set changes nothing (the whole parameter struct,
 * geometry, controller or application compared byte for byte before and after); an accepted
 * set stores exactly the value, which lies in the table range; every parameter always lies in
 * its range.
 */
#include <string.h>

#include "fuzz_common.h"
#include "mec_app.h"
#include "mecanum/mec_params.h"

static mec_robot_params_t g_params;
static mec_geom_t g_geom;
static mec_app_t g_app;

/* The range check is a function of the parameter bytes alone: the last values found in range
 * (for each of the two parameter sets) need no second check. */
static mec_robot_params_t g_ranged[2];
static int g_ranged_valid[2];

static void check_ranges(const mec_robot_params_t *p, int which)
{
    uint32_t i;
    if (g_ranged_valid[which] && memcmp(&g_ranged[which], p, sizeof *p) == 0) {
        return;
    }
    for (i = 0u; i < (uint32_t)MEC_PARAM_COUNT; ++i) {
        int32_t v = 0;
        FZ_CHECK(mec_param_get(p, i, &v) == MEC_OK);
        FZ_CHECK(v >= mec_param_table[i].min && v <= mec_param_table[i].max);
    }
    g_ranged[which] = *p;
    g_ranged_valid[which] = 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static mec_robot_params_t before_p;
    static mec_geom_t before_g;
    static mec_app_t before_app;
    fz_in_t in = {data, size};
    const mec_pose_t pose = {0, 0, 0u};
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    uint32_t ops = 0u;

    /* The starting state is the same for every input (defaults, their geometry, an application
     * initialised from them): computed once, copied for each input. */
    static mec_robot_params_t init_p;
    static mec_geom_t init_g;
    static mec_app_t init_app;
    static int have_init;
    if (!have_init) {
        mec_param_defaults(&init_p);
        memset(&init_g, 0, sizeof init_g);
        FZ_CHECK(mec_geom_compute(&init_p, &init_g) == MEC_OK);
        memset(&init_app, 0, sizeof init_app);
        FZ_CHECK(mec_app_init(&init_app, &init_p, &pose, counts, NULL) == MEC_OK);
        have_init = 1;
    }
    g_params = init_p;
    g_geom = init_g;
    g_app = init_app;

    while (in.n > 0u && ops < 64u) {
        const uint8_t op = fz_u8(&in);
        uint32_t index = fz_u32(&in);
        const int32_t value = fz_i32(&in);
        mec_status_t st;
        int32_t got = 0;
        ++ops;
        if ((op & 0x80u) == 0u) {
            index %= (uint32_t)MEC_PARAM_COUNT + 2u; /* mostly valid indices, a few beyond */
        }
        if ((op & 0x40u) != 0u) {
            char name[MEC_PARAM_NAME_MAX];
            uint32_t found = 0xFFFFFFFFu;
            fz_bytes(&in, (uint8_t *)name, sizeof name);
            st = mec_param_find(name, &found);
            if (st == MEC_OK) {
                FZ_CHECK(found < (uint32_t)MEC_PARAM_COUNT);
                FZ_CHECK(strncmp(name, mec_param_table[found].name, MEC_PARAM_NAME_MAX) == 0);
                index = found;
            } else {
                FZ_CHECK(found == 0xFFFFFFFFu);
            }
        }
        switch (op % 3u) {
        case 0u:
            before_p = g_params;
            before_g = g_geom;
            st = mec_param_set(&g_params, &g_geom, index, value);
            if (st != MEC_OK) {
                FZ_CHECK(st < 0);
                FZ_CHECK(memcmp(&before_p, &g_params, sizeof g_params) == 0);
                FZ_CHECK(memcmp(&before_g, &g_geom, sizeof g_geom) == 0);
            } else {
                FZ_CHECK(mec_param_get(&g_params, index, &got) == MEC_OK && got == value);
                FZ_CHECK(mec_param_check(index, value) == MEC_OK);
            }
            check_ranges(&g_params, 0);
            break;
        case 1u:
            before_app = g_app;
            st = mec_param_set_control(&g_app.ctl, index, value);
            if (st != MEC_OK) {
                FZ_CHECK(memcmp(&before_app.ctl, &g_app.ctl, sizeof g_app.ctl) == 0);
            } else {
                FZ_CHECK(mec_param_get(&g_app.ctl.params, index, &got) == MEC_OK && got == value);
            }
            check_ranges(&g_app.ctl.params, 1);
            break;
        default: {
            const uint32_t ai = (op & 0x80u) != 0u ? index : index % ((uint32_t)MEC_APP_PARAM_COUNT + 1u);
            before_app = g_app;
            st = mec_app_param_set(&g_app, ai, value);
            if (st != MEC_OK) {
                FZ_CHECK(memcmp(&before_app, &g_app, sizeof g_app) == 0);
            } else {
                FZ_CHECK(mec_app_param_get(&g_app, ai, &got) == MEC_OK && got == value);
                FZ_CHECK(value >= mec_app_param_table[ai].min && value <= mec_app_param_table[ai].max);
            }
            break;
        }
        }
    }
    return 0;
}
