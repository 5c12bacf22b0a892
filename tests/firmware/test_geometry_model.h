/*
 * test_geometry_model.h - robots used by the motion tests and an independent double-precision
 * model of docs/conventions.md (normal equations and cofactors, not the core's QR), so the
 * fixed-point results are compared with a different computation of the same definitions.
 */
#ifndef TEST_GEOMETRY_MODEL_H
#define TEST_GEOMETRY_MODEL_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "mecanum/mec_geometry.h"

/* Wheel i at (x[i], y[i]) um in the body frame with roller angle d[i] mdeg (wheels as in the conventions). */
static inline void robot_set_wheels(mec_robot_params_t *p, const int32_t x[MEC_WHEELS], const int32_t y[MEC_WHEELS],
                                    const int32_t d[MEC_WHEELS])
{
    memcpy(p->wheel_x_um, x, sizeof p->wheel_x_um);
    memcpy(p->wheel_y_um, y, sizeof p->wheel_y_um);
    memcpy(p->roller_angle_mdeg, d, sizeof p->roller_angle_mdeg);
}

/* The thesis simulation robot (section 2.2) with a Maxon DCmax16S-like motor (section 2.5). */
static inline void robot_thesis(mec_robot_params_t *p)
{
    static const int32_t x[4] = {100000, 100000, -100000, -100000};
    static const int32_t y[4] = {50000, -50000, 50000, -50000};
    static const int32_t d[4] = {45000, -45000, -45000, 45000};
    memset(p, 0, sizeof *p);
    robot_set_wheels(p, x, y, d);
    p->wheel_radius_um = 10000;
    p->mass_body_mg = 2000000;
    p->mass_wheel_mg = 50000;
    p->inertia_body_gcm2 = 80000;
    p->inertia_wheel_z_gmm2 = 2000;
    p->inertia_wheel_spin_gmm2 = 2500;
    p->motor_voltage_nom_mv = 6000;
    p->motor_torque_stall_unm = 10500;
    p->motor_torque_nom_unm = 4040;
    p->motor_speed_nom_mrad_s = 506800;
    p->gear_ratio_milli = 4400;
    p->supply_limit_mv = 12000;
    p->encoder_cpr = 2048;
    p->encoder_bits = 16;
    p->odom_integration = MEC_ODOM_EXACT;
    p->control_period_us = 1000;
    p->rate_kp_uv_per_rad_s = 20000;
    p->rate_ki_uv_per_rad = 400000;
    p->slip_threshold_mrad_s = 2000;
}

/* A 100 mm wheel kit robot with its centre of mass off the middle. */
static inline void robot_kit(mec_robot_params_t *p)
{
    static const int32_t x[4] = {95000, 95000, -125000, -125000};
    static const int32_t y[4] = {112000, -88000, 112000, -88000};
    static const int32_t d[4] = {45000, -45000, -45000, 45000};
    robot_thesis(p);
    robot_set_wheels(p, x, y, d);
    p->wheel_radius_um = 50000;
    p->mass_body_mg = 4500000;
    p->mass_wheel_mg = 300000;
    p->inertia_body_gcm2 = 350000;
    p->inertia_wheel_z_gmm2 = 250000;
    p->inertia_wheel_spin_gmm2 = 375000;
    p->motor_voltage_nom_mv = 12000;
    p->motor_torque_stall_unm = 150000;
    p->motor_torque_nom_unm = 40000;
    p->motor_speed_nom_mrad_s = 700000;
    p->gear_ratio_milli = 30000;
    p->encoder_cpr = 4 * 11 * 30;
    p->encoder_bits = 32;
}

/* A general robot: unequal roller angles, wheels not on a rectangle. */
static inline void robot_general(mec_robot_params_t *p)
{
    static const int32_t x[4] = {130000, 110000, -90000, -140000};
    static const int32_t y[4] = {70000, -60000, 85000, -55000};
    static const int32_t d[4] = {30000, -50000, -40000, 60000};
    robot_kit(p);
    robot_set_wheels(p, x, y, d);
    p->wheel_radius_um = 20000;
}

/* ---- double model ---- */
typedef struct {
    double k[4][3];
    double kinv[3][4];
    double alloc[4][3];   /* A = K (K^T K)^-1 */
    double n[4];
    double m, cx, cy, iz, j33;
    double cu, cv;
    double r;
} model_t;

static inline void model_build(const mec_robot_params_t *p, model_t *md)
{
    double ktk[3][3] = {{0}};
    double inv[3][3];
    double det;
    double nn = 0;
    double sa = 0, sb = 0, sq = 0;
    int i, j, k;
    const double pi = 3.14159265358979323846;
    md->r = p->wheel_radius_um * 1e-6;
    for (i = 0; i < 4; ++i) {
        const double dl = p->roller_angle_mdeg[i] * 1e-3 * pi / 180.0;
        const double a = p->wheel_x_um[i] * 1e-6;
        const double b = p->wheel_y_um[i] * 1e-6;
        const double ci = a * cos(dl) + b * sin(dl);
        md->k[i][0] = 1.0 / md->r;
        md->k[i][1] = -cos(dl) / sin(dl) / md->r;
        md->k[i][2] = -ci / sin(dl) / md->r;
    }
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            for (k = 0; k < 4; ++k) ktk[i][j] += md->k[k][i] * md->k[k][j];
    inv[0][0] = ktk[1][1] * ktk[2][2] - ktk[1][2] * ktk[2][1];
    inv[0][1] = ktk[0][2] * ktk[2][1] - ktk[0][1] * ktk[2][2];
    inv[0][2] = ktk[0][1] * ktk[1][2] - ktk[0][2] * ktk[1][1];
    inv[1][0] = ktk[1][2] * ktk[2][0] - ktk[1][0] * ktk[2][2];
    inv[1][1] = ktk[0][0] * ktk[2][2] - ktk[0][2] * ktk[2][0];
    inv[1][2] = ktk[0][2] * ktk[1][0] - ktk[0][0] * ktk[1][2];
    inv[2][0] = ktk[1][0] * ktk[2][1] - ktk[1][1] * ktk[2][0];
    inv[2][1] = ktk[0][1] * ktk[2][0] - ktk[0][0] * ktk[2][1];
    inv[2][2] = ktk[0][0] * ktk[1][1] - ktk[0][1] * ktk[1][0];
    det = ktk[0][0] * inv[0][0] + ktk[0][1] * inv[1][0] + ktk[0][2] * inv[2][0];
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) inv[i][j] /= det;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 4; ++j) {
            md->kinv[i][j] = 0;
            for (k = 0; k < 3; ++k) md->kinv[i][j] += inv[i][k] * md->k[j][k];
            md->alloc[j][i] = md->kinv[i][j];
        }
    /* n by cofactors: n_i = (-1)^i det(K without row i) */
    for (i = 0; i < 4; ++i) {
        double m3[3][3];
        int r = 0;
        for (j = 0; j < 4; ++j) {
            if (j == i) continue;
            for (k = 0; k < 3; ++k) m3[r][k] = md->k[j][k];
            ++r;
        }
        md->n[i] = ((i % 2) ? -1.0 : 1.0) *
                   (m3[0][0] * (m3[1][1] * m3[2][2] - m3[1][2] * m3[2][1]) -
                    m3[0][1] * (m3[1][0] * m3[2][2] - m3[1][2] * m3[2][0]) +
                    m3[0][2] * (m3[1][0] * m3[2][1] - m3[1][1] * m3[2][0]));
        nn += md->n[i] * md->n[i];
    }
    nn = sqrt(nn);
    for (i = 0; i < 4; ++i) md->n[i] /= nn;
    for (i = 0; i < 4; ++i) {
        if (fabs(md->n[i]) > 1e-9) {
            if (md->n[i] < 0) {
                for (j = 0; j < 4; ++j) md->n[j] = -md->n[j];
            }
            break;
        }
    }
    for (i = 0; i < 4; ++i) {
        sa += p->wheel_x_um[i] * 1e-6;
        sb += p->wheel_y_um[i] * 1e-6;
        sq += (p->wheel_x_um[i] * 1e-6) * (p->wheel_x_um[i] * 1e-6) + (p->wheel_y_um[i] * 1e-6) * (p->wheel_y_um[i] * 1e-6);
    }
    md->m = (p->mass_body_mg + 4.0 * p->mass_wheel_mg) * 1e-6;
    md->cx = p->mass_wheel_mg * 1e-6 * sa;
    md->cy = p->mass_wheel_mg * 1e-6 * sb;
    md->iz = p->inertia_body_gcm2 * 1e-7 + 4.0 * p->inertia_wheel_z_gmm2 * 1e-9 + p->mass_wheel_mg * 1e-6 * sq;
    md->j33 = p->inertia_wheel_spin_gmm2 * 1e-9;
    {
        const double n_gear = p->gear_ratio_milli * 1e-3;
        const double ms = p->motor_torque_stall_unm * 1e-6;
        const double mn = p->motor_torque_nom_unm * 1e-6;
        md->cu = n_gear * ms / (p->motor_voltage_nom_mv * 1e-3);
        md->cv = n_gear * n_gear * (ms - mn) / (p->motor_speed_nom_mrad_s * 1e-3);
    }
}

/* phi_dot = K nu */
static inline void model_ik(const model_t *md, const double nu[3], double rate[4])
{
    int i;
    for (i = 0; i < 4; ++i) rate[i] = md->k[i][0] * nu[0] + md->k[i][1] * nu[1] + md->k[i][2] * nu[2];
}

/*
 * Minimum-energy torques and voltages (conventions.md): a = body acceleration (a_x, a_y,
 * omega_dot) with (a_x, a_y) = Rot(-psi) world acceleration.
 */
static inline void model_alloc(const model_t *md, const double nu[3], const double acc[3], double torque[4], double volt[4])
{
    const double w = nu[2];
    /* nu_dot = (a - omega z x v, omega_dot), z x v = (-v_y, v_x) */
    const double nud[3] = {acc[0] + w * nu[1], acc[1] - w * nu[0], acc[2]};
    double fb[3];
    double ktk_nud[3] = {0, 0, 0};
    double rate[4];
    double knud[4];
    int i;
    model_ik(md, nud, knud);
    for (i = 0; i < 3; ++i) {
        int k;
        for (k = 0; k < 4; ++k) ktk_nud[i] += md->k[k][i] * knud[k];
    }
    fb[0] = md->m * acc[0] - acc[2] * md->cy - w * w * md->cx + md->j33 * ktk_nud[0];
    fb[1] = md->m * acc[1] + acc[2] * md->cx - w * w * md->cy + md->j33 * ktk_nud[1];
    fb[2] = md->iz * acc[2] + (-md->cy * acc[0] + md->cx * acc[1]) + md->j33 * ktk_nud[2];
    model_ik(md, nu, rate);
    for (i = 0; i < 4; ++i) {
        torque[i] = md->alloc[i][0] * fb[0] + md->alloc[i][1] * fb[1] + md->alloc[i][2] * fb[2];
        volt[i] = (torque[i] + md->cv * rate[i]) / md->cu;
    }
}

#endif /* TEST_GEOMETRY_MODEL_H */
