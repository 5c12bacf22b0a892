/*
 * float_host_main.c - runs the float benchmark harness on the host and writes, for every
 * tick, the raw bytes of its ft_output_t to stdout (tests/cross/test_arm_float_tick.py).
 */
#include <stdint.h>
#include <stdio.h>

#include "bench_inputs.h"
#include "float_tick.h"

int32_t bench_setup(void);
int32_t bench_plant(void);
int32_t bench_tick(void);
const ft_output_t *bench_float_output(void);

int main(void)
{
    if (bench_setup() != 0) {
        return 1;
    }
    for (uint32_t k = 0u; k < BENCH_TICKS; k++) {
        (void)bench_plant();
        if (bench_tick() < 0) {
            return 2;
        }
        if (fwrite(bench_float_output(), sizeof(ft_output_t), 1u, stdout) != 1u) {
            return 3;
        }
    }
    return 0;
}
