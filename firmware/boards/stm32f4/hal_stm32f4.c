/*
 * hal_stm32f4.c - mec_hal.h for the STM32F405/407, driven by the board table (board.h).
 *
 * One driver for every STM32F4 board: what differs (pins, timers, which peripherals exist) is
 * read from mec_board. Registers are reached only through stm32f4_regs.h.
 *
 * Safety of the outputs: from reset every PWM compare is 0, the direction and bridge enable
 * pins are low, and the advanced timers' main output enable (MOE) is clear; only
 * mec_hal_motors_arm sets MOE and the enable pin. Every fault handler calls
 * mec_hal_motors_disarm (register writes only, no stack to speak of) before anything else.
 */
#include <stddef.h>
#include <string.h>

#include "board.h"
#include "mec_hal.h"
#include "mecanum/mec_status.h"
#include "stm32f4_regs.h"

// ---- state ----------------------------------------------------------------------------------

static mec_board_clocks_t clocks;
static int32_t board_status = MEC_ERR_BOARD_NULL;
static volatile uint32_t motors_armed;
static volatile uint32_t fault_latch;
static volatile mec_hal_stats_t stats;
static volatile uint32_t tick_count;
static volatile uint32_t tick_running;
static uint32_t tick_period_us = 1000u;
static void (*volatile tick_fn)(void *ctx);
static void *volatile tick_ctx;
static uint32_t pwm_period[MEC_BOARD_TIMERS + 1];
static uint32_t enc_mask = 0xFFFFu;
/* Plant link (mec_board.plant_link): the counters of the tick, the duties applied. */
static uint32_t plant_counts[MEC_HAL_MOTORS];
static int32_t plant_duty[MEC_HAL_MOTORS];

/* Survives a reset (not zeroed by the startup code; checked by its own sum). */
typedef struct fault_cell {
    uint32_t magic;
    mec_hal_fault_record_t rec;
    uint32_t check;
} fault_cell_t;
#define FAULT_MAGIC 0x464C5421u
__attribute__((section(".noinit"))) static fault_cell_t fault_cell;
static mec_hal_fault_record_t fault_prev;

// ---- small helpers --------------------------------------------------------------------------

/* A bound on busy-waits for flags that the hardware sets within microseconds (or never, on a
 * broken board): about 10 ms at 168 MHz, far longer than any of them needs. */
enum { SPIN_LIMIT = 400000 };

static bool wait_set(uint32_t addr, uint32_t mask)
{
    for (uint32_t i = 0; i < SPIN_LIMIT; i++) {
        if ((REG32(addr) & mask) == mask) {
            return true;
        }
    }
    return false;
}

static bool wait_clear(uint32_t addr, uint32_t mask)
{
    for (uint32_t i = 0; i < SPIN_LIMIT; i++) {
        if ((REG32(addr) & mask) == 0u) {
            return true;
        }
    }
    return false;
}

static uint32_t tim_base(uint8_t t)
{
    static const uint32_t base[MEC_BOARD_TIMERS + 1] = {
        0u,          0x40010000u, 0x40000000u, 0x40000400u, 0x40000800u,
        0x40000C00u, 0x40001000u, 0x40001400u, 0x40010400u, 0x40014000u,
        0x40014400u, 0x40014800u, 0x40001800u, 0x40001C00u, 0x40002000u,
    };
    return t <= MEC_BOARD_TIMERS ? base[t] : 0u;
}

static void tim_clock_on(uint8_t t)
{
    /* RM0090 6.3.13/14: TIM2..7 and 12..14 are APB1ENR bits 0..8, TIM1/8 APB2ENR 0/1,
     * TIM9..11 APB2ENR 16..18. */
    static const uint8_t bit[MEC_BOARD_TIMERS + 1] = { 0, 0, 0, 1, 2, 3, 4, 5, 1, 16, 17, 18, 6, 7, 8 };
    if (t == 0u || t > MEC_BOARD_TIMERS) {
        return;
    }
    uint32_t reg = mec_board_timer_apb2(t) ? RCC_APB2ENR : RCC_APB1ENR;
    REG32(reg) |= 1u << bit[t];
    (void)REG32(reg); /* RM0090 6.3: a read-back delays the first access after enabling */
}

static void nvic_enable(uint32_t irq, uint8_t prio)
{
    volatile uint8_t *ipr = (volatile uint8_t *)(uintptr_t)NVIC_IPR(irq);
    *ipr = (uint8_t)(prio << 4);
    REG32(NVIC_ISER(irq >> 5)) = 1u << (irq & 31u);
}

static void gpio_config(const mec_board_pin_t *p, uint32_t mode)
{
    if (p->port == MEC_BOARD_PORT_NONE) {
        return;
    }
    REG32(RCC_AHB1ENR) |= 1u << p->port;
    (void)REG32(RCC_AHB1ENR);
    uint32_t sh2 = 2u * p->pin;
    if (mode == GPIO_MODE_AF) {
        uint32_t afr = p->pin < 8u ? GPIO_AFRL(p->port) : GPIO_AFRH(p->port);
        uint32_t sh4 = 4u * (p->pin & 7u);
        REG32(afr) = (REG32(afr) & ~(0xFu << sh4)) | ((uint32_t)p->af << sh4);
    }
    REG32(GPIO_OSPEEDR(p->port)) |= 2u << sh2;
    REG32(GPIO_MODER(p->port)) = (REG32(GPIO_MODER(p->port)) & ~(3u << sh2)) | (mode << sh2);
}

static void gpio_pulldown(const mec_board_pin_t *p)
{
    if (p->port != MEC_BOARD_PORT_NONE) {
        uint32_t sh2 = 2u * p->pin;
        REG32(GPIO_PUPDR(p->port)) = (REG32(GPIO_PUPDR(p->port)) & ~(3u << sh2)) | (2u << sh2);
    }
}

static void gpio_write(const mec_board_pin_t *p, bool high)
{
    if (p->port != MEC_BOARD_PORT_NONE) {
        REG32(GPIO_BSRR(p->port)) = high ? (1u << p->pin) : (1u << (p->pin + 16u));
    }
}

// ---- clock tree -----------------------------------------------------------------------------

static int32_t clock_init(void)
{
    if (mec_board.rcc == MEC_BOARD_RCC_ABSENT || mec_board.hse_hz == 0u) {
        return MEC_HAL_OK;
    }
    REG32(RCC_CR) |= RCC_CR_HSEON;
    if (!wait_set(RCC_CR, RCC_CR_HSERDY)) {
        /* No crystal: stay on the 16 MHz internal oscillator, latch the motors off. The table's
         * bus clocks no longer hold, so everything derived from them would be wrong. */
        REG32(RCC_CR) &= ~RCC_CR_HSEON;
        return MEC_ERR_HAL_TIMEOUT;
    }
    REG32(RCC_PLLCFGR) = clocks.pll_m | (clocks.pll_n << 6) | (((clocks.pll_p / 2u) - 1u) << 16) |
                         RCC_PLLCFGR_SRC_HSE | (clocks.pll_q << 24);
    REG32(RCC_CR) |= RCC_CR_PLLON;
    if (!wait_set(RCC_CR, RCC_CR_PLLRDY)) {
        return MEC_ERR_HAL_TIMEOUT;
    }
    /* Wait states before the clock rises (RM0090 3.5.1), then the bus prescalers, then the
     * switch; the clock security system resets to HSI should the crystal fail later. */
    REG32(FLASH_ACR) = clocks.flash_wait_states | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    REG32(RCC_CFGR) = RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2;
    REG32(RCC_CFGR) |= RCC_CFGR_SW_PLL;
    for (uint32_t i = 0; i < SPIN_LIMIT; i++) {
        if ((REG32(RCC_CFGR) & RCC_CFGR_SWS_MASK) == RCC_CFGR_SWS_PLL) {
            REG32(RCC_CR) |= RCC_CR_CSSON;
            return MEC_HAL_OK;
        }
    }
    return MEC_ERR_HAL_TIMEOUT;
}

// ---- motors ---------------------------------------------------------------------------------

static uint32_t ccr_addr(const mec_board_pwm_t *p)
{
    return tim_base(p->timer) + TIM_CCR1 + 4u * (uint32_t)(p->channel - 1u);
}

void mec_hal_motors_disarm(void)
{
    motors_armed = 0u;
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        plant_duty[i] = 0;
    }
    gpio_write(&mec_board.bridge_enable, false);
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_motor_t *m = &mec_board.motors[i];
        if (m->drive == MEC_BOARD_DRIVE_NONE) {
            continue;
        }
        REG32(ccr_addr(&m->pwm_a)) = 0u;
        if (m->drive == MEC_BOARD_DRIVE_PWM_PWM) {
            REG32(ccr_addr(&m->pwm_b)) = 0u;
        } else {
            gpio_write(&m->dir, false);
        }
        if (m->pwm_a.timer == 1u || m->pwm_a.timer == 8u) {
            REG32(tim_base(m->pwm_a.timer) + TIM_BDTR) &= ~TIM_BDTR_MOE;
        }
    }
}

static void pwm_channel_init(const mec_board_pwm_t *p)
{
    uint32_t base = tim_base(p->timer);
    uint32_t ch = (uint32_t)p->channel - 1u;
    uint32_t ccmr = base + (ch < 2u ? TIM_CCMR1 : TIM_CCMR2);
    uint32_t sh = 8u * (ch & 1u);
    REG32(ccmr) = (REG32(ccmr) & ~(0xFFu << sh)) | ((TIM_CCMR_OC_PWM1 | TIM_CCMR_OCPE) << sh);
    REG32(base + TIM_CCR1 + 4u * ch) = 0u;
    REG32(base + TIM_CCER) |= 1u << (4u * ch);
    gpio_pulldown(&p->pin);
    gpio_config(&p->pin, GPIO_MODE_AF);
}

static void motors_init(void)
{
    gpio_write(&mec_board.bridge_enable, false);
    gpio_config(&mec_board.bridge_enable, GPIO_MODE_OUT);
    for (uint8_t t = 1u; t <= MEC_BOARD_TIMERS; t++) {
        bool used = false;
        for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
            const mec_board_motor_t *m = &mec_board.motors[i];
            used = used || (m->drive != MEC_BOARD_DRIVE_NONE && m->pwm_a.timer == t) ||
                   (m->drive == MEC_BOARD_DRIVE_PWM_PWM && m->pwm_b.timer == t);
        }
        if (!used) {
            continue;
        }
        uint32_t base = tim_base(t);
        tim_clock_on(t);
        pwm_period[t] = mec_board_timer_clk_hz(&mec_board, &clocks, t) / mec_board.pwm_hz;
        REG32(base + TIM_PSC) = 0u;
        REG32(base + TIM_ARR) = pwm_period[t] - 1u;
        REG32(base + TIM_CR1) = TIM_CR1_ARPE;
    }
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_motor_t *m = &mec_board.motors[i];
        if (m->drive == MEC_BOARD_DRIVE_NONE) {
            continue;
        }
        pwm_channel_init(&m->pwm_a);
        if (m->drive == MEC_BOARD_DRIVE_PWM_PWM) {
            pwm_channel_init(&m->pwm_b);
        } else {
            gpio_write(&m->dir, false);
            gpio_config(&m->dir, GPIO_MODE_OUT);
        }
    }
    for (uint8_t t = 1u; t <= MEC_BOARD_TIMERS; t++) {
        if (pwm_period[t] != 0u) {
            REG32(tim_base(t) + TIM_EGR) = TIM_EGR_UG;
            REG32(tim_base(t) + TIM_CR1) |= TIM_CR1_CEN;
        }
    }
    mec_hal_motors_disarm();
}

int32_t mec_hal_motors_arm(void)
{
    if (fault_latch != 0u || board_status != MEC_OK) {
        return MEC_ERR_HAL_ARM_REFUSED;
    }
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_motor_t *m = &mec_board.motors[i];
        if (m->drive != MEC_BOARD_DRIVE_NONE && (m->pwm_a.timer == 1u || m->pwm_a.timer == 8u)) {
            REG32(tim_base(m->pwm_a.timer) + TIM_BDTR) |= TIM_BDTR_MOE;
        }
    }
    gpio_write(&mec_board.bridge_enable, true);
    motors_armed = 1u;
    return MEC_HAL_OK;
}

bool mec_hal_motors_armed(void)
{
    return motors_armed != 0u;
}

int32_t mec_hal_motors_set(const int32_t duty_q16[MEC_HAL_MOTORS])
{
    if (duty_q16 == NULL) {
        return MEC_ERR_HAL_ARG;
    }
    if (motors_armed == 0u) {
        return MEC_ERR_HAL_NOT_ARMED;
    }
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_motor_t *m = &mec_board.motors[i];
        int32_t d = duty_q16[i];
        if (d > MEC_HAL_DUTY_FULL || d < -MEC_HAL_DUTY_FULL) {
            stats.duty_clamped = stats.duty_clamped + 1u;
            d = d > 0 ? MEC_HAL_DUTY_FULL : -MEC_HAL_DUTY_FULL;
        }
        plant_duty[i] = d;
        if (m->drive == MEC_BOARD_DRIVE_NONE) {
            continue;
        }
        bool forward = (d >= 0) != (m->invert != 0u);
        uint32_t cmp = mec_board_duty_compare(d, pwm_period[m->pwm_a.timer]);
        if (m->drive == MEC_BOARD_DRIVE_PWM_DIR) {
            gpio_write(&m->dir, forward);
            REG32(ccr_addr(&m->pwm_a)) = cmp;
        } else {
            /* Zero the opposite input first, so the bridge never sees both high. */
            const mec_board_pwm_t *on = forward ? &m->pwm_a : &m->pwm_b;
            const mec_board_pwm_t *off = forward ? &m->pwm_b : &m->pwm_a;
            REG32(ccr_addr(off)) = 0u;
            REG32(ccr_addr(on)) = cmp;
        }
    }
    return MEC_HAL_OK;
}

// ---- encoders -------------------------------------------------------------------------------

static void encoders_init(void)
{
    enc_mask = mec_board_encoder_mask(&mec_board);
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_encoder_t *e = &mec_board.encoders[i];
        if (e->timer == 0u) {
            continue;
        }
        uint32_t base = tim_base(e->timer);
        tim_clock_on(e->timer);
        gpio_config(&e->a, GPIO_MODE_AF);
        gpio_config(&e->b, GPIO_MODE_AF);
        REG32(base + TIM_CR1) = 0u;
        REG32(base + TIM_SMCR) = TIM_SMCR_SMS_ENC3;
        REG32(base + TIM_CCMR1) = TIM_CCMR_CC1S_TI1 | TIM_CCMR_CC2S_TI2 | TIM_CCMR_IC1F(e->filter) |
                                  TIM_CCMR_IC2F(e->filter);
        REG32(base + TIM_CCER) = e->invert != 0u ? TIM_CCER_CC1P : 0u;
        REG32(base + TIM_PSC) = 0u;
        REG32(base + TIM_ARR) = mec_board_timer_bits(e->timer) == 32u ? 0xFFFFFFFFu : 0xFFFFu;
        REG32(base + TIM_CNT) = 0u;
        REG32(base + TIM_CR1) = TIM_CR1_CEN;
    }
}

void mec_hal_encoders_read(uint32_t counts[MEC_HAL_MOTORS])
{
    if (mec_board.plant_link != 0u) {
        for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
            counts[i] = plant_counts[i];
        }
        return;
    }
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        uint8_t t = mec_board.encoders[i].timer;
        counts[i] = t == 0u ? 0u : REG32(tim_base(t) + TIM_CNT) & enc_mask;
    }
}

uint32_t mec_hal_encoder_bits(void)
{
    return mec_board_encoder_bits(&mec_board);
}

void mec_board_plant_counts(const uint32_t counts[MEC_HAL_MOTORS])
{
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        plant_counts[i] = counts[i] & enc_mask;
    }
}

void mec_board_plant_duty(int32_t duty_q16[MEC_HAL_MOTORS])
{
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        duty_q16[i] = motors_armed != 0u ? plant_duty[i] : 0;
    }
}

// ---- control tick and time ------------------------------------------------------------------

static uint32_t tick_irq(uint8_t t)
{
    static const uint8_t irq[8] = { 0, 0, IRQ_TIM2, IRQ_TIM3, IRQ_TIM4, IRQ_TIM5, IRQ_TIM6, IRQ_TIM7 };
    return irq[t & 7u];
}

/* Wired to the TIM2..TIM7 vectors by startup.c. */
void board_timer_irq(void)
{
    uint32_t base = tim_base(mec_board.tick_timer);
    if ((REG32(base + TIM_SR) & TIM_SR_UIF) == 0u) {
        return;
    }
    REG32(base + TIM_SR) = ~TIM_SR_UIF;
    tick_count = tick_count + 1u;
    if (tick_running != 0u) {
        stats.tick_overruns = stats.tick_overruns + 1u;
        return;
    }
    void (*fn)(void *) = tick_fn;
    if (fn != NULL) {
        tick_running = 1u;
        fn(tick_ctx);
        tick_running = 0u;
    }
}

static void tick_init(void)
{
    uint8_t t = mec_board.tick_timer;
    uint32_t base = tim_base(t);
    tick_period_us = 1000000u / mec_board.tick_hz;
    tim_clock_on(t);
    REG32(base + TIM_PSC) = mec_board_timer_clk_hz(&mec_board, &clocks, t) / 1000000u - 1u;
    REG32(base + TIM_ARR) = tick_period_us - 1u;
    REG32(base + TIM_EGR) = TIM_EGR_UG;
    REG32(base + TIM_SR) = 0u;
    REG32(base + TIM_DIER) = TIM_DIER_UIE;
    nvic_enable(tick_irq(t), 2u);
    REG32(base + TIM_CR1) = TIM_CR1_CEN;
}

int32_t mec_hal_tick_start(void (*fn)(void *ctx), void *ctx)
{
    tick_fn = NULL;
    tick_ctx = ctx;
    tick_fn = fn;
    return MEC_HAL_OK;
}

uint32_t mec_hal_tick_hz(void)
{
    return mec_board.tick_hz;
}

uint64_t mec_hal_time_us(void)
{
    uint32_t base = tim_base(mec_board.tick_timer);
    uint32_t before;
    uint32_t cnt;
    uint32_t sr;
    do {
        before = tick_count;
        cnt = REG32(base + TIM_CNT);
        sr = REG32(base + TIM_SR);
    } while (before != tick_count);
    /* An update not yet serviced (interrupts masked, or this is the tick itself): the counter
     * has restarted, the tick count not yet. */
    uint64_t ticks = before;
    if ((sr & TIM_SR_UIF) != 0u && cnt < tick_period_us / 2u) {
        ticks++;
    }
    if (cnt >= tick_period_us) {
        cnt = tick_period_us - 1u;
    }
    return ticks * tick_period_us + cnt;
}

// ---- serial ---------------------------------------------------------------------------------

enum { RX_BYTES = 512, TX_BYTES = 512 };
static uint8_t rx_buf[RX_BYTES];
static uint8_t tx_buf[TX_BYTES];
static volatile uint32_t rx_head; /* interrupt variant: written by the ISR */
static uint32_t rx_tail;
static uint32_t tx_head;
static uint32_t tx_tail;
static uint32_t tx_dma_len;

/* The DMA streams of USART1 (RM0090 table 43): RX DMA2 stream 2, TX DMA2 stream 7, channel 4. */
enum { DMA_RX_STREAM = 2, DMA_TX_STREAM = 7, DMA_USART1_CH = 4 };

static uint32_t usart_base(void)
{
    switch (mec_board.usart) {
    case 1u:
        return 0x40011000u;
    case 2u:
        return 0x40004400u;
    case 3u:
        return 0x40004800u;
    default:
        return 0x40011400u;
    }
}

static uint32_t usart_irq(void)
{
    switch (mec_board.usart) {
    case 1u:
        return IRQ_USART1;
    case 2u:
        return IRQ_USART2;
    case 3u:
        return IRQ_USART3;
    default:
        return IRQ_USART6;
    }
}

static void serial_init(void)
{
    uint32_t u = usart_base();
    bool apb2 = mec_board.usart == 1u || mec_board.usart == 6u;
    uint32_t pclk = apb2 ? clocks.pclk2_hz : clocks.pclk1_hz;
    static const uint8_t en_bit[7] = { 0, 4, 17, 18, 0, 0, 5 };
    REG32(apb2 ? RCC_APB2ENR : RCC_APB1ENR) |= 1u << en_bit[mec_board.usart % 7u];
    (void)REG32(RCC_APB2ENR);
    gpio_config(&mec_board.usart_tx, GPIO_MODE_AF);
    gpio_config(&mec_board.usart_rx, GPIO_MODE_AF);
    REG32(u + USART_CR1) = 0u;
    REG32(u + USART_BRR) = (pclk + mec_board.baud / 2u) / mec_board.baud;
    if (mec_board.usart_dma != 0u) {
        REG32(RCC_AHB1ENR) |= RCC_AHB1ENR_DMA2;
        (void)REG32(RCC_AHB1ENR);
        REG32(DMA2_BASE + DMA_SCR(DMA_RX_STREAM)) = 0u;
        (void)wait_clear(DMA2_BASE + DMA_SCR(DMA_RX_STREAM), DMA_SCR_EN);
        REG32(DMA2_BASE + DMA_LIFCR) = DMA_ALL_FLAGS << DMA_FLAG_SHIFT(DMA_RX_STREAM);
        REG32(DMA2_BASE + DMA_SPAR(DMA_RX_STREAM)) = u + USART_DR;
        REG32(DMA2_BASE + DMA_SM0AR(DMA_RX_STREAM)) = (uint32_t)(uintptr_t)rx_buf;
        REG32(DMA2_BASE + DMA_SNDTR(DMA_RX_STREAM)) = RX_BYTES;
        REG32(DMA2_BASE + DMA_SCR(DMA_RX_STREAM)) =
            DMA_SCR_CHSEL(DMA_USART1_CH) | DMA_SCR_MINC | DMA_SCR_CIRC | DMA_SCR_EN;
        REG32(u + USART_CR3) = USART_CR3_DMAR | USART_CR3_DMAT;
        REG32(u + USART_CR1) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE;
    } else {
        REG32(u + USART_CR1) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
        nvic_enable(usart_irq(), 3u);
    }
}

/* Wired to the USART1/2/3/6 vectors: the receive interrupt of the variant without DMA. */
void board_usart_irq(void)
{
    uint32_t u = usart_base();
    uint32_t sr = REG32(u + USART_SR);
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) != 0u) {
        uint8_t byte = (uint8_t)REG32(u + USART_DR); /* also clears ORE (RM0090 30.6.1) */
        uint32_t next = (rx_head + 1u) % RX_BYTES;
        if (next == rx_tail || (sr & USART_SR_ORE) != 0u) {
            stats.serial_rx_dropped = stats.serial_rx_dropped + 1u;
        }
        if (next != rx_tail) {
            rx_buf[rx_head] = byte;
            rx_head = next;
        }
    }
}

/* Starts the next DMA transfer of the transmit ring when the previous one has finished. */
static void tx_dma_service(void)
{
    uint32_t scr = DMA2_BASE + DMA_SCR(DMA_TX_STREAM);
    if ((REG32(scr) & DMA_SCR_EN) != 0u) {
        return;
    }
    tx_tail = (tx_tail + tx_dma_len) % TX_BYTES;
    tx_dma_len = 0u;
    if (tx_head == tx_tail) {
        return;
    }
    uint32_t n = tx_head > tx_tail ? tx_head - tx_tail : TX_BYTES - tx_tail;
    REG32(DMA2_BASE + DMA_HIFCR) = DMA_ALL_FLAGS << DMA_FLAG_SHIFT(DMA_TX_STREAM);
    REG32(DMA2_BASE + DMA_SPAR(DMA_TX_STREAM)) = usart_base() + USART_DR;
    REG32(DMA2_BASE + DMA_SM0AR(DMA_TX_STREAM)) = (uint32_t)(uintptr_t)&tx_buf[tx_tail];
    REG32(DMA2_BASE + DMA_SNDTR(DMA_TX_STREAM)) = n;
    tx_dma_len = n;
    REG32(scr) = DMA_SCR_CHSEL(DMA_USART1_CH) | DMA_SCR_MINC | DMA_SCR_DIR_M2P | DMA_SCR_EN;
}

int32_t mec_hal_serial_write(const uint8_t *data, uint32_t len)
{
    if (data == NULL && len > 0u) {
        return MEC_ERR_HAL_ARG;
    }
    if (len > (uint32_t)INT32_MAX) {
        return MEC_ERR_HAL_ARG;
    }
    if (mec_board.usart_dma == 0u) {
        uint32_t u = usart_base();
        for (uint32_t i = 0; i < len; i++) {
            if (!wait_set(u + USART_SR, USART_SR_TXE)) {
                return MEC_ERR_HAL_TIMEOUT;
            }
            REG32(u + USART_DR) = data[i];
        }
        return (int32_t)len;
    }
    tx_dma_service();
    uint32_t used = (tx_head + TX_BYTES - tx_tail) % TX_BYTES;
    if (len > TX_BYTES - 1u - used) {
        return MEC_ERR_HAL_BUSY;
    }
    for (uint32_t i = 0; i < len; i++) {
        tx_buf[tx_head] = data[i];
        tx_head = (tx_head + 1u) % TX_BYTES;
    }
    tx_dma_service();
    return (int32_t)len;
}

int32_t mec_hal_serial_read(uint8_t *data, uint32_t cap)
{
    if (data == NULL || cap > (uint32_t)INT32_MAX) {
        return cap == 0u ? 0 : MEC_ERR_HAL_ARG;
    }
    uint32_t head;
    if (mec_board.usart_dma != 0u) {
        tx_dma_service();
        /* The DMA writes the ring circularly; NDTR counts down the bytes left in this lap. A
         * sender faster than the reader overwrites unread bytes: the MAVLink CRC catches it. */
        head = RX_BYTES - REG32(DMA2_BASE + DMA_SNDTR(DMA_RX_STREAM));
        if (head >= RX_BYTES) {
            head = 0u;
        }
    } else {
        head = rx_head;
    }
    uint32_t n = 0u;
    while (rx_tail != head && n < cap) {
        data[n++] = rx_buf[rx_tail];
        rx_tail = (rx_tail + 1u) % RX_BYTES;
    }
    return (int32_t)n;
}

bool mec_board_serial_pending(void)
{
    if (mec_board.usart_dma != 0u) {
        return RX_BYTES - REG32(DMA2_BASE + DMA_SNDTR(DMA_RX_STREAM)) != rx_tail;
    }
    return rx_head != rx_tail;
}

// ---- CAN ------------------------------------------------------------------------------------

static bool can_ready;

static int32_t can_filters(uint8_t node_id)
{
    /* Two 32-bit mask filters into FIFO 0: bank 0 passes identifiers whose node field (the
     * low 7 bits, MEC_CAN_NODE_MASK of the transport) equals node_id, bank 1 node 0
     * (broadcast). Identifier bits sit at register bits 31..3, IDE at 2 (RM0090 32.7.4). */
    REG32(CAN_FMR) |= CAN_FMR_FINIT;
    REG32(CAN_FA1R) &= ~3u;
    REG32(CAN_FM1R) &= ~3u;
    REG32(CAN_FS1R) |= 3u;
    REG32(CAN_FFA1R) &= ~3u;
    REG32(CAN_FR1(0)) = ((uint32_t)node_id << 3) | CAN_TIR_IDE;
    REG32(CAN_FR2(0)) = (0x7Fu << 3) | CAN_TIR_IDE;
    REG32(CAN_FR1(1)) = CAN_TIR_IDE;
    REG32(CAN_FR2(1)) = (0x7Fu << 3) | CAN_TIR_IDE;
    REG32(CAN_FA1R) |= 3u;
    REG32(CAN_FMR) &= ~CAN_FMR_FINIT;
    return MEC_HAL_OK;
}

static int32_t can_init(void)
{
    if (mec_board.can_present == 0u) {
        return MEC_HAL_OK;
    }
    mec_board_can_timing_t t;
    if (mec_board_can_timing(clocks.pclk1_hz, mec_board.can_bitrate, &t) != MEC_OK) {
        return MEC_ERR_HAL_ARG;
    }
    REG32(RCC_APB1ENR) |= 1u << 25;
    (void)REG32(RCC_APB1ENR);
    gpio_config(&mec_board.can_tx, GPIO_MODE_AF);
    gpio_config(&mec_board.can_rx, GPIO_MODE_AF);
    REG32(CAN_MCR) = (REG32(CAN_MCR) & ~CAN_MCR_SLEEP) | CAN_MCR_INRQ;
    if (!wait_set(CAN_MSR, CAN_MSR_INAK)) {
        return MEC_ERR_HAL_TIMEOUT;
    }
    /* Automatic bus-off recovery, transmit in request order (the upload's frames are ordered). */
    REG32(CAN_MCR) = CAN_MCR_INRQ | CAN_MCR_ABOM | CAN_MCR_TXFP;
    REG32(CAN_BTR) = ((t.ts2 - 1u) << 20) | ((t.ts1 - 1u) << 16) | (t.brp - 1u);
    (void)can_filters(mec_board.can_node_id);
    REG32(CAN_MCR) &= ~CAN_MCR_INRQ;
    /* Leaving initialisation needs 11 recessive bits on the bus; without a bus it never
     * happens, which is not an error of ours: the controller joins when the bus appears. */
    (void)wait_clear(CAN_MSR, CAN_MSR_INAK);
    can_ready = true;
    return MEC_HAL_OK;
}

int32_t mec_hal_can_set_node(uint8_t node_id)
{
    if (!can_ready) {
        return MEC_ERR_HAL_ABSENT;
    }
    if (node_id == 0u || node_id > 127u) {
        return MEC_ERR_HAL_ARG;
    }
    return can_filters(node_id);
}

static uint32_t pack_le(const uint8_t *d, uint32_t n)
{
    uint32_t v = 0u;
    for (uint32_t i = 0; i < n; i++) {
        v |= (uint32_t)d[i] << (8u * i);
    }
    return v;
}

int32_t mec_hal_can_send(const mec_hal_can_frame_t *frame)
{
    if (!can_ready) {
        return MEC_ERR_HAL_ABSENT;
    }
    if (frame == NULL || frame->len > 8u || frame->id > 0x1FFFFFFFu) {
        return MEC_ERR_HAL_ARG;
    }
    uint32_t tsr = REG32(CAN_TSR);
    if ((tsr & (7u << 26)) == 0u) {
        return MEC_ERR_HAL_BUSY;
    }
    uint32_t mb = (tsr >> CAN_TSR_CODE_SHIFT) & 3u; /* the next empty mailbox */
    REG32(CAN_TDTR(mb)) = frame->len;
    REG32(CAN_TDLR(mb)) = pack_le(&frame->data[0], frame->len < 4u ? frame->len : 4u);
    REG32(CAN_TDHR(mb)) = frame->len > 4u ? pack_le(&frame->data[4], frame->len - 4u) : 0u;
    REG32(CAN_TIR(mb)) = (frame->id << 3) | CAN_TIR_IDE | CAN_TIR_TXRQ;
    return MEC_HAL_OK;
}

int32_t mec_hal_can_receive(mec_hal_can_frame_t *frame)
{
    if (!can_ready) {
        return MEC_ERR_HAL_ABSENT;
    }
    if (frame == NULL) {
        return MEC_ERR_HAL_ARG;
    }
    uint32_t rf = REG32(CAN_RF0R);
    if ((rf & CAN_RF0R_FOVR0) != 0u) {
        stats.can_rx_dropped = stats.can_rx_dropped + 1u;
        REG32(CAN_RF0R) = CAN_RF0R_FOVR0;
    }
    if ((rf & CAN_RF0R_FMP0) == 0u) {
        return 0;
    }
    uint32_t rir = REG32(CAN_RI0R);
    uint32_t dlc = REG32(CAN_RDT0R) & 0xFu;
    uint32_t lo = REG32(CAN_RDL0R);
    uint32_t hi = REG32(CAN_RDH0R);
    REG32(CAN_RF0R) = CAN_RF0R_RFOM0;
    frame->id = rir >> 3;
    frame->len = (uint8_t)(dlc > 8u ? 8u : dlc);
    for (uint32_t i = 0; i < 4u; i++) {
        frame->data[i] = (uint8_t)(lo >> (8u * i));
        frame->data[4u + i] = (uint8_t)(hi >> (8u * i));
    }
    return 1;
}

// ---- flash for the parameter storage ---------------------------------------------------------

enum { SECTOR_BYTES = 16384, RAM_FLASH_MAX = MEC_BOARD_RAM_FLASH_MAX, ERASE_MAX_MS = 500 };
/* The RAM flash of boards without a flash controller: kept over resets like the real thing. */
__attribute__((section(".noinit"))) static uint8_t ram_flash[MEC_HAL_FLASH_SECTORS][RAM_FLASH_MAX];

uint32_t mec_hal_flash_sector_size(void)
{
    return mec_board.flash == MEC_BOARD_FLASH_RAM ? mec_board.ram_flash_bytes : SECTOR_BYTES;
}

uint32_t mec_hal_flash_erase_max_ms(void)
{
    return mec_board.flash == MEC_BOARD_FLASH_RAM ? 0u : ERASE_MAX_MS;
}

static uint32_t sector_addr(uint32_t sector)
{
    return FLASH_MEM_BASE + (uint32_t)mec_board.flash_sector[sector] * SECTOR_BYTES;
}

static void flash_unlock(void)
{
    if ((REG32(FLASH_CR) & FLASH_CR_LOCK) != 0u) {
        REG32(FLASH_KEYR) = FLASH_KEY1;
        REG32(FLASH_KEYR) = FLASH_KEY2;
    }
    REG32(FLASH_SR) = FLASH_SR_ERRORS | FLASH_SR_EOP;
}

static void flash_lock_and_flush(void)
{
    REG32(FLASH_CR) = FLASH_CR_LOCK;
    /* RM0090 3.5.4: the data cache may hold the old contents; reset it while disabled. */
    uint32_t acr = REG32(FLASH_ACR);
    REG32(FLASH_ACR) = acr & ~FLASH_ACR_DCEN;
    REG32(FLASH_ACR) = (acr & ~FLASH_ACR_DCEN) | (1u << 12);
    REG32(FLASH_ACR) = acr;
}

int32_t mec_hal_flash_erase(uint32_t sector)
{
    if (sector >= MEC_HAL_FLASH_SECTORS) {
        return MEC_ERR_HAL_ARG;
    }
    if (motors_armed != 0u) {
        return MEC_ERR_HAL_BUSY;
    }
    if (mec_board.flash == MEC_BOARD_FLASH_RAM) {
        memset(ram_flash[sector], 0xFF, mec_board.ram_flash_bytes);
        return MEC_HAL_OK;
    }
    mec_hal_watchdog_kick();
    flash_unlock();
    REG32(FLASH_CR) = FLASH_CR_SER | FLASH_CR_SNB(mec_board.flash_sector[sector]) | FLASH_CR_PSIZE32;
    REG32(FLASH_CR) |= FLASH_CR_STRT;
    /* Execution from flash stalls until the erase ends, so this loop runs at most a few times. */
    bool done = wait_clear(FLASH_SR, FLASH_SR_BSY);
    uint32_t sr = REG32(FLASH_SR);
    flash_lock_and_flush();
    mec_hal_watchdog_kick();
    return (done && (sr & FLASH_SR_ERRORS) == 0u) ? MEC_HAL_OK : MEC_ERR_HAL_FLASH_ERASE;
}

int32_t mec_hal_flash_program(uint32_t sector, uint32_t offset, const uint32_t *words, uint32_t n_words)
{
    uint32_t size = mec_hal_flash_sector_size();
    if (sector >= MEC_HAL_FLASH_SECTORS || words == NULL || offset > size || n_words > (size - offset) / 4u) {
        return MEC_ERR_HAL_ARG;
    }
    if (offset % MEC_HAL_FLASH_WORD != 0u) {
        return MEC_ERR_HAL_FLASH_ALIGN;
    }
    if (mec_board.flash == MEC_BOARD_FLASH_RAM) {
        for (uint32_t i = 0; i < n_words; i++) {
            uint8_t *p = &ram_flash[sector][offset + 4u * i];
            uint32_t now = 0u;
            for (uint32_t k = 0; k < 4u; k++) {
                p[k] = (uint8_t)(p[k] & (uint8_t)(words[i] >> (8u * k))); /* programming clears bits */
                now |= (uint32_t)p[k] << (8u * k);
            }
            if (now != words[i]) {
                return MEC_ERR_HAL_FLASH_PROGRAM;
            }
        }
        return MEC_HAL_OK;
    }
    flash_unlock();
    int32_t st = MEC_HAL_OK;
    for (uint32_t i = 0; i < n_words && st == MEC_HAL_OK; i++) {
        uint32_t addr = sector_addr(sector) + offset + 4u * i;
        REG32(FLASH_CR) = FLASH_CR_PG | FLASH_CR_PSIZE32;
        REG32(addr) = words[i];
        if (!wait_clear(FLASH_SR, FLASH_SR_BSY) || (REG32(FLASH_SR) & FLASH_SR_ERRORS) != 0u) {
            st = MEC_ERR_HAL_FLASH_PROGRAM;
        }
    }
    flash_lock_and_flush();
    for (uint32_t i = 0; i < n_words && st == MEC_HAL_OK; i++) {
        if (REG32(sector_addr(sector) + offset + 4u * i) != words[i]) {
            st = MEC_ERR_HAL_FLASH_PROGRAM;
        }
    }
    return st;
}

int32_t mec_hal_flash_read(uint32_t sector, uint32_t offset, void *dst, uint32_t len)
{
    uint32_t size = mec_hal_flash_sector_size();
    if (sector >= MEC_HAL_FLASH_SECTORS || dst == NULL || offset > size || len > size - offset) {
        return MEC_ERR_HAL_ARG;
    }
    if (mec_board.flash == MEC_BOARD_FLASH_RAM) {
        memcpy(dst, &ram_flash[sector][offset], len);
    } else {
        memcpy(dst, (const void *)(uintptr_t)(sector_addr(sector) + offset), len);
    }
    return MEC_HAL_OK;
}

// ---- watchdog -------------------------------------------------------------------------------

void mec_hal_watchdog_start(void)
{
    uint32_t pr = 0u;
    uint32_t rlr = 0u;
    if (mec_board_watchdog(mec_board.watchdog_ms, &pr, &rlr) != MEC_OK) {
        pr = 6u; /* the longest timeout rather than none */
        rlr = 4095u;
    }
    REG32(IWDG_KR) = IWDG_KEY_START;
    REG32(IWDG_KR) = IWDG_KEY_UNLOCK;
    REG32(IWDG_PR) = pr;
    REG32(IWDG_RLR) = rlr;
    (void)wait_clear(IWDG_SR, 3u);
    REG32(IWDG_KR) = IWDG_KEY_RELOAD;
}

void mec_hal_watchdog_kick(void)
{
    REG32(IWDG_KR) = IWDG_KEY_RELOAD;
}

// ---- faults ---------------------------------------------------------------------------------

static uint32_t cell_check(const fault_cell_t *c)
{
    const uint32_t *w = (const uint32_t *)&c->rec;
    uint32_t s = 0x9E3779B9u;
    for (uint32_t i = 0; i < sizeof c->rec / 4u; i++) {
        s = (s ^ w[i]) * 16777619u;
    }
    return s;
}

static void cell_write(uint32_t kind, uint32_t code, uint32_t pc, uint32_t lr, uint32_t addr)
{
    fault_cell.rec.kind = kind;
    fault_cell.rec.code = code;
    fault_cell.rec.pc = pc;
    fault_cell.rec.lr = lr;
    fault_cell.rec.addr = addr;
    fault_cell.magic = FAULT_MAGIC;
    fault_cell.check = cell_check(&fault_cell);
}

static void faults_boot(void)
{
    uint32_t csr = REG32(RCC_CSR);
    bool valid = fault_cell.magic == FAULT_MAGIC && fault_cell.check == cell_check(&fault_cell);
    uint32_t boots = 0u;
    memset(&fault_prev, 0, sizeof fault_prev);
    if ((csr & RCC_CSR_PORRSTF) == 0u && valid) {
        fault_prev = fault_cell.rec;
        boots = fault_cell.rec.boot_count + 1u;
    }
    if ((csr & RCC_CSR_IWDGRSTF) != 0u && fault_prev.kind == MEC_HAL_FAULT_NONE) {
        fault_prev.kind = MEC_HAL_FAULT_WATCHDOG;
    }
    if ((csr & RCC_CSR_PORRSTF) != 0u && mec_board.flash == MEC_BOARD_FLASH_RAM) {
        memset(ram_flash, 0xFF, sizeof ram_flash);
    }
    REG32(RCC_CSR) = csr | RCC_CSR_RMVF;
    fault_cell.rec.boot_count = boots;
    cell_write(MEC_HAL_FAULT_NONE, 0u, 0u, 0u, 0u);
}

void mec_hal_fault_last(mec_hal_fault_record_t *rec)
{
    if (rec != NULL) {
        *rec = fault_prev;
    }
}

bool mec_hal_fault_latched(void)
{
    return fault_latch != 0u || board_status != MEC_OK;
}

static void system_reset(void)
{
    REG32(SCB_AIRCR) = SCB_AIRCR_RESET;
    for (;;) {
    }
}

void mec_hal_fault_raise(uint32_t code)
{
    mec_hal_motors_disarm();
    cell_write(MEC_HAL_FAULT_SOFTWARE, code, 0u, 0u, 0u);
    system_reset();
}

/* Called by the fault vectors of startup.c with the stacked exception frame (r0 r1 r2 r3 r12
 * lr pc xpsr). Cuts the motors first, then records and resets. */
void board_fault(const uint32_t *frame, uint32_t kind)
{
    mec_hal_motors_disarm();
    uint32_t cfsr = REG32(SCB_CFSR);
    uint32_t addr = 0u;
    if ((cfsr & SCB_CFSR_MMARVALID) != 0u) {
        addr = REG32(SCB_MMFAR);
    } else if ((cfsr & SCB_CFSR_BFARVALID) != 0u) {
        addr = REG32(SCB_BFAR);
    }
    if (kind == MEC_HAL_FAULT_SOFTWARE) {
        /* An exception without a handler: 0x1000 + its exception number (IPSR; 2 is NMI,
         * 16 + n is interrupt n). */
        uint32_t ipsr;
        __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
        cfsr = 0x1000u + (ipsr & 0x1FFu);
    }
    cell_write(kind, cfsr, frame != NULL ? frame[6] : 0u, frame != NULL ? frame[5] : 0u, addr);
    system_reset();
}

// ---- board start and counters ----------------------------------------------------------------

int32_t mec_hal_init(void)
{
    /* Divide-by-zero traps; MemManage, BusFault and UsageFault get their own handlers. */
    REG32(SCB_CCR) |= SCB_CCR_DIV0_TRP;
    REG32(SCB_SHCSR) |= SCB_SHCSR_ENABLES;
    faults_boot();
    board_status = mec_board_validate(&mec_board);
    if (board_status != MEC_OK) {
        /* A table that fails keeps every output unconfigured (reset state: inputs). */
        fault_latch = 1u;
        return board_status;
    }
    (void)mec_board_clocks(&mec_board, &clocks);
    int32_t st = clock_init();
    if (st != MEC_HAL_OK) {
        fault_latch = 1u;
        /* Run on the internal 16 MHz clock with every bus undivided. */
        REG32(RCC_CFGR) = 0u;
        clocks.sysclk_hz = clocks.pclk1_hz = clocks.pclk2_hz = 16000000u;
        clocks.tim_apb1_hz = clocks.tim_apb2_hz = 16000000u;
    }
    motors_init();
    encoders_init();
    serial_init();
    int32_t cst = can_init();
    tick_init();
    return st != MEC_HAL_OK ? st : cst;
}

void mec_hal_stats(mec_hal_stats_t *out)
{
    if (out != NULL) {
        out->duty_clamped = stats.duty_clamped;
        out->serial_rx_dropped = stats.serial_rx_dropped;
        out->can_rx_dropped = stats.can_rx_dropped;
        out->tick_overruns = stats.tick_overruns;
    }
}
