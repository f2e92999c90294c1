/*
 * ctf_care.c - algebraic Riccati solver (Hamiltonian Schur method + Newton refinement),
 * real Schur form, SDRE and x_L2 for the ground tool (ctf_ground.h). Host only: LAPACKE.
 */
#include "ctf_ground.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <lapacke.h>

#include "ctf_linalg.h"
#include "ctf_sdc.h"

#define N CTF_NX
#define N2 (2 * CTF_NX)

static lapack_logical select_stable(const double *wr, const double *wi)
{
    (void)wi;
    return (*wr < 0.0) ? 1 : 0;
}

ctf_gen_status_t ctf_gen_schur(const ctf_mat_t *A, ctf_mat_t *Z, ctf_mat_t *S, double wr[CTF_NX],
                               double wi[CTF_NX])
{
    double a[N * N], vs[N * N];
    lapack_int sdim = 0, info;
    int i, j;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            a[i * N + j] = A->m[i][j];
        }
    }
    info = LAPACKE_dgees(LAPACK_ROW_MAJOR, 'V', 'N', NULL, N, a, N, &sdim, wr, wi, vs, N);
    if (info != 0) {
        return CTF_GEN_ECHECK;
    }
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            S->m[i][j] = a[i * N + j];
            Z->m[i][j] = vs[i * N + j];
        }
    }
    /* dgees leaves exact zeros below the subdiagonal; make sure (the core checks it). */
    for (i = 2; i < N; ++i) {
        for (j = 0; j + 1 < i; ++j) {
            S->m[i][j] = 0.0;
        }
    }
    return CTF_GEN_OK;
}

/* R = T A + A^T T - T G T + Q */
static void care_residual_mat(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                              const ctf_mat_t *T, ctf_mat_t *R)
{
    ctf_mat_t TA, TG, TGT;
    int i, j;
    (void)ctf_la_mul(T, A, &TA);
    (void)ctf_la_mul(T, G, &TG);
    (void)ctf_la_mul(&TG, T, &TGT);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            R->m[i][j] = TA.m[i][j] + TA.m[j][i] - TGT.m[i][j] + Q->m[i][j];
        }
    }
}

double ctf_care_residual(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                         const ctf_mat_t *T)
{
    ctf_mat_t R;
    double qn;
    care_residual_mat(A, G, Q, T, &R);
    qn = ctf_la_norm_fro(Q);
    return ctf_la_norm_fro(&R) / ((qn > 0.0) ? qn : 1.0);
}

/* Hamiltonian Schur solution in the state scaled by D (X = D xi). */
static ctf_gen_status_t care_schur(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                   const double D[N], ctf_mat_t *T, double *rcond, char *err,
                                   size_t errlen)
{
    double H[N2 * N2], vs[N2 * N2];
    double wr[N2], wi[N2], u11t[N * N], u21t[N * N], anorm = 0.0;
    lapack_int sdim = 0, info, ipiv[N];
    int i, j;

    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            double as = A->m[i][j] * D[j] / D[i];
            double gs = G->m[i][j] / (D[i] * D[j]);
            double qs = Q->m[i][j] * D[i] * D[j];
            H[i * N2 + j] = as;
            H[i * N2 + (N + j)] = -gs;
            H[(N + i) * N2 + j] = -qs;
            H[(N + j) * N2 + (N + i)] = -as; /* -As^T */
        }
    }
    info =
        LAPACKE_dgees(LAPACK_ROW_MAJOR, 'V', 'S', select_stable, N2, H, N2, &sdim, wr, wi, vs, N2);
    if (info != 0 && info != N2 + 2) {
        snprintf(err, errlen, "Riccati: dgees of the Hamiltonian failed (info %d)", (int)info);
        return CTF_GEN_ECHECK;
    }
    if (sdim != N) {
        snprintf(err, errlen,
                 "Riccati: the Hamiltonian has %d stable eigenvalues, expected %d "
                 "(eigenvalues on or near the imaginary axis: not stabilisable/detectable)",
                 (int)sdim, N);
        return CTF_GEN_ECHECK;
    }
    /* T_s U11 = U21  <=>  U11^T T_s^T = U21^T */
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            u11t[i * N + j] = vs[j * N2 + i];       /* (U11^T)[i][j] = U11[j][i] */
            u21t[i * N + j] = vs[(N + j) * N2 + i]; /* (U21^T)[i][j] = U21[j][i] */
        }
    }
    for (j = 0; j < N; ++j) { /* 1-norm of U11^T */
        double s = 0.0;
        for (i = 0; i < N; ++i) {
            s += fabs(u11t[i * N + j]);
        }
        if (s > anorm) {
            anorm = s;
        }
    }
    info = LAPACKE_dgesv(LAPACK_ROW_MAJOR, N, N, u11t, N, ipiv, u21t, N);
    if (info != 0) {
        snprintf(err, errlen, "Riccati: U11 is singular (dgesv info %d)", (int)info);
        return CTF_GEN_ECHECK;
    }
    *rcond = 0.0;
    (void)LAPACKE_dgecon(LAPACK_ROW_MAJOR, '1', N, u11t, N, anorm, rcond);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            /* u21t now holds T_s^T; T = D^-1 T_s D^-1 */
            T->m[i][j] = u21t[j * N + i] / (D[i] * D[j]);
        }
    }
    (void)ctf_la_symmetrize(T);
    if (!ctf_la_mat_finite(T)) {
        snprintf(err, errlen, "Riccati: non-finite solution");
        return CTF_GEN_ECHECK;
    }
    return CTF_GEN_OK;
}

/* One Newton (Kleinman) step in correction form:
 *   (A - G T)^T dT + dT (A - G T) = -Res(T),  T+ = T + dT. */
static ctf_gen_status_t newton_step(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                    const ctf_mat_t *T, ctf_mat_t *Tn)
{
    ctf_mat_t R, GT, Acl, Z, S, tmp, C;
    double wr[N], wi[N], c[N * N], s[N * N], scale = 1.0;
    lapack_int info;
    int i, j;
    care_residual_mat(A, G, Q, T, &R);
    (void)ctf_la_mul(G, T, &GT);
    (void)ctf_la_axpby(1.0, A, -1.0, &GT, &Acl);
    if (ctf_gen_schur(&Acl, &Z, &S, wr, wi) != CTF_GEN_OK) {
        return CTF_GEN_ECHECK;
    }
    (void)ctf_la_mul_tn(&Z, &R, &tmp);
    (void)ctf_la_mul(&tmp, &Z, &C);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            c[i * N + j] = -C.m[i][j];
            s[i * N + j] = S.m[i][j];
        }
    }
    /* S^T Y + Y S = scale * C' */
    info = LAPACKE_dtrsyl(LAPACK_ROW_MAJOR, 'T', 'N', 1, N, N, s, N, s, N, c, N, &scale);
    if (info < 0 || !(scale > 0.0)) {
        return CTF_GEN_ECHECK;
    }
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            C.m[i][j] = c[i * N + j] / scale;
        }
    }
    (void)ctf_la_mul(&Z, &C, &tmp);
    (void)ctf_la_mul_nt(&tmp, &Z, &R); /* dT */
    (void)ctf_la_axpby(1.0, T, 1.0, &R, Tn);
    (void)ctf_la_symmetrize(Tn);
    return ctf_la_mat_finite(Tn) ? CTF_GEN_OK : CTF_GEN_ECHECK;
}

ctf_gen_status_t ctf_care_schur_scaled(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                       ctf_mat_t *T, char *err, size_t errlen)
{
    double D[N], rc = 0.0;
    int i;
    if (A == NULL || G == NULL || Q == NULL || T == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    for (i = 0; i < N; ++i) {
        D[i] = (Q->m[i][i] > 0.0) ? 1.0 / sqrt(Q->m[i][i]) : 1.0;
    }
    return care_schur(A, G, Q, D, T, &rc, err, errlen);
}

ctf_gen_status_t ctf_care_solve(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                ctf_mat_t *T, ctf_care_info_t *info, char *err, size_t errlen)
{
    double D1[N], Dq[N], rc1 = 0.0, rcq = 0.0, res1 = HUGE_VAL, resq = HUGE_VAL, res;
    ctf_mat_t T1, Tq, Tn;
    ctf_gen_status_t s1, sq;
    char e1[256] = "", eq[256] = "";
    int i, scalable = 1, k;

    if (A == NULL || G == NULL || Q == NULL || T == NULL || info == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    memset(info, 0, sizeof *info);
    for (i = 0; i < N; ++i) {
        D1[i] = 1.0;
        if (Q->m[i][i] > 0.0) {
            Dq[i] = 1.0 / sqrt(Q->m[i][i]);
        } else {
            Dq[i] = 1.0;
            scalable = 0;
        }
    }
    s1 = care_schur(A, G, Q, D1, &T1, &rc1, e1, sizeof e1);
    if (s1 == CTF_GEN_OK) {
        res1 = ctf_care_residual(A, G, Q, &T1);
    }
    sq = CTF_GEN_ECHECK;
    if (scalable) {
        sq = care_schur(A, G, Q, Dq, &Tq, &rcq, eq, sizeof eq);
        if (sq == CTF_GEN_OK) {
            resq = ctf_care_residual(A, G, Q, &Tq);
        }
    }
    if (s1 != CTF_GEN_OK && sq != CTF_GEN_OK) {
        snprintf(err, errlen, "%s", e1);
        return CTF_GEN_ECHECK;
    }
    if (sq == CTF_GEN_OK && !(resq > res1)) {
        *T = Tq;
        res = resq;
        info->cond_u11 = rcq;
        info->scaled = 1;
    } else {
        *T = T1;
        res = res1;
        info->cond_u11 = rc1;
        info->scaled = 0;
    }
    info->residual_schur = res;
    for (k = 0; k < CTF_GEN_NEWTON_MAX; ++k) {
        double rn;
        if (newton_step(A, G, Q, T, &Tn) != CTF_GEN_OK) {
            break;
        }
        rn = ctf_care_residual(A, G, Q, &Tn);
        if (!(rn < res)) {
            break;
        }
        *T = Tn;
        res = rn;
        info->newton_steps++;
    }
    info->residual = res;
    return CTF_GEN_OK;
}

ctf_gen_status_t ctf_gen_sdre(const ctf_table_t *t, const double X[CTF_NX], ctf_mat_t *P,
                              ctf_care_info_t *info, char *err, size_t errlen)
{
    ctf_mat_t F, G, Q;
    ctf_matw_t Bm;
    ctf_status_t st;
    int i;
    if (t == NULL || X == NULL || P == NULL || info == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    st = ctf_sdc_design(&t->ctl.model, t->ctl.sdc, X, t->ctl.Xr, &F);
    if (st == CTF_OK) {
        st = ctf_sdc_Bm(&t->ctl.model, X, &Bm);
    }
    if (st != CTF_OK) {
        snprintf(err, errlen, "SDRE: state rejected by the design model: %s", ctf_status_str(st));
        return CTF_GEN_EINPUT;
    }
    (void)ctf_la_wdwt(&Bm, t->ctl.Rinv, &Bm, &G);
    (void)ctf_la_zero(&Q);
    for (i = 0; i < N; ++i) {
        Q.m[i][i] = t->Q[i];
    }
    return ctf_care_solve(&F, &G, &Q, P, info, err, errlen);
}
