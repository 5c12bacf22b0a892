/*
 * plant_params.c - robot parameters to a plant configuration (plant_params.h).
 */
#include "plant_params.h"

#include <string.h>

void plant_config_from_params(const mec_robot_params_t *params, plant_config_t *cfg)
{
    const double pi = 3.14159265358979323846;
    const double n = (double)params->gear_ratio_milli * 1e-3;
    const double m_stall = (double)params->motor_torque_stall_unm * 1e-6;
    const double m_nom = (double)params->motor_torque_nom_unm * 1e-6;
    const double u_nom = (double)params->motor_voltage_nom_mv * 1e-3;
    const double w_nom = (double)params->motor_speed_nom_mrad_s * 1e-3;
    int i;
    memset(cfg, 0, sizeof *cfg);
    for (i = 0; i < PLANT_WHEELS; ++i) {
        cfg->a_m[i] = (double)params->wheel_x_um[i] * 1e-6;
        cfg->b_m[i] = (double)params->wheel_y_um[i] * 1e-6;
        cfg->delta_rad[i] = (double)params->roller_angle_mdeg[i] * 1e-3 * pi / 180.0;
    }
    cfg->R_m = (double)params->wheel_radius_um * 1e-6;
    cfg->m_G_kg = (double)params->mass_body_mg * 1e-6;
    cfg->m_w_kg = (double)params->mass_wheel_mg * 1e-6;
    cfg->J_Gzz_kg_m2 = (double)params->inertia_body_gcm2 * 1e-7;
    cfg->J_w22_kg_m2 = (double)params->inertia_wheel_z_gmm2 * 1e-9;
    cfg->J_w33_kg_m2 = (double)params->inertia_wheel_spin_gmm2 * 1e-9;
    cfg->cu_n_m_per_v = u_nom > 0.0 ? n * m_stall / u_nom : 0.0;
    cfg->cv_n_m_s_per_rad = w_nom > 0.0 ? n * n * (m_stall - m_nom) / w_nom : -1.0;
    cfg->supply_v = (double)params->supply_limit_mv * 1e-3;
    cfg->counts_per_rev = (double)params->encoder_cpr;
    cfg->encoder_gear = 1.0;
    cfg->counter_bits = (uint32_t)params->encoder_bits;
    cfg->count_noise = 0.0;
    cfg->seed = 1u;
    cfg->dt_s = (double)params->control_period_us * 1e-6;
    cfg->substeps = 1u;
}
