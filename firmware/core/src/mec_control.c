/*
 * mec_control.c - the control tick (contract and stages in mec_control.h).
 *
 * Written for the per-tick budget: no division except the saturation scale, no loop longer
 * than the four wheels (the segment switch aside), every matrix precomputed in mec_geom_t.
 */
#include "mecanum/mec_control.h"

#include <stddef.h>

#include "mec_alloc_null.h"
#include "mec_ctl_dot.h"

/* mec_ctl_dot4 takes the null vector */
typedef char mec_ctl_wheels_is_4[(MEC_WHEELS == 4) ? 1 : -1];

/* ---- set-up ------------------------------------------------------------------------------- */

MEC_SETUP_FN mec_status_t mec_control_init(mec_ctl_t *ctl, const mec_robot_params_t *params, const mec_pose_t *pose,
                              const uint32_t counts[MEC_WHEELS])
{
    mec_ctl_t c = {0};
    mec_status_t st;
    if ((ctl == NULL) || (params == NULL) || (pose == NULL) || (counts == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_geom_compute(params, &c.geom);
    if (st != MEC_OK) {
        return st;
    }
    st = mec_odom_configure(&c.odom, params, &c.geom);
    if (st != MEC_OK) {
        return st;
    }
    st = mec_odom_reset(&c.odom, pose, counts);
    if (st != MEC_OK) {
        return st;
    }
    c.params = *params;
    c.mode = MEC_CTL_IDLE; /* everything else starts at zero: no trajectory, integrators clear */
    *ctl = c;
    return MEC_OK;
}

MEC_SETUP_FN mec_status_t mec_control_set_params(mec_ctl_t *ctl, const mec_robot_params_t *params)
{
    mec_geom_t g;
    mec_odom_t o;
    mec_status_t st;
    if ((ctl == NULL) || (params == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_geom_compute(params, &g);
    if (st != MEC_OK) {
        return st;
    }
    o = ctl->odom; /* configure keeps the pose and counters */
    st = mec_odom_configure(&o, params, &g);
    if (st != MEC_OK) {
        return st;
    }
    ctl->params = *params;
    ctl->geom = g;
    ctl->odom = o;
    ctl->last_tick = 0; /* a snapshot would use the new geometry: none until the next tick */
    return MEC_OK;
}

MEC_SETUP_FN mec_status_t mec_control_start(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                               uint32_t count, uint32_t *bad_index)
{
    mec_status_t st;
    int i;
    if (ctl == NULL) {
        return MEC_ERR_NULL;
    }
    st = mec_traj_load(&ctl->traj, start, segs, count, bad_index);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_RUN;
    ctl->last_tick = 0;
    return MEC_OK;
}

MEC_SETUP_FN mec_status_t mec_control_start_cached(mec_ctl_t *ctl, const mec_traj_point_t *start, const mec_traj_segment_t *segs,
                                      uint32_t count, mec_traj_coef_t *cache, uint32_t *bad_index)
{
    mec_status_t st;
    int i;
    if (ctl == NULL) {
        return MEC_ERR_NULL;
    }
    st = mec_traj_load_cached(&ctl->traj, start, segs, count, cache, bad_index);
    if (st != MEC_OK) {
        return st;
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_RUN;
    ctl->last_tick = 0;
    return MEC_OK;
}

MEC_SETUP_FN void mec_control_stop(mec_ctl_t *ctl)
{
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        ctl->integ_q24[i] = 0;
    }
    ctl->mode = MEC_CTL_IDLE;
    ctl->last_tick = 0;
}

/* ---- the tick ----------------------------------------------------------------------------- */


/* (c x + s y, -s x + c y): the world vector (x, y) in body axes, Q30 unit vector. */
static inline void rot_minus(int32_t c, int32_t s, int32_t x, int32_t y, int32_t *bx, int32_t *by)
{
#if MEC_FIX_MUL_16X16
    /* |s| <= 2^30: -s fits */
    const int32_t u[2] = {c, s};
    const int32_t v[2] = {c, -s};
    const int32_t xy[2] = {x, y};
    const int32_t yx[2] = {y, x};
    *bx = mec_ctl_rshr32_sat(mec_ctl_dot2(u, xy), 30u);
    *by = mec_ctl_rshr32_sat(mec_ctl_dot2(v, yx), 30u);
#else
    *bx = mec_ctl_rshr32_sat(mec_ctl_mul64(c, x) + mec_ctl_mul64(s, y), 30u);
    *by = mec_ctl_rshr32_sat(mec_ctl_mul64(c, y) - mec_ctl_mul64(s, x), 30u);
#endif
}

/*
 * The same values as rot_minus when |x|, |y| < 2^29 for both vectors (32 m/s in Q24,
 * 512 m/s^2 in Q20, far beyond any robot but inside the trajectory check's 128 m/s and
 * 2048 m/s^2 per axis): then 4x and 4y fit, round((c x + s y) / 2^30) = round((c 4x + s 4y) /
 * 2^32) is the high word of one sum with the rounding half (no shift of the 64-bit sum), and
 * |c 4x + s 4y| <= 2^30 (|4x| + |4y|) < 2^62, so the result is below 2^30 and no saturation can
 * act. One test of the four inputs instead of a saturation check per result.
 */
static inline int rot_inputs_small(int32_t a, int32_t b, int32_t c, int32_t d)
{
    /* |v| < 2^29  <=>  v + 2^29 in [0, 2^30): bits 30 and 31 clear in all four */
    const uint32_t any = ((uint32_t)a + 0x20000000u) | ((uint32_t)b + 0x20000000u) | ((uint32_t)c + 0x20000000u) |
                         ((uint32_t)d + 0x20000000u);
    return (any & 0xC0000000u) == 0u;
}

/* round((a x + b y) / 2^32), the sum exact in 64 bits (|a x + b y| < 2^63 - 2^31 by the
 * callers' bounds) */
static inline int32_t dot2_hi(int32_t a, int32_t x, int32_t b, int32_t y)
{
#if MEC_CTL_DOT_ASM
    const uint64_t t = mec_ctl_mac(mec_ctl_mac(0x80000000u, a, x), b, y);
#else
    const uint64_t t = (uint64_t)mec_ctl_mul64(a, x) + (uint64_t)mec_ctl_mul64(b, y) + 0x80000000u;
#endif
    return mec_s32_from_u32((uint32_t)(t >> 32));
}

/* Both rotations of the reference for inputs at or above the bound of rot_inputs_small (32 m/s
 * or 512 m/s^2 per axis): rare, out of line. */
static MEC_RARE_FN void rot_minus_wide(int32_t c, int32_t s, const mec_traj_motion_t *ref, mec_body_vel_t *nu,
                                       mec_body_acc_t *acc)
{
    rot_minus(c, s, ref->vx_q24_m_s, ref->vy_q24_m_s, &nu->vx_q24_m_s, &nu->vy_q24_m_s);
    rot_minus(c, s, ref->ax_q20_m_s2, ref->ay_q20_m_s2, &acc->ax_q20_m_s2, &acc->ay_q20_m_s2);
}

static inline void rot_minus_small(int32_t c, int32_t s, int32_t x, int32_t y, int32_t *bx, int32_t *by)
{
#if MEC_FIX_MUL_16X16 && !MEC_CTL_DOT_ASM
    rot_minus(c, s, x, y, bx, by);
#else
    /* |x|, |y| < 2^29 and |s| <= 2^30: the products 4x, 4y and -s fit */
    const int32_t x4 = x * 4;
    const int32_t y4 = y * 4;
    *bx = dot2_hi(c, x4, s, y4);
    *by = dot2_hi(c, y4, -s, x4);
#endif
}

/*
 * Steps 6-8 of the tick, PI, saturation and conditional integration, in two forms chosen once
 * by mec_geom_compute (pi_fast). Every term is limited so that the 32-bit sums cannot
 * overflow: the error to +-2^31 (both rates within +-2^30: mec_kin_inverse clamps the reference
 * rates, step 5 the measured ones), kp e and the feedforward to +-2^29 (8192 V: both
 * feedforward paths clamp to it), the integrator to the supply limit (<= 100 V, below 2^31 in
 * Q24; one step <= 16 V). |U_i| > supply is tested as U_i + supply outside [0, 2 supply]
 * (0 < supply <= 100 V and |U_i| < 2^31 - 2^23: no wrap).
 */

/* Step 7: the saturation, called only when some |U_i| is above the supply (max |U_i| <= limit
 * would change nothing and return 0; mec_geom_compute makes the limit positive). The three
 * terms of U_i are below 2^29, 2^23 and 2^29 in magnitude, so |U_i| < 2^31 and its negation
 * cannot overflow. unsat receives the commands before it, for the winding test. */
static uint32_t saturate(mec_ctl_t *ctl, mec_ctl_output_t *out, int32_t unsat[MEC_WHEELS])
{
    uint32_t sat;
    int i;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        unsat[i] = out->volt_q16[i];
    }
    sat = mec_alloc_saturate(&ctl->geom, out->volt_q16, ctl->geom.supply_q16);
    if (sat != 0u) {
        ctl->sat_ticks += 1u;
    }
    return sat;
}

/* An integrator winds when its error pushes the saturated command further the same way:
 * err unsat > 0. Where a 32x32->64 multiply is one instruction, the sign of that product
 * (|.| < 2^62) is tested, without a branch per operand; ARMv6-M compares the signs. */
static inline int winds(int32_t err, int32_t unsat)
{
#if MEC_FIX_MUL_16X16
    return ((err > 0) && (unsat > 0)) || ((err < 0) && (unsat < 0));
#else
    return ((int64_t)err * unsat) > 0;
#endif
}

/* v clamped to [-lim, lim], for 0 < lim <= 100 V in Q24 (< 2^31 - 2^28) and
 * |v| <= lim + 2^28 (an integrator plus one step): v + lim in [0, 2 lim] is one unsigned
 * compare (no wrap: 2 lim + 2^28 < 2^32), and the clamp itself, which acts only at the limit,
 * goes out of the straight path */
static inline int32_t clamp_integ(int32_t v, int32_t lim)
{
#if defined(__GNUC__)
    if (__builtin_expect((uint32_t)v + (uint32_t)lim > 2u * (uint32_t)lim, 0))
#else
    if ((uint32_t)v + (uint32_t)lim > 2u * (uint32_t)lim)
#endif
    {
        return (v > 0) ? lim : -lim;
    }
    return v;
}

/*
 * Steps 7 and 8 for any gains, the commands in out->volt_q16: when over != 0 (some |U_i|
 * above the supply) the saturation, mec_alloc_saturate; then each integrator steps unless the
 * tick saturated and it winds, judged on the command before the saturation. Every product
 * saturated and clamped. The second half of pi_general, and pi_fast's saturated tick outside
 * the closed form (whose gains make this step the same bits as integ_step_fast): one copy.
 */
static MEC_CTL_NOINLINE uint32_t saturate_integrate(mec_ctl_t *ctl, mec_ctl_output_t *out, uint32_t over)
{
    const mec_geom_t *g = &ctl->geom;
    const int32_t lim = g->supply_q16 * 256;
    int32_t unsat[MEC_WHEELS];
    uint32_t sat = 0u;
    uint32_t flags;
    int i;
    if (over != 0u) {
        sat = saturate(ctl, out, unsat);
    }
    flags = sat;
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t e = out->rate_ref_q16[i] - out->rate_meas_q16[i];
        /* unsat is set whenever sat != 0 */
        if ((sat != 0u) && winds(e, unsat[i])) {
            flags |= MEC_CTL_FLAG_INTEG_HELD;
        } else {
            const int32_t inc = mec_ctl_clamp_bits(mec_ctl_rshr32_sat(mec_ctl_mul64(g->ki_dt_q30, e), 22u), 28u);
            ctl->integ_q24[i] = clamp_integ(ctl->integ_q24[i] + inc, lim);
        }
    }
    return flags;
}

/*
 * pi_fast's integrator step of one wheel: integ += round(ki_dt e / 2^22), clamped to the
 * supply (lim = supply 2^8 in Q24; supply <= 100 V: fits). Gains below
 * MEC_GEOM_PI_FAST_KI_Q30 make the general path's limit on the step unreachable (|e| < 2^31:
 * |ki_dt e| / 2^22 < 2^28 - 2^8): the same bits. round(ki_dt e / 2^22) =
 * round((ki_dt 2^10) e / 2^32) = the high word of one rounded product with
 * ki_dt_q40 = ki_dt_q30 2^10 (SMMULR on Cortex-M4; ki_dt_q30 < 2^19 here, so it fits).
 */
static inline int32_t integ_step_fast(int32_t integ, int32_t e, int32_t ki_dt_q40, int32_t lim)
{
    return clamp_integ(integ + mec_ctl_mulr_tick(ki_dt_q40, e, 32u), lim);
}

/*
 * Steps 7 and 8 of pi_fast on a saturated tick (max |U_i| = m > supply): the saturation,
 * then each integrator steps unless it winds, judged on the command before the saturation.
 * For a symmetric robot (null_uniform) and commands inside +-MEC_ALLOC_NULL_UNIFORM_MAX_Q16
 * the closed form of mec_alloc_saturate (mec_alloc_null.h) from the extremes hi, lo of
 * w_i = sign(n_i) U_i that pi_fast found, in one pass over the wheels with the winding test
 * and the step; otherwise saturate_integrate. The same bits either way.
 */
static MEC_CTL_NOINLINE uint32_t sat_fast(mec_ctl_t *ctl, mec_ctl_output_t *out, int32_t hi, int32_t lo,
                                          int32_t m)
{
    const mec_geom_t *g = &ctl->geom;
    /* read once: the integrator stores below could alias them for the compiler */
    const int32_t ki_dt_q40 = g->ki_dt_q30 * 1024;
    const int32_t lim = g->supply_q16 * 256;
    int32_t t;
    uint32_t flags;
    int i;
    if ((g->null_uniform == 0) || (m > MEC_ALLOC_NULL_UNIFORM_MAX_Q16)) {
        return saturate_integrate(ctl, out, 1u);
    }
    t = mec_alloc_null_uniform_step(hi, lo, &m);
    flags = (t != 0) ? MEC_CTL_FLAG_SAT_NULL : 0u;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t u = out->volt_q16[i];
        const int32_t e = out->rate_ref_q16[i] - out->rate_meas_q16[i];
        out->volt_q16[i] = u + t * g->null_sign[i];
        if (winds(e, u)) {
            flags |= MEC_CTL_FLAG_INTEG_HELD;
        } else {
            ctl->integ_q24[i] = integ_step_fast(ctl->integ_q24[i], e, ki_dt_q40, lim);
        }
    }
    if (m > g->supply_q16) {
        mec_alloc_scale_to_limit(out->volt_q16, m, g->supply_q16);
        flags |= MEC_CTL_FLAG_SAT_SCALED;
    }
    ctl->sat_ticks += 1u;
    return flags;
}

/*
 * pi_fast's first pass on Cortex-M4 with gcc: the four wheels in one block of assembly, two
 * wheels per LDRD of each array, the C loop's operations one for one: e = ref - meas,
 * U = SMMULR(kp 2^8, e) (round(kp e / 2^24)) + ASR(integ + 2^7, 8) (the integrator rounded to
 * Q16) + ff, w = U sign(n_i) (MUL), then the extremes of w, the first pair ordered by one
 * compare. 56 instructions; gcc's code for the C loop took about 99 in a profile (it runs out
 * of registers and spills), and the M4 tick's median went 592 -> 572 (make bench). The same bits: tests/cross/test_arm_bitexact.py compares the M4 image
 * with the host build, saturated ticks included.
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__thumb2__) && defined(__ARM_FEATURE_DSP)
#define MEC_CTL_PI_ASM 1
/* one pair of wheels: k the pair's byte offset (0 or 8) in each array */
#define MEC_CTL_PI_PAIR(k)                                                                                   \
    "ldrd %[a0], %[a1], [%[out], #" #k " + 32]\n\t"                                                          \
    "ldrd %[b0], %[b1], [%[out], #" #k " + 48]\n\t"                                                          \
    "sub %[a0], %[a0], %[b0]\n\t"                                                                           \
    "sub %[a1], %[a1], %[b1]\n\t"                                                                           \
    "ldrd %[b0], %[b1], [%[integ], #" #k "]\n\t"                                                             \
    "add %[b0], %[b0], #128\n\t"                                                                            \
    "add %[b1], %[b1], #128\n\t"                                                                            \
    "smmulr %[a0], %[kp], %[a0]\n\t"                                                                        \
    "smmulr %[a1], %[kp], %[a1]\n\t"                                                                        \
    "add %[a0], %[a0], %[b0], asr #8\n\t"                                                                   \
    "add %[a1], %[a1], %[b1], asr #8\n\t"                                                                   \
    "ldrd %[b0], %[b1], [%[out], #" #k " + 16]\n\t"                                                          \
    "add %[a0], %[a0], %[b0]\n\t"                                                                           \
    "add %[a1], %[a1], %[b1]\n\t"                                                                           \
    "strd %[a0], %[a1], [%[out], #" #k "]\n\t"                                                               \
    "ldrd %[b0], %[b1], [%[sign], #" #k "]\n\t"                                                              \
    "mul %[b0], %[b0], %[a0]\n\t"                                                                           \
    "mul %[b1], %[b1], %[a1]\n\t"

typedef char mec_ctl_pi_asm_layout[(offsetof(mec_ctl_output_t, volt_q16) == 0 &&
                                    offsetof(mec_ctl_output_t, volt_ff_q16) == 16 &&
                                    offsetof(mec_ctl_output_t, rate_ref_q16) == 32 &&
                                    offsetof(mec_ctl_output_t, rate_meas_q16) == 48)
                                       ? 1
                                       : -1];

static inline void pi_first_pass_asm(mec_ctl_t *ctl, mec_ctl_output_t *out, int32_t kp_q32, int32_t *hi,
                                     int32_t *lo)
{
    int32_t a0;
    int32_t a1;
    int32_t b0;
    int32_t b1;
    int32_t h;
    int32_t l;
    __asm__(MEC_CTL_PI_PAIR(0)
            "cmp %[b0], %[b1]\n\t"
            "itete ge\n\t"
            "movge %[h], %[b0]\n\t"
            "movlt %[h], %[b1]\n\t"
            "movge %[l], %[b1]\n\t"
            "movlt %[l], %[b0]\n\t"
            MEC_CTL_PI_PAIR(8)
            "cmp %[b0], %[h]\n\t"
            "it gt\n\t"
            "movgt %[h], %[b0]\n\t"
            "cmp %[b0], %[l]\n\t"
            "it lt\n\t"
            "movlt %[l], %[b0]\n\t"
            "cmp %[b1], %[h]\n\t"
            "it gt\n\t"
            "movgt %[h], %[b1]\n\t"
            "cmp %[b1], %[l]\n\t"
            "it lt\n\t"
            "movlt %[l], %[b1]\n\t"
            : [a0] "=&r"(a0), [a1] "=&r"(a1), [b0] "=&r"(b0), [b1] "=&r"(b1), [h] "=&r"(h), [l] "=&r"(l),
              "=m"(*(int32_t(*)[MEC_WHEELS])out->volt_q16)
            : [out] "r"(out), [integ] "r"(ctl->integ_q24), [sign] "r"(ctl->geom.null_sign), [kp] "r"(kp_q32),
              "m"(*(const int32_t(*)[3 * MEC_WHEELS])out->volt_ff_q16), "m"(ctl->integ_q24), "m"(ctl->geom.null_sign)
            : "cc");
    *hi = h;
    *lo = l;
}
#else
#define MEC_CTL_PI_ASM 0
#endif

/*
 * Gains below MEC_GEOM_PI_FAST_* make the per-term limits of the general path unreachable
 * (|e| < 2^31: |kp e| / 2^24 < 2^29 - 2^7), so this form drops them and gives the same bits.
 * The first pass computes the commands and the extremes of sign(n_i) U_i: max |U_i| is the
 * saturation test, and the symmetric robot's null step needs nothing more. The integrators
 * step after it, in a second pass, or in sat_fast's when the tick saturates: the conditional
 * integration of pi_general.
 */
static inline uint32_t pi_fast(mec_ctl_t *ctl, mec_ctl_output_t *out)
{
    const mec_geom_t *g = &ctl->geom;
    /* round(kp e / 2^24) = round((kp 2^8) e / 2^32): the high word of one rounded product
     * (SMMULR on Cortex-M4); kp_q24 < 2^22 here, so the scaled gain fits */
    const int32_t kp_q32 = g->kp_q24 * 256;
    int32_t hi;
    int32_t lo;
    int32_t m;
    int i;
#if MEC_CTL_PI_ASM
    pi_first_pass_asm(ctl, out, kp_q32, &hi, &lo);
#else
    hi = INT32_MIN;
    lo = INT32_MAX;
    MEC_CTL_UNROLL_WHEELS
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t e = out->rate_ref_q16[i] - out->rate_meas_q16[i];
        const int32_t u =
            mec_ctl_mulr_tick(kp_q32, e, 32u) + mec_ctl_rshr_s32_inside(ctl->integ_q24[i], 8u) + out->volt_ff_q16[i];
        const int32_t w = u * g->null_sign[i]; /* |u| < 2^31 - 2^23 */
        out->volt_q16[i] = u;
        hi = (w > hi) ? w : hi;
        lo = (w < lo) ? w : lo;
    }
#endif
    m = (hi > -lo) ? hi : -lo; /* |U_i| < 2^31 - 2^23: no overflow */
    if (m > g->supply_q16) {
        return sat_fast(ctl, out, hi, lo, m);
    }
    {
        const int32_t ki_dt_q40 = g->ki_dt_q30 * 1024;
        const int32_t lim = g->supply_q16 * 256;
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; ++i) {
            ctl->integ_q24[i] =
                integ_step_fast(ctl->integ_q24[i], out->rate_ref_q16[i] - out->rate_meas_q16[i], ki_dt_q40, lim);
        }
    }
    return 0u;
}

/* Any gains mec_geom_compute accepts: every product saturated and clamped. */
static uint32_t pi_general(mec_ctl_t *ctl, mec_ctl_output_t *out)
{
    const mec_geom_t *g = &ctl->geom;
    const uint32_t supply = (uint32_t)g->supply_q16;
    uint32_t over = 0u;
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t e = out->rate_ref_q16[i] - out->rate_meas_q16[i];
        const int32_t p = mec_ctl_clamp_bits(mec_ctl_rshr32_sat(mec_ctl_mul64(g->kp_q24, e), 24u), 29u);
        const int32_t u = p + mec_ctl_rshr_s32(ctl->integ_q24[i], 8u) + out->volt_ff_q16[i];
        out->volt_q16[i] = u;
        over |= ((uint32_t)u + supply > 2u * supply) ? 1u : 0u;
    }
    return saturate_integrate(ctl, out, over);
}

/* The slip residual n . rate_meas in Q16 rad/s (|.| <= 2 2^30 2^30: fits), rounded and clamped
 * to +-2^30 (saturating first would give the same). On ARMv7-M with gcc in assembly: four
 * LDRDs and SMLALs from the rounding half 2^29; the clamp acts when the high word is outside
 * [-2^28, 2^28) (the sum outside [-2^60, 2^60)): mec_ctl_rshr32_clamp(acc, 30, 30) bit for bit,
 * 15 instructions where gcc's code for the C form takes about 24. */
static inline int32_t slip_raw(const int32_t n[MEC_WHEELS], const int32_t rate[MEC_WHEELS])
{
#if MEC_FIX_MUL_16X16
    return mec_ctl_rshr32_clamp(mec_ctl_dot4(n, rate), 30u, 30u);
#elif defined(__GNUC__) && !defined(__clang__) && defined(__thumb2__)
    uint32_t lo;
    uint32_t hi;
    uint32_t a0;
    uint32_t a1;
    uint32_t b0;
    uint32_t b1;
    __asm__("ldrd %[a0], %[a1], [%[n]]\n\t"
            "ldrd %[b0], %[b1], [%[m]]\n\t"
            "mov %[lo], #0x20000000\n\t"
            "mov %[hi], #0\n\t"
            "smlal %[lo], %[hi], %[a0], %[b0]\n\t"
            "smlal %[lo], %[hi], %[a1], %[b1]\n\t"
            "ldrd %[a0], %[a1], [%[n], #8]\n\t"
            "ldrd %[b0], %[b1], [%[m], #8]\n\t"
            "smlal %[lo], %[hi], %[a0], %[b0]\n\t"
            "smlal %[lo], %[hi], %[a1], %[b1]\n\t"
            "lsr %[lo], %[lo], #30\n\t"
            "orr %[lo], %[lo], %[hi], lsl #2\n\t"
            "add %[a0], %[hi], #0x10000000\n\t"
            "cmp %[a0], #0x20000000\n\t"
            "itt hs\n\t"
            "mvnhs %[lo], #0xC0000000\n\t"
            "eorhs %[lo], %[lo], %[hi], asr #31"
            : [lo] "=&r"(lo), [hi] "=&r"(hi), [a0] "=&r"(a0), [a1] "=&r"(a1), [b0] "=&r"(b0), [b1] "=&r"(b1)
            : [n] "r"(n), [m] "r"(rate), "m"(*(const int32_t(*)[MEC_WHEELS])n),
              "m"(*(const int32_t(*)[MEC_WHEELS])rate)
            : "cc");
    return mec_s32_from_u32(lo);
#else
    const int64_t acc = mec_ctl_mul64(n[0], rate[0]) + mec_ctl_mul64(n[1], rate[1]) + mec_ctl_mul64(n[2], rate[2]) +
                        mec_ctl_mul64(n[3], rate[3]);
    return mec_ctl_rshr32_clamp(acc, 30u, 30u);
#endif
}

mec_status_t mec_control_tick(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out)
{
    const mec_geom_t *g;
    mec_status_t st;
    uint32_t flags = 0u;
    uint32_t plim;
    uint32_t plim2;
    uint32_t bad = 0u;
    int i;

    if ((ctl == NULL) || (in == NULL) || (out == NULL)) {
        return MEC_ERR_NULL;
    }
    g = &ctl->geom;

    /* 1-2: reference in body axes */
    if (ctl->mode == MEC_CTL_RUN) {
        mec_traj_motion_t ref;
        mec_body_vel_t nu;
        mec_body_acc_t acc;
        int32_t s30;
        int32_t c30;
        mec_traj_eval_motion(&ctl->traj, &ref);
        if (ctl->traj.index >= ctl->traj.count) { /* mec_traj_finished */
            flags |= MEC_CTL_FLAG_TRAJ_DONE;
        }
        /* where the reference was taken, for the positions on request */
        ctl->ref_index = ctl->traj.index;
        ctl->ref_elapsed_us = ctl->traj.elapsed_us;
        (void)mec_traj_advance(&ctl->traj, g->period_us);
        mec_sincos(ref.psi, &s30, &c30);
        if (rot_inputs_small(ref.vx_q24_m_s, ref.vy_q24_m_s, ref.ax_q20_m_s2, ref.ay_q20_m_s2)) {
            rot_minus_small(c30, s30, ref.vx_q24_m_s, ref.vy_q24_m_s, &nu.vx_q24_m_s, &nu.vy_q24_m_s);
            rot_minus_small(c30, s30, ref.ax_q20_m_s2, ref.ay_q20_m_s2, &acc.ax_q20_m_s2, &acc.ay_q20_m_s2);
        } else {
            rot_minus_wide(c30, s30, &ref, &nu, &acc);
        }
        nu.omega_q24_rad_s = ref.omega_q24_rad_s;
        acc.alpha_q20_rad_s2 = ref.alpha_q20_rad_s2;
        /* 3-4: inverse kinematics and feedforward */
        mec_kin_inverse(g, &nu, out->rate_ref_q16);
        if (g->ffv_fused) {
            mec_alloc_ff_voltages(g, &nu, &acc, out->rate_ref_q16, out->volt_ff_q16);
        } else {
            int32_t torque_q20[MEC_WHEELS];
            mec_alloc_torques(g, &nu, &acc, torque_q20);
            mec_alloc_voltages(g, torque_q20, out->rate_ref_q16, out->volt_ff_q16);
            for (i = 0; i < MEC_WHEELS; ++i) {
                /* as mec_alloc_ff_voltages: within +-2^29 (8192 V) */
                out->volt_ff_q16[i] = mec_ctl_clamp_bits(out->volt_ff_q16[i], 29u);
            }
        }
    } else {
        ctl->ref_hold = ctl->odom.pose;
        for (i = 0; i < MEC_WHEELS; ++i) {
            out->rate_ref_q16[i] = 0;
            out->volt_ff_q16[i] = 0;
        }
        flags |= MEC_CTL_FLAG_IDLE;
    }

    /* 5: measured rates, from the deltas against the odometry's reference counts; like the
     * references they are limited to +-2^14 rad/s (Q16 +-2^30), so that differences fit.
     * Plausibility: |rate| <= limit  <=>  rate + limit in [0, 2 limit] (limit <= 2^30, |rate|
     * <= 2^30: no wrap); a wheel beyond it did not turn that far, its encoder glitched, and the
     * step is refused as odometry refuses one (step 9) */
    plim = (uint32_t)g->rate_plaus_q16;
    plim2 = 2u * plim;
    if ((ctl->odom.counter_bits == 16u) && (g->rate_per_count_q16 < 32768)) {
        /* |d| <= 2^15 and 0 < rate_per_count < 2^15: |d rate_per_count| <= 2^30 - 2^15, the
         * 32-bit product is exact and inside the clamp, so neither can act (the same bits as
         * the general loop below); the sign extension is (u ^ 2^15) - 2^15 on the low half */
        const int32_t rpc = g->rate_per_count_q16;
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; ++i) {
            const int32_t d = (int32_t)(((in->enc_counts[i] - ctl->odom.last_counts[i]) & 0xFFFFu) ^ 0x8000u) - 32768;
            const int32_t r = d * rpc;
            out->rate_meas_q16[i] = r;
            {
                const uint32_t v = (uint32_t)r + plim;
                bad |= (v > plim2) ? 1u : 0u;
            }
        }
    } else {
        /* the delta sign-extended from the counter's width, 16 or 32 bits: shifted up by
         * 32 - bits and arithmetically back (mec_s32_from_u32 of the shifted value, then a
         * division by 2^sh rounding down: the arithmetic shift, without its undefined forms) */
        const uint32_t sh = 32u - ctl->odom.counter_bits;
        MEC_CTL_UNROLL_WHEELS
        for (i = 0; i < MEC_WHEELS; ++i) {
            const int32_t d = mec_asr_s32(mec_s32_from_u32((in->enc_counts[i] - ctl->odom.last_counts[i]) << sh), sh);
            const int32_t r = mec_ctl_clamp_bits(mec_ctl_sat32(mec_ctl_mul64(d, g->rate_per_count_q16)), 30u);
            out->rate_meas_q16[i] = r;
            {
                const uint32_t v = (uint32_t)r + plim;
                bad |= (v > plim2) ? 1u : 0u;
            }
        }
    }

    /* The verdict on this period's counts, for the odometry step that follows; and the
     * sequence: the last tick's odometry step must have run (mec_control_odometry sets
     * odom_seq to ticks), or the deltas above span more than one period. */
    st = (bad != 0u) ? MEC_ERR_ODOM_DELTA : MEC_OK;
    ctl->meas_status = st;
    if (ctl->odom_seq != ctl->ticks) {
        st = MEC_ERR_STATE;
    }
    out->slip_q16_rad_s = ctl->slip_filt_q16; /* the odometry step updates it */

    if ((ctl->mode != MEC_CTL_RUN) || (st != MEC_OK)) {
        for (i = 0; i < MEC_WHEELS; ++i) {
            out->volt_q16[i] = 0;
        }
        if (st != MEC_OK) {
            flags |= MEC_CTL_FLAG_ODOM_FAULT;
        }
    } else if (g->pi_fast) {
        flags |= pi_fast(ctl, out);
    } else {
        flags |= pi_general(ctl, out);
    }

    ctl->ticks += 1u;
    ctl->last_tick = 1 + ctl->mode;
    out->flags = flags;
    out->status = st;
    return st;
}

mec_status_t mec_control_odometry(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out)
{
    const mec_geom_t *g;
    mec_status_t st;
    if ((ctl == NULL) || (in == NULL) || (out == NULL)) {
        return MEC_ERR_NULL;
    }
    if (ctl->odom_seq == ctl->ticks) {
        return MEC_ERR_STATE; /* no tick since the last odometry step: nothing changes */
    }
    g = &ctl->geom;
    ctl->odom_seq = ctl->ticks;
    /* the slip residual of the measured rates, n . rate_meas (|.| <= 2 2^30 2^30: fits),
     * clamped to +-2^14 rad/s like the rates and low-passed; a refused step holds the filter */
    st = (ctl->meas_status != MEC_OK) ? mec_odom_refuse(&ctl->odom, in->enc_counts)
                                      : mec_odom_update(&ctl->odom, in->enc_counts);
    if (st == MEC_OK) {
        const int32_t raw = slip_raw(g->null_q30, out->rate_meas_q16);
        /* both within +-2^30: the difference fits */
        ctl->slip_filt_q16 += mec_ctl_rshr_s32(raw - ctl->slip_filt_q16, (uint32_t)MEC_CTL_SLIP_FILTER_SHIFT);
    } else {
        int i;
        /* no command from refused counts (the tick has zeroed it already when it found them
         * implausible) */
        for (i = 0; i < MEC_WHEELS; ++i) {
            out->volt_q16[i] = 0;
        }
        out->flags |= MEC_CTL_FLAG_ODOM_FAULT;
        ctl->odom_faults += 1u;
    }
    out->slip_q16_rad_s = ctl->slip_filt_q16;
    if ((g->slip_flag_q16 > 0) && (mec_abs_sat_s32(ctl->slip_filt_q16) > g->slip_flag_q16)) {
        out->flags |= MEC_CTL_FLAG_SLIP;
    }
    ctl->last_status = st;
    if (out->status == MEC_OK) {
        out->status = st;
    }
    return st;
}

mec_status_t mec_control_cycle(mec_ctl_t *ctl, const mec_ctl_input_t *in, mec_ctl_output_t *out)
{
    const mec_status_t st = mec_control_tick(ctl, in, out);
    const mec_status_t ost = (st == MEC_ERR_NULL) ? st : mec_control_odometry(ctl, in, out);
    return (st != MEC_OK) ? st : ost;
}

/* ---- telemetry of the last tick ----------------------------------------------------------- */

mec_status_t mec_control_reference(const mec_ctl_t *ctl, mec_traj_ref_t *ref)
{
    if ((ctl == NULL) || (ref == NULL)) {
        return MEC_ERR_NULL;
    }
    if (ctl->last_tick == 1 + (int32_t)MEC_CTL_RUN) {
        return (mec_traj_eval_at(&ctl->traj, ctl->ref_index, ctl->ref_elapsed_us, ref) == MEC_OK) ? MEC_OK
                                                                                                 : MEC_ERR_STATE;
    }
    if (ctl->last_tick == 1 + (int32_t)MEC_CTL_IDLE) {
        ref->x_q32_m = ctl->ref_hold.x_q32_m;
        ref->y_q32_m = ctl->ref_hold.y_q32_m;
        ref->psi = mec_pose_heading(&ctl->ref_hold);
        ref->vx_q24_m_s = 0;
        ref->vy_q24_m_s = 0;
        ref->omega_q24_rad_s = 0;
        ref->ax_q20_m_s2 = 0;
        ref->ay_q20_m_s2 = 0;
        ref->alpha_q20_rad_s2 = 0;
        return MEC_OK;
    }
    return MEC_ERR_STATE;
}

MEC_SETUP_FN mec_status_t mec_control_snapshot(const mec_ctl_t *ctl, mec_ctl_snapshot_t *snap)
{
    mec_ctl_snapshot_t s;
    mec_status_t st;
    int32_t s30;
    int32_t c30;
    if ((ctl == NULL) || (snap == NULL)) {
        return MEC_ERR_NULL;
    }
    st = mec_control_reference(ctl, &s.ref);
    if (st != MEC_OK) {
        return st;
    }
    if (ctl->last_tick == 1 + (int32_t)MEC_CTL_RUN) {
        /* the tick's own stages 2 and 4, on the same reference: the same bits */
        mec_sincos(s.ref.psi, &s30, &c30);
        rot_minus(c30, s30, s.ref.vx_q24_m_s, s.ref.vy_q24_m_s, &s.nu_ref.vx_q24_m_s, &s.nu_ref.vy_q24_m_s);
        s.nu_ref.omega_q24_rad_s = s.ref.omega_q24_rad_s;
        rot_minus(c30, s30, s.ref.ax_q20_m_s2, s.ref.ay_q20_m_s2, &s.acc_ref.ax_q20_m_s2, &s.acc_ref.ay_q20_m_s2);
        s.acc_ref.alpha_q20_rad_s2 = s.ref.alpha_q20_rad_s2;
        mec_alloc_torques(&ctl->geom, &s.nu_ref, &s.acc_ref, s.torque_ff_q20);
    } else {
        int i;
        s.nu_ref.vx_q24_m_s = 0;
        s.nu_ref.vy_q24_m_s = 0;
        s.nu_ref.omega_q24_rad_s = 0;
        s.acc_ref.ax_q20_m_s2 = 0;
        s.acc_ref.ay_q20_m_s2 = 0;
        s.acc_ref.alpha_q20_rad_s2 = 0;
        for (i = 0; i < MEC_WHEELS; ++i) {
            s.torque_ff_q20[i] = 0;
        }
    }
    mec_odom_velocity(&ctl->odom, s.odom_vel_q24);
    s.slip_step_q16_rad_s = (ctl->last_status == MEC_OK) ? mec_odom_slip(&ctl->odom) : 0;
    s.tick = ctl->ticks;
    *snap = s;
    return MEC_OK;
}
