/*
 * qemu_plant.c - the host-side plant of the plant link (qemu_plant.h).
 */
#include "qemu_plant.h"

#include <stddef.h>

#include "mec_hal.h"
#include "mecanum/mec_params.h"
#include "plant_params.h"

int qemu_plant_init_defaults(plant_t *p, uint32_t *period_us)
{
    mec_robot_params_t params;
    plant_config_t cfg;
    if (p == NULL || period_us == NULL) {
        return PLANT_ERR_NULL;
    }
    mec_param_defaults(&params);
    plant_config_from_params(&params, &cfg);
    *period_us = (uint32_t)params.control_period_us;
    return plant_init(p, &cfg);
}

int qemu_plant_tick(plant_t *p, const int32_t duty_q16[PLANT_WHEELS], int armed)
{
    double volt[PLANT_WHEELS];
    int i;
    if (p == NULL || duty_q16 == NULL) {
        return PLANT_ERR_NULL;
    }
    for (i = 0; i < PLANT_WHEELS; ++i) {
        int32_t d = duty_q16[i];
        if (d > MEC_HAL_DUTY_FULL || d < -MEC_HAL_DUTY_FULL) {
            d = d > 0 ? MEC_HAL_DUTY_FULL : -MEC_HAL_DUTY_FULL;
        }
        /* The same expression as sitl_hal_advance, evaluated in the same order: the two runs
         * must apply the same doubles. */
        volt[i] = armed ? p->cfg.supply_v * (double)d / (double)MEC_HAL_DUTY_FULL : 0.0;
    }
    return plant_step(p, volt);
}
