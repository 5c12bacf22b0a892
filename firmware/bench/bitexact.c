/*
 * bitexact.c - the image for the bit-exactness test (tests/cross/test_arm_bitexact.py), one per
 * CPU (Cortex-M0+, M3, M4).
 *
 * The image holds the whole core (linked with --whole-archive), so the test calls the core's
 * public functions by name with the same inputs as the host build and compares the outputs.
 * This file adds only what the test needs to check the struct layouts it assumes for 32-bit
 * ARM: sizeof of every public struct, as constants named bench_sizeof_<type>.
 */
#include <stdint.h>

#include "mecanum/mec.h"

#define BENCH_SIZEOF(type) \
    __attribute__((section(".rodata.bench_api"), used)) \
    const uint32_t bench_sizeof_##type = (uint32_t)sizeof(type)

__attribute__((section(".text.bench_api"), used)) uint32_t bench_entry(void) { return 0u; }

BENCH_SIZEOF(mec_robot_params_t);
BENCH_SIZEOF(mec_geom_t);
BENCH_SIZEOF(mec_body_vel_t);
BENCH_SIZEOF(mec_body_acc_t);
BENCH_SIZEOF(mec_traj_point_t);
BENCH_SIZEOF(mec_traj_segment_t);
BENCH_SIZEOF(mec_traj_ref_t);
BENCH_SIZEOF(mec_traj_coef_t);
BENCH_SIZEOF(mec_traj_t);
BENCH_SIZEOF(mec_pose_t);
BENCH_SIZEOF(mec_odom_t);
BENCH_SIZEOF(mec_ctl_input_t);
BENCH_SIZEOF(mec_ctl_output_t);
BENCH_SIZEOF(mec_ctl_t);
