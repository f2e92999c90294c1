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
#include <stddef.h>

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

/* The probe vector of the residual checks: fixed, all entries positive and distinct. */
static const double k_probe[CTF_NX] = {
    1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1
};

/* w->AZ = rows 6..11 of (D^-1 (F - A0) D) Z, after checking that rows 0..5 of F - A0 are
 * zero. An exactly zero pair of entries of Ad skips its row of Z (the Moon factorization's
 * Ad has 3 to 6 non-zero entries per row). */
static ctf_status_t perturbation_ad(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    double(*ad)[CTF_NX] = w->V.m; /* rows 0..5: D^-1 Ad D (V is not yet in use) */
    int r, j;
    for (r = 0; r < R0; ++r) {
        for (j = 0; j < CTF_NX; ++j) {
            if (fabs(w->FY2.m[r][j] - cfg->A0.m[r][j]) > 0.0) {
                return CTF_E_UNSUPPORTED; /* a design model the fast path does not cover */
            }
        }
    }
    for (r = 0; r < NR; ++r) { /* D^-1 Ad D */
        const double di = 1.0 / cfg->D[R0 + r];
        for (j = 0; j < CTF_NX; ++j) {
            ad[r][j] = (w->FY2.m[R0 + r][j] - cfg->A0.m[R0 + r][j]) * (cfg->D[j] * di);
        }
    }
    return ctf_la_mul_rows(NR, CTF_NX, &ad[0][0], CTF_NX, 1, (const double(*)[CTF_NX])cfg->Z.m,
                           &w->E.m[R0], 1);
}

/* w->g1, w->g2 = diagonals of D^-1 G1 D^-1, D^-1 G2 D^-1 (rows 6..11): Bd = Bm(X) - Bm0 is
 * non-zero only at (6+i, i), so
 *   G1 = Bm0 R^-1 Bd^T + Bd R^-1 Bm0^T = diag(2 Bm0[6+i][i] R^-1_i dB_i),
 *   G2 = Bd R^-1 Bd^T = diag(R^-1_i dB_i^2),   dB_i = B(X)_ii - Bm0[6+i][i]. */
static void perturbation_gains(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    int i;
    for (i = 0; i < CTF_NU; ++i) { /* D^-1 G D^-1 */
        const double b0 = cfg->Bm0.m[R0 + i][i];
        const double db = w->bdiag[i] - b0;
        const double d2 = cfg->D[R0 + i] * cfg->D[R0 + i];
        w->g1[i] = 2.0 * b0 * cfg->Rinv[i] * db / d2;
        w->g2[i] = cfg->Rinv[i] * db * db / d2;
    }
}

/* w->WT = rows 6..11 of (D T0 D) Z (W^T, W = Z^T (D T0 D) columns 6..11, T0 symmetric);
 * w->g0 = the diagonal of D^-1 G0 D^-1 (G0 is diagonal: ctf_thetad_check_structure). Both
 * depend on the table only. */
ctf_status_t ctf_thetad_prepare(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    double(*tz)[CTF_NX]; /* columns 0..5: D T0 D, columns 6..11 (V: the step's scratch) */
    ctf_status_t st;
    int i, k;
    if (cfg == 0 || w == 0) {
        return CTF_E_ARG;
    }
    tz = w->V.m;
    for (k = 0; k < CTF_NX; ++k) {
        for (i = 0; i < NR; ++i) {
            tz[k][i] = cfg->T0.m[k][R0 + i] * (cfg->D[k] * cfg->D[R0 + i]);
        }
    }
    st = ctf_la_mul_rows(NR, CTF_NX, &tz[0][0], 1, CTF_NX, (const double(*)[CTF_NX])cfg->Z.m, w->WT,
                         0);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        w->g0[i] = cfg->G0.m[i][i] / (cfg->D[i] * cfg->D[i]);
    }
    w->prep = cfg;
    return CTF_OK;
}

/* t[0..11] += a x[0..11] on rows that do not overlap (restrict: vector instructions). */
static inline void row_add(double *restrict t, double a, const double *restrict x)
{
    CTF_LA_AXPY12(t, a, x);
}

/* C := -z (R + R^T) with R in C on entry, both triangles; cv = C v, the probe's right-hand
 * side (ctf_thetad_probe_rhs), as the combination sum_i v_i C[i] of C's rows (C symmetric).
 * In 2 x 2 blocks of C and their mirrors (each entry the same two operations, fewer passes). */
static void symmetric_rhs(ctf_mat_t *C, double z, double cv[CTF_NX])
{
    double acc[CTF_NX] = { 0.0 };
    const double nz = -z, d2 = -2.0 * z;
    int i, j;
    for (i = 0; i < CTF_NX; i += 2) {
        double *ci = C->m[i], *ci1 = C->m[i + 1];
        const double off = nz * (ci[i + 1] + ci1[i]);
        ci[i] = d2 * ci[i];
        ci1[i + 1] = d2 * ci1[i + 1];
        ci[i + 1] = off;
        ci1[i] = off;
        for (j = i + 2; j < CTF_NX; j += 2) {
            double *cj = C->m[j], *cj1 = C->m[j + 1];
            const double a = nz * (ci[j] + cj[i]), b = nz * (ci[j + 1] + cj1[i]);
            const double c = nz * (ci1[j] + cj[i + 1]), d = nz * (ci1[j + 1] + cj1[i + 1]);
            ci[j] = a;
            ci[j + 1] = b;
            ci1[j] = c;
            ci1[j + 1] = d;
            cj[i] = a;
            cj[i + 1] = c;
            cj1[i] = b;
            cj1[i + 1] = d;
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        CTF_LA_AXPY12(acc, k_probe[i], C->m[i]);
    }
    for (i = 0; i < CTF_NX; ++i) {
        cv[i] = acc[i];
    }
}

/* Y1 := Z^T C1 Z = zeta1 (-(K + K^T) + sum_k g1_k w_k w_k^T), K = Z^T T0 Ad Z = W6 (Ad Z)6
 * (Eq. B.9-B.10, first order), formed as -zeta1 (R + R^T) with R = W E1,
 * E1 = (Ad Z)6 - 1/2 diag(g1) W^T: the rank-one terms of G1 folded into one 12 x 6 x 12
 * product. w->AZ holds E1 afterwards; w->cv = C1 v. */
static ctf_status_t rhs1(ctf_thetad_work_t *w)
{
    ctf_status_t st;
    int r, j;
    for (r = 0; r < NR; ++r) {
        const double h = 0.5 * w->g1[r];
        for (j = 0; j < CTF_NX; ++j) {
            w->E.m[R0 + r][j] -= h * w->WT[r][j];
        }
    }
    st = ctf_la_mul_rows(CTF_NX, NR, &w->WT[0][0], 1, CTF_NX,
                         (const double(*)[CTF_NX]) & w->E.m[R0], w->Y1.m, 0);
    if (st == CTF_OK) {
        symmetric_rhs(&w->Y1, w->zeta[0], w->cv);
    }
    return st;
}

/* FY2 := Z^T C2 Z (Eq. B.11-B.12, second order) in Schur coordinates:
 *   zeta2 (-(Y1 Adz + Adz^T Y1) + V^T G0 V + sum_k g1_k (y_k w_k^T + w_k y_k^T)
 *          + sum_k g2_k w_k w_k^T),
 * V = Z Y1 (Z^T T1 G0 T1 Z = V^T G0 V, G0 diagonal), Adz = Z^T Ad Z = Z6^T (Ad Z)6 so
 * Y1 Adz = V6^T (Ad Z)6 (Y1 symmetric), w_k = W e_k, y_k = (row 6+k of V)^T. Every term
 * but the last is folded into one product, C2 = -zeta2 (R + R^T), R = V^T E - 1/2 W G2 W^T,
 * E = [-1/2 G0_0 V0; E1 - 1/2 diag(g1) W^T - 1/2 G0_6 V6] (rows 0..5, 6..11; E1 of rhs1,
 * G0 = diag(G0_0, G0_6)). */
static ctf_status_t rhs2(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w)
{
    ctf_mat_t *R = &w->FY2;      /* F is no longer needed */
    double(*E)[CTF_NX] = w->E.m; /* rows 6..11: E1 of rhs1 */
    const ctf_mat_t *V = &w->V;
    ctf_status_t st;
    int i, j, r;
    st = ctf_la_mul_rows(CTF_NX, CTF_NX, &cfg->Z.m[0][0], CTF_NX, 1,
                         (const double(*)[CTF_NX])w->Y1.m, w->V.m, 0);
    if (st != CTF_OK) {
        return st;
    }
    for (r = 0; r < R0; ++r) {
        const double h = -0.5 * w->g0[r];
        for (j = 0; j < CTF_NX; ++j) {
            E[r][j] = h * V->m[r][j];
        }
    }
    for (r = 0; r < NR; ++r) {
        const double h1 = 0.5 * w->g1[r], h0 = 0.5 * w->g0[R0 + r];
        for (j = 0; j < CTF_NX; ++j) {
            E[R0 + r][j] -= h1 * w->WT[r][j] + h0 * V->m[R0 + r][j];
        }
    }
    st = ctf_la_mul_rows(CTF_NX, CTF_NX, &V->m[0][0], 1, CTF_NX, (const double(*)[CTF_NX])E, R->m,
                         0);
    if (st != CTF_OK) {
        return st;
    }
    for (r = 0; r < NR; ++r) { /* - 1/2 W G2 W^T: B's X-dependent diagonal entries only */
        const double h = -0.5 * w->g2[r];
        const double *wr = w->WT[r];
        if (fabs(h) <= 0.0) { /* (a NaN is not skipped) */
            continue;
        }
        for (i = 0; i < CTF_NX; ++i) {
            row_add(R->m[i], h * wr[i], wr);
        }
    }
    symmetric_rhs(R, w->zeta[1], w->cv);
    return CTF_OK;
}

/* Pe = sym(T0) e + D^-1 Z (Y1 + Y2) Z^T D^-1 e   (P = T0 + T1 + T2, T_i = D^-1 Z Y_i Z^T D^-1). */
static void p_times_e(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, int with_y)
{
    int i, k;
    double y[CTF_NX] = { 0.0 }, t0t[CTF_NX] = { 0.0 }, ez[CTF_NX] = { 0.0 };
    for (k = 0; k < CTF_NX; ++k) { /* ez = Z^T D^-1 e, T0^T e: combinations of rows */
        const double ek = w->e[k] / cfg->D[k], e = w->e[k];
        CTF_LA_AXPY12(ez, ek, cfg->Z.m[k]);
        CTF_LA_AXPY12(t0t, e, cfg->T0.m[k]);
    }
    if (with_y) { /* y = (Y1 + Y2) ez, both symmetric: rows k times ez_k */
        for (k = 0; k < CTF_NX; ++k) {
            CTF_LA_AXPY12(y, ez[k], w->Y1.m[k]);
            CTF_LA_AXPY12(y, ez[k], w->FY2.m[k]);
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        double s0 = 0.0, s = 0.0;
        for (k = 0; k < CTF_NX; ++k) {
            s0 += cfg->T0.m[i][k] * w->e[k];
            s += cfg->Z.m[i][k] * y[k];
        }
        w->ez[i] = ez[i];
        w->Pe[i] = 0.5 * (s0 + t0t[i]) + s / cfg->D[i];
    }
}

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

/* S v and |S| v of the probe (v > 0), once per step for both residuals. */
static void probe_sv(const ctf_mat_t *S, double sv[CTF_NX], double sa[CTF_NX])
{
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        double a = 0.0, aa = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            const double s = S->m[i][j] * k_probe[j];
            a += s;
            aa += fabs(s);
        }
        sv[i] = a;
        sa[i] = aa;
    }
}

/* rows_and_abs on the columns j0 .. j0 + CTF_LA_COLS - 1 (inlined with a constant j0: every
 * access at a constant offset, the partial sums in registers). */
static inline void rows_and_abs_cols(const ctf_mat_t *M, const double u[CTF_NX],
                                     const double w[CTF_NX], double acc1[CTF_NX],
                                     double acc2[CTF_NX], int j0)
{
    double a1[CTF_LA_COLS] = { 0.0 }, a2[CTF_LA_COLS] = { 0.0 };
    const double *mk = &M->m[0][j0]; /* row k's block, one pointer */
    int j, k;
    for (k = 0; k < CTF_NX; ++k, mk += CTF_NX) {
        CTF_LA_AXPYCOLS(a1, u[k], mk);
        CTF_LA_AXPYCOLSABS(a2, w[k], mk);
    }
    for (j = 0; j < CTF_LA_COLS; ++j) {
        acc1[j0 + j] += a1[j];
        acc2[j0 + j] += a2[j];
    }
}
/* acc += c1 x + c2 |x| over the rows x = M[k] (sum over k < 12) for two pairs of weights
 * (c1, c2) = (u_k, w_k) into acc1, (p_k, q_k) into acc2: the row combinations of the probe. */
static void rows_and_abs(const ctf_mat_t *M, const double u[CTF_NX], const double w[CTF_NX],
                         double acc1[CTF_NX], double acc2[CTF_NX])
{
    /* in column blocks of CTF_LA_COLS (ctf_linalg.h), each with a constant j0 */
    rows_and_abs_cols(M, u, w, acc1, acc2, 0);
#if CTF_LA_COLS == 6
    rows_and_abs_cols(M, u, w, acc1, acc2, 6);
#endif
}

/* ctf_thetad_probe_residual with S v, |S| v given. Y is symmetric (the solver writes both
 * triangles), so Y x = sum_k x_k Y[k] is a combination of Y's rows, as S^T x is of S's:
 * the six products are row combinations (vector instructions), no dot products. */
static double probe_residual(const ctf_mat_t *S, const ctf_mat_t *Y, const double cv[CTF_NX],
                             const double sv[CTF_NX], const double sa[CTF_NX])
{
    double yv[CTF_NX] = { 0.0 }, ya[CTF_NX] = { 0.0 }, num[CTF_NX], den[CTF_NX], worst = 0.0;
    int i;
    for (i = 0; i < CTF_NX; ++i) {
        num[i] = -cv[i];
        den[i] = fabs(cv[i]);
    }
    rows_and_abs(Y, k_probe, k_probe, yv, ya); /* Y v, |Y| v */
    rows_and_abs(Y, sv, sa, num, den);         /* + Y (S v), + |Y| |S| v */
    rows_and_abs(S, yv, ya, num, den);         /* + S^T (Y v), + |S|^T |Y| v */
    for (i = 0; i < CTF_NX; ++i) { /* r = S^T (Y v) + Y (S v) - C v, each entry against the
                                     * size of the terms it sums: max_i |r_i| / d_i */
        const double s = fabs(num[i]) / (den[i] + DBL_MIN);
        if (!(s <= worst)) {
            worst = s; /* also takes a NaN */
        }
    }
    return worst;
}

double ctf_thetad_probe_residual(const ctf_mat_t *S, const ctf_mat_t *Y, const double cv[CTF_NX])
{
    double sv[CTF_NX], sa[CTF_NX];
    probe_sv(S, sv, sa);
    return probe_residual(S, Y, cv, sv, sa);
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
    /* the state's one check; the design model below relies on it */
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    /* the design matrix F(X) or F_e(X) (ctf_sdc_design): the one place it is evaluated */
    st = ctf_sdc_design_checked(&cfg->model, cfg->sdc, X, cfg->Xr, &w->FY2);
    if (st == CTF_OK) {
        st = ctf_sdc_Bdiag_checked(&cfg->model, X, w->bdiag);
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
        /* S's blocks from its subdiagonal (S itself was checked at load, ctf_lyap_blocks;
         * a later change of S shows in the probe residuals, which read all of S) */
        ctf_lyap_partition(&cfg->S, &blk);
        probe_sv(&cfg->S, w->sv, w->sa);
        st = (w->prep == cfg) ? CTF_OK : ctf_thetad_prepare(cfg, w); /* W^T, g0 */
        if (st == CTF_OK) {
            st = perturbation_ad(cfg, w);
        }
        if (st == CTF_OK) {
            perturbation_gains(cfg, w);
            st = rhs1(w);
        }
        if (st == CTF_OK) {
            st = ctf_lyap_solve_qt_sym(&cfg->S, &blk, &w->Y1, &w->V); /* V: not yet used */
        }
        if (st == CTF_OK) {
            w->lyap_res[0] = probe_residual(&cfg->S, &w->Y1, w->cv, w->sv, w->sa);
            st = rhs2(cfg, w);
        }
        if (st == CTF_OK) {
            st = ctf_lyap_solve_qt_sym(&cfg->S, &blk, &w->FY2, &w->V); /* V: no longer used */
        }
        if (st == CTF_OK) {
            w->lyap_res[1] = probe_residual(&cfg->S, &w->FY2, w->cv, w->sv, w->sa);
        }
        if (st != CTF_OK) {
            return (st == CTF_E_TABLE_SCHUR) ? CTF_E_NUMERIC : st;
        }
    }

    /* M = -R^-1 Bm(X)^T P e,  U = M[0..5]   (Eqs. 63, B.13); Bm = [B, diag(I6, 0)].
     * A non-finite Y1 or Y2 reaches P e (every entry of y = (Y1 + Y2) Z^T D^-1 e is a sum
     * over a whole row), and both residuals (NaN): checked here and by the caller. */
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
