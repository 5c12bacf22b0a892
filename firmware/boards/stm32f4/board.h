/*
 * board.h - the board table: everything that differs between STM32F4 boards, as data.
 *
 * One const mec_board_t named mec_board is linked into each image (board_robot.c for the
 * robot's controller, board_qemu.c for QEMU's netduinoplus2 machine); the driver code
 * (hal_stm32f4.c) is the same for all and reads only this table. The table is validated at
 * boot (mec_board_validate) and by the host tests; a table that fails keeps the motors off.
 *
 * This header and board_check.c are portable C (no registers): the arithmetic that turns the
 * table into register values (PLL, CAN bit timing, watchdog, PWM compare, encoder width) is
 * here so that the host tests run it.
 */
#ifndef MEC_BOARD_H
#define MEC_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "mec_hal.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_board_const {
    MEC_BOARD_PORT_NONE = 0xFF,    /* a pin that is not connected */
    MEC_BOARD_PORTS = 9,           /* GPIO A .. I */
    MEC_BOARD_TIMERS = 14,         /* TIM1 .. TIM14; 0 means none */
    MEC_BOARD_ID_ROBOT = 1,        /* image header board ids (stable) */
    MEC_BOARD_ID_QEMU = 2,
    MEC_BOARD_RAM_FLASH_MAX = 256  /* bytes per sector of the RAM flash (MEC_BOARD_FLASH_RAM) */
};

/* Codes of mec_board_validate and the computations, -870 .. -899 (stable). */
enum mec_board_error {
    MEC_ERR_BOARD_NULL = -870,      /* a NULL table or output */
    MEC_ERR_BOARD_CLOCK = -871,     /* no exact PLL setting for hse_hz -> sysclk_hz, or out of range */
    MEC_ERR_BOARD_TIMER = -872,     /* a timer index without the needed function (encoder, PWM, IRQ) */
    MEC_ERR_BOARD_CONFLICT = -873,  /* a timer or pin used twice */
    MEC_ERR_BOARD_PIN = -874,       /* port above I, pin above 15, alternate function above 15 */
    MEC_ERR_BOARD_DRIVE = -875,     /* unknown drive type, or its second pin/channel missing */
    MEC_ERR_BOARD_TICK = -876,      /* tick rate outside 100 .. 20000 Hz or not a whole us period */
    MEC_ERR_BOARD_PWM = -877,       /* PWM rate gives under 256 steps or over the counter width */
    MEC_ERR_BOARD_USART = -878,     /* USART not 1, 2, 3 or 6, or baud rate error above 2 % */
    MEC_ERR_BOARD_CAN = -879,       /* no exact bit timing for the bit rate, or node id 0 / > 127 */
    MEC_ERR_BOARD_FLASH = -880,     /* sectors not 1 and 2, or RAM flash not 64 .. 256 B in words */
    MEC_ERR_BOARD_WATCHDOG = -881,  /* timeout outside 10 .. 30000 ms, or below the erase time */
    MEC_ERR_BOARD_PLANT = -882      /* plant link with motor or encoder hardware, or its width not 16/32 */
};

typedef struct mec_board_pin {
    uint8_t port;   /* 0 = A .. 8 = I, MEC_BOARD_PORT_NONE */
    uint8_t pin;    /* 0 .. 15 */
    uint8_t af;     /* alternate function number (0 for a plain output) */
} mec_board_pin_t;

typedef struct mec_board_pwm {
    uint8_t timer;    /* 1 .. 14 */
    uint8_t channel;  /* 1 .. 4 */
    mec_board_pin_t pin;
} mec_board_pwm_t;

enum mec_board_drive {
    MEC_BOARD_DRIVE_NONE = 0,     /* no output (the QEMU machine) */
    MEC_BOARD_DRIVE_PWM_DIR = 1,  /* one PWM (magnitude) and a direction pin per bridge */
    MEC_BOARD_DRIVE_PWM_PWM = 2   /* two PWM inputs per bridge: forward on a, reverse on b */
};

typedef struct mec_board_motor {
    uint8_t drive;          /* enum mec_board_drive */
    uint8_t invert;         /* 1: the wheel turns backwards for a positive duty */
    mec_board_pwm_t pwm_a;
    mec_board_pwm_t pwm_b;  /* PWM_PWM only */
    mec_board_pin_t dir;    /* PWM_DIR only; high = forward (before invert) */
} mec_board_motor_t;

typedef struct mec_board_encoder {
    uint8_t timer;          /* 1, 2, 3, 4, 5 or 8 (encoder mode); 0 = absent (reads 0) */
    uint8_t invert;         /* 1: count the other way (CC1P) */
    uint8_t filter;         /* input filter IC1F/IC2F 0 .. 15 */
    mec_board_pin_t a;      /* CH1 */
    mec_board_pin_t b;      /* CH2 */
} mec_board_encoder_t;

enum mec_board_rcc {
    MEC_BOARD_RCC_REAL = 0,    /* crystal and PLL exist; their ready flags are waited for */
    MEC_BOARD_RCC_ABSENT = 1   /* no clock controller to program (QEMU): run at sysclk_hz as is */
};

enum mec_board_flash {
    MEC_BOARD_FLASH_SECTORS = 0, /* the chip's flash, sectors flash_sector[0..1] */
    MEC_BOARD_FLASH_RAM = 1      /* no flash controller (QEMU): RAM that behaves like flash */
};

typedef struct mec_board {
    uint32_t board_id;          /* MEC_BOARD_ID_*: goes into the image header */
    const char *name;
    /* clock */
    uint32_t hse_hz;            /* crystal; 0: internal 16 MHz oscillator, no PLL */
    uint32_t sysclk_hz;         /* target core clock, <= 168 MHz */
    uint8_t rcc;                /* enum mec_board_rcc */
    uint32_t timer_clk_override_hz; /* 0: derived from the RCC prescalers; else this for all */
    /* control tick */
    uint8_t tick_timer;         /* 2 .. 7 (their update interrupts are wired) */
    uint32_t tick_hz;
    /* motors */
    uint32_t pwm_hz;
    mec_board_pin_t bridge_enable; /* driven high when armed; may be NONE */
    mec_board_motor_t motors[MEC_HAL_MOTORS];
    mec_board_encoder_t encoders[MEC_HAL_MOTORS];
    /* serial link (MAVLink) */
    uint8_t usart;              /* 1, 2, 3 or 6 */
    uint32_t baud;
    mec_board_pin_t usart_tx, usart_rx;
    uint8_t usart_dma;          /* 1: RX circular and TX by DMA (USART1 only); 0: interrupt RX, polled TX */
    /* CAN */
    uint8_t can_present;        /* 0: no transceiver or no controller (QEMU) */
    uint32_t can_bitrate;
    uint8_t can_node_id;        /* default node id (1 .. 127) */
    mec_board_pin_t can_tx, can_rx;
    /* parameter storage */
    uint8_t flash;              /* enum mec_board_flash */
    uint8_t flash_sector[MEC_HAL_FLASH_SECTORS];
    uint32_t ram_flash_bytes;   /* MEC_BOARD_FLASH_RAM: bytes per emulated sector */
    /* watchdog */
    uint32_t watchdog_ms;
    /* plant link: 1 on a machine without motors and encoders (QEMU). A host-side plant serves
     * them over the serial link in lockstep: MEC_PLANT_COUNTS carries the counters of one tick,
     * the image runs exactly that tick and answers MEC_PLANT_DRIVE with the duties (main_app.c).
     * Until the first MEC_PLANT_COUNTS the tick timer runs the loop with the counters at 0. */
    uint8_t plant_link;
    uint8_t plant_encoder_bits; /* plant_link: the counter width the plant simulates, 16 or 32 */
} mec_board_t;

extern const mec_board_t mec_board;

/* ---- facts of the chip (RM0090), used by validation and the driver ---------------------- */

uint32_t mec_board_timer_bits(uint8_t timer);        /* 16 or 32; 0 for an unknown timer */
bool mec_board_timer_encoder(uint8_t timer);          /* has encoder mode */
uint8_t mec_board_timer_channels(uint8_t timer);      /* output compare channels (0 .. 4) */
bool mec_board_timer_apb2(uint8_t timer);             /* on APB2 (else APB1) */

/* ---- derived settings ------------------------------------------------------------------- */

typedef struct mec_board_clocks {
    uint32_t sysclk_hz, pclk1_hz, pclk2_hz;
    uint32_t tim_apb1_hz, tim_apb2_hz;  /* timer kernels: twice pclk when the APB divides */
    uint32_t pll_m, pll_n, pll_p, pll_q; /* 0 when no PLL */
    uint32_t flash_wait_states;
} mec_board_clocks_t;

/* PLL and bus clocks for the table's clock fields (AHB /1, APB1 /4, APB2 /2 with the PLL).
 * Exact or refused: MEC_OK, MEC_ERR_BOARD_CLOCK, MEC_ERR_BOARD_NULL. */
int32_t mec_board_clocks(const mec_board_t *b, mec_board_clocks_t *out);

uint32_t mec_board_timer_clk_hz(const mec_board_t *b, const mec_board_clocks_t *c, uint8_t timer);

typedef struct mec_board_can_timing {
    uint32_t brp;         /* prescaler 1 .. 1024 */
    uint32_t ts1, ts2;    /* time quanta of segments 1 (1 .. 16) and 2 (1 .. 8) */
    uint32_t sample_permille;
} mec_board_can_timing_t;

/* Exact bit timing for bitrate from pclk1_hz, sample point nearest 87.5 % (ties: more quanta).
 * MEC_OK, MEC_ERR_BOARD_CAN (no exact setting), MEC_ERR_BOARD_NULL. */
int32_t mec_board_can_timing(uint32_t pclk1_hz, uint32_t bitrate, mec_board_can_timing_t *out);

/* Independent watchdog prescaler (PR 0..6: /4 << PR) and reload for timeout_ms at the nominal
 * 32 kHz LSI. MEC_OK, MEC_ERR_BOARD_WATCHDOG, MEC_ERR_BOARD_NULL. */
int32_t mec_board_watchdog(uint32_t timeout_ms, uint32_t *pr, uint32_t *rlr);

/* Compare value for |duty_q16| of a counter period of period_ticks (ARR + 1), clamped to full
 * on. Cannot fail. */
uint32_t mec_board_duty_compare(int32_t duty_q16, uint32_t period_ticks);

/* Counter width common to the four encoders (16 if any is 16-bit; absent ones do not count;
 * with a plant link, plant_encoder_bits) and the mask that reduces a wider counter to it. */
uint32_t mec_board_encoder_bits(const mec_board_t *b);
uint32_t mec_board_encoder_mask(const mec_board_t *b);

/* ---- plant link (boards with plant_link = 1; hal_stm32f4.c) ----------------------------- */

/* The counters of the tick about to run, as MEC_PLANT_COUNTS brought them (masked to the
 * encoder width); mec_hal_encoders_read returns them until the next call. Main loop only. */
void mec_board_plant_counts(const uint32_t counts[MEC_HAL_MOTORS]);

/* The duties the HAL applies now (those of the last mec_hal_motors_set, clamped to
 * +-MEC_HAL_DUTY_FULL; all 0 while disarmed), for MEC_PLANT_DRIVE. Cannot fail. */
void mec_board_plant_duty(int32_t duty_q16[MEC_HAL_MOTORS]);

/* Whether received serial bytes wait to be read (mec_hal_serial_read would return some).
 * Callable with interrupts masked. */
bool mec_board_serial_pending(void);

/* Checks the whole table (codes above); MEC_OK when the image may use it. */
int32_t mec_board_validate(const mec_board_t *b);

#ifdef __cplusplus
}
#endif

#endif /* MEC_BOARD_H */
