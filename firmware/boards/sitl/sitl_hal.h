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
 *  - flash: two sectors of RAM (erased on start), with the documented program/erase semantics;
 *  - watchdog and fault record: nothing to reset, no fault.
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

#endif /* SITL_HAL_H */
