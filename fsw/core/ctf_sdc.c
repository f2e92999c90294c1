/*
 * ctf_sdc.c - SDC factorization F(X), B(X), Bm(X) of the design model (ctf_sdc.h).
 *
 * Equations: docs/control.md §3 (paper Appendix A with the corrections of docs/model.md §8:
 * eps^2 b in the gravity-gradient terms, -(2 eps'/eps)(1 + alpha') in the alpha row).
 * Every entry is written as printed there; the grouping of each row's terms over the
 * columns is the "from the Moon" factorization (x-terms divided by x).
 */
#include "ctf_sdc.h"

#include <math.h>

static int params_ok(const ctf_sdc_params_t *p)
{
    return p != 0 && ctf_la_isfinite(p->nu) && p->nu > 0.0 && p->nu < 1.0 &&
           ctf_la_isfinite(p->l) && p->l > 0.0 && ctf_la_isfinite(p->b) && p->b > 0.0 &&
           p->b <= 0.25;
}

ctf_status_t ctf_sdc_check_state(const double X[CTF_NX])
{
    double x1, r1;
    if (X == 0) {
        return CTF_E_ARG;
    }
    if (!ctf_la_vec_finite(X, CTF_NX)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (!(X[CTF_IX_EPS] > 0.0)) {
        return CTF_E_INPUT_DOMAIN;
    }
    if (!(fabs(cos(X[CTF_IX_BETA])) >= CTF_SDC_COSB_MIN)) {
        return CTF_E_INPUT_DOMAIN;
    }
    if (!(fabs(X[CTF_IX_X]) >= CTF_SDC_X_MIN)) {
        return CTF_E_INPUT_DOMAIN;
    }
    x1 = 1.0 + X[CTF_IX_X];
    r1 = sqrt(x1 * x1 + X[CTF_IX_Y] * X[CTF_IX_Y] + X[CTF_IX_Z] * X[CTF_IX_Z]);
    if (!(r1 >= CTF_SDC_R1_MIN)) {
        return CTF_E_INPUT_DOMAIN;
    }
    return CTF_OK;
}

/* sin(beta)/beta without 0/0: the series 1 - b^2/6 + b^4/120 below CTF_SDC_SINC_SERIES
 * (truncation b^6/5040 < 3e-28, far below rounding). */
static double sinc(double beta)
{
    if (fabs(beta) < CTF_SDC_SINC_SERIES) {
        double b2 = beta * beta;
        return 1.0 - b2 / 6.0 * (1.0 - b2 / 20.0);
    }
    return sin(beta) / beta;
}

/* The trigonometry of the tether frame (docs/model.md §1, Eq. 4) and the geometry of C against the
 * primaries, apart from the rest of a(X) so that F_e's path, which changes one component at
 * a time, computes each only when an angle or a position changes. */
typedef struct {
    double sa, ca, sb, cb, tb;
    double u1x, u1y, u1z, u2x, u2y, u3x, u3y, u3z;
} trig_t;

typedef struct {
    double X1, r1, r2, r13, r23, r15, r25;
} geom_t;

static void trig_of(double al, double be, trig_t *t)
{
    t->sa = sin(al);
    t->ca = cos(al);
    t->sb = sin(be);
    t->cb = cos(be);
    t->tb = t->sb / t->cb;
    t->u1x = t->cb * t->ca;
    t->u1y = t->cb * t->sa;
    t->u1z = t->sb;
    t->u2x = -t->sa;
    t->u2y = t->ca;
    t->u3x = -t->sb * t->ca;
    t->u3y = -t->sb * t->sa;
    t->u3z = t->cb;
}

/* r1 from the Earth (at -1), r2 from the Moon (at 0) */
static void geom_of(const double X[CTF_NX], geom_t *g)
{
    const double x = X[CTF_IX_X], y = X[CTF_IX_Y], z = X[CTF_IX_Z];
    double r1s, r2s;
    g->X1 = 1.0 + x;
    r1s = g->X1 * g->X1 + y * y + z * z;
    r2s = x * x + y * y + z * z;
    g->r1 = sqrt(r1s);
    g->r2 = sqrt(r2s);
    g->r13 = r1s * g->r1;
    g->r23 = r2s * g->r2;
    g->r15 = g->r13 * r1s;
    g->r25 = g->r23 * r2s;
}

/* F(X) for valid p and an X inside the domain (the callers check both). */
static ctf_status_t f_body(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_mat_t *F)
{
    double x, y, z, al, be, eps, ald, bed, epsd;
    double sa, ca, sb, cb, tb, X1, r1, r2, r13, r23, ux, uy, uz, c1, c2;
    double S2c1, S2c2, P2c1, P2c2, nu, k1, k2, w1, w2, g, cb2, sb_cb, ca2msa2, cb2msb2;
    trig_t t;
    geom_t gm;
    int i;

    (void)ctf_la_zero(F);

    x = X[CTF_IX_X];
    y = X[CTF_IX_Y];
    z = X[CTF_IX_Z];
    al = X[CTF_IX_ALPHA];
    be = X[CTF_IX_BETA];
    eps = X[CTF_IX_EPS];
    ald = X[CTF_IX_ALPHAD];
    bed = X[CTF_IX_BETAD];
    epsd = X[CTF_IX_EPSD];
    nu = p->nu;

    trig_of(al, be, &t);
    geom_of(X, &gm);
    sa = t.sa;
    ca = t.ca;
    sb = t.sb;
    cb = t.cb;
    tb = t.tb;
    X1 = gm.X1;
    r1 = gm.r1;
    r2 = gm.r2;
    r13 = gm.r13;
    r23 = gm.r23;
    /* u1 = (cb ca, cb sa, sb): along the tether (docs/model.md §1, Eq. 4) */
    ux = t.u1x;
    uy = t.u1y;
    uz = t.u1z;
    c1 = (X1 * ux + y * uy + z * uz) / r1; /* cos chi1 */
    c2 = (x * ux + y * uy + z * uz) / r2;  /* cos chi2 */
    S2c1 = 1.5 * (5.0 * c1 * c1 - 1.0);
    S2c2 = 1.5 * (5.0 * c2 * c2 - 1.0);
    P2c1 = 0.5 * (3.0 * c1 * c1 - 1.0);
    P2c2 = 0.5 * (3.0 * c2 * c2 - 1.0);
    k1 = (1.0 - nu) / gm.r15; /* (1-nu)/r1^5 */
    k2 = nu / gm.r25;         /* nu/r2^5 */
    w1 = X1 * ca + y * sa;
    w2 = x * ca + y * sa;
    g = p->b * eps * eps; /* Is/(m l^2): eps^2 b (docs/model.md §8, not eps b) */
    cb2 = cb * cb;
    sb_cb = sb * cb;
    ca2msa2 = ca * ca - sa * sa;
    cb2msb2 = cb2 - sb * sb;

    /* rows 0..5: kinematics q' = q' */
    for (i = 0; i < 6; ++i) {
        F->m[i][i + 6] = 1.0;
    }

    /* row 6: x'' (Eq. 18, Appendix A a11..a13) */
    F->m[6][0] = (1.0 - nu) / x + 1.0 - (1.0 - nu) * X1 / (x * r13) - nu / r23 +
                 g * (k1 * X1 * (3.0 * ux * ux - S2c1) / x + k2 * (3.0 * ux * ux - S2c2));
    F->m[6][1] = 3.0 * g * ux * uy * (k1 + k2);
    F->m[6][2] = 3.0 * g * ux * uz * (k1 + k2);
    F->m[6][7] = 2.0;

    /* row 7: y'' (Eq. 19) */
    F->m[7][0] = 3.0 * g * ux * uy * (k1 * X1 / x + k2);
    F->m[7][1] = 1.0 - (1.0 - nu) / r13 - nu / r23 +
                 g * (k1 * (3.0 * uy * uy - S2c1) + k2 * (3.0 * uy * uy - S2c2));
    F->m[7][2] = 3.0 * g * uy * uz * (k1 + k2);
    F->m[7][6] = -2.0;

    /* row 8: z'' (Eq. 20) */
    F->m[8][0] = 3.0 * g * ux * uz * (k1 * X1 / x + k2);
    F->m[8][1] = 3.0 * g * uy * uz * (k1 + k2);
    F->m[8][2] = -(1.0 - nu) / r13 - nu / r23 +
                 g * (k1 * (3.0 * uz * uz - S2c1) + k2 * (3.0 * uz * uz - S2c2));

    /* row 9: alpha'' (Eq. 21); the eps'/eps terms are -(2 eps'/eps)(1 + alpha') */
    F->m[9][0] = -3.0 * sa * ca * (k1 * X1 * X1 / x + k2 * x);
    F->m[9][1] = 3.0 * k1 * (X1 * ca2msa2 + y * sa * ca) + 3.0 * k2 * (x * ca2msa2 + y * sa * ca);
    F->m[9][2] = 3.0 * tb * (k1 * (-X1 * sa + y * ca) + k2 * (-x * sa + y * ca));
    F->m[9][9] = 2.0 * bed * tb - 2.0 * epsd / eps;
    F->m[9][10] = 2.0 * tb;
    F->m[9][11] = -2.0 / eps;

    /* row 10: beta'' (Eq. 22); F->m[10][4] = -sb cb / beta = -cb sinc(beta) */
    F->m[10][0] = -3.0 * sb_cb * ca * ca * (k1 * X1 * X1 / x + k2 * x);
    F->m[10][1] =
        -3.0 * sb_cb *
        (k1 * (2.0 * X1 * sa * ca + y * sa * sa) + k2 * (2.0 * x * sa * ca + y * sa * sa));
    F->m[10][2] = 3.0 * (k1 * (w1 * cb2msb2 + z * sb_cb) + k2 * (w2 * cb2msb2 + z * sb_cb));
    F->m[10][4] = -cb * sinc(be);
    F->m[10][9] = -(2.0 + ald) * sb_cb;
    F->m[10][10] = -2.0 * epsd / eps;

    /* row 11: eps'' (Eq. 23) */
    F->m[11][5] = cb2 + 2.0 * (1.0 - nu) * P2c1 / r13 + 2.0 * nu * P2c2 / r23;
    F->m[11][9] = (2.0 + ald) * eps * cb2;
    F->m[11][10] = eps * bed;

    if (!ctf_la_mat_finite(F)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

ctf_status_t ctf_sdc_F(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_mat_t *F)
{
    ctf_status_t st;
    if (F == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    return f_body(p, X, F);
}

/* B's diagonal for valid p and an X inside the domain. */
static ctf_status_t bdiag_body(const ctf_sdc_params_t *p, const double X[CTF_NX], double d[CTF_NU])
{
    const double Ld = X[CTF_IX_EPS] * p->l; /* eps l = Ld [m]: U4, U5 in m^2 (docs/model.md §3) */
    const double cb = cos(X[CTF_IX_BETA]);
    d[0] = 1.0;
    d[1] = 1.0;
    d[2] = 1.0;
    d[3] = 1.0 / (Ld * Ld * cb * cb);
    d[4] = 1.0 / (Ld * Ld);
    d[5] = 1.0;
    if (!ctf_la_vec_finite(d, CTF_NU)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

ctf_status_t ctf_sdc_Bdiag_checked(const ctf_sdc_params_t *p, const double X[CTF_NX],
                                   double d[CTF_NU])
{
    if (d == 0 || X == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    return bdiag_body(p, X, d);
}

ctf_status_t ctf_sdc_Bdiag(const ctf_sdc_params_t *p, const double X[CTF_NX], double d[CTF_NU])
{
    ctf_status_t st;
    if (d == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    return bdiag_body(p, X, d);
}

ctf_status_t ctf_sdc_Bm(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_matw_t *Bm)
{
    double d[CTF_NU];
    ctf_status_t st;
    int i, j;
    if (Bm == 0) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_Bdiag(p, X, d);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NM; ++j) {
            Bm->m[i][j] = 0.0;
        }
    }
    for (i = 0; i < CTF_NU; ++i) {
        Bm->m[CTF_NU + i][i] = d[i]; /* B: rows 6..11 */
        Bm->m[i][CTF_NU + i] = 1.0;  /* I - B B^+ = diag(I6, 0): rows 0..5 of v */
    }
    return CTF_OK;
}

ctf_status_t ctf_sdc_f(const ctf_sdc_params_t *p, const double X[CTF_NX], double f[CTF_NX])
{
    ctf_mat_t F;
    ctf_status_t st;
    if (f == 0) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_F(p, X, &F);
    if (st != CTF_OK) {
        return st;
    }
    return ctf_la_matvec(&F, X, f);
}

ctf_status_t ctf_sdc_feedforward(const ctf_sdc_params_t *p, const double X[CTF_NX],
                                 double Uff[CTF_NU])
{
    double f[CTF_NX], d[CTF_NU];
    ctf_status_t st;
    int i;
    if (Uff == 0) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_f(p, X, f);
    if (st != CTF_OK) {
        return st;
    }
    st = ctf_sdc_Bdiag(p, X, d);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NU; ++i) {
        Uff[i] = -f[CTF_NU + i] / d[i];
    }
    if (!ctf_la_vec_finite(Uff, CTF_NU)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

/* a(X) from the trigonometry and geometry of X, with the gravity-gradient part of the x, y, z
 * rows apart: a[0..2] without it, gg[0..2] = b eps^2 G. The divided differences of F_e take
 * the two parts apart: G is ~1e-15 of the CRTBP terms, so a difference of their sum along
 * alpha, beta or eps (on which the CRTBP terms do not depend) would be rounding noise of the
 * large terms. No checks (the callers check X). */
/* The part of a(X) that does not depend on the rates x', y', alpha', beta', eps' (positions,
 * angles and eps only): the CRTBP terms, the gravity gradient gg and the gravity torques
 * and stretch. accel_rates completes a(X) from it with the same operations in the same
 * order as the whole expressions of docs/model.md §3, so that F_e's rate columns, along
 * which only rates change, reuse it (ctf_sdc_Fe). */
typedef struct {
    double c0, c1x, c2x, c1y, c2y; /* 1 - nu + x, mu1 X1/r1^3, nu x/r2^3, mu1 y/r1^3, nu y/r2^3 */
    double az;                     /* a[2] (Eq. 20: no rate terms) */
    double gg[3];                  /* b eps^2 G */
    double ga, gb, ge;             /* the gravity terms of Eqs. 21, 22, 23 */
} accel_geo_t;

static void accel_geo(const ctf_sdc_params_t *p, const double X[CTF_NX], const trig_t *t,
                      const geom_t *gm, accel_geo_t *o)
{
    const double x = X[CTF_IX_X], y = X[CTF_IX_Y], z = X[CTF_IX_Z];
    const double eps = X[CTF_IX_EPS];
    const double nu = p->nu, mu1 = 1.0 - nu, X1 = gm->X1;
    double d11, d21, d12, d22, d13, d23, c1, c2, S1, S2, P1, P2, k1, k2, g;

    d11 = X1 * t->u1x + y * t->u1y + z * t->u1z;
    d21 = x * t->u1x + y * t->u1y + z * t->u1z;
    d12 = X1 * t->u2x + y * t->u2y;
    d22 = x * t->u2x + y * t->u2y;
    d13 = X1 * t->u3x + y * t->u3y + z * t->u3z;
    d23 = x * t->u3x + y * t->u3y + z * t->u3z;
    c1 = d11 / gm->r1;
    c2 = d21 / gm->r2;
    S1 = 1.5 * (5.0 * c1 * c1 - 1.0);
    S2 = 1.5 * (5.0 * c2 * c2 - 1.0);
    P1 = 0.5 * (3.0 * c1 * c1 - 1.0);
    P2 = 0.5 * (3.0 * c2 * c2 - 1.0);
    k1 = mu1 / gm->r15;
    k2 = nu / gm->r25;
    g = p->b * eps * eps; /* gravity gradient with the mass factor b eps^2 (docs/model.md §8) */

    o->c0 = 1.0 - nu + x;
    o->c1x = mu1 * X1 / gm->r13;
    o->c2x = nu * x / gm->r23;
    o->c1y = mu1 * y / gm->r13;
    o->c2y = nu * y / gm->r23;
    o->az = -mu1 * z / gm->r13 - nu * z / gm->r23; /* Eq. 20 */
    o->gg[0] = g * (k1 * (3.0 * d11 * t->u1x - X1 * S1) + k2 * (3.0 * d21 * t->u1x - x * S2));
    o->gg[1] = g * (k1 * (3.0 * d11 * t->u1y - y * S1) + k2 * (3.0 * d21 * t->u1y - y * S2));
    o->gg[2] = g * (k1 * (3.0 * d11 * t->u1z - z * S1) + k2 * (3.0 * d21 * t->u1z - z * S2));
    o->ga = (3.0 / t->cb) * (mu1 * d11 * d12 / gm->r15 + nu * d21 * d22 / gm->r25);
    o->gb = 3.0 * (mu1 * d11 * d13 / gm->r15 + nu * d21 * d23 / gm->r25);
    o->ge = 2.0 * eps * (mu1 * P1 / gm->r13 + nu * P2 / gm->r23);
}

/* a(X) from accel_geo's part and X's rates, with the gravity-gradient part of the x, y, z
 * rows apart: a[0..2] without it, gg[0..2] = b eps^2 G. The divided differences of F_e take
 * the two parts apart: G is ~1e-15 of the CRTBP terms, so a difference of their sum along
 * alpha, beta or eps (on which the CRTBP terms do not depend) would be rounding noise of the
 * large terms. No checks (the callers check X). */
static void accel_rates(const double X[CTF_NX], const trig_t *t, const accel_geo_t *o,
                        double a[CTF_NU], double gg[3])
{
    const double eps = X[CTF_IX_EPS], xd = X[CTF_IX_XD], yd = X[CTF_IX_YD];
    const double ald = X[CTF_IX_ALPHAD], bed = X[CTF_IX_BETAD], epsd = X[CTF_IX_EPSD];
    const double y = X[CTF_IX_Y];
    const double w = 1.0 + ald;
    const double er = 2.0 * epsd / eps; /* Is'/Is */

    a[0] = 2.0 * yd + o->c0 - o->c1x - o->c2x;                /* Eq. 18 */
    a[1] = -2.0 * xd + y - o->c1y - o->c2y;                   /* Eq. 19 */
    a[2] = o->az;                                             /* Eq. 20 */
    a[3] = 2.0 * w * bed * t->tb - er * w + o->ga;            /* Eq. 21 */
    a[4] = -er * bed - w * w * t->sb * t->cb + o->gb;         /* Eq. 22 */
    a[5] = eps * (bed * bed + w * w * t->cb * t->cb) + o->ge; /* Eq. 23 */
    gg[0] = o->gg[0];
    gg[1] = o->gg[1];
    gg[2] = o->gg[2];
}

static void accel_core(const ctf_sdc_params_t *p, const double X[CTF_NX], const trig_t *t,
                       const geom_t *gm, double a[CTF_NU], double gg[3])
{
    accel_geo_t o;
    accel_geo(p, X, t, gm, &o);
    accel_rates(X, t, &o, a, gg);
}

ctf_status_t ctf_sdc_accel(const ctf_sdc_params_t *p, const double X[CTF_NX], double a[CTF_NU])
{
    trig_t t;
    geom_t gm;
    double gg[3];
    ctf_status_t st;
    int i;
    if (a == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    trig_of(X[CTF_IX_ALPHA], X[CTF_IX_BETA], &t);
    geom_of(X, &gm);
    accel_core(p, X, &t, &gm, a, gg);
    for (i = 0; i < 3; ++i) {
        a[i] += gg[i];
    }
    if (!ctf_la_vec_finite(a, CTF_NU)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

/* h_j of ctf_sdc_Fe (ctf_sdc.h) */
static double fe_step(int j, const double Xr[CTF_NX])
{
    int q = j % CTF_NU; /* the coordinate of a state or of its rate */
    double s = CTF_SDC_FE_SPOS;
    if (q == CTF_IX_ALPHA || q == CTF_IX_BETA) {
        s = CTF_SDC_FE_SANG;
    } else if (q == CTF_IX_EPS) {
        s = Xr[CTF_IX_EPS];
    }
    return CTF_SDC_FE_HREL * s;
}

/* The trigonometry / geometry of Z after its component j changed (F_e's path). */
static void refresh(int j, const double Z[CTF_NX], trig_t *t, geom_t *gm)
{
    if (j == CTF_IX_ALPHA || j == CTF_IX_BETA) {
        trig_of(Z[CTF_IX_ALPHA], Z[CTF_IX_BETA], t);
    } else if (j <= CTF_IX_Z) {
        geom_of(Z, gm);
    }
}

/* F_e(X) for valid p and X, Xr inside the domain (the callers check them). */
/* a(Z) on F_e's path after Z's component j changed: the trigonometry, the geometry and
 * accel_geo's part are recomputed only for j <= 5 (a position, an angle or eps); a rate
 * column reuses them (accel_rates alone, the same result). */
static void path_accel(const ctf_sdc_params_t *p, int j, const double Z[CTF_NX], trig_t *t,
                       geom_t *gm, accel_geo_t *o, double a[CTF_NU], double gg[3])
{
    if (j < CTF_NU) {
        refresh(j, Z, t, gm);
        accel_geo(p, Z, t, gm, o);
    }
    accel_rates(Z, t, o, a, gg);
}

static ctf_status_t fe_body(const ctf_sdc_params_t *p, const double X[CTF_NX],
                            const double Xr[CTF_NX], ctf_mat_t *F)
{
    double Z[CTF_NX], a0[CTF_NU], a1[CTF_NU], ap[CTF_NU], am[CTF_NU];
    double g0[3], g1[3], gp[3], gm3[3];
    trig_t t, tk;
    geom_t gm, gk;
    accel_geo_t o, ok;
    int i, j;

    (void)ctf_la_zero(F);
    for (i = 0; i < CTF_NU; ++i) {
        F->m[i][CTF_NU + i] = 1.0;
        Z[i] = Xr[i];
        Z[CTF_NU + i] = Xr[CTF_NU + i];
    }
    /* every point of the path mixes components of X and Xr, both checked: x, eps, beta are
     * X's or Xr's, so the model's divisions stay defined; a NaN would reach F (checked) */
    trig_of(Z[CTF_IX_ALPHA], Z[CTF_IX_BETA], &t);
    geom_of(Z, &gm);
    accel_geo(p, Z, &t, &gm, &o);
    accel_rates(Z, &t, &o, a0, g0); /* a(Z_0) = a(Xr) */
    for (j = 0; j < CTF_NX; ++j) {
        double dj = X[j] - Xr[j];
        double h = fe_step(j, Xr);
        Z[j] = X[j];
        path_accel(p, j, Z, &t, &gm, &o, a1, g1); /* a(Z_{j+1}) */
        if (fabs(dj) > h) {
            for (i = 0; i < CTF_NU; ++i) {
                double da = a1[i] - a0[i];
                if (i < 3) {
                    da += g1[i] - g0[i];
                }
                F->m[CTF_NU + i][j] = da / dj;
            }
        } else {
            double mid = Xr[j] + 0.5 * dj;
            tk = t;
            gk = gm;
            ok = o;
            Z[j] = mid + 0.5 * h;
            path_accel(p, j, Z, &tk, &gk, &ok, ap, gp);
            Z[j] = mid - 0.5 * h;
            path_accel(p, j, Z, &tk, &gk, &ok, am, gm3);
            Z[j] = X[j];
            for (i = 0; i < CTF_NU; ++i) {
                double da = ap[i] - am[i];
                if (i < 3) {
                    da += gp[i] - gm3[i];
                }
                F->m[CTF_NU + i][j] = da / h;
            }
        }
        for (i = 0; i < CTF_NU; ++i) {
            a0[i] = a1[i];
        }
        for (i = 0; i < 3; ++i) {
            g0[i] = g1[i];
        }
    }
    if (!ctf_la_mat_finite(F)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

ctf_status_t ctf_sdc_Fe(const ctf_sdc_params_t *p, const double X[CTF_NX], const double Xr[CTF_NX],
                        ctf_mat_t *F)
{
    ctf_status_t st;
    if (F == 0 || X == 0 || Xr == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    st = ctf_sdc_check_state(X);
    if (st == CTF_OK) {
        st = ctf_sdc_check_state(Xr);
    }
    if (st != CTF_OK) {
        return st;
    }
    return fe_body(p, X, Xr, F);
}

ctf_status_t ctf_sdc_design(const ctf_sdc_params_t *p, uint32_t sdc, const double X[CTF_NX],
                            const double Xr[CTF_NX], ctf_mat_t *F)
{
    if (sdc == CTF_FSW_SDC_MOON) {
        return ctf_sdc_F(p, X, F);
    }
    if (sdc == CTF_FSW_SDC_TARGET) {
        return ctf_sdc_Fe(p, X, Xr, F);
    }
    return CTF_E_UNSUPPORTED;
}

ctf_status_t ctf_sdc_design_checked(const ctf_sdc_params_t *p, uint32_t sdc, const double X[CTF_NX],
                                    const double Xr[CTF_NX], ctf_mat_t *F)
{
    if (F == 0 || X == 0 || Xr == 0 || !params_ok(p)) {
        return CTF_E_ARG;
    }
    if (sdc == CTF_FSW_SDC_MOON) {
        return f_body(p, X, F);
    }
    if (sdc == CTF_FSW_SDC_TARGET) {
        return fe_body(p, X, Xr, F);
    }
    return CTF_E_UNSUPPORTED;
}
