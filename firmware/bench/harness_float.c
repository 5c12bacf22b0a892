/*
 * harness_float.c - the float tick's benchmark image: same robot, trajectory and plant as
 * harness.c, driving ft_tick (float_tick.h). Functions called by the emulator by name:
 *   bench_setup()  controller and trajectory; returns 0 or a negative status
 *   bench_plant()  advances the encoders at the last tick's reference rates (not counted)
 *   bench_tick()   one period: ft_tick then ft_odometry_step; returns the active segment
 *                  index (or a negative status)
 * bench_last_flags holds the tick's flags (the values of enum mec_ctl_flags);
 * bench_float_output() gives the last tick's outputs (for a host build of this file, which
 * tests/cross/test_arm_float_tick.py compares with the ARM images).
 */
#include <stdint.h>

#include "bench_inputs.h"
#include "bench_plant.h"
#include "float_tick.h"

static const mec_robot_params_t bench_params = BENCH_ROBOT_PARAMS_INIT;
static const mec_traj_point_t bench_start_wire = BENCH_TRAJ_START_INIT;
static const mec_traj_segment_t bench_segs_wire[BENCH_TRAJ_SEGMENTS] = BENCH_TRAJ_SEGMENTS_INIT;

static ft_segment_t bench_segs[BENCH_TRAJ_SEGMENTS];
static ft_ctl_t bench_ctl;
static ft_output_t bench_out;
static bench_plant_t bench_plant_state;

uint32_t bench_last_flags;
BENCH_CONST const uint32_t bench_controller_bytes = sizeof(ft_ctl_t);

BENCH_API int32_t bench_setup(void)
{
    if (ft_setup(&bench_ctl, &bench_params) != 0) {
        return -1;
    }
    ft_state_t start;
    ft_state_from_wire(&start, &bench_start_wire);
    ft_segments_from_wire(bench_segs, bench_segs_wire, BENCH_TRAJ_SEGMENTS);
    ft_traj_load(&bench_ctl.traj, &start, bench_segs, BENCH_TRAJ_SEGMENTS);
    bench_plant_init(&bench_plant_state);
    for (uint32_t i = 0u; i < 4u; i++) {
        bench_ctl.enc_last[i] = bench_plant_state.counts[i];
        bench_out.rate_ref[i] = 0.0f;
    }
    return 0;
}

BENCH_API int32_t bench_plant(void)
{
    int32_t rate_q16[4];
    for (uint32_t i = 0u; i < 4u; i++) {
        rate_q16[i] = (int32_t)(bench_out.rate_ref[i] * 65536.0f);
    }
    bench_plant_step(&bench_plant_state, rate_q16);
    return 0;
}

BENCH_API const ft_output_t *bench_float_output(void) { return &bench_out; }

BENCH_API int32_t bench_tick(void)
{
    ft_tick(&bench_ctl, bench_plant_state.counts, &bench_out);
    ft_odometry_step(&bench_ctl, &bench_out);
    bench_last_flags = bench_out.flags;
    return (int32_t)bench_ctl.traj.index;
}
