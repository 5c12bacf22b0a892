/*
 * test_params.c - the parameter table: completeness, names, ranges, defaults, and atomic sets
 * that recompute the geometry (and, for a controller, the odometry gains).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "mecanum/mec_control.h"
#include "mecanum/mec_geometry.h"
#include "mecanum/mec_params.h"

static void test_table_covers_struct(void **state)
{
    unsigned char seen[sizeof(mec_robot_params_t)];
    uint32_t i;
    uint32_t j;
    (void)state;
    memset(seen, 0, sizeof seen);
    assert_int_equal(sizeof(mec_robot_params_t), (size_t)MEC_PARAM_COUNT * sizeof(int32_t));
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        const mec_param_desc_t *d = &mec_param_table[i];
        size_t len;
        assert_ptr_equal(mec_param_info(i), d);
        assert_int_equal(d->index, i);
        assert_int_equal(d->type, MEC_PARAM_TYPE_INT32);
        assert_true(d->offset % sizeof(int32_t) == 0u);
        assert_true(d->offset + sizeof(int32_t) <= sizeof(mec_robot_params_t));
        assert_int_equal(seen[d->offset], 0);
        seen[d->offset] = 1;
        assert_true(d->min <= d->default_value && d->default_value <= d->max);
        len = strlen(d->name);
        assert_true(len > 0u && len <= (size_t)MEC_PARAM_NAME_MAX);
        for (j = 0; j < len; j++) {
            const char c = d->name[j];
            assert_true((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_');
        }
        assert_true(strlen(d->unit) > 0u);
        assert_true(strlen(d->description) > 0u);
        for (j = 0; j < i; j++) {
            assert_string_not_equal(d->name, mec_param_table[j].name);
        }
    }
    assert_null(mec_param_info((uint32_t)MEC_PARAM_COUNT));
}

static void test_table_points_at_the_named_fields(void **state)
{
    /* spot checks that a name reaches the field it says, through the public struct */
    mec_robot_params_t p;
    uint32_t idx;
    int32_t v;
    (void)state;
    mec_param_defaults(&p);
    p.wheel_radius_um = 12345;
    p.roller_angle_mdeg[2] = -44444;
    p.wheel_y_um[3] = -777;
    p.slip_threshold_mrad_s = 99;
    assert_int_equal(mec_param_find("WHEEL_R_UM", &idx), MEC_OK);
    assert_int_equal(mec_param_get(&p, idx, &v), MEC_OK);
    assert_int_equal(v, 12345);
    assert_int_equal(mec_param_find("ROLLER3_MDEG", &idx), MEC_OK);
    assert_int_equal(mec_param_get(&p, idx, &v), MEC_OK);
    assert_int_equal(v, -44444);
    assert_int_equal(mec_param_find("WHEEL4_Y_UM", &idx), MEC_OK);
    assert_int_equal(mec_param_get(&p, idx, &v), MEC_OK);
    assert_int_equal(v, -777);
    assert_int_equal(mec_param_find("SLIP_THR_MRADS", &idx), MEC_OK);
    assert_int_equal(mec_param_get(&p, idx, &v), MEC_OK);
    assert_int_equal(v, 99);
}

static void test_find(void **state)
{
    uint32_t idx = 1234u;
    char buf[MEC_PARAM_NAME_MAX];
    uint32_t i;
    (void)state;
    assert_int_equal(mec_param_find("NO_SUCH_PARAM", &idx), MEC_ERR_PARAM_NAME);
    assert_int_equal(idx, 1234u);
    assert_int_equal(mec_param_find("WHEEL_R_U", &idx), MEC_ERR_PARAM_NAME);   /* prefix */
    assert_int_equal(mec_param_find("WHEEL_R_UMX", &idx), MEC_ERR_PARAM_NAME); /* longer */
    assert_int_equal(mec_param_find("wheel_r_um", &idx), MEC_ERR_PARAM_NAME);  /* case */
    assert_int_equal(mec_param_find(NULL, &idx), MEC_ERR_NULL);
    assert_int_equal(mec_param_find("WHEEL_R_UM", NULL), MEC_ERR_NULL);
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        assert_int_equal(mec_param_find(mec_param_table[i].name, &idx), MEC_OK);
        assert_int_equal(idx, i);
    }
    /* a MAVLink param_id of exactly 16 characters carries no terminating NUL */
    memcpy(buf, "GEAR_RATIO_MILLI", sizeof buf);
    assert_int_equal(mec_param_find(buf, &idx), MEC_OK);
    assert_string_equal(mec_param_table[idx].name, "GEAR_RATIO_MILLI");
}

static void test_defaults_are_a_valid_robot(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    uint32_t i;
    (void)state;
    mec_param_defaults(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        int32_t v;
        assert_int_equal(mec_param_get(&p, i, &v), MEC_OK);
        assert_int_equal(v, mec_param_table[i].default_value);
        assert_int_equal(mec_param_check(i, v), MEC_OK);
    }
}

static void test_ranges_refused(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_robot_params_t p0;
    mec_geom_t g0;
    uint32_t i;
    int32_t v;
    (void)state;
    mec_param_defaults(&p);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);
    p0 = p;
    g0 = g;
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        const mec_param_desc_t *d = &mec_param_table[i];
        if (d->min > INT32_MIN) {
            assert_int_equal(mec_param_check(i, d->min - 1), MEC_ERR_PARAM_RANGE);
            assert_int_equal(mec_param_set(&p, &g, i, d->min - 1), MEC_ERR_PARAM_RANGE);
        }
        if (d->max < INT32_MAX) {
            assert_int_equal(mec_param_check(i, d->max + 1), MEC_ERR_PARAM_RANGE);
            assert_int_equal(mec_param_set(&p, &g, i, d->max + 1), MEC_ERR_PARAM_RANGE);
        }
        assert_memory_equal(&p, &p0, sizeof p);
        assert_memory_equal(&g, &g0, sizeof g);
    }
    assert_int_equal(mec_param_check((uint32_t)MEC_PARAM_COUNT, 0), MEC_ERR_PARAM_INDEX);
    assert_int_equal(mec_param_set(&p, &g, (uint32_t)MEC_PARAM_COUNT, 0), MEC_ERR_PARAM_INDEX);
    assert_int_equal(mec_param_get(&p, (uint32_t)MEC_PARAM_COUNT, &v), MEC_ERR_PARAM_INDEX);
    assert_int_equal(mec_param_get(NULL, 0u, &v), MEC_ERR_NULL);
    assert_int_equal(mec_param_get(&p, 0u, NULL), MEC_ERR_NULL);
    assert_int_equal(mec_param_set(NULL, &g, 0u, 0), MEC_ERR_NULL);
    assert_int_equal(mec_param_set(&p, NULL, 0u, 0), MEC_ERR_NULL);
}

static void test_set_recomputes_geometry_atomically(void **state)
{
    mec_robot_params_t p;
    mec_geom_t g;
    mec_robot_params_t p0;
    mec_geom_t g0;
    mec_robot_params_t expect_p;
    mec_geom_t expect_g;
    uint32_t idx;
    (void)state;
    mec_param_defaults(&p);
    memset(&g, 0, sizeof g);
    assert_int_equal(mec_geom_compute(&p, &g), MEC_OK);

    /* a valid set: the geometry equals a fresh computation from the modified parameters */
    assert_int_equal(mec_param_find("WHEEL_R_UM", &idx), MEC_OK);
    assert_int_equal(mec_param_set(&p, &g, idx, 30000), MEC_OK);
    assert_int_equal(p.wheel_radius_um, 30000);
    mec_param_defaults(&expect_p);
    expect_p.wheel_radius_um = 30000;
    memset(&expect_g, 0, sizeof expect_g);
    assert_int_equal(mec_geom_compute(&expect_p, &expect_g), MEC_OK);
    assert_memory_equal(&p, &expect_p, sizeof p);
    /* the fields, not the trailing padding (a struct copy need not preserve padding bytes) */
    assert_memory_equal(&g, &expect_g, offsetof(mec_geom_t, sat_inv_q24) + sizeof g.sat_inv_q24);

    /* in range but geometrically invalid: refused with the geometry's code, nothing changes */
    p0 = p;
    g0 = g;
    assert_int_equal(mec_param_find("ROLLER1_MDEG", &idx), MEC_OK);
    assert_int_equal(mec_param_set(&p, &g, idx, 0), MEC_ERR_GEOM_ROLLER_ANGLE);
    assert_int_equal(mec_param_find("MOT_M_NOM_UNM", &idx), MEC_OK);
    assert_int_equal(mec_param_set(&p, &g, idx, p.motor_torque_stall_unm), MEC_ERR_GEOM_MOTOR);
    assert_int_equal(mec_param_find("ENC_BITS", &idx), MEC_OK);
    assert_int_equal(mec_param_set(&p, &g, idx, 24), MEC_ERR_GEOM_ENCODER);
    assert_memory_equal(&p, &p0, sizeof p);
    assert_memory_equal(&g, &g0, sizeof g);
}

static void test_set_control(void **state)
{
    static mec_ctl_t ctl;
    static mec_ctl_t before;
    mec_robot_params_t p;
    mec_pose_t pose;
    const uint32_t counts[MEC_WHEELS] = {0u, 0u, 0u, 0u};
    uint32_t idx;
    (void)state;
    mec_param_defaults(&p);
    memset(&pose, 0, sizeof pose);
    pose.x_q32_m = (int64_t)5 << 32;
    assert_int_equal(mec_control_init(&ctl, &p, &pose, counts), MEC_OK);

    assert_int_equal(mec_param_find("ENC_CPR", &idx), MEC_OK);
    assert_int_equal(mec_param_set_control(&ctl, idx, 4096), MEC_OK);
    assert_int_equal(ctl.params.encoder_cpr, 4096);
    /* the odometry gains follow the new resolution and the pose is kept */
    {
        mec_odom_t o;
        memset(&o, 0, sizeof o);
        assert_int_equal(mec_odom_configure(&o, &ctl.params, &ctl.geom), MEC_OK);
        assert_memory_equal(&o.disp, &ctl.odom.disp, sizeof o.disp);
        assert_true(ctl.odom.pose.x_q32_m == pose.x_q32_m);
    }
    before = ctl;
    assert_int_equal(mec_param_set_control(&ctl, idx, 3), MEC_ERR_PARAM_RANGE);
    assert_int_equal(mec_param_find("WHEEL1_X_UM", &idx), MEC_OK);
    assert_int_equal(mec_param_set_control(&ctl, idx, MEC_GEOM_POS_MAX_UM + 1), MEC_ERR_PARAM_RANGE);
    assert_int_equal(mec_param_find("ROLLER2_MDEG", &idx), MEC_OK);
    assert_int_equal(mec_param_set_control(&ctl, idx, 180000), MEC_ERR_GEOM_ROLLER_ANGLE);
    assert_memory_equal(&ctl, &before, sizeof ctl);
    assert_int_equal(mec_param_set_control(NULL, idx, 0), MEC_ERR_NULL);
}

/* docs/firmware-core.md carries a copy of the table for readers: it must equal the C table. */
static void test_docs_table_matches(void **state)
{
    char path[1024];
    char line[512];
    char expect[512];
    const char *marker = "tests/firmware/test_params.c";
    const char *here = __FILE__;
    const size_t len = strlen(here);
    const size_t mlen = strlen(marker);
    uint32_t rows = 0;
    FILE *f;
    (void)state;
    assert_true(len >= mlen && strcmp(here + len - mlen, marker) == 0);
    assert_true(len - mlen + sizeof "docs/firmware-core.md" < sizeof path);
    memcpy(path, here, len - mlen);
    strcpy(path + (len - mlen), "docs/firmware-core.md");
    f = fopen(path, "r");
    if (f == NULL) {
        print_error("%s: cannot open\n", path);
        fail();
    }
    while (fgets(line, sizeof line, f) != NULL) {
        const mec_param_desc_t *d;
        if (!(line[0] == '|' && line[1] == ' ' && line[2] >= '0' && line[2] <= '9')) {
            continue;
        }
        line[strcspn(line, "\n")] = '\0';
        if (rows >= (uint32_t)MEC_PARAM_COUNT) {
            rows++;
            break;
        }
        d = &mec_param_table[rows];
        (void)snprintf(expect, sizeof expect, "| %u | %s | %s | %d | %d | %d | %s |", (unsigned)d->index,
                       d->name, d->unit, (int)d->min, (int)d->max, (int)d->default_value, d->description);
        if (strcmp(line, expect) != 0) {
            print_error("docs row differs from the C table:\n  docs: %s\n  C:    %s\n", line, expect);
            (void)fclose(f);
            fail();
        }
        rows++;
    }
    (void)fclose(f);
    assert_int_equal(rows, (uint32_t)MEC_PARAM_COUNT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_covers_struct),
        cmocka_unit_test(test_table_points_at_the_named_fields),
        cmocka_unit_test(test_find),
        cmocka_unit_test(test_defaults_are_a_valid_robot),
        cmocka_unit_test(test_ranges_refused),
        cmocka_unit_test(test_set_recomputes_geometry_atomically),
        cmocka_unit_test(test_set_control),
        cmocka_unit_test(test_docs_table_matches),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
