/*
 * sitl_hal.h - what the SITL board adds to mec_hal.h: its plant, its clock and its sockets.
 *
 * The board implements firmware/hal/mec_hal.h for a Linux process:
 *  - time: simulated time, advanced by exactly one control period per tick (sitl_hal_advance);
 *  - motors: the duty cycles drive the plant (firmware/sim/plant.c) at supply_v * duty;
 *  - encoders: the plant's counters;
 *  - serial: MAVLink bytes from and to one TCP client (listening on 127.0.0.1:tcp_port) and the
 *    last UDP peer (listening on 127.0.0.1:udp_port); a write goes to both;
 *  - CAN: absent (MEC_ERR_HAL_ABSENT);
 *  - flash: two sectors with the documented program/erase semantics, in RAM (erased on start)
 *    or written through to a file of exactly 2 x 16 KiB (sitl_hal_flash_open), the raw image of
 *    the robot's two parameter sectors, so that firmware/storage/ persists across restarts;
 *  - watchdog and fault record: nothing to reset, no fault.
 *
 * Fault injection (SITL only, never in the robot's image): an encoder counter jump, a motor
 * whose driver output is held at 0 V, a supply that sags to a fraction of its nominal value,
 * and a power loss in the middle of a flash operation.
 */
#ifndef SITL_HAL_H
#define SITL_HAL_H

#include <stdint.h>

#include "mec_hal.h"
#include "plant.h"

typedef struct sitl_hal_config {
    uint16_t tcp_port;      /* 0: no TCP */
    uint16_t udp_port;      /* 0: no UDP */
    uint32_t period_us;     /* simulated time per tick */
} sitl_hal_config_t;

/* Opens the sockets. Returns 0, or -1 with a message on stderr (port in use, ...). */
int sitl_hal_init(const sitl_hal_config_t *cfg, plant_t *plant);

/* Steps the plant one period with the voltages of the current duty cycles (zero when disarmed)
 * and advances the simulated time. */
void sitl_hal_advance(void);

/* Accepts a pending TCP client and moves received bytes into the receive buffer. Non-blocking. */
void sitl_hal_poll_io(void);

/* 1 while a TCP client is connected. */
int sitl_hal_client_connected(void);

void sitl_hal_close(void);

/* Backs the flash by the file at path: read if it exists (it must be exactly
 * MEC_HAL_FLASH_SECTORS x sector size bytes), else created erased. Every erase and program is
 * written through to the file at once, so a killed process leaves what the flash held.
 * Returns 0, or -1 with a message on stderr. */
int sitl_hal_flash_open(const char *path);

/* Power loss during flash operation number op (erases and program calls, counted from 1 at
 * the start of the process; 0: never). That operation is left half done (an erase clears the
 * first half of the sector only; a program writes the first half of its words and clears
 * only the low half of the zero bits of the next one), the file is written, a line
 * "mecanum-sitl: power lost during flash ..." goes to stderr and the process exits with
 * status SITL_EXIT_POWER_LOST. */
void sitl_hal_flash_cut_at(uint64_t op);
enum { SITL_EXIT_POWER_LOST = 4 };

/* Flash operations (erase and program calls) so far. */
uint64_t sitl_hal_flash_ops(void);

/* Plant faults: counts added to wheel's counter from now on (a glitch: the count jumps);
 * wheel's driver output held at 0 V (1) or released (0); the supply at scale times its nominal
 * voltage, scale in [0, 1] (the firmware still computes its duty from the nominal supply).
 * Return 0, or -1 for a wheel or scale out of range. */
int sitl_hal_fault_encoder_jump(uint32_t wheel, int32_t counts);
int sitl_hal_fault_motor_stall(uint32_t wheel, int stalled);
int sitl_hal_fault_supply_scale(double scale);

#endif /* SITL_HAL_H */
