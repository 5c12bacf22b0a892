/*
 * qemu_plant.h - the host-side plant of the QEMU image's plant link (host code, not part of the
 * image): firmware/sim's double-precision plant, configured and stepped exactly as SITL
 * configures and steps its own (firmware/boards/sitl/), so that the QEMU run and the SITL run of
 * one scenario see the same plant. Built as a shared library for the host package
 * (mecanum.hil.plant, through cffi): `make hil-plant` -> build/hil/libmecqemuplant.so.
 *
 * The lockstep: before tick k the host sends the counters of qemu_plant_counts in
 * MEC_PLANT_COUNTS(k); the image answers MEC_PLANT_DRIVE(k, duties, armed); qemu_plant_tick
 * applies those duties for one control period.
 *
 * Contract: no allocation, no global state; reentrant on distinct plants.
 */
#ifndef MEC_QEMU_PLANT_H
#define MEC_QEMU_PLANT_H

#include <stdint.h>

#include "plant.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The plant of the firmware's default robot parameters (mec_param_defaults, then
 * plant_config_from_params: dt = CTRL_PERIOD_US, one RK4 substep, no noise, no slip), at rest
 * at the origin, as mecanum-sitl without --noise, --traction or parameters. Writes the control
 * period to *period_us. Returns PLANT_OK or the plant's PLANT_ERR_* code (PLANT_ERR_NULL for a
 * NULL pointer). */
int qemu_plant_init_defaults(plant_t *p, uint32_t *period_us);

/* One control period with the duties of MEC_PLANT_DRIVE: U_i = supply_v * duty_i / 65536 while
 * armed (duties clamped to +-65536 first, as a HAL does), 0 V when disarmed; this is SITL's
 * sitl_hal_advance, term for term. Returns plant_step's status (PLANT_ERR_NULL for NULL). */
int qemu_plant_tick(plant_t *p, const int32_t duty_q16[PLANT_WHEELS], int armed);

#ifdef __cplusplus
}
#endif

#endif /* MEC_QEMU_PLANT_H */
