/*
 * ctf_thetad.c - theta-D controller step (ctf_thetad.h; docs/control.md §4, Appendix B).
 *
 * The fast path: the whole T1/T2 computation runs in the Schur coordinates of
 * Acl, where both Lyapunov equations are S^T Y + Y S = Z^T C Z with S quasi-triangular;
 * the right-hand sides are formed there directly from the structure of the perturbation:
 *  - Ad = F(X) - A0 is zero in rows 0..5 (the kinematic rows), so Ad Z and Z^T T0 Ad Z
 *    cost 6/12 of a dense product and Z^T Ad Z is never formed;
 *  - Bd = Bm(X) - Bm0 lives on B's diagonal, so G1, G2 (and G0) are diagonal and the
 *    terms T0 G1 T0, T0 G2 T0, T1 G1 T0 are sums of rank-one matrices;
 *  - the right-hand sides are symmetric, so only the upper triangle is formed and solved
 *    (ctf_lyap_solve_qt_sym, in place);
 *  - only P e is needed: P e = T0 e + Z (Y1 + Y2) Z^T e, no back-transformation.
 * All of it in the state scaled by D = diag(Q)^-1/2 (ctf_thetad_scaling; the table's Z, S are
 * the Schur factors of D^-1 Acl D): T0 -> D T0 D, Ad -> D^-1 Ad D, G -> D^-1 G D^-1 (still
 * diagonal), e -> D^-1 e, and P e = T0 e + D^-1 Z (Y1 + Y2) Z^T D^-1 e. Each Lyapunov solve is
 * verified by its residual along a probe vector (w->lyap_res, ctf_mode_residual).
 * Equal to the dense formulas to rounding (test_fsw_fastpath.c against the dense
 * reference tests/oracle/ctf_oracle_thetad.c).
 */
#include "ctf_thetad.h"

#include <float.h>
#include <math.h>

#define R0 CTF_THETAD_AD_ROW0
#define NR CTF_THETAD_AD_ROWS

/* The products below handle two rows per pass (one load of the shared row feeds two
 * accumulations): CTF_NX and NR must be even. */
typedef char ctf_thetad_rows_even[(CTF_NX % 2 == 0 && NR % 2 == 0) ? 1 : -1];

static void zero_u(double U[CTF_NU])
{
    int i;
    for (i = 0; i < CTF_NU; ++i) {
        U[i] = 0.0;
    }
}

/* w->AZ = rows 6..11 of (F - A0) Z, after checking that rows 0..5 of F - A0 are zero. */
static ctf_status_t perturbation_ad(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    int r, j, k;
    for (r = 0; r < R0; ++r) {
        for (j = 0; j < CTF_NX; ++j) {
            if (fabs(w->FY2.m[r][j] - cfg->A0.m[r][j]) > 0.0) {
                return CTF_E_UNSUPPORTED; /* a design model the fast path does not cover */
            }
        }
    }
    for (r = 0; r < NR; r += 2) { /* two rows per pass over Z, innermost along the rows */
        double ad0[CTF_NX], ad1[CTF_NX], acc0[CTF_NX] = { 0.0 }, acc1[CTF_NX] = { 0.0 };
        for (k = 0; k < CTF_NX; ++k) {
            /* D^-1 Ad D */
            ad0[k] = (w->FY2.m[R0 + r][k] - cfg->A0.m[R0 + r][k]) * (cfg->D[k] / cfg->D[R0 + r]);
            ad1[k] = (w->FY2.m[R0 + r + 1][k] - cfg->A0.m[R0 + r + 1][k]) *
                     (cfg->D[k] / cfg->D[R0 + r + 1]);
        }
        for (k = 0; k < CTF_NX; ++k) {
            for (j = 0; j < CTF_NX; ++j) {
                acc0[j] += ad0[k] * cfg->Z.m[k][j];
                acc1[j] += ad1[k] * cfg->Z.m[k][j];
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            w->AZ[r][j] = acc0[j];
            w->AZ[r + 1][j] = acc1[j];
        }
    }
    return CTF_OK;
}

/* w->W = columns 6..11 of Z^T T0; w->g1, w->g2 = diagonals of G1, G2 (rows 6..11):
 * Bd = Bm(X) - Bm0 is non-zero only at (6+i, i), so
 *   G1 = Bm0 R^-1 Bd^T + Bd R^-1 Bm0^T = diag(2 Bm0[6+i][i] R^-1_i dB_i),
 *   G2 = Bd R^-1 Bd^T = diag(R^-1_i dB_i^2),   dB_i = B(X)_ii - Bm0[6+i][i]. */
static void perturbation_gains(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    int i, r, k;
    for (i = 0; i < CTF_NX; i += 2) { /* two rows of W per pass over T0 */
        double acc0[NR] = { 0.0 }, acc1[NR] = { 0.0 };
        for (k = 0; k < CTF_NX; ++k) { /* Z^T (D T0 D): the D_k here, D_(6+r) below */
            const double z0 = cfg->Z.m[k][i] * cfg->D[k], z1 = cfg->Z.m[k][i + 1] * cfg->D[k];
            for (r = 0; r < NR; ++r) {
                acc0[r] += z0 * cfg->T0.m[k][R0 + r];
                acc1[r] += z1 * cfg->T0.m[k][R0 + r];
            }
        }
        for (r = 0; r < NR; ++r) {
            w->W[i][r] = acc0[r] * cfg->D[R0 + r];
            w->W[i + 1][r] = acc1[r] * cfg->D[R0 + r];
        }
    }
    for (i = 0; i < CTF_NU; ++i) { /* D^-1 G D^-1 */
        const double b0 = cfg->Bm0.m[R0 + i][i];
        const double db = w->bdiag[i] - b0;
        const double d2 = cfg->D[R0 + i] * cfg->D[R0 + i];
        w->g1[i] = 2.0 * b0 * cfg->Rinv[i] * db / d2;
        w->g2[i] = cfg->Rinv[i] * db * db / d2;
    }
}

/* Y1 := Z^T C1 Z = zeta1 (-(K + K^T) + sum_k g1_k w_k w_k^T), K = Z^T T0 Ad Z = W6 (Ad Z)6
 * (Eq. B.9-B.10, first order), symmetric, both triangles written. */
static void rhs1(ctf_thetad_work_t *w)
{
    int i, j, r;
    ctf_mat_t *K = &w->Y1;
    for (i = 0; i < CTF_NX; i += 2) { /* two rows of K per pass over (Ad Z)6 */
        double acc0[CTF_NX] = { 0.0 }, acc1[CTF_NX] = { 0.0 };
        for (r = 0; r < NR; ++r) {
            const double w0 = w->W[i][r], w1 = w->W[i + 1][r];
            for (j = 0; j < CTF_NX; ++j) {
                acc0[j] += w0 * w->AZ[r][j];
                acc1[j] += w1 * w->AZ[r][j];
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            K->m[i][j] = acc0[j];
            K->m[i + 1][j] = acc1[j];
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = i; j < CTF_NX; ++j) {
            K->m[i][j] = -(K->m[i][j] + K->m[j][i]);
        }
    }
    for (r = 0; r < NR; ++r) { /* + T0 G1 T0: only B's X-dependent diagonal entries */
        const double g1 = w->g1[r];
        if (!(fabs(g1) > 0.0)) {
            continue;
        }
        for (i = 0; i < CTF_NX; ++i) {
            const double gw = g1 * w->W[i][r];
            for (j = i; j < CTF_NX; ++j) {
                K->m[i][j] += gw * w->W[j][r];
            }
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = i; j < CTF_NX; ++j) {
            const double s = w->zeta[0] * K->m[i][j];
            K->m[i][j] = s;
            K->m[j][i] = s;
        }
    }
}

/* FY2 := Z^T C2 Z (Eq. B.11-B.12, second order) in Schur coordinates:
 *   zeta2 (-(Y1 Adz + Adz^T Y1) + V^T G0 V + sum_k g1_k (y_k w_k^T + w_k y_k^T)
 *          + sum_k g2_k w_k w_k^T),
 * V = Z Y1 (Z^T T1 G0 T1 Z = V^T G0 V, G0 diagonal), Adz = Z^T Ad Z = Z6^T (Ad Z)6 so
 * Y1 Adz = (Z6 Y1)^T (Ad Z)6 = V6^T (Ad Z)6 (Y1 symmetric), w_k = W e_k and
 * y_k = Y1 Z^T e_k = (row k of V)^T. */
static void rhs2(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    int i, j, k, r;
    ctf_mat_t *C = &w->FY2; /* F is no longer needed */
    const ctf_mat_t *Y = &w->Y1;
    ctf_mat_t *V = &w->V;
    for (r = 0; r < CTF_NX; r += 2) { /* V = Z Y1, two rows per pass over Y1 */
        double acc0[CTF_NX] = { 0.0 }, acc1[CTF_NX] = { 0.0 };
        for (k = 0; k < CTF_NX; ++k) {
            const double z0 = cfg->Z.m[r][k], z1 = cfg->Z.m[r + 1][k];
            for (j = 0; j < CTF_NX; ++j) {
                acc0[j] += z0 * Y->m[k][j];
                acc1[j] += z1 * Y->m[k][j];
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            V->m[r][j] = acc0[j];
            V->m[r + 1][j] = acc1[j];
        }
    }
    for (i = 0; i < CTF_NX; i += 2) { /* R = Y1 Adz = V6^T (Ad Z)6, two rows per pass */
        double acc0[CTF_NX] = { 0.0 }, acc1[CTF_NX] = { 0.0 };
        for (r = 0; r < NR; ++r) {
            const double v0 = V->m[R0 + r][i], v1 = V->m[R0 + r][i + 1];
            for (j = 0; j < CTF_NX; ++j) {
                acc0[j] += v0 * w->AZ[r][j];
                acc1[j] += v1 * w->AZ[r][j];
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] = acc0[j];
            C->m[i + 1][j] = acc1[j];
        }
    }
    for (i = 0; i < CTF_NX; ++i) { /* upper triangle: -(R + R^T) */
        for (j = i; j < CTF_NX; ++j) {
            C->m[i][j] = -(C->m[i][j] + C->m[j][i]);
        }
    }
    for (r = 0; r < CTF_NX; r += 2) { /* + V^T G0 V, two rows of V per pass over C */
        const double g0 = cfg->G0.m[r][r] / (cfg->D[r] * cfg->D[r]); /* D^-1 G0 D^-1 */
        const double g1r = cfg->G0.m[r + 1][r + 1] / (cfg->D[r + 1] * cfg->D[r + 1]);
        for (i = 0; i < CTF_NX; ++i) {
            const double gv0 = g0 * V->m[r][i], gv1 = g1r * V->m[r + 1][i];
            for (j = i; j < CTF_NX; ++j) {
                C->m[i][j] += gv0 * V->m[r][j] + gv1 * V->m[r + 1][j];
            }
        }
    }
    /* + rank-one terms of G1 (with T1 and T0) and G2 (with T0) */
    for (r = 0; r < NR; ++r) {
        const double g1 = w->g1[r], g2 = w->g2[r];
        const double *y = V->m[R0 + r];
        if (!(fabs(g1) > 0.0) && !(fabs(g2) > 0.0)) {
            continue; /* B's diagonal entry r does not depend on X */
        }
        for (i = 0; i < CTF_NX; ++i) {
            for (j = i; j < CTF_NX; ++j) {
                C->m[i][j] +=
                    g1 * (y[i] * w->W[j][r] + w->W[i][r] * y[j]) + g2 * w->W[i][r] * w->W[j][r];
            }
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = i; j < CTF_NX; ++j) {
            const double s = w->zeta[1] * C->m[i][j];
            C->m[i][j] = s;
            C->m[j][i] = s;
        }
    }
}

/* Pe = sym(T0) e + D^-1 Z (Y1 + Y2) Z^T D^-1 e   (P = T0 + T1 + T2, T_i = D^-1 Z Y_i Z^T D^-1). */
static void p_times_e(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, int with_y)
{
    int i, k;
    double y[CTF_NX];
    for (i = 0; i < CTF_NX; ++i) {
        w->ez[i] = 0.0;
        y[i] = 0.0;
    }
    for (k = 0; k < CTF_NX; ++k) { /* ez = Z^T D^-1 e */
        const double ek = w->e[k] / cfg->D[k];
        for (i = 0; i < CTF_NX; ++i) {
            w->ez[i] += ek * cfg->Z.m[k][i];
        }
    }
    if (with_y) { /* y = (Y1 + Y2) ez, both symmetric: row k times ez_k */
        for (k = 0; k < CTF_NX; ++k) {
            for (i = 0; i < CTF_NX; ++i) {
                y[i] += (w->Y1.m[k][i] + w->FY2.m[k][i]) * w->ez[k];
            }
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        double s0 = 0.0, s = 0.0;
        for (k = 0; k < CTF_NX; ++k) {
            s0 += 0.5 * (cfg->T0.m[i][k] + cfg->T0.m[k][i]) * w->e[k];
            s += cfg->Z.m[i][k] * y[k];
        }
        w->Pe[i] = s0 + s / cfg->D[i];
    }
}

/* The probe vector of the residual checks: fixed, all entries positive and distinct. */
static const double k_probe[CTF_NX] = {
    1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1
};

void ctf_thetad_probe_rhs(const ctf_mat_t *C, double cv[CTF_NX])
{
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        double s = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            s += C->m[i][j] * k_probe[j];
        }
        cv[i] = s;
    }
}

double ctf_thetad_probe_residual(const ctf_mat_t *S, const ctf_mat_t *Y, const double cv[CTF_NX])
{
    double sv[CTF_NX], yv[CTF_NX], sa[CTF_NX], ya[CTF_NX], worst = 0.0;
    int i, j;
    for (i = 0; i < CTF_NX; ++i) { /* S v, Y v and |S| v, |Y| v (v > 0) */
        double a = 0.0, b = 0.0, aa = 0.0, ba = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            const double s = S->m[i][j] * k_probe[j], y = Y->m[i][j] * k_probe[j];
            a += s;
            b += y;
            aa += fabs(s);
            ba += fabs(y);
        }
        sv[i] = a;
        yv[i] = b;
        sa[i] = aa;
        ya[i] = ba;
    }
    for (i = 0; i < CTF_NX; ++i) { /* r = S^T (Y v) + Y (S v) - C v, each entry against the
                                     * size of the terms it sums: max_i |r_i| / d_i */
        double s = -cv[i], d = fabs(cv[i]);
        for (j = 0; j < CTF_NX; ++j) {
            const double p1 = S->m[j][i], p2 = Y->m[i][j];
            s += p1 * yv[j] + p2 * sv[j];
            d += fabs(p1) * ya[j] + fabs(p2) * sa[j];
        }
        s = fabs(s) / (d + DBL_MIN);
        if (!(s <= worst)) {
            worst = s; /* also takes a NaN */
        }
    }
    return worst;
}

ctf_status_t ctf_thetad_scaling(const double Q[CTF_NX], double D[CTF_NX])
{
    int i;
    if (Q == 0 || D == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        D[i] = (Q[i] > 0.0 && ctf_la_isfinite(Q[i])) ? 1.0 / sqrt(Q[i]) : 1.0;
    }
    return CTF_OK;
}

static ctf_status_t step(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, double tau,
                         const double X[CTF_NX], double U[CTF_NU])
{
    ctf_lyap_blocks_t blk;
    ctf_status_t st;
    int i, theta_d;

    if (!ctf_la_isfinite(tau)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (!(tau >= 0.0)) {
        return CTF_E_INPUT_DOMAIN;
    }
    if (cfg->design != CTF_FSW_DESIGN_THETA_D && cfg->design != CTF_FSW_DESIGN_LQR) {
        return CTF_E_UNSUPPORTED;
    }
    theta_d = (cfg->design == CTF_FSW_DESIGN_THETA_D);
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    /* the design matrix F(X) or F_e(X) (ctf_sdc_design): the one place it is evaluated */
    st = ctf_sdc_design(&cfg->model, cfg->sdc, X, cfg->Xr, &w->FY2);
    if (st == CTF_OK) {
        st = ctf_sdc_Bdiag(&cfg->model, X, w->bdiag);
    }
    if (st != CTF_OK) {
        return st;
    }

    if (!theta_d) { /* LQR: P = T0 */
        w->zeta[0] = 0.0;
        w->zeta[1] = 0.0;
        (void)ctf_la_zero(&w->Y1);
        (void)ctf_la_zero(&w->FY2);
        (void)ctf_la_zero(&w->V);
        w->lyap_res[0] = 0.0;
        w->lyap_res[1] = 0.0;
    } else {
        for (i = 0; i < 2; ++i) {
            w->zeta[i] = 1.0 - cfg->k[i] * exp(-cfg->c[i] * tau);
        }
        st = ctf_lyap_blocks(&cfg->S, &blk);
        for (i = 0; i < CTF_NX; ++i) {
            int j;
            for (j = 0; j < CTF_NX; ++j) {
                w->ST.m[i][j] = cfg->S.m[j][i];
            }
        }
        if (st == CTF_OK) {
            st = perturbation_ad(cfg, w);
        }
        if (st == CTF_OK) {
            perturbation_gains(cfg, w);
            rhs1(w);
            ctf_thetad_probe_rhs(&w->Y1, w->cv);
            st = ctf_lyap_solve_qt_sym(&cfg->S, &w->ST, &blk, &w->Y1);
        }
        if (st == CTF_OK) {
            w->lyap_res[0] = ctf_thetad_probe_residual(&cfg->S, &w->Y1, w->cv);
            rhs2(cfg, w);
            ctf_thetad_probe_rhs(&w->FY2, w->cv);
            st = ctf_lyap_solve_qt_sym(&cfg->S, &w->ST, &blk, &w->FY2);
        }
        if (st == CTF_OK) {
            w->lyap_res[1] = ctf_thetad_probe_residual(&cfg->S, &w->FY2, w->cv);
        }
        if (st != CTF_OK) {
            return (st == CTF_E_TABLE_SCHUR) ? CTF_E_NUMERIC : st;
        }
    }

    /* M = -R^-1 Bm(X)^T P e,  U = M[0..5]   (Eqs. 63, B.13); Bm = [B, diag(I6, 0)] */
    for (i = 0; i < CTF_NX; ++i) {
        w->e[i] = X[i] - cfg->Xr[i];
    }
    p_times_e(cfg, w, theta_d);
    if (!ctf_la_vec_finite(w->Pe, CTF_NX)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < CTF_NU; ++i) {
        w->M[i] = -cfg->Rinv[i] * (w->bdiag[i] * w->Pe[R0 + i]);
        w->M[CTF_NU + i] = -cfg->Rinv[CTF_NU + i] * w->Pe[i];
        w->M[2 * CTF_NU + i] = 0.0;
    }
    if (!ctf_la_vec_finite(w->M, CTF_NM)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < CTF_NU; ++i) {
        U[i] = w->M[i];
    }
    return CTF_OK;
}

ctf_status_t ctf_thetad_step(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, double tau,
                             const double X[CTF_NX], double U[CTF_NU])
{
    ctf_status_t st;
    if (U == 0) {
        return CTF_E_ARG;
    }
    if (cfg == 0 || w == 0 || X == 0) {
        zero_u(U);
        return CTF_E_ARG;
    }
    st = step(cfg, w, tau, X, U);
    if (st != CTF_OK) {
        zero_u(U);
    }
    return st;
}

ctf_status_t ctf_thetad_check_structure(const ctf_thetad_config_t *cfg)
{
    int i, j;
    if (cfg == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NM; ++j) {
            const double v = cfg->Bm0.m[i][j];
            if (j < CTF_NU && i == R0 + j) {
                continue; /* B's diagonal: any value */
            }
            if (j >= CTF_NU && i < CTF_NU && j == CTF_NU + i) {
                if (fabs(v - 1.0) > 0.0) {
                    return CTF_E_TABLE_MODEL; /* I - B B^+ = diag(I6, 0) exactly */
                }
            } else if (fabs(v) > 0.0) {
                return CTF_E_TABLE_MODEL;
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            if (j != i && fabs(cfg->G0.m[i][j]) > 0.0) {
                return CTF_E_TABLE_MODEL;
            }
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_thetad_diag(const ctf_thetad_config_t *cfg, const ctf_thetad_work_t *w,
                             ctf_thetad_diag_t *d)
{
    ctf_mat_t tmp;
    ctf_status_t st;
    int i, j;
    if (cfg == 0 || w == 0 || d == 0) {
        return CTF_E_ARG;
    }
    st = ctf_la_mul(&cfg->Z, &w->Y1, &tmp);
    if (st == CTF_OK) {
        st = ctf_la_mul_nt(&tmp, &cfg->Z, &d->T1);
    }
    if (st == CTF_OK) {
        st = ctf_la_mul(&cfg->Z, &w->FY2, &tmp);
    }
    if (st == CTF_OK) {
        st = ctf_la_mul_nt(&tmp, &cfg->Z, &d->T2);
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            const double s = cfg->D[i] * cfg->D[j]; /* T = D^-1 Tt D^-1 */
            d->T1.m[i][j] /= s;
            d->T2.m[i][j] /= s;
            d->P.m[i][j] = cfg->T0.m[i][j] + d->T1.m[i][j] + d->T2.m[i][j];
        }
    }
    return ctf_la_symmetrize(&d->P);
}
