/* bench_plant.c - encoder stand-in of the benchmark images (contract in bench_plant.h). */
#include "bench_plant.h"

#include "bench_inputs.h"

/* The linker script's entry symbol: the images are never reset, so it only anchors the link. */
BENCH_API uint32_t bench_entry(void) { return 0u; }

void bench_plant_init(bench_plant_t *plant)
{
    for (uint32_t i = 0u; i < 4u; i++) {
        plant->counts[i] = 0x7FFFFF00u + 1000u * i; /* near the 32-bit wrap: it happens early */
        plant->frac_q16[i] = 0;
    }
}

void bench_plant_step(bench_plant_t *plant, const int32_t rate_q16[4])
{
    for (uint32_t i = 0u; i < 4u; i++) {
        int64_t rate = rate_q16[i];
        if (i == 0u) {
            rate = (rate * BENCH_SLOW_WHEEL_Q16) / 65536;
        }
        plant->frac_q16[i] += (rate * (int64_t)BENCH_COUNTS_PER_RATE_Q24) / 16777216;
        const int64_t whole = plant->frac_q16[i] / 65536;
        plant->frac_q16[i] -= whole * 65536;
        plant->counts[i] += (uint32_t)(int32_t)whole;
    }
}
