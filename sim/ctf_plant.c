/*
 * ctf_plant.c - truth dynamics of the two-satellite Coulomb tether formation near the
 * Earth-Moon L2 point (docs/model.md §1-§5; Huang, Ma, Liu, Aerosp. Sci. Technol. 2014).
 *
 * Units: the state is non-dimensional (Eq. 17): x = X/l, eps = Ld/l, tau = omega t, with
 * l in metres. Commands and SRP forces are physical (N, N m, C) and are scaled here, once,
 * into the generalised inputs U and d of Eq. 33. The Lagrangian and the energy are per
 * m omega^2 l^2.
 *
 * Equations and where they are implemented:
 *   Eq. 4         tether unit vectors u1, u2, u3        plant_geometry()
 *   Eqs. 13, 17   potential, scaling (§2)               plant_energy_split()
 *   Eqs. 18-23    equations of motion (§3)              plant_free_accel()
 *   Eqs. 14, 25   Coulomb potential, force (§4)         plant_coulomb_potential(), _force()
 *                 (the charge law, charges from T_L, is the flight software's)
 *   Eqs. 29-32    SRP and its generalised forces (§5)   plant_srp_eval()
 *   Eq. 33        X' = f(X) + B(X) U + d                ctf_plant_deriv()
 *
 * No heap, no recursion, every loop bounded by a named constant.
 */
#include "ctf_plant.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

/* Domain limits. cos beta = 0 is the singularity of the (alpha, beta) parametrisation
 * (alpha'' divides by cos beta); r = 0 is a primary's centre. Below these the model is not
 * evaluated. The limits are far from any physical state (r2 >= Moon radius ~ 4.5e-3). */
#define PLANT_COS_BETA_MIN 1e-12
#define PLANT_R_MIN 1e-12

/* Tolerance of the consistency check m = m1 + m2, b = m1 m2 / m^2 of a parameter set. */
#define PLANT_PARAM_REL_TOL 1e-12

/* Tolerance of the check that the thrust misalignment is a rotation (R^T R = I). */
#define PLANT_ROT_TOL 1e-12

/* Generalised-input indices: U[k], d[k] for the rows x'', y'', z'', alpha'', beta'', eps''. */
enum { IN_X = 0, IN_Y = 1, IN_Z = 2, IN_ALPHA = 3, IN_BETA = 4, IN_L = 5 };

/* State indices (docs/model.md §1, Eq. 33). */
enum {
    SX = 0,
    SY = 1,
    SZ = 2,
    SALPHA = 3,
    SBETA = 4,
    SEPS = 5,
    SXD = 6,
    SYD = 7,
    SZD = 8,
    SALPHAD = 9,
    SBETAD = 10,
    SEPSD = 11
};

/* Geometry at one state: tether frame (Eq. 4) and the position vectors of C from the two
 * primaries, in units of l (docs/model.md §1). */
typedef struct {
    double sa, ca, sb, cb;
    double u1[3], u2[3], u3[3];
    double r1v[3], r2v[3]; /* r1 = (1+x, y, z) from Earth, r2 = (x, y, z) from the Moon */
    double r1, r2;
} plant_geom_t;

/* ---------------------------------------------------------------------------------------- */

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* v[i] * 0 is 0 for a finite entry and NaN for +-Inf or NaN, and a NaN survives the
 * sum: no branch per entry (this check runs on every stage's state and derivative). */
static int all_finite(const double *v, size_t n)
{
    double acc = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        acc += v[i] * 0.0;
    }
    return isfinite(acc) ? 1 : 0;
}

/* Legendre P2 and the gravity-gradient shape function S2 (docs/model.md §1, Eq. 24). */
static double legendre_p2(double c)
{
    return 0.5 * (3.0 * c * c - 1.0);
}

static double shape_s2(double c)
{
    return 1.5 * (5.0 * c * c - 1.0);
}

/* The input errors of docs/model.md §11 (read only when p->input_errors): finite, scales
 * >= 0, and the misalignment a rotation (it must not change |T|). */
static ctf_sim_status_t plant_check_errors(const ctf_plant_params_t *p)
{
    const double v[] = { p->thrust_scale[0], p->thrust_scale[1], p->thrust_scale[2],
                         p->torque_scale[0], p->torque_scale[1], p->coulomb_scale };
    int i;
    int j;

    if (!all_finite(v, sizeof v / sizeof v[0]) || !all_finite(&p->thrust_rot[0][0], 9)) {
        return CTF_SIM_ENONFINITE;
    }
    for (i = 0; i < (int)(sizeof v / sizeof v[0]); ++i) {
        if (v[i] < 0.0) {
            return CTF_SIM_EARG;
        }
    }
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            const double rtr = p->thrust_rot[0][i] * p->thrust_rot[0][j] +
                               p->thrust_rot[1][i] * p->thrust_rot[1][j] +
                               p->thrust_rot[2][i] * p->thrust_rot[2][j];
            if (fabs(rtr - (i == j ? 1.0 : 0.0)) > PLANT_ROT_TOL) {
                return CTF_SIM_EARG;
            }
        }
    }
    return CTF_SIM_OK;
}

/* The commands that act on the plant (docs/model.md §11): the held input itself without
 * input errors; else thrust R (k o T), torques k_t o T. Charges are unchanged (the Coulomb
 * scale acts on the force, plant_coulomb_force). */
static void plant_applied_input(const ctf_plant_params_t *p, const ctf_plant_input_t *in,
                                ctf_plant_input_t *out)
{
    double t[3];
    int i;

    *out = *in;
    if (!p->input_errors) {
        return;
    }
    for (i = 0; i < 3; ++i) {
        t[i] = p->thrust_scale[i] * in->thrust_N[i];
    }
    for (i = 0; i < 3; ++i) {
        out->thrust_N[i] =
            p->thrust_rot[i][0] * t[0] + p->thrust_rot[i][1] * t[1] + p->thrust_rot[i][2] * t[2];
    }
    out->torque_Nm[0] = p->torque_scale[0] * in->torque_Nm[0];
    out->torque_Nm[1] = p->torque_scale[1] * in->torque_Nm[1];
}

/* A parameter set is usable when every constant is finite and physical and the derived
 * m, b agree with m1, m2 (a hand-built struct that forgot them is rejected, not used). */
static ctf_sim_status_t plant_check_params(const ctf_plant_params_t *p)
{
    const double v[] = { p->nu, p->l,    p->omega,   p->omega_B, p->m1,    p->m2,
                         p->m,  p->b,    p->kc,      p->debye,   p->A1,    p->A2,
                         p->Cr, p->flux, p->c_light, p->gamma,   p->delta, p->ws };
    double m_sum;
    double b_ref;

    if (!all_finite(v, sizeof v / sizeof v[0])) {
        return CTF_SIM_ENONFINITE;
    }
    if (!(p->nu > 0.0 && p->nu < 1.0) || !(p->l > 0.0) || !(p->omega > 0.0) || !(p->m1 > 0.0) ||
        !(p->m2 > 0.0) || !(p->kc > 0.0) || !(p->debye > 0.0) || p->A1 < 0.0 || p->A2 < 0.0 ||
        p->Cr < 0.0 || p->flux < 0.0 || !(p->c_light > 0.0)) {
        return CTF_SIM_EARG;
    }
    m_sum = p->m1 + p->m2;
    b_ref = p->m1 * p->m2 / (m_sum * m_sum);
    if (fabs(p->m - m_sum) > PLANT_PARAM_REL_TOL * m_sum ||
        fabs(p->b - b_ref) > PLANT_PARAM_REL_TOL * b_ref) {
        return CTF_SIM_EARG;
    }
    return p->input_errors ? plant_check_errors(p) : CTF_SIM_OK;
}

/* Tether frame (Eq. 4) and primary distances; rejects the singular states. */
static ctf_sim_status_t plant_geometry(const double X[CTF_SIM_NX], plant_geom_t *g)
{
    const double x = X[SX];
    const double y = X[SY];
    const double z = X[SZ];

    g->sa = sin(X[SALPHA]);
    g->ca = cos(X[SALPHA]);
    g->sb = sin(X[SBETA]);
    g->cb = cos(X[SBETA]);
    if (fabs(g->cb) < PLANT_COS_BETA_MIN) {
        return CTF_SIM_EDOMAIN;
    }
    /* u1 along the tether from m2 towards m1; u2 = du1/dalpha / cos beta; u3 = du1/dbeta. */
    g->u1[0] = g->cb * g->ca;
    g->u1[1] = g->cb * g->sa;
    g->u1[2] = g->sb;
    g->u2[0] = -g->sa;
    g->u2[1] = g->ca;
    g->u2[2] = 0.0;
    g->u3[0] = -g->sb * g->ca;
    g->u3[1] = -g->sb * g->sa;
    g->u3[2] = g->cb;

    g->r1v[0] = 1.0 + x; /* Earth at x = -1 */
    g->r1v[1] = y;
    g->r1v[2] = z;
    g->r2v[0] = x; /* Moon at the origin */
    g->r2v[1] = y;
    g->r2v[2] = z;
    g->r1 = sqrt(dot3(g->r1v, g->r1v));
    g->r2 = sqrt(dot3(g->r2v, g->r2v));
    if (!(g->r1 >= PLANT_R_MIN) || !(g->r2 >= PLANT_R_MIN)) {
        return CTF_SIM_EDOMAIN;
    }
    return CTF_SIM_OK;
}

/* Eq. 25: screened Coulomb force along the tether, > 0 repulsive (like charges).
 * The charge law (turning a commanded T_L into charges) belongs to the flight software: the
 * plant only receives q1, q2 and computes the force they really produce with its own
 * (true) Debye length p->debye (docs/model.md §4).
 * It is -dV_c/dLd of the Debye-Hueckel potential of Eq. 14, V_c = kc q1 q2 exp(-Ld/lambda)/Ld:
 *   dV_c/dLd = -kc q1 q2 exp(-Ld/lambda) (1/Ld^2 + 1/(lambda Ld))
 *            = -kc q1 q2 exp(-Ld/lambda)/Ld^2 (1 + Ld/lambda) = -T_L.
 * (tests/unit/test_plant.c checks this by a central difference.) */
static double plant_coulomb_force(const ctf_plant_params_t *p, double Ld, double q1, double q2)
{
    const double ratio = Ld / p->debye;
    const double tl = p->kc * q1 * q2 * exp(-ratio) / (Ld * Ld) * (1.0 + ratio);
    return p->input_errors ? p->coulomb_scale * tl : tl; /* docs/model.md §11 */
}

/* Eq. 14: the Coulomb potential, per m omega^2 l^2. */
static double plant_coulomb_potential(const ctf_plant_params_t *p, double Ld, double q1, double q2)
{
    const double scale = p->m * p->omega * p->omega * p->l * p->l;
    const double vc = p->kc * q1 * q2 * exp(-Ld / p->debye) / Ld / scale;
    return p->input_errors ? p->coulomb_scale * vc : vc; /* T_L = -dV_c/dLd stays true */
}

/* Eqs. 29-32 as corrected in docs/model.md §5 and §8.
 * Eq. 29-30: at 1 AU, |Fs_i| = Cr A_i F / c; in the rotating frame the Sun line turns at
 * ws = omega - omega_B, so with the fixed cone/clock angles (gamma, delta) of the satellite
 * normal the force is Fs_i cos^2(gamma) [cos th, -sin th sin delta, sin th cos delta],
 * th = ws t - gamma = (ws/omega) tau - gamma. Both satellites share gamma, delta; own areas.
 * Eq. 31-32 (corrected): the forces act at r_1 = r_C + (m2/m) Ld u1, r_2 = r_C - (m1/m) Ld u1,
 * so by virtual work Q_j = F_1 . dr_1/dq_j + F_2 . dr_2/dq_j:
 *   Q_XYZ = F_1 + F_2,   Fd = (m2/m) F_1 - (m1/m) F_2,
 *   Q_alpha = Ld cos(beta) Fd.u2 (dr_i/dalpha is along cos(beta) u2),
 *   Q_beta = Ld Fd.u3,   Q_L = Fd.u1,
 * and are scaled like the controls (Eqs. 15-17: a generalised force Q_q enters q'' as
 * Q_q / (generalised mass * m omega^2)):
 *   d7..9 = Q_XYZ/(m w^2 l), d10 = Q_alpha/(b m w^2 Ld^2 cos^2 beta),
 *   d11 = Q_beta/(b m w^2 Ld^2), d12 = Q_L/(b m w^2 l). */
/* The factors of the SRP model that do not depend on the state: computed once per RK4
 * step (pressure, delta) and once per stage time (the Sun direction; stages 2 and 3 share
 * theirs), so the trigonometry is not repeated for every stage. */
typedef struct {
    double pressure; /* N per m^2 of area */
    double sd, cd;   /* sin, cos of the clock angle delta */
    double dir[3];   /* Sun direction at the time set by plant_srp_time */
} plant_srp_k_t;

static void plant_srp_consts(const ctf_plant_params_t *p, plant_srp_k_t *k)
{
    const double cg = cos(p->gamma);
    k->pressure = p->Cr * p->flux / p->c_light * cg * cg;
    k->sd = sin(p->delta);
    k->cd = cos(p->delta);
}

static void plant_srp_time(const ctf_plant_params_t *p, double tau, plant_srp_k_t *k)
{
    const double theta = (p->ws / p->omega) * tau - p->gamma;
    k->dir[0] = cos(theta);
    k->dir[1] = -sin(theta) * k->sd;
    k->dir[2] = sin(theta) * k->cd;
}

static void plant_srp_eval(const ctf_plant_params_t *p, const plant_srp_k_t *sk,
                           const plant_geom_t *g, double Ld, double F1[3], double F2[3],
                           double d[CTF_SIM_NQ])
{
    const double pressure = sk->pressure;
    const double *dir = sk->dir;
    const double w1 = p->m2 / p->m;
    const double w2 = p->m1 / p->m;
    const double mw2 = p->m * p->omega * p->omega;
    const double bmw2 = p->b * mw2;
    double Fd[3];
    double q_alpha;
    double q_beta;
    double q_l;
    int k;

    for (k = 0; k < 3; ++k) {
        F1[k] = pressure * p->A1 * dir[k];
        F2[k] = pressure * p->A2 * dir[k];
        Fd[k] = w1 * F1[k] - w2 * F2[k];
        d[IN_X + k] = (F1[k] + F2[k]) / (mw2 * p->l);
    }
    q_alpha = Ld * g->cb * dot3(Fd, g->u2);
    q_beta = Ld * dot3(Fd, g->u3);
    q_l = dot3(Fd, g->u1);
    d[IN_ALPHA] = q_alpha / (bmw2 * Ld * Ld * g->cb * g->cb);
    d[IN_BETA] = q_beta / (bmw2 * Ld * Ld);
    d[IN_L] = q_l / (bmw2 * p->l);
}

/* Eqs. 18-23 without inputs (docs/model.md §3): the Euler-Lagrange equations of the
 * Lagrangian of docs/model.md §2, solved for the second derivatives. acc[k] is the second
 * derivative of coordinate k (x, y, z, alpha, beta, eps).
 * - x, y, z (Eqs. 18-20): CRTBP terms plus the gravity-gradient force of the dumbbell,
 *   eps^2 b G_k = -d/dx_k of the P2 part of V. The printed paper carries eps*b; the
 *   derivative of its own potential (Eq. 13, Is/(m l^2) = b eps^2) gives eps^2*b
 *   (docs/model.md §8). G_k = sum_i mu_i/r_i^5 [3 (r_i.u1) u1_k - (r_i)_k S2(c_i)].
 * - alpha (Eq. 21): d/dtau[b eps^2 cos^2(beta)(1+alpha')] = dL/dalpha; the -2 eps'/eps
 *   (1+alpha') term is Is'/Is (a growing tether slows its rotation; the printed sign is
 *   unreadable, docs/model.md §8); the gravity torque uses du1/dalpha = cos(beta) u2.
 * - beta (Eq. 22): same with d/dbeta u1 = u3 and the centrifugal -(1+alpha')^2 sb cb.
 * - eps (Eq. 23): centrifugal stretch plus the P2 gravity-gradient stretch. */
static void plant_free_accel(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                             const plant_geom_t *g, double acc[CTF_SIM_NQ])
{
    const double nu = p->nu;
    const double mu1 = 1.0 - nu; /* Earth's non-dimensional gravitational parameter */
    const double x = X[SX];
    const double y = X[SY];
    const double z = X[SZ];
    const double eps = X[SEPS];
    const double xd = X[SXD];
    const double yd = X[SYD];
    const double alpha_d = X[SALPHAD];
    const double beta_d = X[SBETAD];
    const double eps_d = X[SEPSD];
    const double r1_3 = g->r1 * g->r1 * g->r1;
    const double r2_3 = g->r2 * g->r2 * g->r2;
    const double r1_5 = r1_3 * g->r1 * g->r1;
    const double r2_5 = r2_3 * g->r2 * g->r2;
    const double p1 = dot3(g->r1v, g->u1); /* r1.u1 */
    const double p2 = dot3(g->r2v, g->u1); /* r2.u1 */
    const double c1 = p1 / g->r1;          /* cos chi1 */
    const double c2 = p2 / g->r2;          /* cos chi2 */
    const double s2_1 = shape_s2(c1);
    const double s2_2 = shape_s2(c2);
    const double be2 = p->b * eps * eps; /* Is / (m l^2) */
    const double spin = 1.0 + alpha_d;   /* inertial in-plane rate of the tether, / omega */
    const double tb = g->sb / g->cb;
    const double eps_rate = eps_d / eps; /* Is'/(2 Is) */
    double G[3];
    int k;

    for (k = 0; k < 3; ++k) {
        G[k] = mu1 / r1_5 * (3.0 * p1 * g->u1[k] - g->r1v[k] * s2_1) +
               nu / r2_5 * (3.0 * p2 * g->u1[k] - g->r2v[k] * s2_2);
    }

    /* Eqs. 18-20 */
    acc[IN_X] = 2.0 * yd + (mu1 + x) - mu1 * (1.0 + x) / r1_3 - nu * x / r2_3 + be2 * G[0];
    acc[IN_Y] = -2.0 * xd + y - mu1 * y / r1_3 - nu * y / r2_3 + be2 * G[1];
    acc[IN_Z] = -mu1 * z / r1_3 - nu * z / r2_3 + be2 * G[2];

    /* Eq. 21 */
    acc[IN_ALPHA] = 2.0 * spin * beta_d * tb - 2.0 * eps_rate * spin +
                    (3.0 / g->cb) * (mu1 * p1 * dot3(g->r1v, g->u2) / r1_5 +
                                     nu * p2 * dot3(g->r2v, g->u2) / r2_5);
    /* Eq. 22 */
    acc[IN_BETA] =
        -2.0 * eps_rate * beta_d - spin * spin * g->sb * g->cb +
        3.0 * (mu1 * p1 * dot3(g->r1v, g->u3) / r1_5 + nu * p2 * dot3(g->r2v, g->u3) / r2_5);
    /* Eq. 23 */
    acc[IN_L] = eps * (beta_d * beta_d + spin * spin * g->cb * g->cb) +
                2.0 * eps * (mu1 * legendre_p2(c1) / r1_3 + nu * legendre_p2(c2) / r2_3);
}

/* Common checks of a state: finite, eps > 0, geometry defined. */
static ctf_sim_status_t plant_check_state(const double X[CTF_SIM_NX], plant_geom_t *g)
{
    if (!all_finite(X, CTF_SIM_NX)) {
        return CTF_SIM_ENONFINITE;
    }
    if (!(X[SEPS] > 0.0)) {
        return CTF_SIM_EDOMAIN;
    }
    return plant_geometry(X, g);
}

/* Energy parts (see ctf_plant.h). The Lagrangian of docs/model.md §2 is L = T2 + T1 + T0 - V
 * with T2 quadratic, T1 linear and T0 free of the rates:
 *   T2 = 1/2 |v|^2 + 1/2 b eps^2 (beta'^2 + alpha'^2 cb^2) + 1/2 b eps'^2,
 *   T1 = x y' - y x' + b eps^2 alpha' cb^2,
 *   T0 = 1/2 ((x+1-nu)^2 + y^2) + 1/2 b eps^2 cb^2.
 * L does not depend on tau, so h = sum q' dL/dq' - L = (2 T2 + T1) - L = T2 - T0 + V is a
 * first integral (Jacobi-type). The Coulomb force is conservative for constant charges
 * (T_L = -dV_c/dLd, see plant_coulomb_force), so L - V_c gives h + V_c. */
static void plant_energy_split(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                               const plant_geom_t *g, double q1, double q2, double *h_orbit,
                               double *h_tether)
{
    const double nu = p->nu;
    const double mu1 = 1.0 - nu;
    const double x = X[SX];
    const double y = X[SY];
    const double eps = X[SEPS];
    const double be2 = p->b * eps * eps;
    const double cb2 = g->cb * g->cb;
    const double c1 = dot3(g->r1v, g->u1) / g->r1;
    const double c2 = dot3(g->r2v, g->u1) / g->r2;
    const double r1_3 = g->r1 * g->r1 * g->r1;
    const double r2_3 = g->r2 * g->r2 * g->r2;
    const double t2_orbit = 0.5 * (X[SXD] * X[SXD] + X[SYD] * X[SYD] + X[SZD] * X[SZD]);
    const double t0_orbit = 0.5 * ((x + mu1) * (x + mu1) + y * y);
    const double v_orbit = -mu1 / g->r1 - nu / g->r2;
    const double t2_tether = 0.5 * be2 * (X[SBETAD] * X[SBETAD] + X[SALPHAD] * X[SALPHAD] * cb2) +
                             0.5 * p->b * X[SEPSD] * X[SEPSD];
    const double t0_tether = 0.5 * be2 * cb2;
    const double v_tether = -be2 * (mu1 * legendre_p2(c1) / r1_3 + nu * legendre_p2(c2) / r2_3);
    const double v_coulomb = plant_coulomb_potential(p, eps * p->l, q1, q2);

    *h_orbit = t2_orbit - t0_orbit + v_orbit;
    *h_tether = t2_tether - t0_tether + v_tether + v_coulomb;
}

/* ---------------------------------------------------------------------------------------- */

ctf_sim_status_t ctf_plant_params_check(const ctf_plant_params_t *p)
{
    if (p == NULL) {
        return CTF_SIM_EARG;
    }
    return plant_check_params(p);
}

ctf_sim_status_t ctf_plant_state_check(const double X[CTF_SIM_NX])
{
    plant_geom_t g;
    if (X == NULL) {
        return CTF_SIM_EARG;
    }
    return plant_check_state(X, &g);
}

ctf_sim_status_t ctf_plant_coulomb(const ctf_plant_params_t *p, double Ld_m, double q1, double q2,
                                   double *TL_N)
{
    ctf_sim_status_t st;
    double tl;

    if (p == NULL || TL_N == NULL) {
        return CTF_SIM_EARG;
    }
    st = plant_check_params(p);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (!isfinite(Ld_m) || !isfinite(q1) || !isfinite(q2)) {
        return CTF_SIM_ENONFINITE;
    }
    if (!(Ld_m > 0.0)) {
        return CTF_SIM_EDOMAIN;
    }
    tl = plant_coulomb_force(p, Ld_m, q1, q2);
    if (!isfinite(tl)) {
        return CTF_SIM_ENONFINITE;
    }
    *TL_N = tl;
    return CTF_SIM_OK;
}

ctf_sim_status_t ctf_plant_srp(const ctf_plant_params_t *p, double tau, const double X[CTF_SIM_NX],
                               double F1[3], double F2[3], double d[6])
{
    plant_geom_t g;
    double f1[3] = { 0.0, 0.0, 0.0 };
    double f2[3] = { 0.0, 0.0, 0.0 };
    double dd[CTF_SIM_NQ] = { 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 };
    ctf_sim_status_t st;

    if (p == NULL || X == NULL || F1 == NULL || F2 == NULL || d == NULL) {
        return CTF_SIM_EARG;
    }
    st = plant_check_params(p);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (!isfinite(tau)) {
        return CTF_SIM_ENONFINITE;
    }
    st = plant_check_state(X, &g);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (p->srp_enabled) {
        plant_srp_k_t sk;
        plant_srp_consts(p, &sk);
        plant_srp_time(p, tau, &sk);
        plant_srp_eval(p, &sk, &g, X[SEPS] * p->l, f1, f2, dd);
        if (!all_finite(f1, 3) || !all_finite(f2, 3) || !all_finite(dd, CTF_SIM_NQ)) {
            return CTF_SIM_ENONFINITE;
        }
    }
    memcpy(F1, f1, sizeof f1);
    memcpy(F2, f2, sizeof f2);
    memcpy(d, dd, sizeof dd);
    return CTF_SIM_OK;
}

/* Checks of the parameters and the held input, done once per ctf_plant_deriv call and
 * once per RK4 step (not per stage: neither changes within a step). */
static ctf_sim_status_t plant_check_call(const ctf_plant_params_t *p, double tau,
                                         const ctf_plant_input_t *in)
{
    ctf_sim_status_t st = plant_check_params(p);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (!isfinite(tau) || !all_finite(in->thrust_N, 3) || !all_finite(in->torque_Nm, 2) ||
        !all_finite(in->q_C, 2)) {
        return CTF_SIM_ENONFINITE;
    }
    return CTF_SIM_OK;
}

/* dX/dtau once plant_check_call passed (the state is checked here), at the time whose Sun
 * direction sk holds (plant_srp_time). */
static ctf_sim_status_t plant_deriv_checked(const ctf_plant_params_t *p, const plant_srp_k_t *sk,
                                            const double X[CTF_SIM_NX], const ctf_plant_input_t *in,
                                            double dX[CTF_SIM_NX], ctf_plant_aux_t *aux)
{
    plant_geom_t g;
    ctf_plant_aux_t a;
    double acc[CTF_SIM_NQ];
    double out[CTF_SIM_NX];
    double Ld;
    double mw2;
    double bmw2;
    ctf_sim_status_t st;
    int k;

    st = plant_check_state(X, &g);
    if (st != CTF_SIM_OK) {
        return st;
    }

    memset(&a, 0, sizeof a);
    Ld = X[SEPS] * p->l;
    mw2 = p->m * p->omega * p->omega;
    bmw2 = p->b * mw2;

    /* Generalised controls (Eq. 33, docs/model.md §3). The plant gets charges, not T_L, and
     * computes the force it really feels with its own Debye length (§4). */
    a.coulomb_N = plant_coulomb_force(p, Ld, in->q_C[0], in->q_C[1]);
    for (k = 0; k < 3; ++k) {
        a.U[IN_X + k] = in->thrust_N[k] / (mw2 * p->l);
    }
    a.U[IN_ALPHA] = in->torque_Nm[0] / bmw2; /* [m^2]; divided by Ld^2 cos^2 beta below */
    a.U[IN_BETA] = in->torque_Nm[1] / bmw2;  /* [m^2]; divided by Ld^2 below */
    a.U[IN_L] = a.coulomb_N / (bmw2 * p->l);

    if (p->srp_enabled) {
        plant_srp_eval(p, sk, &g, Ld, a.srp1_N, a.srp2_N, a.d);
    }

    plant_free_accel(p, X, &g, acc);

    for (k = 0; k < CTF_SIM_NQ; ++k) {
        out[k] = X[SXD + k];
    }
    out[SXD] = acc[IN_X] + a.U[IN_X] + a.d[IN_X];
    out[SYD] = acc[IN_Y] + a.U[IN_Y] + a.d[IN_Y];
    out[SZD] = acc[IN_Z] + a.U[IN_Z] + a.d[IN_Z];
    /* B(X) of Eq. 33: U4/(eps^2 l^2 cos^2 beta), U5/(eps^2 l^2); eps l = Ld. */
    out[SALPHAD] = acc[IN_ALPHA] + a.U[IN_ALPHA] / (Ld * Ld * g.cb * g.cb) + a.d[IN_ALPHA];
    out[SBETAD] = acc[IN_BETA] + a.U[IN_BETA] / (Ld * Ld) + a.d[IN_BETA];
    out[SEPSD] = acc[IN_L] + a.U[IN_L] + a.d[IN_L];

    if (!all_finite(out, CTF_SIM_NX) || !isfinite(a.coulomb_N)) {
        return CTF_SIM_ENONFINITE;
    }
    memcpy(dX, out, sizeof out);
    if (aux != NULL) {
        *aux = a;
    }
    return CTF_SIM_OK;
}

ctf_sim_status_t ctf_plant_deriv(const ctf_plant_params_t *p, double tau,
                                 const double X[CTF_SIM_NX], const ctf_plant_input_t *in,
                                 double dX[CTF_SIM_NX], ctf_plant_aux_t *aux)
{
    plant_srp_k_t sk;
    ctf_plant_input_t act;
    ctf_sim_status_t st;
    if (p == NULL || X == NULL || in == NULL || dX == NULL) {
        return CTF_SIM_EARG;
    }
    st = plant_check_call(p, tau, in);
    if (st != CTF_SIM_OK) {
        return st;
    }
    plant_applied_input(p, in, &act);
    plant_srp_consts(p, &sk);
    plant_srp_time(p, tau, &sk);
    return plant_deriv_checked(p, &sk, X, &act, dX, aux);
}

/* Classical 4-stage Runge-Kutta (global error O(h^4)), inputs held over the step (the
 * zero-order hold of docs/sil.md §3), tau advanced in the stages because SRP depends on time. */
ctf_sim_status_t ctf_plant_rk4(const ctf_plant_params_t *p, double tau, double h,
                               const ctf_plant_input_t *in, double X[CTF_SIM_NX])
{
    double k1[CTF_SIM_NX];
    double k2[CTF_SIM_NX];
    double k3[CTF_SIM_NX];
    double k4[CTF_SIM_NX];
    double Xs[CTF_SIM_NX];
    double Xn[CTF_SIM_NX];
    const double half = 0.5 * h;
    plant_srp_k_t sk;
    ctf_plant_input_t act;
    ctf_sim_status_t st;
    int i;

    if (p == NULL || in == NULL || X == NULL) {
        return CTF_SIM_EARG;
    }
    if (!isfinite(h) || !isfinite(tau)) {
        return CTF_SIM_ENONFINITE;
    }
    if (!(h > 0.0)) {
        return CTF_SIM_EARG;
    }
    st = plant_check_call(p, tau, in);
    if (st != CTF_SIM_OK) {
        return st;
    }
    plant_applied_input(p, in, &act); /* held over the step, like the input */
    plant_srp_consts(p, &sk);
    plant_srp_time(p, tau, &sk);
    st = plant_deriv_checked(p, &sk, X, &act, k1, NULL);
    if (st != CTF_SIM_OK) {
        return st;
    }
    for (i = 0; i < CTF_SIM_NX; ++i) {
        Xs[i] = X[i] + half * k1[i];
    }
    plant_srp_time(p, tau + half, &sk); /* also stage 3's */
    st = plant_deriv_checked(p, &sk, Xs, &act, k2, NULL);
    if (st != CTF_SIM_OK) {
        return st;
    }
    for (i = 0; i < CTF_SIM_NX; ++i) {
        Xs[i] = X[i] + half * k2[i];
    }
    st = plant_deriv_checked(p, &sk, Xs, &act, k3, NULL);
    if (st != CTF_SIM_OK) {
        return st;
    }
    for (i = 0; i < CTF_SIM_NX; ++i) {
        Xs[i] = X[i] + h * k3[i];
    }
    plant_srp_time(p, tau + h, &sk);
    st = plant_deriv_checked(p, &sk, Xs, &act, k4, NULL);
    if (st != CTF_SIM_OK) {
        return st;
    }
    for (i = 0; i < CTF_SIM_NX; ++i) {
        Xn[i] = X[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    if (!all_finite(Xn, CTF_SIM_NX)) {
        return CTF_SIM_ENONFINITE;
    }
    memcpy(X, Xn, sizeof Xn);
    return CTF_SIM_OK;
}

ctf_sim_status_t ctf_plant_energy_parts(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                                        double q1, double q2, double *h_orbit, double *h_tether)
{
    plant_geom_t g;
    double ho;
    double ht;
    ctf_sim_status_t st;

    if (p == NULL || X == NULL || h_orbit == NULL || h_tether == NULL) {
        return CTF_SIM_EARG;
    }
    st = plant_check_params(p);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (!isfinite(q1) || !isfinite(q2)) {
        return CTF_SIM_ENONFINITE;
    }
    st = plant_check_state(X, &g);
    if (st != CTF_SIM_OK) {
        return st;
    }
    plant_energy_split(p, X, &g, q1, q2, &ho, &ht);
    if (!isfinite(ho) || !isfinite(ht)) {
        return CTF_SIM_ENONFINITE;
    }
    *h_orbit = ho;
    *h_tether = ht;
    return CTF_SIM_OK;
}

ctf_sim_status_t ctf_plant_energy(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                                  double q1, double q2, double *h)
{
    double ho;
    double ht;
    ctf_sim_status_t st;

    if (h == NULL) {
        return CTF_SIM_EARG;
    }
    st = ctf_plant_energy_parts(p, X, q1, q2, &ho, &ht);
    if (st != CTF_SIM_OK) {
        return st;
    }
    *h = ho + ht;
    return CTF_SIM_OK;
}
