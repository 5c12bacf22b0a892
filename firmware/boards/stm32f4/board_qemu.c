/*
 * board_qemu.c - the same image for QEMU's netduinoplus2 machine (an STM32F405 model).
 *
 * What QEMU 7.2 emulates of the chip decides every difference from board_robot.c:
 *  - no clock controller (RCC reads as zero: the ready flags of the crystal and the PLL would
 *    never rise), so the clock is left alone (rcc ABSENT); its timers count at 1 GHz
 *    ("clock-frequency" of the SoC's TIM2..5), hence the override;
 *  - TIM2..TIM5 only, without encoder mode or compare outputs: the tick runs on TIM2, and there
 *    are no encoders and no motor outputs: a host-side plant serves them over the serial link
 *    in lockstep (plant_link; host package mecanum.hil), with the robot's counter width (16
 *    bits, as the robot's TIM3/TIM4), so that a run is the robot's run bit for bit;
 *  - USART1..6 without DMA (there is no DMA controller): receive by interrupt, send by polling;
 *  - no bxCAN, no flash controller (flash is read-only memory), no IWDG (writes are ignored):
 *    CAN absent, parameter storage in RAM with flash semantics (lost at power-off).
 */
#include "board.h"

#define PIN(port, n, af) { (uint8_t)(port), (uint8_t)(n), (uint8_t)(af) }
#define NOPIN { MEC_BOARD_PORT_NONE, 0u, 0u }
#define NOPWM { 0u, 0u, NOPIN }
#define NOMOTOR { MEC_BOARD_DRIVE_NONE, 0u, NOPWM, NOPWM, NOPIN }
#define NOENC { 0u, 0u, 0u, NOPIN, NOPIN }

const mec_board_t mec_board = {
    .board_id = MEC_BOARD_ID_QEMU,
    .name = "qemu-netduinoplus2",
    .hse_hz = 0u,
    .sysclk_hz = 168000000u,
    .rcc = MEC_BOARD_RCC_ABSENT,
    .timer_clk_override_hz = 1000000000u,
    .tick_timer = 2u,
    .tick_hz = 1000u,
    .pwm_hz = 20000u,
    .bridge_enable = NOPIN,
    .motors = { NOMOTOR, NOMOTOR, NOMOTOR, NOMOTOR },
    .encoders = { NOENC, NOENC, NOENC, NOENC },
    .usart = 1u,
    .baud = 115200u,
    .usart_tx = PIN(0, 9, 7),
    .usart_rx = PIN(0, 10, 7),
    .usart_dma = 0u,
    .can_present = 0u,
    .can_bitrate = 1000000u,
    .can_node_id = 1u,
    .can_tx = NOPIN,
    .can_rx = NOPIN,
    .flash = MEC_BOARD_FLASH_RAM,
    .flash_sector = { 1u, 2u },
    .ram_flash_bytes = 256u,
    .watchdog_ms = 1500u,
    .plant_link = 1u,
    .plant_encoder_bits = 16u,
};
