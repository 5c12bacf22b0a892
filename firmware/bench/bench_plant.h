/*
 * bench_plant.h - the benchmark's stand-in for the robot: encoder counters that follow the
 * wheel rates the controller asked for on the previous tick (wheel 1 turning 2 % slow, a
 * slipping wheel). Integer only, shared by the fixed-point and the float images so that both
 * ticks see the same counts. Its cost is not part of any figure (the runner counts the tick
 * function alone).
 */
#ifndef MECANUM_BENCH_PLANT_H
#define MECANUM_BENCH_PLANT_H

#include <stdint.h>

/* Functions the emulator calls by name: kept by the linker script, never inlined. */
#define BENCH_API __attribute__((section(".text.bench_api"), noinline, used))
/* Constants the emulator reads by name. */
#define BENCH_CONST __attribute__((section(".rodata.bench_api"), used))

typedef struct bench_plant {
    uint32_t counts[4];   /* raw encoder counters, wrap at 32 bits */
    int64_t frac_q16[4];  /* counts not yet whole, Q16 */
} bench_plant_t;

void bench_plant_init(bench_plant_t *plant);

/* Advances the counters by one control period at the wheel rates rate_q16 (Q15.16 rad/s). */
void bench_plant_step(bench_plant_t *plant, const int32_t rate_q16[4]);

#endif /* MECANUM_BENCH_PLANT_H */
