/*
 * board_robot.c - the robot's controller: STM32F405RG, 8 MHz crystal, four H-bridges with
 * PWM and direction, four quadrature encoders, MAVLink on USART1, CAN1 at 1 Mbit/s.
 *
 * Pins (alternate functions from the STM32F405 datasheet, table 9):
 *   PWM     TIM8 CH1..CH4  PC6 PC7 PC8 PC9 (AF3)   direction PB12 PB13 PB14 PB15
 *   bridges enable         PD2
 *   encoders TIM2 PA15/PB3 (AF1), TIM3 PA6/PA7 (AF2), TIM4 PB6/PB7 (AF2), TIM5 PA0/PA1 (AF2)
 *   USART1  PA9 TX, PA10 RX (AF7), DMA2 stream 7 / stream 2 channel 4
 *   CAN1    PB9 TX, PB8 RX (AF9)
 *   storage flash sectors 1 and 2 (0x08004000, 0x08008000)
 */
#include "board.h"

#define PIN(port, n, af) { (uint8_t)(port), (uint8_t)(n), (uint8_t)(af) }
#define NOPIN { MEC_BOARD_PORT_NONE, 0u, 0u }
#define NOPWM { 0u, 0u, NOPIN }
enum { PA = 0, PB = 1, PC = 2, PD = 3 };

const mec_board_t mec_board = {
    .board_id = MEC_BOARD_ID_ROBOT,
    .name = "stm32f405-robot",
    .hse_hz = 8000000u,
    .sysclk_hz = 168000000u,
    .rcc = MEC_BOARD_RCC_REAL,
    .timer_clk_override_hz = 0u,
    .tick_timer = 7u,
    .tick_hz = 1000u,
    .pwm_hz = 20000u,
    .bridge_enable = PIN(PD, 2, 0),
    .motors = {
        { MEC_BOARD_DRIVE_PWM_DIR, 0u, { 8u, 1u, PIN(PC, 6, 3) }, NOPWM, PIN(PB, 12, 0) },
        { MEC_BOARD_DRIVE_PWM_DIR, 1u, { 8u, 2u, PIN(PC, 7, 3) }, NOPWM, PIN(PB, 13, 0) },
        { MEC_BOARD_DRIVE_PWM_DIR, 0u, { 8u, 3u, PIN(PC, 8, 3) }, NOPWM, PIN(PB, 14, 0) },
        { MEC_BOARD_DRIVE_PWM_DIR, 1u, { 8u, 4u, PIN(PC, 9, 3) }, NOPWM, PIN(PB, 15, 0) },
    },
    .encoders = {
        { 2u, 0u, 6u, PIN(PA, 15, 1), PIN(PB, 3, 1) },
        { 3u, 1u, 6u, PIN(PA, 6, 2), PIN(PA, 7, 2) },
        { 4u, 0u, 6u, PIN(PB, 6, 2), PIN(PB, 7, 2) },
        { 5u, 1u, 6u, PIN(PA, 0, 2), PIN(PA, 1, 2) },
    },
    .usart = 1u,
    .baud = 921600u,
    .usart_tx = PIN(PA, 9, 7),
    .usart_rx = PIN(PA, 10, 7),
    .usart_dma = 1u,
    .can_present = 1u,
    .can_bitrate = 1000000u,
    .can_node_id = 1u,
    .can_tx = PIN(PB, 9, 9),
    .can_rx = PIN(PB, 8, 9),
    .flash = MEC_BOARD_FLASH_SECTORS,
    .flash_sector = { 1u, 2u },
    .ram_flash_bytes = 0u,
    .watchdog_ms = 1500u,
    .plant_link = 0u,
    .plant_encoder_bits = 0u,
};
