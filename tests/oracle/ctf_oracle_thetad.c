/*
 * ctf_oracle_thetad.c - dense reference theta-D step of its own (ctf_oracle_thetad.h).
 *
 * No function of fsw/ is called: the model, the checks, the products and the Lyapunov
 * solves are written here from docs/model.md §3, docs/control.md §1, §3, §4, §6.1 and
 * docs/design.md §3, with LAPACKE (an independent library) for the Schur form and the
 * Sylvester solve.
 */
#include "ctf_oracle_thetad.h"

#include <float.h>
#include <lapacke.h>
#include <math.h>

#define N CTF_NX
#define NM CTF_NM

/* docs/control.md §6.1: the input validation's margins */
#define REF_COSB_MIN 1e-6
#define REF_X_MIN 1e-9
#define REF_R1_MIN 1e-9

/* docs/design.md §3: F_e's central-difference step h_j = 1e-2 of the state's scale (1e-4 in
 * position and its rates, 1e-2 rad for the angles and their rates, Xr's eps for eps, eps') */
#define REF_FE_HREL 1e-2
#define REF_FE_SPOS 1e-4
#define REF_FE_SANG 1e-2

static int ref_finite(double v)
{
    return fabs(v) <= DBL_MAX; /* false for NaN and +-Inf */
}

/* docs/control.md §6.1: non-finite -> NONFINITE; eps <= 0, |cos beta| < 1e-6, |x| < 1e-9,
 * r1 < 1e-9 -> DOMAIN. */
static ctf_status_t ref_check_state(const double X[N])
{
    int i;
    double r1;
    for (i = 0; i < N; ++i) {
        if (!ref_finite(X[i])) {
            return CTF_E_INPUT_NONFINITE;
        }
    }
    r1 = sqrt((1.0 + X[0]) * (1.0 + X[0]) + X[1] * X[1] + X[2] * X[2]);
    if (X[5] <= 0.0 || fabs(cos(X[4])) < REF_COSB_MIN || fabs(X[0]) < REF_X_MIN ||
        r1 < REF_R1_MIN) {
        return CTF_E_INPUT_DOMAIN;
    }
    return CTF_OK;
}

/* ---- the model of docs/model.md §1, §3 --------------------------------------------------- */

typedef struct {
    double u1[3], u2[3], u3[3]; /* tether frame (docs/model.md §1) */
    double r1v[3], r2v[3];      /* C from the Earth (at -1) and from the Moon (at 0) */
    double r1, r2;
    double d11, d12, d13, d21, d22, d23; /* r_i . u_k */
    double c1, c2;                       /* cos chi_i */
} ref_geo_t;

static void ref_geometry(const double X[N], ref_geo_t *g)
{
    const double al = X[3], be = X[4];
    int k;
    g->u1[0] = cos(be) * cos(al);
    g->u1[1] = cos(be) * sin(al);
    g->u1[2] = sin(be);
    g->u2[0] = -sin(al);
    g->u2[1] = cos(al);
    g->u2[2] = 0.0;
    g->u3[0] = -sin(be) * cos(al);
    g->u3[1] = -sin(be) * sin(al);
    g->u3[2] = cos(be);
    g->r1v[0] = 1.0 + X[0];
    g->r2v[0] = X[0];
    for (k = 1; k < 3; ++k) {
        g->r1v[k] = X[k];
        g->r2v[k] = X[k];
    }
    g->r1 = sqrt(g->r1v[0] * g->r1v[0] + g->r1v[1] * g->r1v[1] + g->r1v[2] * g->r1v[2]);
    g->r2 = sqrt(g->r2v[0] * g->r2v[0] + g->r2v[1] * g->r2v[1] + g->r2v[2] * g->r2v[2]);
    g->d11 = g->d12 = g->d13 = g->d21 = g->d22 = g->d23 = 0.0;
    for (k = 0; k < 3; ++k) {
        g->d11 += g->r1v[k] * g->u1[k];
        g->d12 += g->r1v[k] * g->u2[k];
        g->d13 += g->r1v[k] * g->u3[k];
        g->d21 += g->r2v[k] * g->u1[k];
        g->d22 += g->r2v[k] * g->u2[k];
        g->d23 += g->r2v[k] * g->u3[k];
    }
    g->c1 = g->d11 / g->r1;
    g->c2 = g->d21 / g->r2;
}

static double ref_p2(double c)
{
    return (3.0 * c * c - 1.0) / 2.0;
}

static double ref_s2(double c)
{
    return 1.5 * (5.0 * c * c - 1.0);
}

/* The accelerations of docs/model.md §3 without U and d: acr[0..5] without the gravity
 * gradient of the x, y, z rows, gg[0..2] = b eps^2 (Gx, Gy, Gz). The two parts are kept
 * apart because docs/design.md §3 differences them apart (gg is ~1e-15 of acr). */
static void ref_accel(const ctf_sdc_params_t *p, const double X[N], double acr[6], double gg[3])
{
    const double nu = p->nu, mu1 = 1.0 - nu;
    const double eps = X[5], xd = X[6], yd = X[7], ald = X[9], bed = X[10], epsd = X[11];
    ref_geo_t g;
    double r13, r23, k1, k2, s1, s2;
    int k;
    ref_geometry(X, &g);
    r13 = g.r1 * g.r1 * g.r1;
    r23 = g.r2 * g.r2 * g.r2;
    k1 = mu1 / (r13 * g.r1 * g.r1);
    k2 = nu / (r23 * g.r2 * g.r2);
    s1 = ref_s2(g.c1);
    s2 = ref_s2(g.c2);
    acr[0] = 2.0 * yd + (1.0 - nu + X[0]) - mu1 * (1.0 + X[0]) / r13 - nu * X[0] / r23;
    acr[1] = -2.0 * xd + X[1] - mu1 * X[1] / r13 - nu * X[1] / r23;
    acr[2] = -mu1 * X[2] / r13 - nu * X[2] / r23;
    for (k = 0; k < 3; ++k) {
        gg[k] = p->b * eps * eps *
                (k1 * (3.0 * g.d11 * g.u1[k] - g.r1v[k] * s1) +
                 k2 * (3.0 * g.d21 * g.u1[k] - g.r2v[k] * s2));
    }
    acr[3] = 2.0 * (1.0 + ald) * bed * tan(X[4]) - (2.0 * epsd / eps) * (1.0 + ald) +
             (3.0 / cos(X[4])) * (k1 * g.d11 * g.d12 + k2 * g.d21 * g.d22);
    acr[4] = -(2.0 * epsd / eps) * bed - (1.0 + ald) * (1.0 + ald) * sin(X[4]) * cos(X[4]) +
             3.0 * (k1 * g.d11 * g.d13 + k2 * g.d21 * g.d23);
    acr[5] = eps * (bed * bed + (1.0 + ald) * (1.0 + ald) * cos(X[4]) * cos(X[4])) +
             2.0 * eps * (mu1 * ref_p2(g.c1) / r13 + nu * ref_p2(g.c2) / r23);
}

/* F(X) of docs/control.md §3 (Appendix A, "from the Moon"), entry by entry as printed. */
static void ref_F_moon(const ctf_sdc_params_t *p, const double X[N], ctf_mat_t *F)
{
    const double nu = p->nu, x = X[0], y = X[1], z = X[2], al = X[3], be = X[4], eps = X[5];
    const double ald = X[9], bed = X[10], epsd = X[11];
    const double sa = sin(al), ca = cos(al), sb = sin(be), cb = cos(be), tb = tan(be);
    const double X1 = 1.0 + x, ux = cb * ca, uy = cb * sa, uz = sb;
    const double r1 = sqrt(X1 * X1 + y * y + z * z), r2 = sqrt(x * x + y * y + z * z);
    const double r13 = r1 * r1 * r1, r23 = r2 * r2 * r2;
    const double k1 = (1.0 - nu) / pow(r1, 5.0), k2 = nu / pow(r2, 5.0);
    const double c1 = (X1 * ux + y * uy + z * uz) / r1, c2 = (x * ux + y * uy + z * uz) / r2;
    const double w1 = X1 * ca + y * sa, w2 = x * ca + y * sa, g = p->b * eps * eps;
    const double S1 = ref_s2(c1), S2 = ref_s2(c2);
    /* sin(beta)/beta: 1 - beta^2/6 near 0 (docs/control.md §3, without 0/0) */
    const double sinc = fabs(be) < 1e-4 ? 1.0 - be * be / 6.0 + be * be * be * be / 120.0 : sb / be;
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            F->m[i][j] = 0.0;
        }
    }
    for (i = 0; i < 6; ++i) {
        F->m[i][i + 6] = 1.0;
    }
    F->m[6][0] = (1.0 - nu) / x + 1.0 - (1.0 - nu) * X1 / (x * r13) - nu / r23 +
                 g * (k1 * X1 * (3.0 * ux * ux - S1) / x + k2 * (3.0 * ux * ux - S2));
    F->m[6][1] = 3.0 * g * ux * uy * (k1 + k2);
    F->m[6][2] = 3.0 * g * ux * uz * (k1 + k2);
    F->m[6][7] = 2.0;
    F->m[7][0] = 3.0 * g * ux * uy * (k1 * X1 / x + k2);
    F->m[7][1] = 1.0 - (1.0 - nu) / r13 - nu / r23 +
                 g * (k1 * (3.0 * uy * uy - S1) + k2 * (3.0 * uy * uy - S2));
    F->m[7][2] = 3.0 * g * uy * uz * (k1 + k2);
    F->m[7][6] = -2.0;
    F->m[8][0] = 3.0 * g * ux * uz * (k1 * X1 / x + k2);
    F->m[8][1] = 3.0 * g * uy * uz * (k1 + k2);
    F->m[8][2] =
        -(1.0 - nu) / r13 - nu / r23 + g * (k1 * (3.0 * uz * uz - S1) + k2 * (3.0 * uz * uz - S2));
    F->m[9][0] = -3.0 * sa * ca * (k1 * X1 * X1 / x + k2 * x);
    F->m[9][1] = 3.0 * k1 * (X1 * (ca * ca - sa * sa) + y * sa * ca) +
                 3.0 * k2 * (x * (ca * ca - sa * sa) + y * sa * ca);
    F->m[9][2] = 3.0 * tb * (k1 * (-X1 * sa + y * ca) + k2 * (-x * sa + y * ca));
    F->m[9][9] = 2.0 * bed * tb - 2.0 * epsd / eps;
    F->m[9][10] = 2.0 * tb;
    F->m[9][11] = -2.0 / eps;
    F->m[10][0] = -3.0 * sb * cb * ca * ca * (k1 * X1 * X1 / x + k2 * x);
    F->m[10][1] =
        -3.0 * sb * cb *
        (k1 * (2.0 * X1 * sa * ca + y * sa * sa) + k2 * (2.0 * x * sa * ca + y * sa * sa));
    F->m[10][2] = 3.0 * (k1 * (w1 * (cb * cb - sb * sb) + z * sb * cb) +
                         k2 * (w2 * (cb * cb - sb * sb) + z * sb * cb));
    F->m[10][4] = -cb * sinc;
    F->m[10][9] = -(2.0 + ald) * sb * cb;
    F->m[10][10] = -2.0 * epsd / eps;
    F->m[11][5] = cb * cb + 2.0 * (1.0 - nu) * ref_p2(c1) / r13 + 2.0 * nu * ref_p2(c2) / r23;
    F->m[11][9] = (2.0 + ald) * eps * cb * cb;
    F->m[11][10] = eps * bed;
}

/* F_e(X) about Xr by the rule of docs/design.md §3: the path Z_0 = Xr, Z_{j+1} = Z_j with
 * component j set to X_j; column j of rows 6..11 is (a(Z_{j+1}) - a(Z_j)) / (X_j - Xr_j), or,
 * for an offset at most h_j, the central difference of step h_j at the midpoint. The
 * gravity-gradient part of rows 6..8 is differenced apart from the rest. */
static void ref_F_target(const ctf_sdc_params_t *p, const double X[N], const double Xr[N],
                         ctf_mat_t *F)
{
    double Z[N], a0[6], g0[3], a1[6], g1[3], ap[6], gp[3], am[6], gm[3];
    int i, j;
    for (i = 0; i < N; ++i) {
        Z[i] = Xr[i];
        for (j = 0; j < N; ++j) {
            F->m[i][j] = 0.0;
        }
    }
    for (i = 0; i < 6; ++i) {
        F->m[i][i + 6] = 1.0;
    }
    ref_accel(p, Z, a0, g0);
    for (j = 0; j < N; ++j) {
        const int q = j % 6;
        const double s = (q == 3 || q == 4) ? REF_FE_SANG : (q == 5) ? Xr[5] : REF_FE_SPOS;
        const double h = REF_FE_HREL * s, dj = X[j] - Xr[j];
        Z[j] = X[j];
        ref_accel(p, Z, a1, g1);
        if (fabs(dj) > h) {
            for (i = 0; i < 6; ++i) {
                F->m[6 + i][j] = ((a1[i] - a0[i]) + (i < 3 ? g1[i] - g0[i] : 0.0)) / dj;
            }
        } else {
            const double mid = Xr[j] + 0.5 * dj;
            Z[j] = mid + 0.5 * h;
            ref_accel(p, Z, ap, gp);
            Z[j] = mid - 0.5 * h;
            ref_accel(p, Z, am, gm);
            Z[j] = X[j];
            for (i = 0; i < 6; ++i) {
                F->m[6 + i][j] = ((ap[i] - am[i]) + (i < 3 ? gp[i] - gm[i] : 0.0)) / h;
            }
        }
        for (i = 0; i < 6; ++i) {
            a0[i] = a1[i];
        }
        for (i = 0; i < 3; ++i) {
            g0[i] = g1[i];
        }
    }
}

/* Bm(X) = [B(X), I - B B^+] of docs/control.md §1: B zero in rows 0..5, in rows 6..11 the
 * diagonal (1, 1, 1, 1/(Ld^2 cos^2 beta), 1/Ld^2, 1) with Ld = eps l; I - B B^+ = diag(I6, 0). */
static void ref_Bm(const ctf_sdc_params_t *p, const double X[N], ctf_matw_t *Bm)
{
    const double Ld = X[5] * p->l, cb = cos(X[4]);
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < NM; ++j) {
            Bm->m[i][j] = 0.0;
        }
    }
    Bm->m[6][0] = 1.0;
    Bm->m[7][1] = 1.0;
    Bm->m[8][2] = 1.0;
    Bm->m[9][3] = 1.0 / (Ld * Ld * cb * cb);
    Bm->m[10][4] = 1.0 / (Ld * Ld);
    Bm->m[11][5] = 1.0;
    for (i = 0; i < 6; ++i) {
        Bm->m[i][6 + i] = 1.0;
    }
}

/* ---- dense products ------------------------------------------------------------------------ */

/* C = op(A) op(B), op = transpose when ta / tb; C must not alias A or B. */
static void ref_mul(const ctf_mat_t *A, int ta, const ctf_mat_t *B, int tb, ctf_mat_t *C)
{
    int i, j, k;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            double s = 0.0;
            for (k = 0; k < N; ++k) {
                s += (ta ? A->m[k][i] : A->m[i][k]) * (tb ? B->m[j][k] : B->m[k][j]);
            }
            C->m[i][j] = s;
        }
    }
}

/* C = A R^-1 B^T for two 12 x 18 matrices */
static void ref_wrw(const ctf_matw_t *A, const double rinv[NM], const ctf_matw_t *B, ctf_mat_t *C)
{
    int i, j, k;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            double s = 0.0;
            for (k = 0; k < NM; ++k) {
                s += A->m[i][k] * rinv[k] * B->m[j][k];
            }
            C->m[i][j] = s;
        }
    }
}

static void ref_sym(ctf_mat_t *A)
{
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = i + 1; j < N; ++j) {
            const double m = 0.5 * (A->m[i][j] + A->m[j][i]);
            A->m[i][j] = m;
            A->m[j][i] = m;
        }
    }
}

static int ref_mat_finite(const ctf_mat_t *A)
{
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            if (!ref_finite(A->m[i][j])) {
                return 0;
            }
        }
    }
    return 1;
}

/* ---- Lyapunov equations by LAPACKE ---------------------------------------------------------- */

/* The real Schur form Ab = Zs Ss Zs^T (dgees) of the scaled closed loop Ab = E^-1 Acl E,
 * E = diag(Q)^-1/2 (1 where Q_ii <= 0): docs/control.md §5.2, weights over many decades leave
 * the Schur form of Acl itself accurate to its largest entries only. CTF_E_NUMERIC unless
 * every eigenvalue has a negative real part. */
static ctf_status_t ref_schur(const ctf_thetad_config_t *cfg, const double Q[N], ctf_tref_work_t *w)
{
    double wr[N], wi[N];
    lapack_int sdim = 0, info;
    int i;
    if (!ref_mat_finite(&cfg->Acl)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < N; ++i) {
        w->E[i] = (ref_finite(Q[i]) && Q[i] > 0.0) ? 1.0 / sqrt(Q[i]) : 1.0;
    }
    for (i = 0; i < N; ++i) {
        int j;
        for (j = 0; j < N; ++j) {
            w->Ss.m[i][j] = cfg->Acl.m[i][j] * w->E[j] / w->E[i];
        }
    }
    info = LAPACKE_dgees(LAPACK_ROW_MAJOR, 'V', 'N', NULL, N, &w->Ss.m[0][0], N, &sdim, wr, wi,
                         &w->Zs.m[0][0], N);
    if (info != 0) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < N; ++i) {
        if (!(wr[i] < 0.0)) {
            return CTF_E_NUMERIC; /* no unique stabilising Lyapunov solution */
        }
    }
    return CTF_OK;
}

/* T of Acl^T T + T Acl = C: with Acl = E Ab E^-1 it is Ab^T Tb + Tb Ab = E C E, T = E^-1 Tb
 * E^-1; Tb = Zs Y Zs^T with Ss^T Y + Y Ss = Zs^T (E C E) Zs (dtrsyl). */
static ctf_status_t ref_lyap(ctf_tref_work_t *w, const ctf_mat_t *C, ctf_mat_t *T)
{
    double scale = 1.0;
    lapack_int info;
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            T->m[i][j] = C->m[i][j] * w->E[i] * w->E[j];
        }
    }
    ref_mul(&w->Zs, 1, T, 0, &w->t1);      /* Zs^T (E C E) */
    ref_mul(&w->t1, 0, &w->Zs, 0, &w->t2); /* ... Zs */
    info = LAPACKE_dtrsyl(LAPACK_ROW_MAJOR, 'T', 'N', 1, N, N, &w->Ss.m[0][0], N, &w->Ss.m[0][0], N,
                          &w->t2.m[0][0], N, &scale);
    if (info != 0 || !(scale > 0.0)) {
        return CTF_E_NUMERIC;
    }
    ref_mul(&w->Zs, 0, &w->t2, 0, &w->t1); /* Zs Y */
    ref_mul(&w->t1, 0, &w->Zs, 1, T);      /* Zs Y Zs^T */
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            T->m[i][j] /= scale * w->E[i] * w->E[j];
        }
    }
    ref_sym(T); /* the right-hand side is symmetric, so is the unique solution */
    return ref_mat_finite(T) ? CTF_OK : CTF_E_NUMERIC;
}

/* ---- the step ----------------------------------------------------------------------------- */

/* C1 = zeta1 (-T0 Ad - Ad^T T0 + T0 G1 T0)   (Eqs. B.9-B.10) */
static void ref_rhs1(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w)
{
    int i, j;
    ref_mul(&cfg->T0, 0, &w->G1, 0, &w->t1);
    ref_mul(&w->t1, 0, &cfg->T0, 0, &w->C1); /* T0 G1 T0 */
    ref_mul(&cfg->T0, 0, &w->Ad, 0, &w->t1); /* T0 Ad */
    ref_mul(&w->Ad, 1, &cfg->T0, 0, &w->t2); /* Ad^T T0 */
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            w->C1.m[i][j] = w->zeta[0] * (w->C1.m[i][j] - w->t1.m[i][j] - w->t2.m[i][j]);
        }
    }
}

/* C2 = zeta2 (-T1 Ad - Ad^T T1 + T1 G0 T1 + T1 G1 T0 + T0 G1 T1 + T0 G2 T0)   (Eqs.
 * B.11-B.12); every product formed in full, none from another by transposition */
static void ref_rhs2(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w)
{
    int i, j, k;
    ctf_mat_t acc;
    const ctf_mat_t *L[4], *Mid[4], *R[4];
    L[0] = &w->T1, Mid[0] = &cfg->G0, R[0] = &w->T1;
    L[1] = &w->T1, Mid[1] = &w->G1, R[1] = &cfg->T0;
    L[2] = &cfg->T0, Mid[2] = &w->G1, R[2] = &w->T1;
    L[3] = &cfg->T0, Mid[3] = &w->G2, R[3] = &cfg->T0;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            acc.m[i][j] = 0.0;
        }
    }
    for (k = 0; k < 4; ++k) {
        ref_mul(L[k], 0, Mid[k], 0, &w->t1);
        ref_mul(&w->t1, 0, R[k], 0, &w->t2);
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                acc.m[i][j] += w->t2.m[i][j];
            }
        }
    }
    ref_mul(&w->T1, 0, &w->Ad, 0, &w->t1); /* T1 Ad */
    ref_mul(&w->Ad, 1, &w->T1, 0, &w->t2); /* Ad^T T1 */
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            w->C2.m[i][j] = w->zeta[1] * (acc.m[i][j] - w->t1.m[i][j] - w->t2.m[i][j]);
        }
    }
}

static ctf_status_t ref_step(const ctf_thetad_config_t *cfg, const double Q[N], ctf_tref_work_t *w,
                             double tau, const double X[N], double U[CTF_NU])
{
    ctf_status_t st;
    int i, j;

    if (!ref_finite(tau)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (tau < 0.0) {
        return CTF_E_INPUT_DOMAIN;
    }
    if (cfg->design != CTF_FSW_DESIGN_THETA_D && cfg->design != CTF_FSW_DESIGN_LQR) {
        return CTF_E_UNSUPPORTED;
    }
    st = ref_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    if (cfg->sdc == CTF_FSW_SDC_MOON) {
        ref_F_moon(&cfg->model, X, &w->F);
    } else if (cfg->sdc == CTF_FSW_SDC_TARGET) {
        st = ref_check_state(cfg->Xr);
        if (st != CTF_OK) {
            return st;
        }
        ref_F_target(&cfg->model, X, cfg->Xr, &w->F);
    } else {
        return CTF_E_UNSUPPORTED;
    }
    if (!ref_mat_finite(&w->F)) {
        return CTF_E_NUMERIC;
    }
    ref_Bm(&cfg->model, X, &w->Bm);

    if (cfg->design == CTF_FSW_DESIGN_LQR) {
        w->P = cfg->T0;
        w->zeta[0] = 0.0;
        w->zeta[1] = 0.0;
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                w->T1.m[i][j] = 0.0;
                w->T2.m[i][j] = 0.0;
            }
        }
    } else {
        for (i = 0; i < 2; ++i) {
            w->zeta[i] = 1.0 - cfg->k[i] * exp(-cfg->c[i] * tau);
        }
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                w->Ad.m[i][j] = w->F.m[i][j] - cfg->A0.m[i][j];
            }
            for (j = 0; j < NM; ++j) {
                w->Bd.m[i][j] = w->Bm.m[i][j] - cfg->Bm0.m[i][j];
            }
        }
        /* G1 = Bm0 R^-1 Bd^T + Bd R^-1 Bm0^T, G2 = Bd R^-1 Bd^T */
        ref_wrw(&cfg->Bm0, cfg->Rinv, &w->Bd, &w->t1);
        ref_wrw(&w->Bd, cfg->Rinv, &cfg->Bm0, &w->t2);
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                w->G1.m[i][j] = w->t1.m[i][j] + w->t2.m[i][j];
            }
        }
        ref_wrw(&w->Bd, cfg->Rinv, &w->Bd, &w->G2);
        st = ref_schur(cfg, Q, w);
        if (st == CTF_OK) {
            ref_rhs1(cfg, w);
            st = ref_lyap(w, &w->C1, &w->T1);
        }
        if (st == CTF_OK) {
            ref_rhs2(cfg, w);
            st = ref_lyap(w, &w->C2, &w->T2);
        }
        if (st != CTF_OK) {
            return st;
        }
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                w->P.m[i][j] = cfg->T0.m[i][j] + w->T1.m[i][j] + w->T2.m[i][j];
            }
        }
        ref_sym(&w->P); /* T0 is symmetric within the table tolerance */
    }
    if (!ref_mat_finite(&w->P)) {
        return CTF_E_NUMERIC;
    }

    /* M = -R^-1 Bm(X)^T P e,  U = M[0..5]   (Eq. 54 and B.13) */
    for (i = 0; i < N; ++i) {
        w->e[i] = X[i] - cfg->Xr[i];
    }
    for (i = 0; i < N; ++i) {
        double s = 0.0;
        for (j = 0; j < N; ++j) {
            s += w->P.m[i][j] * w->e[j];
        }
        w->Pe[i] = s;
    }
    for (j = 0; j < NM; ++j) {
        double s = 0.0;
        for (i = 0; i < N; ++i) {
            s += w->Bm.m[i][j] * w->Pe[i];
        }
        w->M[j] = -cfg->Rinv[j] * s;
        if (!ref_finite(w->M[j])) {
            return CTF_E_NUMERIC;
        }
    }
    for (i = 0; i < CTF_NU; ++i) {
        U[i] = w->M[i];
    }
    return CTF_OK;
}

ctf_status_t ctf_tref_thetad_step(const ctf_thetad_config_t *cfg, const double Q[CTF_NX],
                                  ctf_tref_work_t *w, double tau, const double X[CTF_NX],
                                  double U[CTF_NU])
{
    ctf_status_t st = CTF_E_ARG;
    int i;
    if (U == 0) {
        return CTF_E_ARG;
    }
    if (cfg != 0 && Q != 0 && w != 0 && X != 0) {
        st = ref_step(cfg, Q, w, tau, X, U);
    }
    if (st != CTF_OK) {
        for (i = 0; i < CTF_NU; ++i) {
            U[i] = 0.0;
        }
    }
    return st;
}
