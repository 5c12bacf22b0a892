/*
 * harness.c - the fixed-point core's benchmark image: the kit robot profile's parameters
 * (generated bench_inputs.h), a trajectory of quintic segments far from the origin and the
 * encoder stand-in of bench_plant.h, driving mec_control_tick and mec_control_odometry.
 * Functions called by the emulator by name:
 *   bench_setup()  mec_control_init + mec_control_start; returns 0 or the core's status
 *   bench_plant()  advances the encoders at the last tick's reference rates (not counted)
 *   bench_tick()   one period: mec_control_tick then mec_control_odometry (each counted on
 *                  its own); returns the active segment index, or the first error status
 *   bench_snapshot()  one mec_control_snapshot of the last tick (telemetry; counted apart from
 *                  the tick); returns its status
 * bench_last_flags holds the tick's flags (enum mec_ctl_flags); bench_controller_bytes is
 * sizeof(mec_ctl_t).
 */
#include <stdint.h>

#include "bench_inputs.h"
#include "bench_plant.h"
#include "mecanum/mec.h"

static const mec_robot_params_t bench_params = BENCH_ROBOT_PARAMS_INIT;
static const mec_traj_point_t bench_start = BENCH_TRAJ_START_INIT;
static const mec_traj_segment_t bench_segs[BENCH_TRAJ_SEGMENTS] = BENCH_TRAJ_SEGMENTS_INIT;

static mec_ctl_t bench_ctl;
static mec_ctl_input_t bench_in;
static mec_ctl_output_t bench_out;
static mec_ctl_snapshot_t bench_snap;
static bench_plant_t bench_plant_state;

uint32_t bench_last_flags;
BENCH_CONST const uint32_t bench_controller_bytes = sizeof(mec_ctl_t);

BENCH_API int32_t bench_setup(void)
{
    mec_pose_t pose;
    uint32_t bad = 0u;
    bench_plant_init(&bench_plant_state);
    /* The pose starts where the trajectory starts: um to Q31.32 m, urad to a binary angle. */
    pose.x_q32_m = (int64_t)bench_start.x_um * 4294967296LL / 1000000;
    pose.y_q32_m = (int64_t)bench_start.y_um * 4294967296LL / 1000000;
    pose.heading = (mec_bangle64_t)mec_bangle_from_rad_q29(
                       (int32_t)((int64_t)bench_start.psi_urad * 536870912LL / 1000000))
                   << 32;
    mec_status_t st = mec_control_init(&bench_ctl, &bench_params, &pose, bench_plant_state.counts);
    if (st != MEC_OK) {
        return st;
    }
    st = mec_control_start(&bench_ctl, &bench_start, bench_segs, BENCH_TRAJ_SEGMENTS, &bad);
    for (uint32_t i = 0u; i < 4u; i++) {
        bench_out.rate_ref_q16[i] = 0;
    }
    return st;
}

BENCH_API int32_t bench_plant(void)
{
    bench_plant_step(&bench_plant_state, bench_out.rate_ref_q16);
    for (uint32_t i = 0u; i < 4u; i++) {
        bench_in.enc_counts[i] = bench_plant_state.counts[i];
    }
    return 0;
}

BENCH_API int32_t bench_tick(void)
{
    const mec_status_t st = mec_control_tick(&bench_ctl, &bench_in, &bench_out);
    const mec_status_t ost = mec_control_odometry(&bench_ctl, &bench_in, &bench_out);
    bench_last_flags = bench_out.flags;
    return st != MEC_OK ? st : ost != MEC_OK ? ost : (int32_t)bench_ctl.traj.index;
}

BENCH_API int32_t bench_snapshot(void)
{
    return mec_control_snapshot(&bench_ctl, &bench_snap);
}
