/*
 * runner_selftest.c - small functions with instruction counts that can be read off their
 * disassembly, used to check the unicorn runner itself (tests/cross/test_arm_runner.py).
 * Not part of any product image.
 */
#include <stdint.h>

#define BENCH_API __attribute__((section(".text.bench_api"), noinline, used))

uint32_t selftest_data_word = 0x12345678u;
uint32_t selftest_bss_word;

BENCH_API uint32_t bench_entry(void) { return 0u; }

/* Straight-line code: every instruction of its disassembly executes exactly once. */
BENCH_API uint32_t selftest_straight(uint32_t a, uint32_t b, uint32_t c, uint32_t d)
{
    return ((a * b) ^ (c + (d << 3))) - (a >> 5);
}

/* A counted loop: each extra iteration costs exactly the loop body of the disassembly. */
BENCH_API uint32_t selftest_loop(uint32_t n)
{
    uint32_t s = 0u;
    for (uint32_t i = 0u; i < n; i++) {
        s += i * i + (s >> 3);
    }
    return s;
}

/* Six arguments: the last two travel on the stack (AAPCS). */
BENCH_API uint32_t selftest_six(uint32_t a, uint32_t b, uint32_t c, uint32_t d, uint32_t e,
                                uint32_t f)
{
    return a + 2u * b + 3u * c + 4u * d + 5u * e + 6u * f;
}

/* Writes n words of a pattern to dst and bumps the .bss word. */
BENCH_API void selftest_fill(uint32_t *dst, uint32_t n)
{
    for (uint32_t i = 0u; i < n; i++) {
        dst[i] = 0xA5A50000u + i;
    }
    selftest_bss_word += n;
}

BENCH_API uint32_t selftest_load(const volatile uint32_t *src) { return *src; }

BENCH_API void selftest_spin(volatile uint32_t *flag)
{
    while (*flag == 0u) {
    }
}

BENCH_API void selftest_trap(void) { __builtin_trap(); }

__attribute__((noinline)) uint32_t selftest_inner(uint32_t x) { return x * 3u + 1u; }

BENCH_API uint32_t selftest_outer(uint32_t x)
{
    return selftest_inner(x) + selftest_inner(x + 1u);
}

#if defined(__ARM_ARCH_7M__) || defined(__ARM_ARCH_7EM__)
/* An ARMv7-M instruction (hardware divide): undefined on ARMv6-M. */
BENCH_API int32_t selftest_divide(int32_t a, int32_t b) { return a / b; }
#endif

#if defined(__ARM_FP)
/* Single-precision FPU arithmetic (hard-float ABI is not used: argument in r0). */
BENCH_API uint32_t selftest_fpu(uint32_t n)
{
    float x = 1.5f;
    for (uint32_t i = 0u; i < n; i++) {
        x = x * 1.25f + 0.5f;
    }
    return (uint32_t)x;
}
#endif
