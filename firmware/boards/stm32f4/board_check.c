/*
 * board_check.c - facts of the STM32F405/407 and the arithmetic from the board table to
 * register values (contracts in board.h). Portable: the host tests run this file as it is.
 */
#include "board.h"

#include <stddef.h>

#include "mecanum/mec_status.h"

// ---- chip facts (RM0090 chapters 14 .. 20, table 2) ---------------------------------------

uint32_t mec_board_timer_bits(uint8_t timer)
{
    if (timer == 2u || timer == 5u) {
        return 32u;
    }
    return (timer >= 1u && timer <= MEC_BOARD_TIMERS) ? 16u : 0u;
}

bool mec_board_timer_encoder(uint8_t timer)
{
    return timer == 1u || timer == 2u || timer == 3u || timer == 4u || timer == 5u || timer == 8u;
}

uint8_t mec_board_timer_channels(uint8_t timer)
{
    if (timer == 1u || timer == 8u || (timer >= 2u && timer <= 5u)) {
        return 4u;
    }
    if (timer == 9u || timer == 12u) {
        return 2u;
    }
    if (timer == 10u || timer == 11u || timer == 13u || timer == 14u) {
        return 1u;
    }
    return 0u;
}

bool mec_board_timer_apb2(uint8_t timer)
{
    return timer == 1u || timer == 8u || timer == 9u || timer == 10u || timer == 11u;
}

// ---- clocks -------------------------------------------------------------------------------

enum {
    HSI_HZ = 16000000u,
    SYSCLK_MAX_HZ = 168000000u,
    PCLK1_MAX_HZ = 42000000u,
    PCLK2_MAX_HZ = 84000000u
};

int32_t mec_board_clocks(const mec_board_t *b, mec_board_clocks_t *out)
{
    if (b == NULL || out == NULL) {
        return MEC_ERR_BOARD_NULL;
    }
    mec_board_clocks_t c = { 0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u };
    if (b->hse_hz == 0u || b->rcc == MEC_BOARD_RCC_ABSENT) {
        /* No PLL: every bus at the core clock (reset prescalers). */
        uint32_t f = b->hse_hz == 0u && b->rcc == MEC_BOARD_RCC_REAL ? HSI_HZ : b->sysclk_hz;
        if (f != b->sysclk_hz || f == 0u || f > SYSCLK_MAX_HZ) {
            return MEC_ERR_BOARD_CLOCK;
        }
        c.sysclk_hz = c.pclk1_hz = c.pclk2_hz = c.tim_apb1_hz = c.tim_apb2_hz = f;
    } else {
        /* RM0090 6.3.2: VCO input hse/M in 1 .. 2 MHz (2 MHz preferred: less jitter), VCO
         * output in 100 .. 432 MHz with N 50 .. 432, sysclk = VCO/P with P in {2,4,6,8}, and
         * the 48 MHz domain VCO/Q (Q 2 .. 15) at most 48 MHz. */
        if (b->hse_hz < 4000000u || b->hse_hz > 26000000u || b->sysclk_hz > SYSCLK_MAX_HZ ||
            b->sysclk_hz < 24000000u) {
            return MEC_ERR_BOARD_CLOCK;
        }
        bool found = false;
        for (uint32_t m = 2u; m <= 63u && !found; m++) {
            if (b->hse_hz % m != 0u) {
                continue;
            }
            uint32_t vin = b->hse_hz / m;
            if (vin < 1000000u || vin > 2000000u) {
                continue;
            }
            for (uint32_t p = 2u; p <= 8u && !found; p += 2u) {
                uint64_t vco = (uint64_t)b->sysclk_hz * p;
                if (vco % vin != 0u) {
                    continue;
                }
                uint64_t n = vco / vin;
                if (n < 50u || n > 432u || vco < 100000000u || vco > 432000000u) {
                    continue;
                }
                uint32_t q = (uint32_t)((vco + 47999999u) / 48000000u);
                if (q < 2u) {
                    q = 2u;
                }
                if (q > 15u) {
                    continue;
                }
                c.pll_m = m;
                c.pll_n = (uint32_t)n;
                c.pll_p = p;
                c.pll_q = q;
                found = true;
            }
        }
        if (!found) {
            return MEC_ERR_BOARD_CLOCK;
        }
        c.sysclk_hz = b->sysclk_hz;
        c.pclk1_hz = b->sysclk_hz / 4u;
        c.pclk2_hz = b->sysclk_hz / 2u;
        c.tim_apb1_hz = 2u * c.pclk1_hz;
        c.tim_apb2_hz = 2u * c.pclk2_hz;
    }
    if (c.pclk1_hz > PCLK1_MAX_HZ && b->rcc == MEC_BOARD_RCC_REAL) {
        return MEC_ERR_BOARD_CLOCK;
    }
    /* RM0090 table 10 at 2.7 .. 3.6 V: one wait state per started 30 MHz above the first. */
    c.flash_wait_states = (c.sysclk_hz - 1u) / 30000000u;
    if (b->timer_clk_override_hz != 0u) {
        c.tim_apb1_hz = c.tim_apb2_hz = b->timer_clk_override_hz;
    }
    *out = c;
    return MEC_OK;
}

uint32_t mec_board_timer_clk_hz(const mec_board_t *b, const mec_board_clocks_t *c, uint8_t timer)
{
    (void)b;
    return mec_board_timer_apb2(timer) ? c->tim_apb2_hz : c->tim_apb1_hz;
}

// ---- CAN bit timing (RM0090 32.7.7) ---------------------------------------------------------

int32_t mec_board_can_timing(uint32_t pclk1_hz, uint32_t bitrate, mec_board_can_timing_t *out)
{
    if (out == NULL) {
        return MEC_ERR_BOARD_NULL;
    }
    if (bitrate == 0u || pclk1_hz == 0u) {
        return MEC_ERR_BOARD_CAN;
    }
    bool found = false;
    uint32_t best_err = 0u;
    mec_board_can_timing_t best = { 0u, 0u, 0u, 0u };
    for (uint32_t nq = 25u; nq >= 8u; nq--) {
        uint64_t per_bit = (uint64_t)bitrate * nq;
        if ((uint64_t)pclk1_hz % per_bit != 0u) {
            continue;
        }
        uint64_t brp = (uint64_t)pclk1_hz / per_bit;
        if (brp < 1u || brp > 1024u) {
            continue;
        }
        for (uint32_t ts2 = 1u; ts2 <= 8u; ts2++) {
            uint32_t ts1 = nq - 1u - ts2;
            if (ts1 < 1u || ts1 > 16u || ts2 > ts1) {
                continue;
            }
            uint32_t sp = (1000u * (1u + ts1) + nq / 2u) / nq;
            uint32_t err = sp > 875u ? sp - 875u : 875u - sp;
            if (!found || err < best_err) {
                found = true;
                best_err = err;
                best.brp = (uint32_t)brp;
                best.ts1 = ts1;
                best.ts2 = ts2;
                best.sample_permille = sp;
            }
        }
    }
    if (!found) {
        return MEC_ERR_BOARD_CAN;
    }
    *out = best;
    return MEC_OK;
}

// ---- watchdog (RM0090 19.3: LSI / (4 << PR), 12-bit reload) ------------------------------

int32_t mec_board_watchdog(uint32_t timeout_ms, uint32_t *pr, uint32_t *rlr)
{
    if (pr == NULL || rlr == NULL) {
        return MEC_ERR_BOARD_NULL;
    }
    if (timeout_ms < 10u || timeout_ms > 30000u) {
        return MEC_ERR_BOARD_WATCHDOG;
    }
    for (uint32_t p = 0u; p <= 6u; p++) {
        uint32_t div = 4u << p;
        uint64_t ticks = (uint64_t)timeout_ms * 32000u / (1000u * (uint64_t)div);
        if (ticks >= 1u && ticks <= 4096u) {
            *pr = p;
            *rlr = (uint32_t)ticks - 1u;
            return MEC_OK;
        }
    }
    return MEC_ERR_BOARD_WATCHDOG;
}

// ---- PWM and encoders ---------------------------------------------------------------------

uint32_t mec_board_duty_compare(int32_t duty_q16, uint32_t period_ticks)
{
    uint32_t mag = duty_q16 < 0 ? (uint32_t)0 - (uint32_t)duty_q16 : (uint32_t)duty_q16;
    if (mag >= (uint32_t)MEC_HAL_DUTY_FULL) {
        return period_ticks;
    }
    return (uint32_t)(((uint64_t)mag * period_ticks + 32768u) >> 16);
}

uint32_t mec_board_encoder_bits(const mec_board_t *b)
{
    if (b->plant_link != 0u) {
        return b->plant_encoder_bits == 16u ? 16u : 32u;
    }
    uint32_t bits = 32u;
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        uint32_t w = mec_board_timer_bits(b->encoders[i].timer);
        if (b->encoders[i].timer != 0u && w < bits) {
            bits = w;
        }
    }
    return bits;
}

uint32_t mec_board_encoder_mask(const mec_board_t *b)
{
    return mec_board_encoder_bits(b) == 16u ? 0xFFFFu : 0xFFFFFFFFu;
}

// ---- validation ---------------------------------------------------------------------------

typedef struct used {
    uint16_t pins[MEC_BOARD_PORTS];  /* one bit per pin */
    uint16_t timers;                 /* one bit per timer, for exclusive uses */
} used_t;

static int32_t take_pin(used_t *u, const mec_board_pin_t *p, bool required)
{
    if (p->port == MEC_BOARD_PORT_NONE) {
        return required ? MEC_ERR_BOARD_PIN : MEC_OK;
    }
    if (p->port >= MEC_BOARD_PORTS || p->pin > 15u || p->af > 15u) {
        return MEC_ERR_BOARD_PIN;
    }
    uint16_t bit = (uint16_t)(1u << p->pin);
    if ((u->pins[p->port] & bit) != 0u) {
        return MEC_ERR_BOARD_CONFLICT;
    }
    u->pins[p->port] = (uint16_t)(u->pins[p->port] | bit);
    return MEC_OK;
}

static int32_t take_timer(used_t *u, uint8_t t)
{
    uint16_t bit = (uint16_t)(1u << t);
    if ((u->timers & bit) != 0u) {
        return MEC_ERR_BOARD_CONFLICT;
    }
    u->timers = (uint16_t)(u->timers | bit);
    return MEC_OK;
}

/* PWM channels: several channels may share a timer (that is the point), but a timer used
 * for PWM may not also count an encoder or the tick, and a channel is used once. */
static int32_t check_pwm(const mec_board_pwm_t *p, uint16_t *pwm_timers, uint8_t chans[MEC_BOARD_TIMERS + 1])
{
    if (p->timer < 1u || p->timer > MEC_BOARD_TIMERS || p->channel < 1u ||
        p->channel > mec_board_timer_channels(p->timer)) {
        return MEC_ERR_BOARD_TIMER;
    }
    uint8_t bit = (uint8_t)(1u << (p->channel - 1u));
    if ((chans[p->timer] & bit) != 0u) {
        return MEC_ERR_BOARD_CONFLICT;
    }
    chans[p->timer] = (uint8_t)(chans[p->timer] | bit);
    *pwm_timers = (uint16_t)(*pwm_timers | (1u << p->timer));
    return MEC_OK;
}

#define TRY(expr)                                                                                  \
    do {                                                                                           \
        int32_t st_ = (expr);                                                                      \
        if (st_ != MEC_OK) {                                                                       \
            return st_;                                                                            \
        }                                                                                          \
    } while (0)

int32_t mec_board_validate(const mec_board_t *b)
{
    if (b == NULL) {
        return MEC_ERR_BOARD_NULL;
    }
    mec_board_clocks_t c;
    TRY(mec_board_clocks(b, &c));
    used_t u = { { 0u }, 0u };

    /* tick: a whole number of microseconds, from a timer whose update interrupt is wired */
    if (b->tick_timer < 2u || b->tick_timer > 7u) {
        return MEC_ERR_BOARD_TIMER;
    }
    if (b->tick_hz < 100u || b->tick_hz > 20000u || 1000000u % b->tick_hz != 0u ||
        mec_board_timer_clk_hz(b, &c, b->tick_timer) % 1000000u != 0u) {
        return MEC_ERR_BOARD_TICK;
    }
    TRY(take_timer(&u, b->tick_timer));

    if (b->plant_link != 0u) {
        /* The plant serves motors and encoders: hardware for them as well would be two
         * sources for the same counter. */
        if (b->plant_link != 1u || (b->plant_encoder_bits != 16u && b->plant_encoder_bits != 32u)) {
            return MEC_ERR_BOARD_PLANT;
        }
        for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
            if (b->encoders[i].timer != 0u || b->motors[i].drive != MEC_BOARD_DRIVE_NONE) {
                return MEC_ERR_BOARD_PLANT;
            }
        }
    }
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_encoder_t *e = &b->encoders[i];
        if (e->timer == 0u) {
            continue;
        }
        if (!mec_board_timer_encoder(e->timer) || e->filter > 15u) {
            return MEC_ERR_BOARD_TIMER;
        }
        TRY(take_timer(&u, e->timer));
        TRY(take_pin(&u, &e->a, true));
        TRY(take_pin(&u, &e->b, true));
    }

    uint16_t pwm_timers = 0u;
    uint8_t chans[MEC_BOARD_TIMERS + 1] = { 0u };
    for (uint32_t i = 0; i < MEC_HAL_MOTORS; i++) {
        const mec_board_motor_t *m = &b->motors[i];
        switch ((enum mec_board_drive)m->drive) {
        case MEC_BOARD_DRIVE_NONE:
            break;
        case MEC_BOARD_DRIVE_PWM_DIR:
            TRY(check_pwm(&m->pwm_a, &pwm_timers, chans));
            TRY(take_pin(&u, &m->pwm_a.pin, true));
            if (m->dir.port == MEC_BOARD_PORT_NONE) {
                return MEC_ERR_BOARD_DRIVE;
            }
            TRY(take_pin(&u, &m->dir, true));
            break;
        case MEC_BOARD_DRIVE_PWM_PWM:
            TRY(check_pwm(&m->pwm_a, &pwm_timers, chans));
            if (m->pwm_b.timer == 0u) {
                return MEC_ERR_BOARD_DRIVE;
            }
            TRY(check_pwm(&m->pwm_b, &pwm_timers, chans));
            TRY(take_pin(&u, &m->pwm_a.pin, true));
            TRY(take_pin(&u, &m->pwm_b.pin, true));
            break;
        default:
            return MEC_ERR_BOARD_DRIVE;
        }
    }
    if ((pwm_timers & u.timers) != 0u) {
        return MEC_ERR_BOARD_CONFLICT;
    }
    for (uint8_t t = 1u; t <= MEC_BOARD_TIMERS; t++) {
        if ((pwm_timers & (1u << t)) == 0u) {
            continue;
        }
        uint32_t clk = mec_board_timer_clk_hz(b, &c, t);
        if (b->pwm_hz == 0u) {
            return MEC_ERR_BOARD_PWM;
        }
        uint32_t period = clk / b->pwm_hz;
        if (period < 256u || (mec_board_timer_bits(t) == 16u && period > 65536u)) {
            return MEC_ERR_BOARD_PWM;
        }
    }
    TRY(take_pin(&u, &b->bridge_enable, false));

    /* USART: oversampling by 16, BRR = pclk / baud, error at most 2 % */
    uint32_t pclk;
    if (b->usart == 1u || b->usart == 6u) {
        pclk = c.pclk2_hz;
    } else if (b->usart == 2u || b->usart == 3u) {
        pclk = c.pclk1_hz;
    } else {
        return MEC_ERR_BOARD_USART;
    }
    if (b->baud == 0u || pclk / b->baud < 16u || (b->usart_dma != 0u && b->usart != 1u)) {
        return MEC_ERR_BOARD_USART;
    }
    uint32_t brr = (pclk + b->baud / 2u) / b->baud;
    uint64_t actual = (uint64_t)pclk * 1000u / brr;
    uint64_t want = (uint64_t)b->baud * 1000u;
    uint64_t err = actual > want ? actual - want : want - actual;
    if (err * 50u > want) {
        return MEC_ERR_BOARD_USART;
    }
    TRY(take_pin(&u, &b->usart_tx, true));
    TRY(take_pin(&u, &b->usart_rx, true));

    if (b->can_present != 0u) {
        mec_board_can_timing_t t;
        if (b->can_node_id == 0u || b->can_node_id > 127u) {
            return MEC_ERR_BOARD_CAN;
        }
        TRY(mec_board_can_timing(c.pclk1_hz, b->can_bitrate, &t));
        TRY(take_pin(&u, &b->can_tx, true));
        TRY(take_pin(&u, &b->can_rx, true));
    }

    if (b->flash == MEC_BOARD_FLASH_SECTORS) {
        /* The linker script keeps sectors 1 and 2 (16 KiB each) out of the image. */
        if (b->flash_sector[0] == b->flash_sector[1] || b->flash_sector[0] < 1u || b->flash_sector[0] > 2u ||
            b->flash_sector[1] < 1u || b->flash_sector[1] > 2u) {
            return MEC_ERR_BOARD_FLASH;
        }
    } else if (b->flash == MEC_BOARD_FLASH_RAM) {
        if (b->ram_flash_bytes < 64u || b->ram_flash_bytes > MEC_BOARD_RAM_FLASH_MAX || b->ram_flash_bytes % 4u != 0u) {
            return MEC_ERR_BOARD_FLASH;
        }
    } else {
        return MEC_ERR_BOARD_FLASH;
    }

    uint32_t pr = 0u;
    uint32_t rlr = 0u;
    TRY(mec_board_watchdog(b->watchdog_ms, &pr, &rlr));
    /* A 16 KiB erase takes up to 500 ms; the LSI may run up to 47 kHz (datasheet), i.e. the
     * timeout may be 32/47 of nominal: it must still cover an erase. */
    if ((uint64_t)b->watchdog_ms * 32u < 500u * 47u) {
        return MEC_ERR_BOARD_WATCHDOG;
    }
    return MEC_OK;
}
