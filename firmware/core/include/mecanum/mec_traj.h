/*
 * mec_traj.h - time-parameterised trajectory segments and their evaluation.
 *
 * ---- Representation (what the upload protocol carries) -----------------------------------
 * A trajectory is a start state followed by segments. Each segment carries its duration and
 * the state at its end: world x, y, psi and their first and second time derivatives, in
 * integer decimal units so that a host writes them exactly:
 *
 *   mec_traj_segment_t, 40 bytes, little-endian, fields in this order, no padding:
 *     uint32 duration_us                        [MEC_TRAJ_DURATION_MIN_US, _MAX_US]
 *     int32  x_um, y_um                         |.| <= MEC_TRAJ_POS_MAX_UM
 *     int32  psi_urad                           any (unwrapped heading, +-2147 rad)
 *     int32  vx_um_s, vy_um_s                   |.| <= MEC_TRAJ_VEL_MAX_UM_S
 *     int32  omega_urad_s                       |.| <= MEC_TRAJ_OMEGA_MAX_URAD_S
 *     int32  ax_um_s2, ay_um_s2                 |.| <= MEC_TRAJ_ACC_MAX_UM_S2
 *     int32  alpha_urad_s2                      |.| <= MEC_TRAJ_ALPHA_MAX_URAD_S2
 *
 * Between the state at the start of a segment (the previous segment's end, or the start
 * state) and its end state, each of x, y, psi is the quintic Hermite polynomial in
 * tau = t / duration in [0, 1] that matches position, velocity and acceleration at both ends;
 * consecutive segments therefore join with continuous position, velocity and acceleration
 * (C2). The heading is unwrapped (psi_urad may exceed pi), so a segment may turn more than
 * half a turn.
 *
 * ---- Evaluation ----------------------------------------------------------------------------
 * The polynomial coefficients of the active segment are computed once, when the segment
 * becomes active (exact 128-bit intermediate products and rounded divisions), in the formats
 * of mec_traj_t, expanded about the segment's middle; each tick evaluates them by Horner's rule
 * in v = tau - 1/2 (Q0.32, |v| <= 1/2), with no division: one multiply-accumulate per
 * coefficient.
 * Every segment is checked when the trajectory is loaded (all its coefficients are computed
 * once), so a segment switch during the run cannot fail.
 * After the last segment the reference holds the final position with zero velocity and
 * acceleration.
 */
#ifndef MECANUM_MEC_TRAJ_H
#define MECANUM_MEC_TRAJ_H

#include <stdint.h>

#include "mecanum/mec_fix.h"
#include "mecanum/mec_status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum mec_traj_limits {
    MEC_TRAJ_DURATION_MIN_US = 1000,        /* 1 ms (MEC_ERR_TRAJ_DURATION) */
    MEC_TRAJ_DURATION_MAX_US = 100000000,   /* 100 s */
    MEC_TRAJ_POS_MAX_UM = 2000000000,       /* 2 km from the origin (MEC_ERR_TRAJ_VALUE) */
    MEC_TRAJ_VEL_MAX_UM_S = 20000000,       /* 20 m/s */
    MEC_TRAJ_OMEGA_MAX_URAD_S = 100000000,  /* 100 rad/s */
    MEC_TRAJ_ACC_MAX_UM_S2 = 100000000,     /* 100 m/s^2 */
    MEC_TRAJ_ALPHA_MAX_URAD_S2 = 1000000000 /* 1000 rad/s^2 */
};

/*
 * Fractional bits of the per-segment polynomial coefficients. Each of the nine polynomials
 * (position, velocity, acceleration of x, y, psi) gets, per segment, the largest number of
 * fractional bits (up to the _MAX below) for which the sum of its coefficients' magnitudes stays
 * below 2^31, so that Horner's rule cannot overflow and a short segment keeps far more
 * resolution than its output format; a segment that would need fewer than _MIN is refused.
 */
enum mec_traj_frac {
    MEC_TRAJ_FRAC_TAU = 30,       /* tau in [0, 1], Q1.30; evaluated as v = tau - 1/2 in Q0.32 */
    MEC_TRAJ_FRAC_POS_MAX = 32,   /* x, y offset from the segment start, m */
    MEC_TRAJ_FRAC_POS_MIN = 16,
    MEC_TRAJ_FRAC_PSI_MAX = 32,   /* heading offset from the segment start, turns */
    MEC_TRAJ_FRAC_PSI_MIN = 20,
    MEC_TRAJ_FRAC_VEL_MAX = 30,   /* m/s, rad/s; output Q7.24 */
    MEC_TRAJ_FRAC_VEL_MIN = 24,
    MEC_TRAJ_FRAC_ACC_MAX = 28,   /* m/s^2, rad/s^2; output Q11.20 */
    MEC_TRAJ_FRAC_ACC_MIN = 20
};

/* A state in wire units (world frame). */
typedef struct mec_traj_point {
    int32_t x_um;
    int32_t y_um;
    int32_t psi_urad;
    int32_t vx_um_s;        /* x_dot */
    int32_t vy_um_s;        /* y_dot */
    int32_t omega_urad_s;   /* psi_dot */
    int32_t ax_um_s2;       /* x_ddot */
    int32_t ay_um_s2;       /* y_ddot */
    int32_t alpha_urad_s2;  /* psi_ddot */
} mec_traj_point_t;

typedef struct mec_traj_segment {
    uint32_t duration_us;
    mec_traj_point_t end;
} mec_traj_segment_t;

/* The evaluated reference, world frame, in the core's formats (mec_fix.h). */
typedef struct mec_traj_ref {
    int64_t x_q32_m;
    int64_t y_q32_m;
    mec_bangle_t psi;            /* heading, binary angle */
    int32_t vx_q24_m_s;          /* x_dot, world */
    int32_t vy_q24_m_s;          /* y_dot, world */
    int32_t omega_q24_rad_s;     /* psi_dot */
    int32_t ax_q20_m_s2;         /* x_ddot, world */
    int32_t ay_q20_m_s2;         /* y_ddot, world */
    int32_t alpha_q20_rad_s2;    /* psi_ddot */
} mec_traj_ref_t;

/* The per-tick part of the reference: heading, velocities and accelerations (no positions). */
typedef struct mec_traj_motion {
    mec_bangle_t psi;            /* heading, binary angle */
    int32_t vx_q24_m_s;          /* x_dot, world */
    int32_t vy_q24_m_s;          /* y_dot, world */
    int32_t omega_q24_rad_s;     /* psi_dot */
    int32_t ax_q20_m_s2;         /* x_ddot, world */
    int32_t ay_q20_m_s2;         /* y_ddot, world */
    int32_t alpha_q20_rad_s2;    /* psi_ddot */
} mec_traj_motion_t;

/* Coefficients of the active segment (axis 0 = x, 1 = y, 2 = psi). */
typedef struct mec_traj_coef {
    int64_t x0_q32_m;                /* segment start position */
    int64_t y0_q32_m;
    mec_bangle_t psi0;               /* segment start heading */
    int32_t pos[3][6];               /* offset: sum pos[j] tau^j; m (x, y) and turns (psi) */
    int32_t vel[3][5];               /* velocity: sum vel[j] tau^j */
    int32_t acc[3][4];               /* acceleration: sum acc[j] tau^j */
    /* The formats, kept as the shifts the evaluation applies: pos[a][] has 32 - pos_shl[a]
     * fractional bits (its sum times 2^pos_shl[a] is Q32), vel[a][] has 24 + vel_shr[a] (its sum
     * rounded by 2^vel_shr[a] is Q24), acc[a][] has 20 + acc_shr[a] (rounded by 2^acc_shr[a] to
     * Q20); see enum mec_traj_frac for their ranges. */
    uint32_t pos_shl[3];             /* [0, 32 - MEC_TRAJ_FRAC_POS_MIN] (psi: _PSI_MIN) */
    uint32_t vel_shr[3];             /* [0, MEC_TRAJ_FRAC_VEL_MAX - 24] */
    uint32_t acc_shr[3];             /* [0, MEC_TRAJ_FRAC_ACC_MAX - 20] */
    /* tau_q30 = round(elapsed_us tau_mul / 2^(32 - tau_shl)), formed as the high word of
     * (elapsed_us << tau_shl) tau_mul + 2^31: duration_us < 2^(32 - tau_shl), so the shifted
     * time fits 32 bits. Both zero for the hold state. */
    uint32_t tau_mul;                /* (2^30, 2^31] */
    uint32_t duration_us;            /* 0 for the hold state */
    uint16_t tau_shl;                /* [5, 22] */
    /* 1: the constant terms vel[a][0] and acc[a][0] include the rounding half of their output,
     * 2^(vel_shr[a] - 1) and 2^(acc_shr[a] - 1) (none for a zero shift), so that the output is
     * the polynomial's value shifted right (a floor); set when the value plus that half stays
     * below 2^31 for every polynomial of the segment. 0: they do not, and the output is the
     * value rounded by the shift. The same outputs either way. (Two 16-bit fields, so that
     * the struct has no padding: copies are the same bytes on every target.) */
    uint16_t rounded;
} mec_traj_coef_t;

/*
 * A loaded trajectory. The segment array is owned by the caller (an upload buffer) and must
 * stay alive and unchanged while the trajectory is in use; it is never written.
 */
typedef struct mec_traj {
    const mec_traj_segment_t *segs;
    uint32_t count;
    uint32_t index;            /* active segment; == count when finished */
    uint32_t elapsed_us;       /* time into the active segment */
    uint64_t time_us;          /* time since the start of the trajectory */
    mec_traj_point_t first;    /* start state of the trajectory (wire units) */
    mec_traj_point_t start;    /* start state of the active segment; the final state when finished */
    uint32_t seg_duration_us;  /* duration of the active segment, 0 when finished (a copy of its
                                * coefficients' duration_us, so that a step reads it directly) */
    const mec_traj_coef_t *cache; /* per-segment coefficients (mec_traj_load_cached), or NULL */
    mec_traj_coef_t coef;      /* the active segment's coefficients when there is no cache */
} mec_traj_t;

/*
 * Checks one segment that starts at state *from; on success writes its coefficients to *coef
 * (coef may be NULL to check only). Returns MEC_OK, MEC_ERR_NULL (from or seg NULL),
 * MEC_ERR_TRAJ_DURATION (duration outside its limits), MEC_ERR_TRAJ_VALUE (a value of *from
 * or seg->end outside its limit, or a coefficient outside its Q-format: the segment moves too
 * far for its duration). Cost: about 50 128-bit divisions, about 55,000 instructions on
 * Cortex-M3/M4; not for an interrupt. Reentrant.
 */
mec_status_t mec_traj_segment_check(const mec_traj_point_t *from, const mec_traj_segment_t *seg,
                                    mec_traj_coef_t *coef);

/*
 * Loads a trajectory: checks every segment (mec_traj_segment_check) and, only if all pass,
 * sets *traj to time 0 of segment 0. On failure *traj is unchanged and *bad_index (when not
 * NULL) receives the index of the first refused segment (count for a bad start state).
 * Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_TRAJ_EMPTY (count == 0), or a segment's code.
 * Cost: count times a segment check. Not for an interrupt.
 */
mec_status_t mec_traj_load(mec_traj_t *traj, const mec_traj_point_t *start,
                           const mec_traj_segment_t *segs, uint32_t count, uint32_t *bad_index);

/*
 * As mec_traj_load, and also writes every segment's coefficients to cache[0 .. count-1]
 * (caller-owned, sizeof(mec_traj_coef_t) = 248 bytes per segment, kept alive and unchanged
 * while the trajectory runs), so that a segment switch costs nothing: the tick's cost is then
 * the same at a switch as elsewhere. On failure *traj is unchanged; cache may have been
 * partly written. Returns as mec_traj_load (and MEC_ERR_NULL for a NULL cache).
 */
mec_status_t mec_traj_load_cached(mec_traj_t *traj, const mec_traj_point_t *start,
                                  const mec_traj_segment_t *segs, uint32_t count,
                                  mec_traj_coef_t *cache, uint32_t *bad_index);

/*
 * Advances time by dt_us, switching segments as they end (one coefficient computation per
 * switch; time left over carries into the next segment). Returns 1 when the trajectory has
 * finished (time at or past the end of the last segment), else 0. Cannot fail.
 * Cost: a few instructions; a switch costs one mec_traj_segment_check (nothing with a cache).
 */
uint32_t mec_traj_advance(mec_traj_t *traj, uint32_t dt_us);

/*
 * Sets the time to time_us from the start (O(number of segments)); past the end gives the
 * finished state. Cannot fail. For tests and host tools, not for the tick.
 */
void mec_traj_seek(mec_traj_t *traj, uint64_t time_us);

/*
 * Evaluates the reference at the current time. Cannot fail (values saturate).
 * Cost: 36 32x32->64 multiplies (Horner), nine shifts, no division. Reentrant, ISR-safe.
 */
void mec_traj_eval(const mec_traj_t *traj, mec_traj_ref_t *ref);

/*
 * The per-tick part of mec_traj_eval: heading, velocities and accelerations at the current
 * time, the same bits as the corresponding fields of mec_traj_eval; the positions x, y are not
 * evaluated. Cannot fail. Cost: 26 Horner steps, seven shifts, no division (about 102
 * instructions on Cortex-M3, 77 on Cortex-M4, 580 on Cortex-M0+). Reentrant, ISR-safe.
 */
void mec_traj_eval_motion(const mec_traj_t *traj, mec_traj_motion_t *motion);

/*
 * The whole reference (as mec_traj_eval) at elapsed_us into segment index, where index is the
 * active segment or one already left (index <= traj->index; index == count is the hold state
 * after the end). For the active segment this is
 * mec_traj_eval at that time; for a segment already left, its coefficients come from the cache
 * (mec_traj_load_cached) or are recomputed from the segment buffer, which must be unchanged.
 * Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_ARG (index after the active segment, or elapsed_us
 * beyond the segment's duration), MEC_ERR_STATE (the buffer changed: a segment
 * left no longer passes its check). Cost: as mec_traj_eval, plus one segment check (about
 * 55,000 instructions on Cortex-M3/M4) for a segment already left without a cache. For
 * telemetry, not for an interrupt.
 */
mec_status_t mec_traj_eval_at(const mec_traj_t *traj, uint32_t index, uint32_t elapsed_us, mec_traj_ref_t *ref);

/* 1 when finished, else 0. */
uint32_t mec_traj_finished(const mec_traj_t *traj);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_TRAJ_H */
