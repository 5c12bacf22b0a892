/*
 * plant.c - the double-precision plant (contract in plant.h).
 */
#include "plant.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

static int finite_nonneg(double v)
{
    return isfinite(v) && v >= 0.0;
}

/* ---- init --------------------------------------------------------------------------------- */

static int invert3(const double a[3][3], double inv[3][3])
{
    const double c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    const double c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    const double c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    const double det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    const double scale = fabs(a[0][0]) + fabs(a[1][1]) + fabs(a[2][2]);
    if (!isfinite(det) || fabs(det) <= 1e-14 * scale * scale * scale) {
        return PLANT_ERR_GEOMETRY;
    }
    inv[0][0] = c00 / det;
    inv[1][0] = c01 / det;
    inv[2][0] = c02 / det;
    inv[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) / det;
    inv[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) / det;
    inv[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) / det;
    inv[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) / det;
    inv[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) / det;
    inv[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) / det;
    return PLANT_OK;
}

int plant_init(plant_t *p, const plant_config_t *cfg)
{
    plant_t n;
    double mb[3][3];
    double ktk[3][3];
    int i;
    int r;
    int c;
    if (p == NULL || cfg == NULL) {
        return PLANT_ERR_NULL;
    }
    memset(&n, 0, sizeof n);
    n.cfg = *cfg;
    if (!(isfinite(cfg->R_m) && cfg->R_m > 0.0)) {
        return PLANT_ERR_GEOMETRY;
    }
    if (!finite_nonneg(cfg->m_G_kg) || !finite_nonneg(cfg->m_w_kg) || !finite_nonneg(cfg->J_Gzz_kg_m2) ||
        !finite_nonneg(cfg->J_w22_kg_m2) || !finite_nonneg(cfg->J_w33_kg_m2) ||
        cfg->m_G_kg + 4.0 * cfg->m_w_kg <= 0.0) {
        return PLANT_ERR_MASS;
    }
    if (!(isfinite(cfg->cu_n_m_per_v) && cfg->cu_n_m_per_v > 0.0) || !finite_nonneg(cfg->cv_n_m_s_per_rad) ||
        !(cfg->supply_v > 0.0) || isnan(cfg->supply_v)) {
        return PLANT_ERR_MOTOR;
    }
    if (!(isfinite(cfg->counts_per_rev) && cfg->counts_per_rev > 0.0) ||
        !(isfinite(cfg->encoder_gear) && cfg->encoder_gear > 0.0) ||
        (cfg->counter_bits != 16u && cfg->counter_bits != 32u)) {
        return PLANT_ERR_ENCODER;
    }
    if (!(isfinite(cfg->dt_s) && cfg->dt_s > 0.0) || cfg->substeps == 0u || !finite_nonneg(cfg->count_noise) ||
        !finite_nonneg(cfg->traction_n)) {
        return PLANT_ERR_STEP;
    }
    if (cfg->traction_n > 0.0 && !(cfg->J_w33_kg_m2 > 0.0)) {
        return PLANT_ERR_MASS;
    }
    if (cfg->trailer_enable != 0u &&
        (!(isfinite(cfg->trailer_length_m) && cfg->trailer_length_m > 0.0) || !isfinite(cfg->hitch_x_m) ||
         !isfinite(cfg->hitch_y_m))) {
        return PLANT_ERR_TRAILER;
    }
    n.m_kg = cfg->m_G_kg + 4.0 * cfg->m_w_kg;
    n.Iz = cfg->J_Gzz_kg_m2 + 4.0 * cfg->J_w22_kg_m2;
    for (i = 0; i < PLANT_WHEELS; ++i) {
        const double s = sin(cfg->delta_rad[i]);
        const double co = cos(cfg->delta_rad[i]);
        const double ci = cfg->a_m[i] * co + cfg->b_m[i] * s;
        if (!isfinite(cfg->a_m[i]) || !isfinite(cfg->b_m[i]) || !isfinite(cfg->delta_rad[i]) ||
            fabs(s) < 1e-9) {
            return PLANT_ERR_GEOMETRY;
        }
        n.K[i][0] = 1.0 / cfg->R_m;
        n.K[i][1] = -(co / s) / cfg->R_m;
        n.K[i][2] = -(ci / s) / cfg->R_m;
        n.w[i][0] = s;
        n.w[i][1] = -co;
        n.w[i][2] = -ci;
        n.rs[i] = cfg->R_m * s;
        n.c_m[0] += cfg->m_w_kg * cfg->a_m[i];
        n.c_m[1] += cfg->m_w_kg * cfg->b_m[i];
        n.Iz += cfg->m_w_kg * (cfg->a_m[i] * cfg->a_m[i] + cfg->b_m[i] * cfg->b_m[i]);
    }
    for (r = 0; r < 3; ++r) {
        for (c = 0; c < 3; ++c) {
            ktk[r][c] = 0.0;
            for (i = 0; i < PLANT_WHEELS; ++i) {
                ktk[r][c] += n.K[i][r] * n.K[i][c];
            }
        }
    }
    /* rank(K) < 3 shows as a singular K^T K. */
    {
        double dummy[3][3];
        if (invert3((const double(*)[3])ktk, dummy) != PLANT_OK) {
            return PLANT_ERR_GEOMETRY;
        }
    }
    mb[0][0] = n.m_kg;
    mb[0][1] = 0.0;
    mb[0][2] = -n.c_m[1];
    mb[1][0] = 0.0;
    mb[1][1] = n.m_kg;
    mb[1][2] = n.c_m[0];
    mb[2][0] = -n.c_m[1];
    mb[2][1] = n.c_m[0];
    mb[2][2] = n.Iz;
    for (r = 0; r < 3; ++r) {
        for (c = 0; c < 3; ++c) {
            n.Mr[r][c] = mb[r][c];
            mb[r][c] += cfg->J_w33_kg_m2 * ktk[r][c];
        }
    }
    if (invert3((const double(*)[3])mb, n.Mb_inv) != PLANT_OK) {
        return PLANT_ERR_GEOMETRY;
    }
    n.rng = cfg->seed != 0u ? cfg->seed : 0x9E3779B97F4A7C15ull;
    *p = n;
    return PLANT_OK;
}

int plant_set_state(plant_t *p, const double pose[3], const double nu[3], const double phi[PLANT_WHEELS])
{
    int i;
    if (p == NULL) {
        return PLANT_ERR_NULL;
    }
    for (i = 0; i < 3; ++i) {
        p->state[i] = pose != NULL ? pose[i] : 0.0;
        p->state[3 + i] = nu != NULL ? nu[i] : 0.0;
    }
    for (i = 0; i < PLANT_WHEELS; ++i) {
        p->state[6 + i] = phi != NULL ? phi[i] : 0.0;
        p->state[10 + i] = p->K[i][0] * p->state[3] + p->K[i][1] * p->state[4] + p->K[i][2] * p->state[5];
        p->slipping[i] = 0;
    }
    if (p->cfg.trailer_enable != 0u) {
        p->trailer_theta_rad = p->state[2];
    }
    return PLANT_OK;
}

/* ---- trailer ------------------------------------------------------------------------------ */

static double trailer_rate(const plant_t *p, const double y[PLANT_STATES], double theta)
{
    const double rel = theta - y[2];
    const double w = y[5];
    const double vhx = y[3] - w * p->cfg.hitch_y_m;
    const double vhy = y[4] + w * p->cfg.hitch_x_m;
    return (-sin(rel) * vhx + cos(rel) * vhy) / p->cfg.trailer_length_m;
}

int plant_trailer_rate(const plant_t *p, const double y[PLANT_STATES], double theta_rad, double *rate_rad_s)
{
    if (p == NULL || y == NULL || rate_rad_s == NULL) {
        return PLANT_ERR_NULL;
    }
    if (p->cfg.trailer_enable == 0u) {
        return PLANT_ERR_TRAILER;
    }
    *rate_rad_s = trailer_rate(p, y, theta_rad);
    return PLANT_OK;
}

int plant_set_trailer(plant_t *p, double theta_rad)
{
    if (p == NULL) {
        return PLANT_ERR_NULL;
    }
    if (p->cfg.trailer_enable == 0u || !isfinite(theta_rad)) {
        return PLANT_ERR_TRAILER;
    }
    p->trailer_theta_rad = theta_rad;
    return PLANT_OK;
}

int plant_trailer_state(const plant_t *p, double *theta_rad, double *hitch_angle_rad, double centre_xy_m[2])
{
    const double pi = 3.14159265358979323846;
    if (p == NULL) {
        return PLANT_ERR_NULL;
    }
    if (p->cfg.trailer_enable == 0u) {
        return PLANT_ERR_TRAILER;
    }
    if (theta_rad != NULL) {
        *theta_rad = p->trailer_theta_rad;
    }
    if (hitch_angle_rad != NULL) {
        double a = fmod(p->trailer_theta_rad - p->state[2] + pi, 2.0 * pi);
        *hitch_angle_rad = (a < 0.0 ? a + 2.0 * pi : a) - pi;
    }
    if (centre_xy_m != NULL) {
        const double cp = cos(p->state[2]);
        const double sp = sin(p->state[2]);
        const double hx = p->state[0] + cp * p->cfg.hitch_x_m - sp * p->cfg.hitch_y_m;
        const double hy = p->state[1] + sp * p->cfg.hitch_x_m + cp * p->cfg.hitch_y_m;
        centre_xy_m[0] = hx - p->cfg.trailer_length_m * cos(p->trailer_theta_rad);
        centre_xy_m[1] = hy - p->cfg.trailer_length_m * sin(p->trailer_theta_rad);
    }
    return PLANT_OK;
}

/* ---- dynamics ----------------------------------------------------------------------------- */

static int any_slipping(const plant_t *p)
{
    return p->slipping[0] != 0 || p->slipping[1] != 0 || p->slipping[2] != 0 || p->slipping[3] != 0;
}

int plant_derivative(const plant_t *p, const double y[PLANT_STATES], const double u[PLANT_WHEELS],
                     double dy[PLANT_STATES])
{
    const double vx = y[3];
    const double vy = y[4];
    const double w = y[5];
    const double cpsi = cos(y[2]);
    const double spsi = sin(y[2]);
    const double jw = p->cfg.J_w33_kg_m2;
    const double fmax = p->cfg.traction_n;
    double knu[PLANT_WHEELS];
    double rate[PLANT_WHEELS];
    double torque[PLANT_WHEELS];
    double f[3];
    int i;
    int r;
    if (p == NULL || y == NULL || u == NULL || dy == NULL) {
        return PLANT_ERR_NULL;
    }
    f[0] = -(-p->m_kg * w * vy - w * w * p->c_m[0]);
    f[1] = -(p->m_kg * w * vx - w * w * p->c_m[1]);
    f[2] = -(w * (p->c_m[0] * vx + p->c_m[1] * vy));
    for (i = 0; i < PLANT_WHEELS; ++i) {
        knu[i] = p->K[i][0] * vx + p->K[i][1] * vy + p->K[i][2] * w;
        rate[i] = p->slipping[i] != 0 ? y[10 + i] : knu[i];
        torque[i] = p->cfg.cu_n_m_per_v * u[i] - p->cfg.cv_n_m_s_per_rad * rate[i];
    }
    dy[0] = cpsi * vx - spsi * vy;
    dy[1] = spsi * vx + cpsi * vy;
    dy[2] = w;
    if (!any_slipping(p)) {
        /* every contact sticks: the constrained dynamics, M_b nu_dot = K^T M - h */
        for (i = 0; i < PLANT_WHEELS; ++i) {
            for (r = 0; r < 3; ++r) {
                f[r] += p->K[i][r] * torque[i];
            }
        }
        for (r = 0; r < 3; ++r) {
            dy[3 + r] = p->Mb_inv[r][0] * f[0] + p->Mb_inv[r][1] * f[1] + p->Mb_inv[r][2] * f[2];
        }
    } else {
        /* (M_r + J_w33 sum_sticking K_j^T K_j) nu_dot = sum_sticking M_j K_j^T + sum_slipping f_i w_i - h */
        double a[3][3];
        double inv[3][3];
        int c;
        for (r = 0; r < 3; ++r) {
            for (c = 0; c < 3; ++c) {
                a[r][c] = p->Mr[r][c];
            }
        }
        for (i = 0; i < PLANT_WHEELS; ++i) {
            if (p->slipping[i] == 0) {
                for (r = 0; r < 3; ++r) {
                    f[r] += p->K[i][r] * torque[i];
                    for (c = 0; c < 3; ++c) {
                        a[r][c] += jw * p->K[i][r] * p->K[i][c];
                    }
                }
            } else {
                for (r = 0; r < 3; ++r) {
                    f[r] += (double)p->slipping[i] * fmax * p->w[i][r];
                }
            }
        }
        if (invert3((const double(*)[3])a, inv) != PLANT_OK) {
            return PLANT_ERR_GEOMETRY;
        }
        for (r = 0; r < 3; ++r) {
            dy[3 + r] = inv[r][0] * f[0] + inv[r][1] * f[1] + inv[r][2] * f[2];
        }
    }
    for (i = 0; i < PLANT_WHEELS; ++i) {
        dy[6 + i] = rate[i];
        if (p->slipping[i] == 0) {
            dy[10 + i] = p->K[i][0] * dy[3] + p->K[i][1] * dy[4] + p->K[i][2] * dy[5];
        } else {
            dy[10 + i] = (torque[i] - p->rs[i] * (double)p->slipping[i] * fmax) / jw;
        }
    }
    return PLANT_OK;
}

/*
 * Sticking and slipping for the coming step: a slipping wheel whose slip velocity has changed
 * sign sticks again; then every sticking wheel whose contact force would exceed the traction
 * limit slips, with the friction force's sign that of the force it needed. Decided with the
 * voltages of the step, repeated while the set changes (at most once per wheel).
 */
static void update_contacts(plant_t *p, const double u[PLANT_WHEELS])
{
    int i;
    int pass;
    if (!(p->cfg.traction_n > 0.0)) {
        return;
    }
    for (i = 0; i < PLANT_WHEELS; ++i) {
        const double knu = p->K[i][0] * p->state[3] + p->K[i][1] * p->state[4] + p->K[i][2] * p->state[5];
        const double slip = p->rs[i] * (p->state[10 + i] - knu);
        if (p->slipping[i] != 0 && slip * (double)p->slipping[i] < 0.0) {
            p->slipping[i] = 0;
            p->state[10 + i] = knu;
        }
    }
    for (pass = 0; pass < PLANT_WHEELS; ++pass) {
        double dy[PLANT_STATES];
        int changed = 0;
        if (plant_derivative(p, p->state, u, dy) != PLANT_OK) {
            return;
        }
        for (i = 0; i < PLANT_WHEELS; ++i) {
            if (p->slipping[i] == 0) {
                const double knu = p->K[i][0] * p->state[3] + p->K[i][1] * p->state[4] + p->K[i][2] * p->state[5];
                const double torque = p->cfg.cu_n_m_per_v * u[i] - p->cfg.cv_n_m_s_per_rad * knu;
                const double lambda = (torque - p->cfg.J_w33_kg_m2 * dy[10 + i]) / p->rs[i];
                if (fabs(lambda) > p->cfg.traction_n) {
                    p->slipping[i] = lambda > 0.0 ? 1 : -1;
                    p->state[10 + i] = knu;
                    changed = 1;
                }
            }
        }
        if (!changed) {
            break;
        }
    }
}

int plant_step(plant_t *p, const double volt_v[PLANT_WHEELS])
{
    double u[PLANT_WHEELS];
    double h;
    uint32_t s;
    int i;
    if (p == NULL || volt_v == NULL) {
        return PLANT_ERR_NULL;
    }
    for (i = 0; i < PLANT_WHEELS; ++i) {
        if (!isfinite(volt_v[i])) {
            return PLANT_ERR_INPUT;
        }
        u[i] = volt_v[i] > p->cfg.supply_v ? p->cfg.supply_v : (volt_v[i] < -p->cfg.supply_v ? -p->cfg.supply_v : volt_v[i]);
    }
    {
        double rate[PLANT_WHEELS];
        plant_wheel_rates(p, rate);
        for (i = 0; i < PLANT_WHEELS; ++i) {
            p->volt[i] = u[i];
            p->torque[i] = p->cfg.cu_n_m_per_v * u[i] - p->cfg.cv_n_m_s_per_rad * rate[i];
        }
    }
    update_contacts(p, u);
    for (i = 0; i < PLANT_WHEELS; ++i) {
        p->slip_steps += p->slipping[i] != 0 ? 1u : 0u;
    }
    h = p->cfg.dt_s / (double)p->cfg.substeps;
    for (s = 0u; s < p->cfg.substeps; ++s) {
        double k1[PLANT_STATES];
        double k2[PLANT_STATES];
        double k3[PLANT_STATES];
        double k4[PLANT_STATES];
        double t[PLANT_STATES];
        const int trailer = p->cfg.trailer_enable != 0u;
        const double th = p->trailer_theta_rad;
        double kt1 = 0.0;
        double kt2 = 0.0;
        double kt3 = 0.0;
        double kt4 = 0.0;
        int j;
        (void)plant_derivative(p, p->state, u, k1);
        if (trailer) {
            kt1 = trailer_rate(p, p->state, th);
        }
        for (j = 0; j < PLANT_STATES; ++j) {
            t[j] = p->state[j] + 0.5 * h * k1[j];
        }
        (void)plant_derivative(p, t, u, k2);
        if (trailer) {
            kt2 = trailer_rate(p, t, th + 0.5 * h * kt1);
        }
        for (j = 0; j < PLANT_STATES; ++j) {
            t[j] = p->state[j] + 0.5 * h * k2[j];
        }
        (void)plant_derivative(p, t, u, k3);
        if (trailer) {
            kt3 = trailer_rate(p, t, th + 0.5 * h * kt2);
        }
        for (j = 0; j < PLANT_STATES; ++j) {
            t[j] = p->state[j] + h * k3[j];
        }
        (void)plant_derivative(p, t, u, k4);
        if (trailer) {
            kt4 = trailer_rate(p, t, th + h * kt3);
            p->trailer_theta_rad = th + h / 6.0 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4);
        }
        for (j = 0; j < PLANT_STATES; ++j) {
            p->state[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    p->steps++;
    p->t_s = (double)p->steps * p->cfg.dt_s;
    return PLANT_OK;
}

/* ---- sensors ------------------------------------------------------------------------------ */

/* xorshift64* (Vigna): small, seedable, the same sequence on every platform. */
static double uniform01(uint64_t *s)
{
    uint64_t x = *s;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *s = x;
    return ((double)((x * 2685821657736338717ull) >> 11) + 0.5) / 9007199254740992.0;
}

static double gaussian(uint64_t *s)
{
    const double u1 = uniform01(s);
    const double u2 = uniform01(s);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

void plant_counts(plant_t *p, uint32_t counts[PLANT_WHEELS])
{
    int i;
    const double per_rad = p->cfg.counts_per_rev * p->cfg.encoder_gear / 6.283185307179586;
    for (i = 0; i < PLANT_WHEELS; ++i) {
        double c = floor(p->state[6 + i] * per_rad);
        int64_t n;
        if (p->cfg.count_noise > 0.0) {
            c += floor(p->cfg.count_noise * gaussian(&p->rng) + 0.5);
        }
        /* fmod keeps the value inside int64 for any run length; the wrap is that of the counter. */
        c = fmod(c, 4294967296.0);
        n = (int64_t)c;
        counts[i] = (uint32_t)((uint64_t)n & (p->cfg.counter_bits == 16u ? 0xFFFFull : 0xFFFFFFFFull));
    }
}

void plant_wheel_rates(const plant_t *p, double rate_rad_s[PLANT_WHEELS])
{
    int i;
    for (i = 0; i < PLANT_WHEELS; ++i) {
        rate_rad_s[i] = p->slipping[i] != 0
                            ? p->state[10 + i]
                            : p->K[i][0] * p->state[3] + p->K[i][1] * p->state[4] + p->K[i][2] * p->state[5];
    }
}
