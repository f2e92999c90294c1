/*
 * ctf_test_fsw.c - test support for the fsw and ground-tool unit tests (ctf_test_fsw.h).
 */
#include "ctf_test_fsw.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lapacke.h>

#include "ctf_ground.h"

void ctf_tf_rng_seed(ctf_tf_rng_t *r, uint64_t seed)
{
    r->s = seed ? seed : 0x9E3779B97F4A7C15ull;
}

/* xorshift64* (Vigna): plenty for test inputs, deterministic on every platform */
double ctf_tf_uniform(ctf_tf_rng_t *r, double lo, double hi)
{
    uint64_t x = r->s;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    r->s = x;
    x *= 0x2545F4914F6CDD1Dull;
    return lo + (hi - lo) * ((double)(x >> 11) * (1.0 / 9007199254740992.0));
}

int ctf_tf_paper_scenario(ctf_scenario_t *s)
{
    char err[CTF_SCN_ERRLEN];
    const char *path = getenv("CTF_TEST_SCENARIO");
    if (path == NULL) {
        path = CTF_TF_PAPER;
    }
    if (ctf_scenario_load(path, s, err, sizeof err) != CTF_SCN_OK) {
        fprintf(stderr, "ctf_tf_paper_scenario: %s (run from the repository root)\n", err);
        return -1;
    }
    return 0;
}

int ctf_tf_paper_table(ctf_table_t *t)
{
    static ctf_scenario_t s;
    static ctf_gen_report_t rep;
    char err[1024];
    if (ctf_tf_paper_scenario(&s) != 0) {
        return -1;
    }
    if (ctf_gen_build(&s, t, &rep, err, sizeof err) != CTF_GEN_OK) {
        fprintf(stderr, "ctf_tf_paper_table: %s\n", err);
        return -1;
    }
    return 0;
}

void ctf_tf_mul(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            long double s = 0.0L;
            for (k = 0; k < n; ++k) {
                s += (long double)A[i * n + k] * B[k * n + j];
            }
            C[i * n + j] = (double)s;
        }
    }
}

void ctf_tf_mul_tn(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            long double s = 0.0L;
            for (k = 0; k < n; ++k) {
                s += (long double)A[k * n + i] * B[k * n + j];
            }
            C[i * n + j] = (double)s;
        }
    }
}

void ctf_tf_mul_nt(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            long double s = 0.0L;
            for (k = 0; k < n; ++k) {
                s += (long double)A[i * n + k] * B[j * n + k];
            }
            C[i * n + j] = (double)s;
        }
    }
}

double ctf_tf_norm(int n, const double *A)
{
    long double s = 0.0L;
    int i;
    for (i = 0; i < n * n; ++i) {
        s += (long double)A[i] * A[i];
    }
    return (double)sqrtl(s);
}

double ctf_tf_diff(int n, const double *A, const double *B)
{
    long double s = 0.0L;
    int i;
    for (i = 0; i < n * n; ++i) {
        long double d = (long double)A[i] - B[i];
        s += d * d;
    }
    return (double)sqrtl(s);
}

void ctf_tf_from_mat(const ctf_mat_t *M, double *a)
{
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            a[i * CTF_NX + j] = M->m[i][j];
        }
    }
}

void ctf_tf_to_mat(const double *a, ctf_mat_t *M)
{
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            M->m[i][j] = a[i * CTF_NX + j];
        }
    }
}

double ctf_tf_table_riccati(const ctf_table_t *t, double *A, double *G, double *Q, double *T)
{
    int i;
    ctf_tf_from_mat(&t->ctl.A0, A);
    ctf_tf_from_mat(&t->ctl.G0, G);
    ctf_tf_from_mat(&t->ctl.T0, T);
    for (i = 0; i < CTF_NX * CTF_NX; ++i) {
        Q[i] = 0.0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        Q[i * CTF_NX + i] = t->Q[i];
    }
    return ctf_tf_riccati_residual(CTF_NX, A, G, Q, T);
}

double ctf_tf_riccati_residual(int n, const double *A, const double *G, const double *Q,
                               const double *T)
{
    double TA[CTF_TF_NMAX * CTF_TF_NMAX], TG[CTF_TF_NMAX * CTF_TF_NMAX];
    double TGT[CTF_TF_NMAX * CTF_TF_NMAX], R[CTF_TF_NMAX * CTF_TF_NMAX] = { 0 };
    int i, j;
    if (n < 1 || n > CTF_TF_NMAX) {
        return HUGE_VAL;
    }
    ctf_tf_mul(n, T, A, TA);
    ctf_tf_mul(n, T, G, TG);
    ctf_tf_mul(n, TG, T, TGT);
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            R[i * n + j] = (double)((long double)TA[i * n + j] + TA[j * n + i] - TGT[i * n + j] +
                                    Q[i * n + j]);
        }
    }
    return ctf_tf_norm(n, R) / ctf_tf_norm(n, Q);
}

double ctf_tf_lyap_residual(int n, const double *A, const double *T, const double *C)
{
    double AT[CTF_TF_NMAX * CTF_TF_NMAX], TA[CTF_TF_NMAX * CTF_TF_NMAX];
    double R[CTF_TF_NMAX * CTF_TF_NMAX] = { 0 };
    int i;
    if (n < 1 || n > CTF_TF_NMAX) {
        return HUGE_VAL;
    }
    ctf_tf_mul_tn(n, A, T, AT);
    ctf_tf_mul(n, T, A, TA);
    for (i = 0; i < n * n; ++i) {
        R[i] = (double)((long double)AT[i] + TA[i] - C[i]);
    }
    return ctf_tf_norm(n, R) / ctf_tf_norm(n, C);
}

int ctf_tf_lyap_kron(int n, const double *A, const double *C, double *T)
{
    /* row-major vec: vec(M X N) = (M (x) N^T) vec(X); A^T T = (A^T (x) I) vec(T),
     * T A = (I (x) A^T) vec(T). */
    int nn = n * n, i, j, k, l;
    double *K = calloc((size_t)nn * (size_t)nn, sizeof(double));
    lapack_int *ipiv = calloc((size_t)nn, sizeof(lapack_int));
    lapack_int info;
    if (K == NULL || ipiv == NULL) {
        free(K);
        free(ipiv);
        return -1;
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            int row = i * n + j;
            /* (A^T T)_ij = sum_k A[k][i] T[k][j] */
            for (k = 0; k < n; ++k) {
                K[(size_t)row * (size_t)nn + (size_t)(k * n + j)] += A[k * n + i];
            }
            /* (T A)_ij = sum_l T[i][l] A[l][j] */
            for (l = 0; l < n; ++l) {
                K[(size_t)row * (size_t)nn + (size_t)(i * n + l)] += A[l * n + j];
            }
            T[row] = C[row];
        }
    }
    info = LAPACKE_dgesv(LAPACK_ROW_MAJOR, nn, 1, K, nn, ipiv, T, 1);
    free(K);
    free(ipiv);
    return (info == 0) ? 0 : -1;
}

int ctf_tf_lyap_trsyl(int n, const double *A, const double *C, double *T)
{
    double S[CTF_TF_NMAX * CTF_TF_NMAX], Z[CTF_TF_NMAX * CTF_TF_NMAX];
    double W[CTF_TF_NMAX * CTF_TF_NMAX], Y[CTF_TF_NMAX * CTF_TF_NMAX];
    double wr[CTF_TF_NMAX], wi[CTF_TF_NMAX], scale = 1.0;
    lapack_int sdim = 0, info;
    int i;
    memcpy(S, A, sizeof(double) * (size_t)(n * n));
    info = LAPACKE_dgees(LAPACK_ROW_MAJOR, 'V', 'N', NULL, n, S, n, &sdim, wr, wi, Z, n);
    if (info != 0) {
        return -1;
    }
    ctf_tf_mul_tn(n, Z, C, W);
    ctf_tf_mul(n, W, Z, Y); /* Y = Z^T C Z */
    info = LAPACKE_dtrsyl(LAPACK_ROW_MAJOR, 'T', 'N', 1, n, n, S, n, S, n, Y, n, &scale);
    if (info < 0) {
        return -1;
    }
    for (i = 0; i < n * n; ++i) {
        Y[i] /= scale;
    }
    ctf_tf_mul(n, Z, Y, W);
    ctf_tf_mul_nt(n, W, Z, T);
    return 0;
}
