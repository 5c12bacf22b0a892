/*
 * mec_params.c - the parameter table and its setters (contracts in mec_params.h).
 *
 * The defaults describe the thesis robot of chapter 2 (section 2.2: 200 mm x 100 mm wheel
 * rectangle centred on G, R = 10 mm, X-pattern rollers) with the masses of a 2 kg build and a
 * small DC gear motor; a robot profile overrides them.
 *
 * The table ranges are those of each field alone and agree with the limits of mec_geom_compute
 * (mec_geometry.h, enum mec_geom_limits); relations between fields (M_n < M_stall, rank of K,
 * |sin delta| >= sin 5 deg, counter width 16 or 32) are left to mec_geom_compute, which every
 * set runs.
 */
#define MEC_FIX_INLINE 1
#include "mecanum/mec_params.h"

#include <stddef.h>
#include <string.h>

#define MEC_PARAM_OFF(field) ((uint32_t)offsetof(mec_robot_params_t, field))
#define MEC_PARAM_ROW(idx, nm, un, desc, field, lo, hi, dflt) \
    { nm, un, desc, idx, MEC_PARAM_OFF(field), MEC_PARAM_TYPE_INT32, lo, hi, dflt }

const mec_param_desc_t mec_param_table[MEC_PARAM_COUNT] = {
    MEC_PARAM_ROW(0u, "WHEEL1_X_UM", "um", "a_1: body x of wheel 1 (front left) from G", wheel_x_um[0],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, 100000),
    MEC_PARAM_ROW(1u, "WHEEL2_X_UM", "um", "a_2: body x of wheel 2 (front right) from G", wheel_x_um[1],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, 100000),
    MEC_PARAM_ROW(2u, "WHEEL3_X_UM", "um", "a_3: body x of wheel 3 (rear left) from G", wheel_x_um[2],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, -100000),
    MEC_PARAM_ROW(3u, "WHEEL4_X_UM", "um", "a_4: body x of wheel 4 (rear right) from G", wheel_x_um[3],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, -100000),
    MEC_PARAM_ROW(4u, "WHEEL1_Y_UM", "um", "b_1: body y of wheel 1 from G", wheel_y_um[0],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, 50000),
    MEC_PARAM_ROW(5u, "WHEEL2_Y_UM", "um", "b_2: body y of wheel 2 from G", wheel_y_um[1],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, -50000),
    MEC_PARAM_ROW(6u, "WHEEL3_Y_UM", "um", "b_3: body y of wheel 3 from G", wheel_y_um[2],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, 50000),
    MEC_PARAM_ROW(7u, "WHEEL4_Y_UM", "um", "b_4: body y of wheel 4 from G", wheel_y_um[3],
                  -MEC_GEOM_POS_MAX_UM, MEC_GEOM_POS_MAX_UM, -50000),
    MEC_PARAM_ROW(8u, "ROLLER1_MDEG", "mdeg", "delta_1: roller angle of wheel 1 (thesis Fig. 2.2)",
                  roller_angle_mdeg[0], 1 - MEC_GEOM_ROLLER_MAX_MDEG, MEC_GEOM_ROLLER_MAX_MDEG, 45000),
    MEC_PARAM_ROW(9u, "ROLLER2_MDEG", "mdeg", "delta_2: roller angle of wheel 2", roller_angle_mdeg[1],
                  1 - MEC_GEOM_ROLLER_MAX_MDEG, MEC_GEOM_ROLLER_MAX_MDEG, -45000),
    MEC_PARAM_ROW(10u, "ROLLER3_MDEG", "mdeg", "delta_3: roller angle of wheel 3", roller_angle_mdeg[2],
                  1 - MEC_GEOM_ROLLER_MAX_MDEG, MEC_GEOM_ROLLER_MAX_MDEG, -45000),
    MEC_PARAM_ROW(11u, "ROLLER4_MDEG", "mdeg", "delta_4: roller angle of wheel 4", roller_angle_mdeg[3],
                  1 - MEC_GEOM_ROLLER_MAX_MDEG, MEC_GEOM_ROLLER_MAX_MDEG, 45000),
    MEC_PARAM_ROW(12u, "WHEEL_R_UM", "um", "R: wheel radius", wheel_radius_um, MEC_GEOM_RADIUS_MIN_UM,
                  MEC_GEOM_RADIUS_MAX_UM, 10000),
    MEC_PARAM_ROW(13u, "MASS_BODY_MG", "mg", "m_G: mass of the body without wheels", mass_body_mg, 1,
                  MEC_GEOM_MASS_MAX_MG, 2000000),
    MEC_PARAM_ROW(14u, "MASS_WHEEL_MG", "mg", "m_w: mass of one wheel", mass_wheel_mg, 0,
                  MEC_GEOM_MASS_MAX_MG, 50000),
    MEC_PARAM_ROW(15u, "J_BODY_GCM2", "g cm^2", "J_Gzz: body inertia about G, vertical axis",
                  inertia_body_gcm2, 0, INT32_MAX, 80000),
    MEC_PARAM_ROW(16u, "J_WHEEL_Z_GMM2", "g mm^2", "J_w22: wheel inertia about its vertical axis",
                  inertia_wheel_z_gmm2, 0, INT32_MAX, 2000),
    MEC_PARAM_ROW(17u, "J_WHEEL_S_GMM2", "g mm^2", "J_w33: wheel inertia about its axle",
                  inertia_wheel_spin_gmm2, 0, INT32_MAX, 2500),
    MEC_PARAM_ROW(18u, "MOT_U_NOM_MV", "mV", "U_n: motor nominal voltage", motor_voltage_nom_mv, 1,
                  INT32_MAX, 6000),
    MEC_PARAM_ROW(19u, "MOT_M_STALL_UNM", "uN m", "M_stall: stall torque at the motor shaft",
                  motor_torque_stall_unm, 1, INT32_MAX, 10500),
    MEC_PARAM_ROW(20u, "MOT_M_NOM_UNM", "uN m", "M_n: nominal torque at the motor shaft (< M_stall)",
                  motor_torque_nom_unm, 0, INT32_MAX, 4040),
    MEC_PARAM_ROW(21u, "MOT_W_NOM_MRADS", "mrad/s", "omega_n: motor shaft speed at M_n",
                  motor_speed_nom_mrad_s, 1, INT32_MAX, 506800),
    MEC_PARAM_ROW(22u, "GEAR_RATIO_MILLI", "milli", "N * 1000: motor turns per wheel turn",
                  gear_ratio_milli, 1, INT32_MAX, 4400),
    MEC_PARAM_ROW(23u, "SUPPLY_MV", "mV", "largest |U_i| the motor drivers can apply", supply_limit_mv,
                  1, MEC_GEOM_SUPPLY_MAX_MV, 12000),
    MEC_PARAM_ROW(24u, "ENC_CPR", "count", "encoder counts per wheel revolution", encoder_cpr,
                  MEC_GEOM_CPR_MIN, MEC_GEOM_CPR_MAX, 2048),
    MEC_PARAM_ROW(25u, "ENC_BITS", "bit", "encoder counter width: 16 or 32", encoder_bits, 16, 32, 16),
    MEC_PARAM_ROW(26u, "ODOM_MODE", "enum", "odometry integration: 0 midpoint, 1 exact arc",
                  odom_integration, MEC_ODOM_MIDPOINT, MEC_ODOM_EXACT, MEC_ODOM_EXACT),
    MEC_PARAM_ROW(27u, "CTRL_PERIOD_US", "us", "control tick period", control_period_us,
                  MEC_GEOM_PERIOD_MIN_US, MEC_GEOM_PERIOD_MAX_US, 1000),
    MEC_PARAM_ROW(28u, "RATE_KP_UV_RADS", "uV/(rad/s)", "wheel-rate PI proportional gain",
                  rate_kp_uv_per_rad_s, 0, INT32_MAX, 20000),
    MEC_PARAM_ROW(29u, "RATE_KI_UV_RAD", "uV/rad", "wheel-rate PI integral gain", rate_ki_uv_per_rad, 0,
                  INT32_MAX, 400000),
    MEC_PARAM_ROW(30u, "SLIP_THR_MRADS", "mrad/s", "slip flag threshold on the filtered slip residual, raised to its count floor; 0 off",
                  slip_threshold_mrad_s, 0, INT32_MAX, 2000),
};

/* Every field of mec_robot_params_t is an int32_t described by exactly one row. */
typedef char mec_param_table_covers_struct[(sizeof(mec_robot_params_t) ==
                                            (size_t)MEC_PARAM_COUNT * sizeof(int32_t)) ? 1 : -1];

const mec_param_desc_t *mec_param_info(uint32_t index)
{
    return (index < (uint32_t)MEC_PARAM_COUNT) ? &mec_param_table[index] : NULL;
}

mec_status_t mec_param_find(const char *name, uint32_t *index)
{
    uint32_t i;
    if ((name == NULL) || (index == NULL)) {
        return MEC_ERR_NULL;
    }
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        const char *t = mec_param_table[i].name;
        size_t k = 0;
        while ((k < (size_t)MEC_PARAM_NAME_MAX) && (t[k] != '\0') && (name[k] == t[k])) {
            k++;
        }
        /* equal if the table name ended where name ends (or name fills all 16 characters) */
        if ((t[k] == '\0') && ((k == (size_t)MEC_PARAM_NAME_MAX) || (name[k] == '\0'))) {
            *index = i;
            return MEC_OK;
        }
    }
    return MEC_ERR_PARAM_NAME;
}

static void mec_param_write(mec_robot_params_t *params, uint32_t index, int32_t value)
{
    memcpy((unsigned char *)params + mec_param_table[index].offset, &value, sizeof value);
}

void mec_param_defaults(mec_robot_params_t *params)
{
    uint32_t i;
    memset(params, 0, sizeof *params);
    for (i = 0; i < (uint32_t)MEC_PARAM_COUNT; i++) {
        mec_param_write(params, i, mec_param_table[i].default_value);
    }
}

mec_status_t mec_param_get(const mec_robot_params_t *params, uint32_t index, int32_t *value)
{
    if ((params == NULL) || (value == NULL)) {
        return MEC_ERR_NULL;
    }
    if (index >= (uint32_t)MEC_PARAM_COUNT) {
        return MEC_ERR_PARAM_INDEX;
    }
    memcpy(value, (const unsigned char *)params + mec_param_table[index].offset, sizeof *value);
    return MEC_OK;
}

mec_status_t mec_param_check(uint32_t index, int32_t value)
{
    if (index >= (uint32_t)MEC_PARAM_COUNT) {
        return MEC_ERR_PARAM_INDEX;
    }
    if ((value < mec_param_table[index].min) || (value > mec_param_table[index].max)) {
        return MEC_ERR_PARAM_RANGE;
    }
    return MEC_OK;
}

mec_status_t mec_param_set(mec_robot_params_t *params, mec_geom_t *geom, uint32_t index, int32_t value)
{
    mec_robot_params_t next;
    mec_geom_t g;
    mec_status_t st;
    if ((params == NULL) || (geom == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_param_check(index, value);
    if (st != MEC_OK) {
        return st;
    }
    next = *params;
    mec_param_write(&next, index, value);
    st = mec_geom_compute(&next, &g);
    if (st != MEC_OK) {
        return st;
    }
    *params = next;
    *geom = g;
    return MEC_OK;
}

mec_status_t mec_param_set_control(mec_ctl_t *ctl, uint32_t index, int32_t value)
{
    mec_robot_params_t next;
    mec_status_t st;
    if (ctl == NULL) {
        return MEC_ERR_NULL;
    }
    st = mec_param_check(index, value);
    if (st != MEC_OK) {
        return st;
    }
    next = ctl->params;
    mec_param_write(&next, index, value);
    return mec_control_set_params(ctl, &next);
}
