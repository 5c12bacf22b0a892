/*
 * plant.h - the robot as a physical system, in double precision, for SITL and the host-side
 * plant of the QEMU runs.
 *
 * Model (docs/conventions.md, body-frame form; docs/sitl.md describes what is left out):
 *  - state: world pose (x, y, psi) of G, body velocity nu = (v_x, v_y, omega), wheel angles phi_i;
 *  - rigid-body dynamics with the no-slip roller constraint phi_dot = K nu:
 *        M_b nu_dot = K^T M - h(nu),
 *        M_b = [[m, 0, -c_y], [0, m, c_x], [-c_y, c_x, I_z]] + J_w33 K^T K,
 *        h(nu) = (-m w v_y - w^2 c_x, m w v_x - w^2 c_y, w (c . v));
 *  - DC motors at the wheel: M_i = C_u U_i - C_v phi_dot_i, U_i clamped to +-supply_v (the
 *    supply limit); C_u, C_v are the wheel-side constants (gearbox included, as the core's);
 *  - encoders: integer counts floor(phi_i * counts_per_rev * encoder_gear / 2 pi), plus optional
 *    Gaussian count noise (a seeded generator, measurement noise only: it never accumulates),
 *    wrapping at 16 or 32 bits as the counter of a timer does;
 *  - integration: classical RK4 at a fixed step dt_s, voltages held over the step (the zero-order
 *    hold of a PWM updated once per control tick), substeps RK4 steps per plant_step.
 *  - wheel slip (traction_n > 0): each wheel's contact transmits along its constrained direction
 *    w_i = (sin delta_i, -cos delta_i, -c_i) (generalized, body frame) a force of at most
 *    traction_n (Coulomb friction at a fixed normal load, the same for the four wheels). A
 *    sticking wheel obeys the constraint phi_dot_i = (K nu)_i and transmits the force
 *    lambda_i = (M_i - J_w33 phi_ddot_i) / (R sin delta_i) that it needs; when |lambda_i| would
 *    exceed traction_n, the wheel slips: it becomes a degree of freedom of its own,
 *    J_w33 phi_ddot_i = M_i - R sin delta_i f_i, and the body receives f_i w_i with
 *    f_i = traction_n sign(s_i), s_i = R sin delta_i (phi_dot_i - (K nu)_i) the slip velocity.
 *    A slipping wheel sticks again when its slip velocity changes sign (its rate is then set to
 *    (K nu)_i). Sticking and slipping are decided once per step, at its start. With every wheel
 *    sticking these equations are exactly the constrained dynamics above. traction_n = 0: no
 *    limit (the contact never slips).
 *  - trailer (trailer_enable != 0; off by default): a passive trailer pulled at a hitch point H
 *    fixed on the body (hitch_x_m, hitch_y_m in body axes from G), its rod of trailer_length_m
 *    rigidly along its centre line (the rod-trailer joint fixed at 0), the axle centre T at
 *    H - l (cos theta, sin theta). Its one state, the heading theta, follows from the axle's
 *    no-side-slip constraint (-sin theta, cos theta) . v_T = 0:
 *        theta_dot = (-sin(theta - psi) (v_x - omega h_y) + cos(theta - psi) (v_y + omega h_x)) / l,
 *    integrated in the same RK4 stages as the robot's state. With the hitch at G this is the
 *    reference model's scenario 2 (mecanum.model.trailer Scenario.CONVENTIONAL_FIXED, alpha = 0),
 *    which has no forces: the trailer's forces on the robot are not modelled (the robot moves as
 *    if it pulled nothing). The hitch angle is theta - psi, 0 with the trailer straight behind.
 *
 * Contract: no allocation, no global state; one plant_t per robot; functions are reentrant on
 * distinct plants. Returns PLANT_OK or a negative PLANT_ERR_* code; a refused call changes
 * nothing.
 */
#ifndef MEC_SIM_PLANT_H
#define MEC_SIM_PLANT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum plant_status {
    PLANT_OK = 0,
    PLANT_ERR_NULL = -1,       /* a pointer argument is NULL */
    PLANT_ERR_GEOMETRY = -2,   /* R <= 0, sin(delta_i) = 0, rank(K) < 3, singular mass matrix */
    PLANT_ERR_MASS = -3,       /* a mass or inertia negative or not finite, total mass 0, or
                                  J_w33 = 0 with a traction limit (a slipping wheel needs inertia) */
    PLANT_ERR_MOTOR = -4,      /* C_u <= 0, C_v < 0 or supply_v <= 0 */
    PLANT_ERR_ENCODER = -5,    /* counts_per_rev or encoder_gear <= 0, counter_bits not 16/32 */
    PLANT_ERR_STEP = -6,       /* dt_s <= 0 or not finite, substeps 0, noise or traction < 0 */
    PLANT_ERR_INPUT = -7,      /* a voltage is NaN or infinite */
    PLANT_ERR_TRAILER = -8     /* trailer on with trailer_length_m <= 0 or a hitch offset not
                                  finite; or a trailer call on a plant without a trailer */
};

enum { PLANT_WHEELS = 4, PLANT_STATES = 14 };

typedef struct plant_config {
    double a_m[PLANT_WHEELS];       /* wheel positions relative to G, body frame */
    double b_m[PLANT_WHEELS];
    double delta_rad[PLANT_WHEELS]; /* roller angles (thesis Fig. 2.2) */
    double R_m;
    double m_G_kg;
    double m_w_kg;
    double J_Gzz_kg_m2;
    double J_w22_kg_m2;
    double J_w33_kg_m2;
    double cu_n_m_per_v;            /* wheel side */
    double cv_n_m_s_per_rad;
    double supply_v;
    double counts_per_rev;          /* encoder counts per turn of the encoder shaft */
    double encoder_gear;            /* encoder shaft turns per wheel turn (1: on the wheel) */
    uint32_t counter_bits;          /* 16 or 32 */
    double count_noise;             /* standard deviation of the count noise, counts; 0 off */
    uint64_t seed;                  /* noise generator seed */
    double traction_n;              /* largest contact force per wheel, N; 0: no slip */
    double dt_s;                    /* one plant_step */
    uint32_t substeps;              /* RK4 steps per plant_step, >= 1 */
    uint32_t trailer_enable;        /* 0: no trailer (the fields below unused) */
    double hitch_x_m;               /* hitch point H relative to G, body axes */
    double hitch_y_m;
    double trailer_length_m;        /* l, from H to the trailer's axle centre T, > 0 */
} plant_config_t;

/* State vector order: x, y, psi, v_x, v_y, omega, phi_1 .. phi_4, phi_dot_1 .. phi_dot_4 (the
 * wheel rates; equal to (K nu)_i while wheel i sticks). */
typedef struct plant {
    plant_config_t cfg;
    double K[PLANT_WHEELS][3];
    double Mb_inv[3][3];
    double Mr[3][3];                /* rigid part of the mass matrix (body and wheel masses) */
    double w[PLANT_WHEELS][3];      /* constrained direction of each contact, generalized */
    double rs[PLANT_WHEELS];        /* R sin(delta_i) */
    int slipping[PLANT_WHEELS];     /* 0 sticking, else the sign of the friction force */
    uint64_t slip_steps;            /* monotonic: wheel-steps spent slipping */
    double m_kg;
    double c_m[2];                  /* first moment of the wheel masses, kg m */
    double Iz;
    double state[PLANT_STATES];
    double t_s;
    double volt[PLANT_WHEELS];      /* applied (clamped) voltages of the last step */
    double torque[PLANT_WHEELS];    /* motor torques at the start of the last step */
    uint64_t rng;
    uint64_t steps;
    double trailer_theta_rad;       /* trailer heading (world), when the trailer is on */
} plant_t;

/* Checks *cfg and initialises *p at rest at the origin. Returns PLANT_OK or a PLANT_ERR_* code. */
int plant_init(plant_t *p, const plant_config_t *cfg);

/* Sets the pose (x, y, psi), body velocity nu and wheel angles (may be NULL: all zero). With a
 * trailer, also puts it straight behind (theta = psi); plant_set_trailer then sets another. */
int plant_set_state(plant_t *p, const double pose[3], const double nu[3], const double phi[PLANT_WHEELS]);

/* One step of dt_s with the voltages held (clamped to +-supply_v). PLANT_ERR_INPUT for NaN/inf. */
int plant_step(plant_t *p, const double volt_v[PLANT_WHEELS]);

/* State derivative at state y with voltages u (already clamped), for tests. */
int plant_derivative(const plant_t *p, const double y[PLANT_STATES], const double u[PLANT_WHEELS],
                     double dy[PLANT_STATES]);

/* Encoder counters now (wrapped to counter_bits; noise drawn per call when enabled). */
void plant_counts(plant_t *p, uint32_t counts[PLANT_WHEELS]);

/* Wheel rates, rad/s: (K nu)_i while wheel i sticks, its own rate while it slips. */
void plant_wheel_rates(const plant_t *p, double rate_rad_s[PLANT_WHEELS]);

/* Trailer state: heading theta (world, unwrapped as integrated), hitch angle theta - psi wrapped
 * to [-pi, pi), axle centre T (world). Any output pointer may be NULL. PLANT_ERR_TRAILER without
 * a trailer. */
int plant_trailer_state(const plant_t *p, double *theta_rad, double *hitch_angle_rad, double centre_xy_m[2]);

/* Sets the trailer heading theta (world). PLANT_ERR_TRAILER without a trailer or if not finite. */
int plant_set_trailer(plant_t *p, double theta_rad);

/* theta_dot at robot state y and trailer heading theta_rad, for tests. PLANT_ERR_TRAILER without
 * a trailer. */
int plant_trailer_rate(const plant_t *p, const double y[PLANT_STATES], double theta_rad, double *rate_rad_s);

#ifdef __cplusplus
}
#endif

#endif /* MEC_SIM_PLANT_H */
