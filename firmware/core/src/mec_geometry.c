/*
 * mec_geometry.c - derived geometry from the robot's parameters (contracts in mec_geometry.h).
 *
 * Everything is computed once, at set time, in 128-bit integer arithmetic: K scaled by R
 * (Kt = R K, entries 1, -cot(delta), -c/sin(delta) in metres) in Q16.48, a Gram-Schmidt QR
 * factorisation Kt = Q R_qr, and from it K^+ = R R_qr^-1 Q^T and the null vector n of K^T.
 * QR rather than (K^T K)^-1: the normal equations square the condition number, and with
 * columns in units as different as 1 and a few centimetres that costs digits we need.
 * Each output is rounded once from a Q48 (or wider) intermediate.
 */
#include "mecanum/mec_geometry.h"

#include <stddef.h>

#include "mec_geom_wide.h"

/* ---- fixed point Q48 helpers -------------------------------------------------------------- */

enum { FX = 48 };
#define FX_ONE ((int64_t)1 << FX)

typedef mec_geom_i128_t wide_t;

/* A sticky overflow flag: set by any helper whose result does not fit. */
typedef struct {
    int overflow;
} fx_ctx_t;

/* Takes the status first: q must not be read in the same call that writes it. */
static int64_t fx_take(fx_ctx_t *cx, mec_status_t st, const int64_t *v)
{
    if (st != MEC_OK) {
        cx->overflow = 1;
        return 0;
    }
    return *v;
}

static int64_t fx_shr(fx_ctx_t *cx, wide_t a, uint32_t n)
{
    int64_t q = 0;
    const mec_status_t st = mec_geom_i128_shr_s64(a, n, &q);
    return fx_take(cx, st, &q);
}

static int64_t fx_divw(fx_ctx_t *cx, wide_t num, wide_t den)
{
    int64_t q = 0;
    const mec_status_t st = mec_geom_i128_div_s64(num, den, &q);
    return fx_take(cx, st, &q);
}

/* v as int64_t, or 0 and the overflow flag when it does not fit (no implementation-defined
 * conversion: a negative value is rebuilt from its complement) */
static int64_t fx_narrow(fx_ctx_t *cx, wide_t v)
{
    const int neg = (v.lo >> 63) != 0u;
    if (v.hi != (neg ? UINT64_MAX : 0u)) {
        cx->overflow = 1;
        return 0;
    }
    return neg ? -(int64_t)(~v.lo) - 1 : (int64_t)v.lo;
}

/* a - b, flagged instead of wrapping: in an ill-conditioned geometry the Q48 intermediates of
 * the QR factorisation and its back substitution can each be near the int64 range */
static int64_t fx_sub(fx_ctx_t *cx, int64_t a, int64_t b)
{
    return fx_narrow(cx, mec_geom_i128_sub(mec_geom_i128_from_s64(a), mec_geom_i128_from_s64(b)));
}

/* a + b, flagged instead of wrapping (as fx_sub) */
static int64_t fx_add(fx_ctx_t *cx, int64_t a, int64_t b)
{
    return fx_narrow(cx, mec_geom_i128_add(mec_geom_i128_from_s64(a), mec_geom_i128_from_s64(b)));
}

/* a * b in Q48 */
static int64_t fx_mul(fx_ctx_t *cx, int64_t a, int64_t b)
{
    return fx_shr(cx, mec_geom_i128_mul_s64(a, b), FX);
}

/* a / b in Q48 */
static int64_t fx_div(fx_ctx_t *cx, int64_t a, int64_t b)
{
    return fx_divw(cx, mec_geom_i128_shl(mec_geom_i128_from_s64(a), FX), mec_geom_i128_from_s64(b));
}

/* sum a_i b_i over 4, Q48, one rounding */
static int64_t fx_dot4(fx_ctx_t *cx, const int64_t a[4], const int64_t b[4])
{
    wide_t acc = mec_geom_i128_from_s64(0);
    int i;
    for (i = 0; i < 4; ++i) {
        acc = mec_geom_i128_add(acc, mec_geom_i128_mul_s64(a[i], b[i]));
    }
    return fx_shr(cx, acc, FX);
}

/* |a| in Q48 */
static int64_t fx_norm4(const int64_t a[4])
{
    wide_t acc = mec_geom_i128_from_s64(0);
    int i;
    for (i = 0; i < 4; ++i) {
        acc = mec_geom_i128_add(acc, mec_geom_i128_mul_s64(a[i], a[i]));
    }
    /* sqrt(x 2^96) = sqrt(x) 2^48: already Q48; the floor loses at most one unit */
    return (int64_t)mec_geom_i128_isqrt(acc);
}

/* round(num / den) with both as products of two int64 */
static int64_t fx_ratio(fx_ctx_t *cx, int64_t n1, int64_t n2, uint32_t shl, int64_t d1, int64_t d2)
{
    return fx_divw(cx, mec_geom_i128_shl(mec_geom_i128_mul_s64(n1, n2), shl), mec_geom_i128_mul_s64(d1, d2));
}

static int fits_s32(int64_t v)
{
    return (v >= INT32_MIN) && (v <= INT32_MAX);
}

static int32_t to_s32(fx_ctx_t *cx, int64_t v)
{
    if (!fits_s32(v)) {
        cx->overflow = 1;
        return 0;
    }
    return (int32_t)v;
}

/* |v|, INT64_MIN giving INT64_MAX (still "too large" for every bound it is compared with) */
static int64_t abs64(int64_t v)
{
    return (v >= 0) ? v : (v == INT64_MIN) ? INT64_MAX : -v;
}

/* ---- parameter checks ---------------------------------------------------------------------- */

static mec_status_t check_params(const mec_robot_params_t *p)
{
    int i;
    for (i = 0; i < MEC_WHEELS; ++i) {
        if ((p->wheel_x_um[i] > MEC_GEOM_POS_MAX_UM) || (p->wheel_x_um[i] < -MEC_GEOM_POS_MAX_UM) ||
            (p->wheel_y_um[i] > MEC_GEOM_POS_MAX_UM) || (p->wheel_y_um[i] < -MEC_GEOM_POS_MAX_UM)) {
            return MEC_ERR_GEOM_POSITION;
        }
    }
    if ((p->wheel_radius_um < MEC_GEOM_RADIUS_MIN_UM) || (p->wheel_radius_um > MEC_GEOM_RADIUS_MAX_UM)) {
        return MEC_ERR_GEOM_WHEEL_RADIUS;
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        const int32_t d = p->roller_angle_mdeg[i];
        int32_t ad;
        if ((d <= -MEC_GEOM_ROLLER_MAX_MDEG) || (d > MEC_GEOM_ROLLER_MAX_MDEG)) {
            return MEC_ERR_GEOM_ROLLER_ANGLE;
        }
        ad = (d < 0) ? -d : d;
        if ((ad < MEC_GEOM_ROLLER_MIN_MDEG) || (ad > MEC_GEOM_ROLLER_MAX_MDEG - MEC_GEOM_ROLLER_MIN_MDEG)) {
            return MEC_ERR_GEOM_ROLLER_ANGLE;
        }
    }
    return MEC_OK;
}

static mec_status_t check_params_late(const mec_robot_params_t *p)
{
    if ((p->mass_body_mg <= 0) || (p->mass_body_mg > MEC_GEOM_MASS_MAX_MG) || (p->mass_wheel_mg < 0) ||
        (p->mass_wheel_mg > MEC_GEOM_MASS_MAX_MG)) {
        return MEC_ERR_GEOM_MASS;
    }
    if ((p->inertia_body_gcm2 < 0) || (p->inertia_wheel_z_gmm2 < 0) || (p->inertia_wheel_spin_gmm2 < 0)) {
        return MEC_ERR_GEOM_INERTIA;
    }
    if ((p->motor_voltage_nom_mv <= 0) || (p->motor_torque_stall_unm <= 0) || (p->motor_torque_nom_unm < 0) ||
        (p->motor_torque_nom_unm >= p->motor_torque_stall_unm) || (p->motor_speed_nom_mrad_s <= 0) ||
        (p->gear_ratio_milli <= 0)) {
        return MEC_ERR_GEOM_MOTOR;
    }
    if ((p->supply_limit_mv <= 0) || (p->supply_limit_mv > MEC_GEOM_SUPPLY_MAX_MV)) {
        return MEC_ERR_GEOM_SUPPLY;
    }
    if ((p->encoder_cpr < MEC_GEOM_CPR_MIN) || (p->encoder_cpr > MEC_GEOM_CPR_MAX) ||
        ((p->encoder_bits != 16) && (p->encoder_bits != 32))) {
        return MEC_ERR_GEOM_ENCODER;
    }
    if ((p->control_period_us < MEC_GEOM_PERIOD_MIN_US) || (p->control_period_us > MEC_GEOM_PERIOD_MAX_US)) {
        return MEC_ERR_GEOM_PERIOD;
    }
    if (((p->odom_integration != (int32_t)MEC_ODOM_MIDPOINT) && (p->odom_integration != (int32_t)MEC_ODOM_EXACT)) ||
        (p->rate_kp_uv_per_rad_s < 0) || (p->rate_ki_uv_per_rad < 0) || (p->slip_threshold_mrad_s < 0)) {
        return MEC_ERR_ARG;
    }
    return MEC_OK;
}

/* ---- kinematic matrices ------------------------------------------------------------------- */

/* Roller angle in millidegrees to a binary angle, rounded (2^32 / 360000 per mdeg). */
static mec_bangle_t bangle_from_mdeg(int32_t mdeg)
{
    const int64_t num = (int64_t)mdeg * INT64_C(4294967296);
    const int64_t half = 180000;
    const int64_t q = (num >= 0) ? (num + half) / 360000 : -((-num + half) / 360000);
    /* conversion of a negative value to unsigned is defined: modulo 2^32 */
    return (mec_bangle_t)(uint64_t)q;
}

typedef struct {
    int64_t kt[3][4];     /* columns of R K, Q48 (column 2 in metres) */
    int64_t w[3][4];      /* (R K)^+ = R_qr^-1 Q^T, Q48 (row 2 per metre) */
    int64_t n[4];         /* null vector, Q48 */
} kin_t;

static mec_status_t compute_kin(const mec_robot_params_t *p, kin_t *k, fx_ctx_t *cx)
{
    int64_t q[3][4];
    int64_t u[4];
    int64_t r00, r01, r02, r11, r12, r22;
    int64_t best_norm = -1;
    int best = 0;
    int i;
    int j;

    for (i = 0; i < MEC_WHEELS; ++i) {
        int32_t s30;
        int32_t c30;
        int64_t cm48;
        mec_sincos(bangle_from_mdeg(p->roller_angle_mdeg[i]), &s30, &c30);
        k->kt[0][i] = FX_ONE;
        k->kt[1][i] = fx_div(cx, -(int64_t)c30, (int64_t)s30);
        /* c_i = a cos + b sin in um*2^30, to metres Q48: * 2^18 / 1e6 */
        cm48 = fx_ratio(cx, (int64_t)p->wheel_x_um[i] * c30 + (int64_t)p->wheel_y_um[i] * s30, 1, 18, 1000000, 1);
        k->kt[2][i] = fx_div(cx, -cm48, (int64_t)s30 * 262144);
    }

    /* Gram-Schmidt, modified form */
    r00 = fx_norm4(k->kt[0]);
    for (i = 0; i < 4; ++i) {
        q[0][i] = fx_div(cx, k->kt[0][i], r00);
    }
    r01 = fx_dot4(cx, q[0], k->kt[1]);
    for (i = 0; i < 4; ++i) {
        u[i] = fx_sub(cx, k->kt[1][i], fx_mul(cx, r01, q[0][i]));
    }
    r11 = fx_norm4(u);
    /* relative rank test: what is left of a column after projection, against its length */
    if ((r11 == 0) || (r11 < (fx_norm4(k->kt[1]) >> 20)) || (r11 < (FX_ONE >> 30))) {
        return MEC_ERR_GEOM_RANK;
    }
    for (i = 0; i < 4; ++i) {
        q[1][i] = fx_div(cx, u[i], r11);
    }
    r02 = fx_dot4(cx, q[0], k->kt[2]);
    for (i = 0; i < 4; ++i) {
        u[i] = fx_sub(cx, k->kt[2][i], fx_mul(cx, r02, q[0][i]));
    }
    r12 = fx_dot4(cx, q[1], u);
    for (i = 0; i < 4; ++i) {
        u[i] = fx_sub(cx, u[i], fx_mul(cx, r12, q[1][i]));
    }
    r22 = fx_norm4(u);
    if ((r22 == 0) || (r22 < (fx_norm4(k->kt[2]) >> 20)) || (r22 < (FX_ONE >> 30))) {
        return MEC_ERR_GEOM_RANK;
    }
    for (i = 0; i < 4; ++i) {
        q[2][i] = fx_div(cx, u[i], r22);
    }

    /* null vector: the unit vector e_j least inside span(Q), with span(Q) projected out */
    for (j = 0; j < 4; ++j) {
        int64_t e[4] = {0, 0, 0, 0};
        int64_t nrm;
        int kk;
        e[j] = FX_ONE;
        for (kk = 0; kk < 3; ++kk) {
            const int64_t proj = q[kk][j];
            for (i = 0; i < 4; ++i) {
                e[i] = fx_sub(cx, e[i], fx_mul(cx, proj, q[kk][i]));
            }
        }
        nrm = fx_norm4(e);
        if (nrm > best_norm) {
            best_norm = nrm;
            best = j;
            for (i = 0; i < 4; ++i) {
                k->n[i] = e[i];
            }
        }
    }
    (void)best;
    for (i = 0; i < 4; ++i) {
        k->n[i] = fx_div(cx, k->n[i], best_norm);
    }
    /* sign: the first component that is not zero at Q30 is positive */
    for (i = 0; i < 4; ++i) {
        if (abs64(k->n[i]) >= ((int64_t)1 << 17)) {
            if (k->n[i] < 0) {
                for (j = 0; j < 4; ++j) {
                    k->n[j] = -k->n[j];
                }
            }
            break;
        }
    }

    /* back substitution: R_qr W = Q^T */
    for (i = 0; i < 4; ++i) {
        k->w[2][i] = fx_div(cx, q[2][i], r22);
        k->w[1][i] = fx_div(cx, fx_sub(cx, q[1][i], fx_mul(cx, r12, k->w[2][i])), r11);
        k->w[0][i] = fx_div(cx, fx_sub(cx, fx_sub(cx, q[0][i], fx_mul(cx, r01, k->w[1][i])), fx_mul(cx, r02, k->w[2][i])), r00);
    }
    return MEC_OK;
}

/* ---- the public function ------------------------------------------------------------------ */

mec_status_t mec_geom_compute(const mec_robot_params_t *params, mec_geom_t *geom)
{
    const int64_t e6 = 1000000;
    fx_ctx_t cx = {0};
    kin_t kin;
    mec_geom_t g;
    mec_status_t st;
    int64_t rmu;
    int64_t mr[3][3];
    int64_t sum_a = 0;
    int64_t sum_b = 0;
    int64_t sum_sq = 0;
    int64_t j33_48;
    int64_t gear, ms, dm, un, wn;
    fx_ctx_t fc = {0}; /* the fused voltage matrices: not fitting only disables them */
    int64_t ff40_acc[MEC_WHEELS][MEC_DOF] = {{0}};
    int64_t ff40_cor[MEC_WHEELS][2] = {{0}};
    int64_t ff40_cen[MEC_WHEELS] = {0};
    int i;
    int j;

    if ((params == NULL) || (geom == NULL)) {
        return MEC_ERR_NULL;
    }
    st = check_params(params);
    if (st != MEC_OK) {
        return st;
    }
    st = compute_kin(params, &kin, &cx);
    if (st != MEC_OK) {
        return st;
    }
    st = check_params_late(params);
    if (st != MEC_OK) {
        return st;
    }
    rmu = params->wheel_radius_um;

    /* K = Kt / R: Q48 -> Q20 and metres -> um */
    for (i = 0; i < MEC_WHEELS; ++i) {
        for (j = 0; j < MEC_DOF; ++j) {
            const int64_t v = fx_ratio(&cx, kin.kt[j][i], e6, 0, rmu, (int64_t)1 << 28);
            if (abs64(v) >= ((int64_t)1 << 29)) {
                cx.overflow = 1;
            }
            g.k_q20[i][j] = to_s32(&cx, v);
        }
    }
    /* K^+ = R (Kt)^+ */
    for (j = 0; j < MEC_DOF; ++j) {
        for (i = 0; i < MEC_WHEELS; ++i) {
            g.kinv_q48[j][i] = fx_ratio(&cx, kin.w[j][i], rmu, 0, e6, 1);
            g.kinv_q30[j][i] = to_s32(&cx, fx_ratio(&cx, kin.w[j][i], rmu, 0, e6, (int64_t)1 << 18));
            if ((g.kinv_q30[j][i] >= (1 << 30)) || (g.kinv_q30[j][i] <= -(1 << 30))) {
                cx.overflow = 1; /* |K^+| < 1 keeps the forward-kinematics sum inside int64 */
            }
        }
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        g.null_q30[i] = to_s32(&cx, fx_shr(&cx, mec_geom_i128_from_s64(kin.n[i]), 18));
    }

    /* rigid-body mass matrix in Q40: [[m, 0, -c_y], [0, m, c_x], [-c_y, c_x, I_z]] */
    for (i = 0; i < MEC_WHEELS; ++i) {
        sum_a += params->wheel_x_um[i];
        sum_b += params->wheel_y_um[i];
        sum_sq += (int64_t)params->wheel_x_um[i] * params->wheel_x_um[i] +
                  (int64_t)params->wheel_y_um[i] * params->wheel_y_um[i];
    }
    {
        const int64_t m_mg = (int64_t)params->mass_body_mg + 4 * (int64_t)params->mass_wheel_mg;
        const int64_t mw = params->mass_wheel_mg;
        const int64_t m40 = fx_ratio(&cx, m_mg, 1, 40, e6, 1);
        const int64_t cx40 = fx_ratio(&cx, mw, sum_a, 40, e6, e6);
        const int64_t cy40 = fx_ratio(&cx, mw, sum_b, 40, e6, e6);
        /* I_z in units of 1e-18 kg m^2, then to Q40 */
        wide_t iz = mec_geom_i128_mul_s64(params->inertia_body_gcm2, INT64_C(100000000000));
        int64_t iz40;
        iz = mec_geom_i128_add(iz, mec_geom_i128_mul_s64(4 * (int64_t)params->inertia_wheel_z_gmm2, INT64_C(1000000000)));
        iz = mec_geom_i128_add(iz, mec_geom_i128_mul_s64(mw, sum_sq));
        iz40 = fx_divw(&cx, mec_geom_i128_shl(iz, 40), mec_geom_i128_from_s64(MEC_GEOM_E18));
        mr[0][0] = m40;
        mr[0][1] = 0;
        mr[0][2] = -cy40;
        mr[1][0] = 0;
        mr[1][1] = m40;
        mr[1][2] = cx40;
        mr[2][0] = -cy40;
        mr[2][1] = cx40;
        mr[2][2] = iz40;
        j33_48 = fx_ratio(&cx, params->inertia_wheel_spin_gmm2, 1, 48, INT64_C(1000000000), 1);

        for (i = 0; i < MEC_WHEELS; ++i) {
            wide_t cen = mec_geom_i128_from_s64(0);
            int64_t cen40;
            for (j = 0; j < MEC_DOF; ++j) {
                wide_t acc = mec_geom_i128_from_s64(0);
                int64_t amr40;
                int64_t jk48;
                int64_t amr24;
                int64_t jk24;
                int kk;
                for (kk = 0; kk < MEC_DOF; ++kk) {
                    acc = mec_geom_i128_add(acc, mec_geom_i128_mul_s64(kin.w[kk][i], mr[kk][j]));
                }
                amr40 = fx_shr(&cx, acc, FX);
                amr24 = fx_ratio(&cx, amr40, rmu, 0, e6, (int64_t)1 << 16);
                jk48 = fx_mul(&cx, j33_48, kin.kt[j][i]);
                jk24 = fx_ratio(&cx, jk48, e6, 0, rmu, (int64_t)1 << 24);
                /* |entries| < 16 N m per m/s^2 keep the torque sum inside int64 (mec_alloc.c) */
                if ((abs64(amr24 + jk24) >= ((int64_t)1 << 28)) || (abs64(jk24) >= ((int64_t)1 << 28))) {
                    cx.overflow = 1;
                }
                g.ff_acc_q24[i][j] = to_s32(&cx, amr24 + jk24);
                if (j < 2) {
                    g.ff_cor_q24[i][j] = to_s32(&cx, jk24);
                }
                /* the same entries in Q40, for the fused voltage matrices below */
                {
                    const int64_t jk40 = fx_ratio(&fc, jk48, e6, 0, rmu, (int64_t)1 << 8);
                    ff40_acc[i][j] = fx_add(&fc, fx_ratio(&fc, amr40, rmu, 0, e6, 1), jk40);
                    if (j < 2) {
                        ff40_cor[i][j] = jk40;
                    }
                }
            }
            cen = mec_geom_i128_add(mec_geom_i128_mul_s64(kin.w[0][i], cx40), mec_geom_i128_mul_s64(kin.w[1][i], cy40));
            cen40 = fx_shr(&cx, cen, FX);
            g.ff_cen_q30[i] = to_s32(&cx, fx_ratio(&cx, cen40, rmu, 0, e6, (int64_t)1 << 10));
            ff40_cen[i] = fx_ratio(&fc, cen40, rmu, 0, e6, 1);
            if ((g.ff_cen_q30[i] >= (1 << 30)) || (g.ff_cen_q30[i] <= -(1 << 30))) {
                cx.overflow = 1;
            }
        }
    }

    /* motor at the wheel: C_u = N M_s / U_n, C_v = N^2 (M_s - M_n) / w_n (N = gear / 1000) */
    gear = params->gear_ratio_milli;
    ms = params->motor_torque_stall_unm;
    dm = ms - params->motor_torque_nom_unm;
    un = params->motor_voltage_nom_mv;
    wn = params->motor_speed_nom_mrad_s;
    {
        fx_ctx_t mc = {0};
        const int64_t cu = fx_ratio(&mc, gear, ms, 24, un, e6);
        const int64_t cv = fx_divw(&mc, mec_geom_i128_shl(mec_geom_i128_mul(mec_geom_i128_mul_s64(gear, dm), gear), 24),
                                   mec_geom_i128_mul_s64(wn, INT64_C(1000000000)));
        const int64_t icu = fx_ratio(&mc, un, e6, 20, gear, ms);
        const int64_t kv = fx_divw(&mc, mec_geom_i128_shl(mec_geom_i128_mul(mec_geom_i128_mul_s64(gear, dm), un), 24),
                                   mec_geom_i128_mul(mec_geom_i128_mul_s64(wn, ms), 1000));
        if (mc.overflow || (cu <= 0) || !fits_s32(cu) || !fits_s32(cv) || (icu <= 0) || !fits_s32(icu) ||
            !fits_s32(kv)) {
            return MEC_ERR_GEOM_MOTOR;
        }
        g.cu_q24 = (int32_t)cu;
        g.cv_q24 = (int32_t)cv;
        g.inv_cu_q20 = (int32_t)icu;
        g.kv_q24 = (int32_t)kv;
    }
    /* Fused feedforward voltages (mec_alloc_ff_voltages): U = M / C_u + (C_v / C_u) K nu with
     * M = ff_acc a + ff_cor (omega v_y, -omega v_x) + ff_cen (-omega^2), so
     * U = V_a a + V_q q(nu) + kv K nu with V_a = ff_acc / C_u, V_q = (ff_cor, ff_cen) / C_u,
     * q(nu) = (omega v_y, -omega v_x, -omega^2) and 1 / C_u = U_n / (N M_stall): each entry one
     * rounding of the Q40 feedforward entry times that exact ratio. Used only when every entry
     * is inside the bounds that keep the tick's 64-bit sums exact (mec_alloc.c). */
    {
        const int64_t un_e6 = (int64_t)params->motor_voltage_nom_mv * e6;
        int fits = 1;
        for (i = 0; i < MEC_WHEELS; ++i) {
            for (j = 0; j < MEC_DOF; ++j) {
                const int64_t v = fx_ratio(&fc, ff40_acc[i][j], un_e6, 0, gear, (int64_t)ms << 20);
                fits = fits && (abs64(v) < ((int64_t)1 << 28));
                g.ffv_q[i][j] = fits ? (int32_t)v : 0;
                if (j < 2) {
                    const int64_t w = fx_ratio(&fc, ff40_cor[i][j], un_e6, 0, gear, (int64_t)ms << 20);
                    fits = fits && (abs64(w) < ((int64_t)1 << 28));
                    g.ffv_q[i][3 + j] = fits ? (int32_t)w : 0;
                }
            }
            {
                const int64_t c = fx_ratio(&fc, ff40_cen[i], un_e6, 0, gear, (int64_t)ms << 14);
                fits = fits && (abs64(c) < ((int64_t)1 << 30));
                g.ffv_q[i][5] = fits ? (int32_t)c : 0;
            }
        }
        g.ffv_fused = (fits && !fc.overflow) ? 1 : 0;
        for (i = 0; i < MEC_WHEELS; ++i) {
            g.ffv_q[i][6] = g.ffv_fused ? g.kv_q24 : 0;
            if (!g.ffv_fused) {
                for (j = 0; j < 6; ++j) {
                    g.ffv_q[i][j] = 0;
                }
            }
        }
    }

    g.supply_q16 = to_s32(&cx, fx_ratio(&cx, params->supply_limit_mv, 1, 16, 1000, 1));
    g.period_us = (uint32_t)params->control_period_us;
    {
        /* supply_q16 <= 100 V (2^23 in Q16): the shifted margin product is below 2^50 */
        uint64_t plaus = (uint64_t)1 << 30;
        if ((g.kv_q24 > 0) && (g.supply_q16 > 0)) {
            const uint64_t w = ((uint64_t)MEC_GEOM_RATE_MARGIN * ((uint64_t)(uint32_t)g.supply_q16 << 24)) /
                               (uint64_t)(uint32_t)g.kv_q24;
            plaus = (w < plaus) ? w : plaus;
        }
        g.rate_plaus_q16 = (int32_t)plaus;
    }
    {
        fx_ctx_t gc = {0};
        const int64_t kp = fx_ratio(&gc, params->rate_kp_uv_per_rad_s, 1, 24, e6, 1);
        const int64_t ki = fx_ratio(&gc, params->rate_ki_uv_per_rad, params->control_period_us, 30, e6, e6);
        if (gc.overflow || !fits_s32(kp) || !fits_s32(ki)) {
            return MEC_ERR_ARG;
        }
        g.kp_q24 = (int32_t)kp;
        g.ki_dt_q30 = (int32_t)ki;
        /* below these gains the PI's per-term limits cannot act (mec_control.c) */
        g.pi_fast = ((g.kp_q24 < MEC_GEOM_PI_FAST_KP_Q24) && (g.ki_dt_q30 < MEC_GEOM_PI_FAST_KI_Q30)) ? 1 : 0;
    }
    g.rate_per_count_q16 = to_s32(&cx, fx_divw(&cx, mec_geom_i128_shl(mec_geom_i128_mul_s64(MEC_GEOM_TWO_PI_E18, e6), 16),
                                               mec_geom_i128_mul_s64(MEC_GEOM_E18, (int64_t)params->encoder_cpr * params->control_period_us)));
    g.rad_per_count_q30 = to_s32(&cx, fx_divw(&cx, mec_geom_i128_shl(mec_geom_i128_from_s64(MEC_GEOM_TWO_PI_E18), 30),
                                              mec_geom_i128_mul_s64(MEC_GEOM_E18, params->encoder_cpr)));
    g.slip_threshold_q16 = to_s32(&cx, fx_ratio(&cx, params->slip_threshold_mrad_s, 1, 16, 1000, 1));
    {
        /* The quantisation floor of the tick's filtered residual (mec_control.h): with counts
         * that are the quantised angles of a rigid motion, the per-tick residual is
         * sum_i n_i rpc (e_i,k-1 - e_i,k), e the quantisation errors (an interval of width one
         * count), plus 2.5 units of rounding; the low-pass by 2^-4 bounds the telescoping part
         * by sum |n_i| rpc / 16, the rounding of the inputs by 2.5 units and its own rounding
         * by 0.5 / 2^-4 = 8 units. One unit more covers the rounding of n. */
        uint64_t sum_abs_n = 0u;
        uint64_t floor_q16;
        for (i = 0; i < MEC_WHEELS; ++i) {
            sum_abs_n += (uint64_t)((g.null_q30[i] < 0) ? -(int64_t)g.null_q30[i] : (int64_t)g.null_q30[i]);
        }
        floor_q16 = ((sum_abs_n * (uint64_t)(uint32_t)g.rate_per_count_q16) >> (30u + (uint32_t)MEC_CTL_SLIP_FLOOR_SHIFT)) + 12u;
        g.slip_floor_q16 = (floor_q16 > (uint64_t)INT32_MAX) ? INT32_MAX : (int32_t)floor_q16;
        g.slip_flag_q16 = (g.slip_threshold_q16 <= 0)                  ? 0
                          : (g.slip_threshold_q16 < g.slip_floor_q16) ? g.slip_floor_q16
                                                                      : g.slip_threshold_q16;
    }

    /* saturation tables */
    g.null_uniform = 1;
    for (i = 0; i < MEC_WHEELS; ++i) {
        g.null_abs_q30[i] = (g.null_q30[i] < 0) ? -g.null_q30[i] : g.null_q30[i];
        g.null_sign[i] = (g.null_q30[i] < 0) ? -1 : 1;
        if (g.null_abs_q30[i] != g.null_abs_q30[0]) {
            g.null_uniform = 0;
        }
    }
    for (i = 0; i < MEC_WHEELS; ++i) {
        for (j = 0; j < MEC_WHEELS; ++j) {
            const int64_t s = (int64_t)g.null_abs_q30[i] + g.null_abs_q30[j];
            int64_t inv = (s == 0) ? 0 : (((int64_t)1 << 54) + s / 2) / s;
            if (inv > INT32_MAX) {
                inv = INT32_MAX; /* |n_p| + |n_q| < 2^-7: such a pair never decides the min-max */
            }
            g.sat_inv_q24[i][j] = (int32_t)inv;
        }
    }

    if (cx.overflow) {
        return MEC_ERR_GEOM_CONDITION;
    }
    *geom = g;
    return MEC_OK;
}
