/*
 * plant_params.h - a plant configuration from the firmware's robot parameters (mec_geometry.h),
 * so that SITL simulates exactly the robot its firmware believes it drives.
 *
 * Units: the parameters' integer decimal units to SI; motor constants at the wheel as in
 * docs/conventions.md: C_u = N M_stall / U_n, C_v = N^2 (M_stall - M_n) / omega_n. The encoder is
 * on the wheel (ENC_CPR is per wheel revolution), its counter ENC_BITS wide.
 */
#ifndef MEC_SIM_PLANT_PARAMS_H
#define MEC_SIM_PLANT_PARAMS_H

#include "mecanum/mec_geometry.h"
#include "plant.h"

/* Fills *cfg from *params, with dt_s = the control period, one RK4 substep, no noise. The
 * plant checks the result in plant_init. Cannot fail (both pointers non-NULL). */
void plant_config_from_params(const mec_robot_params_t *params, plant_config_t *cfg);

#endif /* MEC_SIM_PLANT_PARAMS_H */
