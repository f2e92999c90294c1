/*
 * ctf_nav.c - the flight navigation filter (ctf_nav.h; docs/navigation.md §3).
 */
#include "ctf_nav.h"

#include <math.h>

#include "ctf_linalg.h"

#define NXI CTF_NAV_NXI
#define NN CTF_NAV_N
#define MMAX CTF_MEAS_M_MAX

/* Components of X the clone copies, in clone order: x y z x' y' z' (docs/navigation.md §3.1) */
static const int k_clone_idx[CTF_NAV_NC] = { CTF_IX_X,  CTF_IX_Y,  CTF_IX_Z,
                                             CTF_IX_XD, CTF_IX_YD, CTF_IX_ZD };
/* First component of each group in the 9 measured components, and its size */
static const int k_z0[CTF_MEAS_NGROUPS] = { 0, 6, 7 };
static const int k_zm[CTF_MEAS_NGROUPS] = { CTF_MEAS_OD_M, CTF_MEAS_RANGE_M, CTF_MEAS_ANGLES_M };

static int nonneg(double v)
{
    return ctf_la_isfinite(v) && v >= 0.0;
}

static int positive(double v)
{
    return ctf_la_isfinite(v) && v > 0.0;
}

static int whole(double v)
{
    /* exact: an integer stored as a real */
    return ctf_la_isfinite(v) && !(floor(v) < v) && !(floor(v) > v);
}

ctf_status_t ctf_nav_table_check(const ctf_nav_table_t *t)
{
    const double *all;
    unsigned i;
    if (t == 0) {
        return CTF_E_ARG;
    }
    all = &t->enabled;
    for (i = 0u; i < CTF_NAV_TABLE_NREAL; ++i) {
        if (!ctf_la_isfinite(all[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    if (!(t->enabled > 0.0)) {
        /* disabled: a fixed layout of zeros (a scenario without `sensors`) */
        for (i = 0u; i < CTF_NAV_TABLE_NREAL; ++i) {
            if (!(fabs(all[i]) <= 0.0)) {
                return CTF_E_TABLE_VALUE;
            }
        }
        return CTF_OK;
    }
    if (!(t->enabled >= 1.0 && t->enabled <= 1.0) || !positive(t->od_interval) ||
        !positive(t->tau_a)) {
        return CTF_E_TABLE_VALUE;
    }
    for (i = 0u; i < CTF_MEAS_NGROUPS; ++i) {
        if (!nonneg(t->latency_max[i]) || !positive(t->gate[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    for (i = 0u; i < NXI; ++i) {
        if (!positive(t->p0_sigma[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    for (i = 0u; i < CTF_NAV_NA; ++i) {
        if (!nonneg(t->sigma_a[i]) || !nonneg(t->q[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    for (i = 0u; i < CTF_MEAS_NZ; ++i) {
        if (!positive(t->r_sigma[i]) || !nonneg(t->bias_sigma[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    if (!whole(t->reject_hold) || !whole(t->reject_safe) || !(t->reject_hold >= 1.0) ||
        !(t->reject_hold < t->reject_safe) || !(t->reject_safe <= CTF_NAV_REJECT_MAX)) {
        return CTF_E_TABLE_VALUE;
    }
    return CTF_OK;
}

static int config_ok(const ctf_nav_config_t *cfg)
{
    int i;
    if (ctf_nav_table_check(&cfg->tab) != CTF_OK || !(cfg->tab.enabled > 0.0) ||
        !positive(cfg->model.l) || !positive(cfg->model.b) || !positive(cfg->model.nu) ||
        !positive(cfg->m) || !positive(cfg->omega) || !positive(cfg->period) ||
        !positive(cfg->charge.kc) || !positive(cfg->charge.debye_m)) {
        return 0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        if (!ctf_la_isfinite(cfg->X0[i])) {
            return 0;
        }
    }
    return 1;
}

ctf_status_t ctf_nav_init(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav)
{
    int i, j;
    if (cfg == 0 || nav == 0 || !config_ok(cfg)) {
        return CTF_E_ARG;
    }
    nav->initialized = 0;
    nav->have_clone = 0;
    nav->tau = 0.0;
    nav->clone_tau = 0.0;
    for (i = 0; i < NXI; ++i) {
        nav->D[i] = cfg->tab.p0_sigma[i];
    }
    for (i = 0; i < CTF_NAV_NC; ++i) {
        nav->D[CTF_NAV_IC + i] = cfg->tab.p0_sigma[k_clone_idx[i]];
    }
    for (i = 0; i < NN; ++i) {
        nav->x[i] = 0.0;
        for (j = 0; j < NN; ++j) {
            nav->P[i][j] = 0.0;
        }
    }
    for (i = 0; i < CTF_MEAS_NGROUPS; ++i) {
        nav->reject_run[i] = 0u;
        nav->accepted[i] = 0u;
        nav->rejected[i] = 0u;
        nav->unmatched[i] = 0u;
    }
    nav->resets = 0u;
    return CTF_OK;
}

/* §3.2: xi = [X0; 0], P = I (the clone block too, uncorrelated: it is not used until a
 * clone is taken, which overwrites its rows and columns), no clone. */
static void start(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav, double tau)
{
    int i, j;
    for (i = 0; i < NN; ++i) {
        nav->x[i] = (i < CTF_NX) ? cfg->X0[i] : 0.0;
        for (j = 0; j < NN; ++j) {
            nav->P[i][j] = (i == j) ? 1.0 : 0.0;
        }
    }
    nav->have_clone = 0;
    nav->clone_tau = 0.0;
    nav->tau = tau;
    nav->initialized = 1;
    for (i = 0; i < CTF_MEAS_NGROUPS; ++i) {
        nav->reject_run[i] = 0u;
    }
}

ctf_status_t ctf_nav_inputs(const ctf_nav_config_t *cfg, const ctf_nav_cmd_t *cmd, ctf_nav_u_t *u)
{
    double mw2, bmw2;
    int i;
    if (cfg == 0 || cmd == 0 || u == 0) {
        return CTF_E_ARG;
    }
    mw2 = cfg->m * cfg->omega * cfg->omega;
    bmw2 = cfg->model.b * mw2;
    /* docs/model.md §3.1 */
    for (i = 0; i < 3; ++i) {
        u->U[i] = cmd->thrust_N[i] / (mw2 * cfg->model.l);
    }
    u->U[3] = cmd->torque_Nm[0] / bmw2;
    u->U[4] = cmd->torque_Nm[1] / bmw2;
    u->q_C[0] = cmd->q_C[0];
    u->q_C[1] = cmd->q_C[1];
    u->u6_per_N = 1.0 / (bmw2 * cfg->model.l);
    if (!ctf_la_vec_finite(u->U, 5) || !ctf_la_vec_finite(u->q_C, 2) ||
        !ctf_la_isfinite(u->u6_per_N)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

/* U6 at eps: the held charges' force with the assumed Debye length (docs/model.md §4). */
static ctf_status_t u6_of(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u, double eps, double *u6)
{
    double TL = 0.0;
    ctf_status_t st = ctf_charge_force(&cfg->charge, u->q_C[0], u->q_C[1], eps * cfg->model.l, &TL);
    if (st != CTF_OK) {
        return st;
    }
    *u6 = TL * u->u6_per_N;
    return CTF_OK;
}

ctf_status_t ctf_nav_deriv(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u,
                           const double xi[CTF_NAV_NXI], double g[CTF_NAV_NXI])
{
    double acc[CTF_NU], d[CTF_NU], U[CTF_NU];
    ctf_status_t st;
    int i;
    if (cfg == 0 || u == 0 || xi == 0 || g == 0) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_accel(&cfg->model, xi, acc);
    if (st == CTF_OK) {
        st = ctf_sdc_Bdiag(&cfg->model, xi, d);
    }
    if (st == CTF_OK) {
        st = u6_of(cfg, u, xi[CTF_IX_EPS], &U[5]);
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < 5; ++i) {
        U[i] = u->U[i];
    }
    for (i = 0; i < CTF_NU; ++i) {
        g[i] = xi[CTF_NU + i];
        g[CTF_NU + i] = acc[i] + d[i] * U[i] + xi[CTF_NAV_IA + i];
        g[CTF_NAV_IA + i] = -xi[CTF_NAV_IA + i] / cfg->tab.tau_a;
    }
    if (!ctf_la_vec_finite(g, NXI)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

/* ---- the Jacobian (docs/navigation.md §3.7) ----------------------------------------- */

/* The tether frame's unit vectors and their derivatives (docs/model.md §1, Eq. 4). */
typedef struct {
    double sa, ca, sb, cb;
    double u1[3], u2[3], u3[3];
    double u1a[3]; /* du1/dalpha = cb u2 */
    double u2a[3]; /* du2/dalpha */
    double u3a[3]; /* du3/dalpha; du1/dbeta = u3, du2/dbeta = 0, du3/dbeta = -u1 */
} frame_t;

static void frame_of(double al, double be, frame_t *f)
{
    f->sa = sin(al);
    f->ca = cos(al);
    f->sb = sin(be);
    f->cb = cos(be);
    f->u1[0] = f->cb * f->ca;
    f->u1[1] = f->cb * f->sa;
    f->u1[2] = f->sb;
    f->u2[0] = -f->sa;
    f->u2[1] = f->ca;
    f->u2[2] = 0.0;
    f->u3[0] = -f->sb * f->ca;
    f->u3[1] = -f->sb * f->sa;
    f->u3[2] = f->cb;
    f->u1a[0] = -f->cb * f->sa;
    f->u1a[1] = f->cb * f->ca;
    f->u1a[2] = 0.0;
    f->u2a[0] = -f->ca;
    f->u2a[1] = -f->sa;
    f->u2a[2] = 0.0;
    f->u3a[0] = f->sb * f->sa;
    f->u3a[1] = -f->sb * f->ca;
    f->u3a[2] = 0.0;
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* The gravity part of a(X) = f(X)[6..11] differentiated for one primary of share mu at
 * r (from that primary), added into J's rows 6..11; g = b eps^2, eps = X's eps. The terms
 * (docs/navigation.md §3.7), with d = r.u1, e = r.u2, f = r.u3, s^-n = |r|^-n:
 *   CRTBP      -mu r_k s^-3                           (x'', y'', z'')
 *   gradient   g mu phi_k,  phi_k = 3 d u1_k s^-5 - 7.5 r_k d^2 s^-7 + 1.5 r_k s^-5
 *   alpha''    (3 / cb) mu d e s^-5
 *   beta''     3 mu d f s^-5
 *   eps''      2 eps mu (1.5 d^2 s^-5 - 0.5 s^-3)
 * with dd/dalpha = cb e, dd/dbeta = f, de/dalpha = r.u2a, de/dbeta = 0, df/dalpha = -sb e,
 * df/dbeta = -d. */
static void gravity_jac(double mu, const double r[3], const frame_t *fr, double g, double eps,
                        double J[CTF_NAV_NXI][CTF_NAV_NXI])
{
    const double s2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    const double s = sqrt(s2);
    const double i3 = 1.0 / (s2 * s), i5 = i3 / s2, i7 = i5 / s2, i9 = i7 / s2;
    const double d = dot3(r, fr->u1), e = dot3(r, fr->u2), f = dot3(r, fr->u3);
    const double da = fr->cb * e, db = f;
    const double ea = dot3(r, fr->u2a);
    const double fa = -fr->sb * e, fb = -d;
    const double *u1 = fr->u1;
    double phi;
    int k, j;

    for (k = 0; k < 3; ++k) {
        const int row = CTF_NU + k;
        for (j = 0; j < 3; ++j) {
            const double dkj = (k == j) ? 1.0 : 0.0;
            /* CRTBP: -mu d(r_k s^-3)/dr_j */
            double v = -mu * (dkj * i3 - 3.0 * r[k] * r[j] * i5);
            /* gradient: g mu dphi_k/dr_j */
            double dphi = 3.0 * u1[j] * u1[k] * i5 - 15.0 * d * u1[k] * r[j] * i7 -
                          7.5 * dkj * d * d * i7 - 15.0 * r[k] * d * u1[j] * i7 +
                          52.5 * r[k] * d * d * r[j] * i9 + 1.5 * dkj * i5 - 7.5 * r[k] * r[j] * i7;
            J[row][j] += v + g * mu * dphi;
        }
        /* gradient along alpha, beta, eps */
        J[row][CTF_IX_ALPHA] +=
            g * mu * (3.0 * (da * u1[k] + d * fr->u1a[k]) * i5 - 15.0 * r[k] * d * da * i7);
        J[row][CTF_IX_BETA] +=
            g * mu * (3.0 * (db * u1[k] + d * fr->u3[k]) * i5 - 15.0 * r[k] * d * db * i7);
        phi = 3.0 * d * u1[k] * i5 - 7.5 * r[k] * d * d * i7 + 1.5 * r[k] * i5;
        J[row][CTF_IX_EPS] += 2.0 * g / eps * mu * phi; /* d(b eps^2)/deps = 2 g / eps */
    }
    for (j = 0; j < 3; ++j) {
        /* alpha'': (3 / cb) mu d e s^-5 */
        J[9][j] +=
            (3.0 / fr->cb) * mu * ((u1[j] * e + d * fr->u2[j]) * i5 - 5.0 * d * e * r[j] * i7);
        /* beta'': 3 mu d f s^-5 */
        J[10][j] += 3.0 * mu * ((u1[j] * f + d * fr->u3[j]) * i5 - 5.0 * d * f * r[j] * i7);
        /* eps'': 2 eps mu (1.5 d^2 s^-5 - 0.5 s^-3) */
        J[11][j] +=
            2.0 * eps * mu * (3.0 * d * u1[j] * i5 - 7.5 * d * d * r[j] * i7 + 1.5 * r[j] * i5);
    }
    J[9][CTF_IX_ALPHA] += (3.0 / fr->cb) * mu * (da * e + d * ea) * i5;
    J[9][CTF_IX_BETA] += 3.0 * mu * (fr->sb / (fr->cb * fr->cb) * d * e + (db * e) / fr->cb) * i5;
    J[10][CTF_IX_ALPHA] += 3.0 * mu * (da * f + d * fa) * i5;
    J[10][CTF_IX_BETA] += 3.0 * mu * (db * f + d * fb) * i5;
    J[11][CTF_IX_ALPHA] += 2.0 * eps * mu * 3.0 * d * da * i5;
    J[11][CTF_IX_BETA] += 2.0 * eps * mu * 3.0 * d * db * i5;
    J[11][CTF_IX_EPS] += 2.0 * mu * (1.5 * d * d * i5 - 0.5 * i3);
}

ctf_status_t ctf_nav_jacobian(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u,
                              const double xi[CTF_NAV_NXI], double J[CTF_NAV_NXI][CTF_NAV_NXI])
{
    const double nu = cfg != 0 ? cfg->model.nu : 0.0;
    double r1[3], r2[3], bd[CTF_NU], u6, ratio, eps, bed, ald, epsd, w, er, tb, cb2;
    frame_t fr;
    ctf_status_t st;
    int i, j;

    if (cfg == 0 || u == 0 || xi == 0 || J == 0) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_Bdiag(&cfg->model, xi, bd); /* also the domain check of X */
    if (st == CTF_OK) {
        st = u6_of(cfg, u, xi[CTF_IX_EPS], &u6);
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            J[i][j] = 0.0;
        }
    }
    eps = xi[CTF_IX_EPS];
    ald = xi[CTF_IX_ALPHAD];
    bed = xi[CTF_IX_BETAD];
    epsd = xi[CTF_IX_EPSD];
    w = 1.0 + ald;
    er = 2.0 * epsd / eps;
    frame_of(xi[CTF_IX_ALPHA], xi[CTF_IX_BETA], &fr);
    tb = fr.sb / fr.cb;
    cb2 = fr.cb * fr.cb;

    for (i = 0; i < CTF_NU; ++i) {
        J[i][CTF_NU + i] = 1.0;                                    /* kinematics */
        J[CTF_NU + i][CTF_NAV_IA + i] = 1.0;                       /* the empirical acceleration */
        J[CTF_NAV_IA + i][CTF_NAV_IA + i] = -1.0 / cfg->tab.tau_a; /* Gauss-Markov */
    }
    /* CRTBP rotating-frame terms (Eqs. 18-19): Coriolis and centrifugal */
    J[6][CTF_IX_YD] = 2.0;
    J[6][CTF_IX_X] = 1.0;
    J[7][CTF_IX_XD] = -2.0;
    J[7][CTF_IX_Y] = 1.0;
    /* alpha'' (Eq. 21): 2 w beta' tan beta - (2 eps'/eps) w + U4 d3 */
    J[9][CTF_IX_BETA] = 2.0 * w * bed / cb2 + 2.0 * tb * bd[3] * u->U[3];
    J[9][CTF_IX_EPS] = 2.0 * epsd * w / (eps * eps) - 2.0 * bd[3] * u->U[3] / eps;
    J[9][CTF_IX_ALPHAD] = 2.0 * bed * tb - er;
    J[9][CTF_IX_BETAD] = 2.0 * w * tb;
    J[9][CTF_IX_EPSD] = -2.0 * w / eps;
    /* beta'' (Eq. 22): -(2 eps'/eps) beta' - w^2 sb cb + U5 d4 */
    J[10][CTF_IX_BETA] = -w * w * (cb2 - fr.sb * fr.sb);
    J[10][CTF_IX_EPS] = 2.0 * epsd * bed / (eps * eps) - 2.0 * bd[4] * u->U[4] / eps;
    J[10][CTF_IX_ALPHAD] = -2.0 * w * fr.sb * fr.cb;
    J[10][CTF_IX_BETAD] = -er;
    J[10][CTF_IX_EPSD] = -2.0 * bed / eps;
    /* eps'' (Eq. 23): eps (beta'^2 + w^2 cb^2) + U6(eps); dT_L/dLd = -T_L (r^2 + 2 r + 2) /
     * (Ld (1 + r)), r = Ld / lambda (docs/model.md §4) */
    ratio = eps * cfg->model.l / cfg->charge.debye_m;
    J[11][CTF_IX_EPS] =
        bed * bed + w * w * cb2 - u6 * (ratio * ratio + 2.0 * ratio + 2.0) / (eps * (1.0 + ratio));
    J[11][CTF_IX_BETA] = -2.0 * eps * w * w * fr.cb * fr.sb;
    J[11][CTF_IX_ALPHAD] = 2.0 * eps * w * cb2;
    J[11][CTF_IX_BETAD] = 2.0 * eps * bed;

    /* gravity of the Earth (at -1) and of the Moon (at 0) */
    r1[0] = 1.0 + xi[CTF_IX_X];
    r2[0] = xi[CTF_IX_X];
    r1[1] = r2[1] = xi[CTF_IX_Y];
    r1[2] = r2[2] = xi[CTF_IX_Z];
    gravity_jac(1.0 - nu, r1, &fr, cfg->model.b * eps * eps, eps, J);
    gravity_jac(nu, r2, &fr, cfg->model.b * eps * eps, eps, J);

    for (i = 0; i < NXI; ++i) {
        if (!ctf_la_vec_finite(J[i], NXI)) {
            return CTF_E_NUMERIC;
        }
    }
    return CTF_OK;
}

/* ---- prediction (§3.3) ----------------------------------------------------------------- */

static ctf_status_t rk4(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u, double h,
                        double xi[CTF_NAV_NXI])
{
    double k1[NXI], k2[NXI], k3[NXI], k4[NXI], y[NXI];
    ctf_status_t st;
    int i;
    st = ctf_nav_deriv(cfg, u, xi, k1);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < NXI; ++i) {
        y[i] = xi[i] + 0.5 * h * k1[i];
    }
    st = ctf_nav_deriv(cfg, u, y, k2);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < NXI; ++i) {
        y[i] = xi[i] + 0.5 * h * k2[i];
    }
    st = ctf_nav_deriv(cfg, u, y, k3);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < NXI; ++i) {
        y[i] = xi[i] + h * k3[i];
    }
    st = ctf_nav_deriv(cfg, u, y, k4);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < NXI; ++i) {
        xi[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    return CTF_OK;
}

/* One substep of h from xi at its start: Phi_s from J there, the mean by RK4, and
 * P = Phi_s P Phi_s^T + Qd_s (the clone block of Phi the identity). */
static ctf_status_t substep(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav,
                            const ctf_nav_u_t *u, double h)
{
    const ctf_nav_table_t *t = &cfg->tab;
    const double *D = nav->D;
    ctf_status_t st;
    int i, j, k;

    st = ctf_nav_jacobian(cfg, u, nav->x, nav->w.pred.A);
    if (st != CTF_OK) {
        return st;
    }
    /* A = J_s h = D^-1 J D h, in place */
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            nav->w.pred.A[i][j] *= D[j] / D[i] * h;
        }
    }
    /* Phi_s = I + A + A^2 / 2 */
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            double s = 0.0;
            for (k = 0; k < NXI; ++k) {
                s += nav->w.pred.A[i][k] * nav->w.pred.A[k][j];
            }
            nav->w.pred.Phi[i][j] = ((i == j) ? 1.0 : 0.0) + nav->w.pred.A[i][j] + 0.5 * s;
        }
    }
    st = rk4(cfg, u, h, nav->x);
    if (st != CTF_OK) {
        return st;
    }
    /* T = rows 0..17 of Phi_full P (Phi_full = diag(Phi_s, I6): the clone rows stay P's) */
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NN; ++j) {
            double s = 0.0;
            for (k = 0; k < NXI; ++k) {
                s += nav->w.pred.Phi[i][k] * nav->P[k][j];
            }
            nav->w.pred.T[i][j] = s;
        }
    }
    /* P = Phi_full P Phi_full^T: the xi block T Phi_s^T, the xi-clone block T's clone
     * columns and its transpose; the clone block unchanged */
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            double s = 0.0;
            for (k = 0; k < NXI; ++k) {
                s += nav->w.pred.T[i][k] * nav->w.pred.Phi[j][k];
            }
            nav->P[i][j] = s;
        }
        for (j = NXI; j < NN; ++j) {
            nav->P[i][j] = nav->w.pred.T[i][j];
            nav->P[j][i] = nav->w.pred.T[i][j];
        }
    }
    /* Qd, physical, scaled by D^-1 . D^-1 (§3.3 item 3) */
    for (i = 0; i < CTF_NAV_NA; ++i) {
        const int p = i, v = CTF_NU + i, a = CTF_NAV_IA + i;
        const double q = t->q[i];
        const double gm = t->sigma_a[i] * t->sigma_a[i] * (1.0 - exp(-2.0 * h / t->tau_a));
        nav->P[p][p] += q * h * h * h / 3.0 / (D[p] * D[p]);
        nav->P[p][v] += q * h * h / 2.0 / (D[p] * D[v]);
        nav->P[v][p] += q * h * h / 2.0 / (D[p] * D[v]);
        nav->P[v][v] += q * h / (D[v] * D[v]);
        nav->P[a][a] += gm / (D[a] * D[a]);
    }
    return CTF_OK;
}

static ctf_status_t predict(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav,
                            const ctf_nav_cmd_t *cmd, double tau, ctf_nav_output_t *out)
{
    const double T = cfg->period;
    const double delta = tau - nav->tau;
    ctf_nav_u_t u;
    double nsr, h;
    uint32_t ns, s;
    ctf_status_t st;

    nsr = ceil(delta / T - 1e-9);
    if (!(nsr <= (double)CTF_NAV_SUBSTEPS_MAX)) {
        start(cfg, nav, tau); /* a gap too long to predict over: start again (§3.3) */
        nav->resets++;
        return CTF_OK;
    }
    ns = (nsr >= 1.0) ? (uint32_t)nsr : 1u;
    h = delta / (double)ns;
    st = ctf_nav_inputs(cfg, cmd, &u);
    if (st != CTF_OK) {
        return st;
    }
    for (s = 0u; s < ns; ++s) {
        st = substep(cfg, nav, &u, h);
        if (st != CTF_OK) {
            return st;
        }
    }
    nav->tau = tau;
    out->substeps = ns;
    return CTF_OK;
}

/* ---- clone and updates (§3.4) --------------------------------------------------------- */

static void take_clone(ctf_nav_filter_t *nav, double tau)
{
    int i, j;
    for (i = 0; i < CTF_NAV_NC; ++i) {
        const int ci = CTF_NAV_IC + i, si = k_clone_idx[i];
        nav->x[ci] = nav->x[si];
        for (j = 0; j < NXI; ++j) {
            nav->P[ci][j] = nav->P[si][j];
            nav->P[j][ci] = nav->P[j][si];
        }
    }
    for (i = 0; i < CTF_NAV_NC; ++i) {
        for (j = 0; j < CTF_NAV_NC; ++j) {
            nav->P[CTF_NAV_IC + i][CTF_NAV_IC + j] = nav->P[k_clone_idx[i]][k_clone_idx[j]];
        }
    }
    nav->have_clone = 1;
    nav->clone_tau = tau;
}

/* Cholesky of the m x m C into L (lower); 0 if C is not positive definite. */
static int cholesky(int m, const double C[MMAX][MMAX], double L[MMAX][MMAX])
{
    int i, j, k;
    for (j = 0; j < m; ++j) {
        double d = C[j][j];
        for (k = 0; k < j; ++k) {
            d -= L[j][k] * L[j][k];
        }
        if (!(d > 0.0) || !ctf_la_isfinite(d)) {
            return 0;
        }
        L[j][j] = sqrt(d);
        for (i = j + 1; i < m; ++i) {
            double s = C[i][j];
            for (k = 0; k < j; ++k) {
                s -= L[i][k] * L[j][k];
            }
            L[i][j] = s / L[j][j];
        }
        for (i = 0; i < j; ++i) {
            L[i][j] = 0.0;
        }
    }
    return 1;
}

/* Solves L L^T y = b in place (b of length m). */
static void chol_solve(int m, const double L[MMAX][MMAX], double b[MMAX])
{
    int i, k;
    for (i = 0; i < m; ++i) {
        double s = b[i];
        for (k = 0; k < i; ++k) {
            s -= L[i][k] * b[k];
        }
        b[i] = s / L[i][i];
    }
    for (i = m - 1; i >= 0; --i) {
        double s = b[i];
        for (k = i + 1; k < m; ++k) {
            s -= L[k][i] * b[k];
        }
        b[i] = s / L[i][i];
    }
}

/* The measurement of group g: m, H_s (into nav->w.upd.Hs), r and R. 0 if the group has nothing
 * to apply (status set to UNMATCHED). */
static int measurement(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav, int g, double tau,
                       const ctf_meas_t *meas, double r[MMAX], double R[MMAX])
{
    const double T = cfg->period;
    const double *D = nav->D;
    const int m = k_zm[g], z0 = k_z0[g];
    double epoch, dl;
    int i, j;

    for (i = 0; i < MMAX; ++i) {
        for (j = 0; j < NN; ++j) {
            nav->w.upd.Hs[i][j] = 0.0;
        }
        r[i] = 0.0;
        R[i] = 0.0;
    }
    for (i = 0; i < m; ++i) {
        const double s = cfg->tab.r_sigma[z0 + i], b = cfg->tab.bias_sigma[z0 + i];
        R[i] = s * s + b * b;
    }
    if (g == CTF_MEAS_OD) {
        epoch = meas->od_tau;
        if (!nav->have_clone || !(fabs(nav->clone_tau - epoch) <= 0.5 * T)) {
            return 0;
        }
        for (i = 0; i < m; ++i) {
            nav->w.upd.Hs[i][CTF_NAV_IC + i] = D[CTF_NAV_IC + i];
            r[i] = meas->od[i] - nav->x[CTF_NAV_IC + i];
        }
        return 1;
    }
    epoch = (g == CTF_MEAS_RANGE) ? meas->range_tau : meas->angles_tau;
    dl = tau - epoch;
    if (!(dl >= -0.5 * T) || !(dl <= cfg->tab.latency_max[g] + 0.5 * T)) {
        return 0;
    }
    if (dl < 0.0) {
        dl = 0.0; /* an epoch within half a period after tau: the same step */
    }
    for (i = 0; i < m; ++i) {
        /* z_hat = q - dl q' (first-order back-propagation) */
        const int q = (g == CTF_MEAS_RANGE) ? CTF_IX_EPS : CTF_IX_ALPHA + i;
        const double z = (g == CTF_MEAS_RANGE) ? meas->eps : meas->angles[i];
        nav->w.upd.Hs[i][q] = D[q];
        nav->w.upd.Hs[i][CTF_NU + q] = -dl * D[CTF_NU + q];
        r[i] = z - (nav->x[q] - dl * nav->x[CTF_NU + q]);
    }
    return 1;
}

/* One group's update: gate, Joseph form (§3.4). */
static ctf_status_t update_group(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav, int g,
                                 double tau, const ctf_meas_t *meas, ctf_nav_output_t *out)
{
    const int m = k_zm[g], z0 = k_z0[g];
    double r[MMAX], R[MMAX], y[MMAX], nis = 0.0;
    int i, j, k;

    if (!measurement(cfg, nav, g, tau, meas, r, R)) {
        out->status[g] = CTF_NAV_GROUP_UNMATCHED;
        nav->unmatched[g]++;
        return CTF_OK;
    }
    /* PHt = P H_s^T (24 x m), C = H_s P H_s^T + R */
    for (i = 0; i < NN; ++i) {
        for (j = 0; j < m; ++j) {
            double s = 0.0;
            for (k = 0; k < NN; ++k) {
                s += nav->P[i][k] * nav->w.upd.Hs[j][k];
            }
            nav->w.upd.PHt[i][j] = s;
        }
    }
    for (i = 0; i < m; ++i) {
        for (j = 0; j < m; ++j) {
            double s = 0.0;
            for (k = 0; k < NN; ++k) {
                s += nav->w.upd.Hs[i][k] * nav->w.upd.PHt[k][j];
            }
            nav->w.upd.C[i][j] = s + ((i == j) ? R[i] : 0.0);
        }
    }
    /* symmetric by construction up to rounding: use its lower triangle */
    if (!cholesky(m, (const double(*)[MMAX])nav->w.upd.C, nav->w.upd.L)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < m; ++i) {
        y[i] = r[i];
    }
    chol_solve(m, (const double(*)[MMAX])nav->w.upd.L, y);
    for (i = 0; i < m; ++i) {
        nis += r[i] * y[i];
        out->innov[z0 + i] = r[i];
        out->innov_sigma[z0 + i] = sqrt(nav->w.upd.C[i][i]);
    }
    out->nis[g] = nis;
    if (!ctf_la_isfinite(nis)) {
        return CTF_E_NUMERIC;
    }
    if (nis > cfg->tab.gate[g]) {
        out->status[g] = CTF_NAV_GROUP_REJECTED;
        nav->rejected[g]++;
        if (nav->reject_run[g] < (uint32_t)CTF_NAV_REJECT_MAX) {
            nav->reject_run[g]++;
        }
        if (nav->reject_run[g] == (uint32_t)cfg->tab.reject_hold) {
            for (i = 0; i < NXI; ++i) {
                nav->P[i][i] += 1.0; /* the scaled initial uncertainty added (§3.4) */
            }
        }
        return CTF_OK;
    }
    /* K_s = PHt C^-1: row i solves C k = PHt[i] (C symmetric) */
    for (i = 0; i < NN; ++i) {
        double b[MMAX];
        for (j = 0; j < MMAX; ++j) {
            b[j] = (j < m) ? nav->w.upd.PHt[i][j] : 0.0;
        }
        chol_solve(m, (const double(*)[MMAX])nav->w.upd.L, b);
        for (j = 0; j < m; ++j) {
            nav->w.upd.K[i][j] = b[j];
        }
    }
    /* [xi; c] += D K_s r */
    for (i = 0; i < NN; ++i) {
        double s = 0.0;
        for (j = 0; j < m; ++j) {
            s += nav->w.upd.K[i][j] * r[j];
        }
        nav->x[i] += nav->D[i] * s;
    }
    /* Joseph form P = (I - K_s H_s) P (I - K_s H_s)^T + K_s R K_s^T, factor by factor
     * without forming I - K_s H_s (O(N^2 m)): P <- P - K_s (P H_s^T)^T = (I - K_s H_s) P
     * (H_s P = (P H_s^T)^T, P symmetric), U = P H_s^T of that, P <- P - U K_s^T + K_s R K_s^T */
    for (i = 0; i < NN; ++i) {
        for (j = 0; j < NN; ++j) {
            double s = 0.0;
            for (k = 0; k < m; ++k) {
                s += nav->w.upd.K[i][k] * nav->w.upd.PHt[j][k];
            }
            nav->P[i][j] -= s;
        }
    }
    for (i = 0; i < NN; ++i) {
        for (j = 0; j < m; ++j) {
            double s = 0.0;
            for (k = 0; k < NN; ++k) {
                s += nav->P[i][k] * nav->w.upd.Hs[j][k];
            }
            nav->w.upd.U[i][j] = s;
        }
    }
    for (i = 0; i < NN; ++i) {
        for (j = 0; j < NN; ++j) {
            double s = 0.0;
            for (k = 0; k < m; ++k) {
                s += nav->w.upd.K[j][k] * (R[k] * nav->w.upd.K[i][k] - nav->w.upd.U[i][k]);
            }
            nav->P[i][j] += s;
        }
    }
    for (i = 0; i < NN; ++i) { /* P = (P + P^T) / 2 */
        for (j = i + 1; j < NN; ++j) {
            const double s = 0.5 * (nav->P[i][j] + nav->P[j][i]);
            nav->P[i][j] = s;
            nav->P[j][i] = s;
        }
    }
    out->status[g] = CTF_NAV_GROUP_ACCEPTED;
    nav->accepted[g]++;
    nav->reject_run[g] = 0u;
    return CTF_OK;
}

static void output(const ctf_nav_filter_t *nav, ctf_nav_output_t *out)
{
    int i, j, k = 0;
    out->tau = nav->tau;
    for (i = 0; i < NXI; ++i) {
        out->xhat[i] = nav->x[i];
        out->scale[i] = nav->D[i];
        for (j = i; j < NXI; ++j) {
            out->p[k++] = nav->P[i][j];
        }
    }
    for (i = 0; i < CTF_MEAS_NGROUPS; ++i) {
        out->reject_run[i] = nav->reject_run[i];
    }
    out->resets = nav->resets;
}

static void clear_output(ctf_nav_output_t *out)
{
    int i;
    for (i = 0; i < CTF_MEAS_NGROUPS; ++i) {
        out->status[i] = CTF_NAV_GROUP_NONE;
        out->nis[i] = 0.0;
    }
    for (i = 0; i < CTF_MEAS_NZ; ++i) {
        out->innov[i] = 0.0;
        out->innov_sigma[i] = 0.0;
    }
    out->substeps = 0u;
}

static const uint32_t k_valid_bit[CTF_MEAS_NGROUPS] = { CTF_MEAS_VALID_OD, CTF_MEAS_VALID_RANGE,
                                                        CTF_MEAS_VALID_ANGLES };

ctf_status_t ctf_nav_step(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav, double tau,
                          const ctf_meas_t *meas, const ctf_nav_cmd_t *cmd, ctf_nav_output_t *out)
{
    ctf_status_t st = CTF_OK;
    double run = 0.0;
    int g, i, j;

    if (cfg == 0 || nav == 0 || meas == 0 || cmd == 0 || out == 0 || !ctf_la_isfinite(tau)) {
        return CTF_E_ARG;
    }
    clear_output(out);
    if (!nav->initialized) {
        start(cfg, nav, tau); /* §3.2: no prediction on the first step */
    } else {
        st = predict(cfg, nav, cmd, tau, out);
    }
    if (st == CTF_OK) {
        const double T = cfg->period, Tod = cfg->tab.od_interval;
        const double jod = floor(tau / Tod + 0.5);
        if (fabs(tau - jod * Tod) <= 0.5 * T) {
            take_clone(nav, tau);
        }
        for (g = 0; g < CTF_MEAS_NGROUPS && st == CTF_OK; ++g) {
            if ((meas->valid & k_valid_bit[g]) != 0u) {
                st = update_group(cfg, nav, g, tau, meas, out);
            }
        }
    }
    if (st == CTF_OK) {
        for (i = 0; i < NN && st == CTF_OK; ++i) {
            if (!ctf_la_isfinite(nav->x[i])) {
                st = CTF_E_NUMERIC;
            }
            for (j = 0; j < NN; ++j) {
                if (!ctf_la_isfinite(nav->P[i][j])) {
                    st = CTF_E_NUMERIC;
                }
            }
        }
    }
    if (st != CTF_OK) {
        nav->initialized = 0; /* the next step starts again from X0 (counted as a reset) */
        nav->resets++;
        st = CTF_E_NUMERIC;
    }
    output(nav, out);
    if (st != CTF_OK) {
        return st;
    }
    for (g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        if ((double)nav->reject_run[g] > run) {
            run = (double)nav->reject_run[g];
        }
    }
    if (run >= cfg->tab.reject_safe) {
        return CTF_E_NAV_LOST;
    }
    if (run >= cfg->tab.reject_hold) {
        return CTF_E_NAV_REJECT;
    }
    return CTF_OK;
}
