/*
 * test_board.c - the board table of one STM32F4 variant (BOARD_UNDER_TEST, linked from
 * firmware/boards/stm32f4/board_<variant>.c) and the arithmetic that turns it into register
 * values (board_check.c): validation and its refusals, PLL, CAN bit timing, watchdog, PWM
 * compare values, and the encoder counter width at the boundary between board and core.
 *
 * The checks recompute each result from the reference manual's formulas (RM0090 6.3.2 PLL,
 * 32.7.7 CAN bit timing, 19.3 IWDG) rather than compare with typed-in register values.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "board.h"
#include "mecanum/mec_odometry.h"
#include "mecanum/mec_params.h"
#include "mecanum/mec_status.h"

#ifndef BOARD_UNDER_TEST
#error "BOARD_UNDER_TEST names the variant (robot, qemu)"
#endif

static int is_robot(void)
{
    return strcmp(BOARD_UNDER_TEST, "robot") == 0;
}

// ---- the table as linked ----------------------------------------------------------------------

static void test_table_is_valid(void **state)
{
    (void)state;
    assert_int_equal(mec_board_validate(&mec_board), MEC_OK);
    assert_int_equal(mec_board.board_id, is_robot() ? MEC_BOARD_ID_ROBOT : MEC_BOARD_ID_QEMU);
    assert_int_equal(mec_board_validate(NULL), MEC_ERR_BOARD_NULL);
}

static void test_clocks_follow_the_formulas(void **state)
{
    (void)state;
    mec_board_clocks_t c;
    assert_int_equal(mec_board_clocks(&mec_board, &c), MEC_OK);
    assert_int_equal(c.sysclk_hz, mec_board.sysclk_hz);
    if (mec_board.rcc == MEC_BOARD_RCC_REAL && mec_board.hse_hz != 0u) {
        uint64_t vin = mec_board.hse_hz / c.pll_m;
        assert_int_equal((uint64_t)mec_board.hse_hz % c.pll_m, 0);
        assert_in_range(vin, 1000000u, 2000000u);
        uint64_t vco = vin * c.pll_n;
        assert_in_range(vco, 100000000u, 432000000u);
        assert_int_equal(vco / c.pll_p, mec_board.sysclk_hz);
        assert_int_equal(vco % c.pll_p, 0);
        assert_true(vco / c.pll_q <= 48000000u);
        assert_true(c.pclk1_hz <= 42000000u && c.pclk2_hz <= 84000000u);
        assert_int_equal(c.tim_apb1_hz, 2u * c.pclk1_hz);
        /* RM0090 table 10: the wait states cover the clock in 30 MHz steps. */
        assert_true((c.flash_wait_states + 1u) * 30000000u >= c.sysclk_hz);
        assert_true(c.flash_wait_states * 30000000u < c.sysclk_hz);
    } else {
        assert_int_equal(c.pll_m, 0);
        assert_int_equal(c.tim_apb1_hz, mec_board.timer_clk_override_hz);
    }
}

static void check_pll(uint32_t hse, uint32_t sys, int32_t expect)
{
    mec_board_t b = mec_board;
    b.rcc = MEC_BOARD_RCC_REAL;
    b.timer_clk_override_hz = 0u;
    b.hse_hz = hse;
    b.sysclk_hz = sys;
    mec_board_clocks_t c;
    assert_int_equal(mec_board_clocks(&b, &c), expect);
    if (expect == MEC_OK && hse != 0u) {
        uint64_t vco = (uint64_t)hse / c.pll_m * c.pll_n;
        assert_int_equal(vco / c.pll_p, sys);
        assert_int_equal(vco % c.pll_p, 0);
    }
}

static void test_pll_search(void **state)
{
    (void)state;
    check_pll(8000000u, 168000000u, MEC_OK);
    check_pll(25000000u, 168000000u, MEC_OK);
    check_pll(12000000u, 120000000u, MEC_OK);
    check_pll(8000000u, 100000000u, MEC_OK);
    check_pll(0u, 16000000u, MEC_OK);                  /* internal oscillator, no PLL */
    check_pll(0u, 168000000u, MEC_ERR_BOARD_CLOCK);    /* no PLL: the internal 16 MHz only */
    check_pll(8000000u, 180000000u, MEC_ERR_BOARD_CLOCK);
    check_pll(8000000u, 167999999u, MEC_ERR_BOARD_CLOCK);
    check_pll(3000000u, 168000000u, MEC_ERR_BOARD_CLOCK);
    assert_int_equal(mec_board_clocks(NULL, NULL), MEC_ERR_BOARD_NULL);
}

static void check_can(uint32_t pclk, uint32_t rate)
{
    mec_board_can_timing_t t;
    assert_int_equal(mec_board_can_timing(pclk, rate, &t), MEC_OK);
    uint32_t nq = 1u + t.ts1 + t.ts2;
    assert_int_equal((uint64_t)t.brp * nq * rate, pclk);
    assert_in_range(t.ts1, 1, 16);
    assert_in_range(t.ts2, 1, 8);
    assert_in_range(nq, 8, 25);
    assert_in_range(t.sample_permille, 750, 900);
    assert_int_equal(t.sample_permille, (1000u * (1u + t.ts1) + nq / 2u) / nq);
}

static void test_can_timing(void **state)
{
    (void)state;
    mec_board_clocks_t c;
    assert_int_equal(mec_board_clocks(&mec_board, &c), MEC_OK);
    check_can(c.pclk1_hz, 1000000u);
    check_can(42000000u, 1000000u);
    check_can(42000000u, 500000u);
    check_can(42000000u, 250000u);
    check_can(16000000u, 1000000u);
    mec_board_can_timing_t t;
    assert_int_equal(mec_board_can_timing(42000000u, 1100000u, &t), MEC_ERR_BOARD_CAN);
    assert_int_equal(mec_board_can_timing(42000000u, 0u, &t), MEC_ERR_BOARD_CAN);
    assert_int_equal(mec_board_can_timing(42000000u, 1000000u, NULL), MEC_ERR_BOARD_NULL);
}

static void test_watchdog(void **state)
{
    (void)state;
    const uint32_t ms[] = { 10u, 100u, 1500u, 8000u, 30000u, mec_board.watchdog_ms };
    for (size_t i = 0; i < sizeof ms / sizeof ms[0]; i++) {
        uint32_t pr = 99u;
        uint32_t rlr = 99999u;
        assert_int_equal(mec_board_watchdog(ms[i], &pr, &rlr), MEC_OK);
        assert_true(pr <= 6u && rlr <= 4095u);
        /* timeout = (4 << PR) (RLR + 1) / 32 kHz, within one watchdog tick below the ask */
        uint64_t got_us = (uint64_t)(4u << pr) * (rlr + 1u) * 1000000u / 32000u;
        uint64_t tick_us = (uint64_t)(4u << pr) * 1000000u / 32000u;
        assert_true(got_us <= (uint64_t)ms[i] * 1000u);
        assert_true(got_us + tick_us > (uint64_t)ms[i] * 1000u);
    }
    uint32_t pr, rlr;
    assert_int_equal(mec_board_watchdog(5u, &pr, &rlr), MEC_ERR_BOARD_WATCHDOG);
    assert_int_equal(mec_board_watchdog(30001u, &pr, &rlr), MEC_ERR_BOARD_WATCHDOG);
    assert_int_equal(mec_board_watchdog(100u, NULL, &rlr), MEC_ERR_BOARD_NULL);
}

static void test_duty_compare(void **state)
{
    (void)state;
    const uint32_t period = 8400u;
    assert_int_equal(mec_board_duty_compare(0, period), 0);
    assert_int_equal(mec_board_duty_compare(MEC_HAL_DUTY_FULL, period), period);
    assert_int_equal(mec_board_duty_compare(-MEC_HAL_DUTY_FULL, period), period);
    assert_int_equal(mec_board_duty_compare(MEC_HAL_DUTY_FULL / 2, period), period / 2u);
    assert_int_equal(mec_board_duty_compare(-MEC_HAL_DUTY_FULL / 4, period), period / 4u);
    assert_int_equal(mec_board_duty_compare(INT32_MAX, period), period);
    assert_int_equal(mec_board_duty_compare(INT32_MIN, period), period);
    /* Monotonic and never above the period over the whole range. */
    uint32_t prev = 0u;
    for (int32_t d = 0; d <= MEC_HAL_DUTY_FULL; d += 7) {
        uint32_t c = mec_board_duty_compare(d, period);
        assert_true(c >= prev && c <= period);
        assert_int_equal(c, mec_board_duty_compare(-d, period));
        prev = c;
    }
}

// ---- encoder width at the board boundary --------------------------------------------------------

/* A 32-bit counter masked to the board's common width, and a true 16-bit counter, fed the same
 * motion through the core's odometry, give bit-identical poses; so does the unmasked 32-bit
 * counter with a 32-bit odometry. The motion crosses 0xFFFF -> 0x10000 and 0xFFFFFFFF -> 0 in
 * both directions. */
static void test_encoder_wrap_at_the_boundary(void **state)
{
    (void)state;
    mec_board_t b = mec_board;
    if (!is_robot()) {
        /* the plant link serves the robot's width */
        assert_int_equal(mec_board_encoder_bits(&b), 16u);
        b.plant_link = 0u;
        assert_int_equal(mec_board_encoder_bits(&b), 32u); /* no encoders: no constraint */
        b.encoders[0].timer = 3u;
    }
    /* the robot mixes TIM2/TIM5 (32-bit) with TIM3/TIM4 (16-bit) */
    assert_int_equal(mec_board_encoder_bits(&b), 16u);
    uint32_t mask = mec_board_encoder_mask(&b);
    assert_int_equal(mask, 0xFFFFu);

    mec_robot_params_t p16, p32;
    mec_param_defaults(&p16);
    p16.encoder_bits = 16;
    p32 = p16;
    p32.encoder_bits = 32;
    static mec_geom_t g16, g32;
    assert_int_equal(mec_geom_compute(&p16, &g16), MEC_OK);
    assert_int_equal(mec_geom_compute(&p32, &g32), MEC_OK);
    static mec_odom_t masked, native16, native32;
    assert_int_equal(mec_odom_configure(&masked, &p16, &g16), MEC_OK);
    assert_int_equal(mec_odom_configure(&native16, &p16, &g16), MEC_OK);
    assert_int_equal(mec_odom_configure(&native32, &p32, &g32), MEC_OK);

    const int64_t start[MEC_WHEELS] = { 0xFFFF0000LL, 0xFFF0LL, -40000LL, 0x7FFFFF00LL };
    const int32_t step[MEC_WHEELS] = { 997, 1201, -1303, 1409 };
    int64_t pos[MEC_WHEELS];
    uint32_t c_masked[MEC_WHEELS], c16[MEC_WHEELS], c32[MEC_WHEELS];
    const mec_pose_t zero = { 0, 0, 0 };
    for (int w = 0; w < MEC_WHEELS; w++) {
        pos[w] = start[w];
        c32[w] = (uint32_t)(uint64_t)pos[w];
        c_masked[w] = c32[w] & mask;
        c16[w] = (uint32_t)(uint16_t)(uint64_t)pos[w];
    }
    assert_int_equal(mec_odom_reset(&masked, &zero, c_masked), MEC_OK);
    assert_int_equal(mec_odom_reset(&native16, &zero, c16), MEC_OK);
    assert_int_equal(mec_odom_reset(&native32, &zero, c32), MEC_OK);
    for (int k = 0; k < 300; k++) {
        int dir = k < 150 ? 1 : -1;
        for (int w = 0; w < MEC_WHEELS; w++) {
            pos[w] += dir * step[w];
            c32[w] = (uint32_t)(uint64_t)pos[w];
            c_masked[w] = c32[w] & mask;
            c16[w] = (uint32_t)(uint16_t)(uint64_t)pos[w];
        }
        assert_int_equal(mec_odom_update(&masked, c_masked), MEC_OK);
        assert_int_equal(mec_odom_update(&native16, c16), MEC_OK);
        assert_int_equal(mec_odom_update(&native32, c32), MEC_OK);
        assert_memory_equal(&masked.pose, &native16.pose, sizeof masked.pose);
        assert_memory_equal(&masked.pose, &native32.pose, sizeof masked.pose);
        if (k == 149) { /* the robot did move (the way back returns it to the start) */
            assert_true(masked.pose.x_q32_m != 0 || masked.pose.y_q32_m != 0 || masked.pose.heading != 0);
        }
    }
    /* the walk did cross both wraps */
    assert_true(start[0] + 150 * step[0] > 0xFFFFFFFFLL);
    assert_true(start[1] + 150 * step[1] > 0xFFFFLL);
}

// ---- refusals ------------------------------------------------------------------------------------

static void expect(const mec_board_t *b, int32_t code)
{
    assert_int_equal(mec_board_validate(b), code);
}

static void test_refusals_common(void **state)
{
    (void)state;
    mec_board_t b;
    b = mec_board; b.tick_hz = 50u; expect(&b, MEC_ERR_BOARD_TICK);
    b = mec_board; b.tick_hz = 7000u; expect(&b, MEC_ERR_BOARD_TICK);   /* not a whole us */
    b = mec_board; b.tick_timer = 1u; expect(&b, MEC_ERR_BOARD_TIMER);
    b = mec_board; b.tick_timer = 9u; expect(&b, MEC_ERR_BOARD_TIMER);
    b = mec_board; b.usart = 4u; expect(&b, MEC_ERR_BOARD_USART);
    b = mec_board; b.usart = 2u; b.usart_dma = 1u; expect(&b, MEC_ERR_BOARD_USART);
    b = mec_board; b.baud = 0u; expect(&b, MEC_ERR_BOARD_USART);
    b = mec_board; b.usart_tx.port = 9u; expect(&b, MEC_ERR_BOARD_PIN);
    b = mec_board; b.usart_tx.pin = 16u; expect(&b, MEC_ERR_BOARD_PIN);
    b = mec_board; b.usart_rx = b.usart_tx; expect(&b, MEC_ERR_BOARD_CONFLICT);
    b = mec_board; b.watchdog_ms = 600u; expect(&b, MEC_ERR_BOARD_WATCHDOG); /* below an erase */
    b = mec_board; b.watchdog_ms = 0u; expect(&b, MEC_ERR_BOARD_WATCHDOG);
    b = mec_board; b.flash = 7u; expect(&b, MEC_ERR_BOARD_FLASH);
    b = mec_board; b.flash = MEC_BOARD_FLASH_SECTORS; b.flash_sector[1] = b.flash_sector[0];
    expect(&b, MEC_ERR_BOARD_FLASH);
    b = mec_board; b.flash = MEC_BOARD_FLASH_SECTORS; b.flash_sector[0] = 3u; expect(&b, MEC_ERR_BOARD_FLASH);
    b = mec_board; b.flash = MEC_BOARD_FLASH_RAM; b.ram_flash_bytes = MEC_BOARD_RAM_FLASH_MAX + 4u;
    expect(&b, MEC_ERR_BOARD_FLASH);
    b = mec_board; b.sysclk_hz = 200000000u; expect(&b, MEC_ERR_BOARD_CLOCK);
}

/* A plant link is the only source of the counters and the drive: with encoder or motor
 * hardware as well, or a width the odometry does not have, the table is refused. */
static void test_plant_link(void **state)
{
    (void)state;
    mec_board_t b = mec_board;
    if (is_robot()) {
        assert_int_equal(b.plant_link, 0u);
        b.plant_link = 1u;
        b.plant_encoder_bits = 16u;
        expect(&b, MEC_ERR_BOARD_PLANT); /* the robot has encoders and motors */
        return;
    }
    assert_int_equal(b.plant_link, 1u);
    assert_int_equal(b.plant_encoder_bits, 16u);
    assert_int_equal(mec_board_encoder_mask(&b), 0xFFFFu);
    b.plant_encoder_bits = 32u;
    assert_int_equal(mec_board_validate(&b), MEC_OK);
    assert_int_equal(mec_board_encoder_bits(&b), 32u);
    b = mec_board; b.plant_encoder_bits = 24u; expect(&b, MEC_ERR_BOARD_PLANT);
    b = mec_board; b.plant_link = 2u; expect(&b, MEC_ERR_BOARD_PLANT);
    b = mec_board; b.encoders[0].timer = 3u; b.encoders[0].a = (mec_board_pin_t){ 0u, 6u, 2u };
    b.encoders[0].b = (mec_board_pin_t){ 0u, 7u, 2u }; expect(&b, MEC_ERR_BOARD_PLANT);
    b = mec_board; b.motors[0].drive = MEC_BOARD_DRIVE_PWM_DIR; expect(&b, MEC_ERR_BOARD_PLANT);
}

static void test_refusals_robot(void **state)
{
    (void)state;
    if (!is_robot()) {
        skip();
    }
    mec_board_t b;
    b = mec_board; b.encoders[1].timer = 6u; expect(&b, MEC_ERR_BOARD_TIMER);  /* no encoder mode */
    b = mec_board; b.encoders[1].timer = b.encoders[0].timer; expect(&b, MEC_ERR_BOARD_CONFLICT);
    b = mec_board; b.encoders[0].timer = b.tick_timer == 7u ? 8u : 7u;
    expect(&b, b.tick_timer == 7u ? MEC_ERR_BOARD_CONFLICT : MEC_ERR_BOARD_TIMER); /* TIM8 drives PWM */
    b = mec_board; b.encoders[2].filter = 16u; expect(&b, MEC_ERR_BOARD_TIMER);
    b = mec_board; b.motors[1].pwm_a = b.motors[0].pwm_a; expect(&b, MEC_ERR_BOARD_CONFLICT);
    b = mec_board; b.motors[0].pwm_a.channel = 5u; expect(&b, MEC_ERR_BOARD_TIMER);
    b = mec_board; b.motors[0].pwm_a.timer = 6u; expect(&b, MEC_ERR_BOARD_TIMER);  /* basic timer */
    b = mec_board; b.motors[0].drive = 9u; expect(&b, MEC_ERR_BOARD_DRIVE);
    b = mec_board; b.motors[0].dir.port = MEC_BOARD_PORT_NONE; expect(&b, MEC_ERR_BOARD_DRIVE);
    b = mec_board; b.motors[0].drive = MEC_BOARD_DRIVE_PWM_PWM; expect(&b, MEC_ERR_BOARD_DRIVE);
    b = mec_board; b.motors[2].dir = b.encoders[0].a; expect(&b, MEC_ERR_BOARD_CONFLICT);
    b = mec_board; b.pwm_hz = 1000000u; expect(&b, MEC_ERR_BOARD_PWM);  /* under 256 steps */
    b = mec_board; b.pwm_hz = 100u; expect(&b, MEC_ERR_BOARD_PWM);      /* over 16 bits */
    b = mec_board; b.can_node_id = 0u; expect(&b, MEC_ERR_BOARD_CAN);
    b = mec_board; b.can_node_id = 128u; expect(&b, MEC_ERR_BOARD_CAN);
    b = mec_board; b.can_bitrate = 1100000u; expect(&b, MEC_ERR_BOARD_CAN);
    b = mec_board; b.can_rx = b.usart_rx; expect(&b, MEC_ERR_BOARD_CONFLICT);
    /* Two PWM inputs per bridge is a valid table too: TIM1 gives the reverse channels. */
    b = mec_board;
    for (uint8_t i = 0; i < MEC_HAL_MOTORS; i++) {
        b.motors[i].drive = MEC_BOARD_DRIVE_PWM_PWM;
        b.motors[i].pwm_b.timer = 1u;
        b.motors[i].pwm_b.channel = (uint8_t)(i + 1u);
        b.motors[i].pwm_b.pin.port = 4u; /* PE9, PE11, PE13, PE14: TIM1 CH1..4, AF1 */
        b.motors[i].pwm_b.pin.pin = (uint8_t)(i == 3u ? 14u : 9u + 2u * i);
        b.motors[i].pwm_b.pin.af = 1u;
        b.motors[i].dir.port = MEC_BOARD_PORT_NONE;
    }
    expect(&b, MEC_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_is_valid),
        cmocka_unit_test(test_clocks_follow_the_formulas),
        cmocka_unit_test(test_pll_search),
        cmocka_unit_test(test_can_timing),
        cmocka_unit_test(test_watchdog),
        cmocka_unit_test(test_duty_compare),
        cmocka_unit_test(test_encoder_wrap_at_the_boundary),
        cmocka_unit_test(test_refusals_common),
        cmocka_unit_test(test_refusals_robot),
        cmocka_unit_test(test_plant_link),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
