/*
 * ctf_linalg.c - small fixed-size dense linear algebra (ctf_linalg.h).
 */
#include "ctf_linalg.h"

#include <float.h>
#include <math.h>

int ctf_la_isfinite(double v)
{
    /* NaN fails every comparison, +-Inf exceeds DBL_MAX: no float equality needed. */
    return (fabs(v) <= DBL_MAX) ? 1 : 0;
}

int ctf_la_vec_finite(const double *v, int n)
{
    int i;
    if (v == 0 || n < 0) {
        return 0;
    }
    /* v * 0 is 0 for a finite v and NaN for +-Inf or NaN, and a NaN survives the sum:
     * one multiply-add per entry, no branch (the step checks several matrices). */
    {
        double acc = 0.0;
        for (i = 0; i < n; ++i) {
            acc += v[i] * 0.0;
        }
        return ctf_la_isfinite(acc);
    }
}

int ctf_la_mat_finite(const ctf_mat_t *A)
{
    /* as ctf_la_vec_finite, a row at a time into 12 partial sums (vector instructions) */
    double acc[CTF_NX] = { 0.0 }, s = 0.0;
    int i;
    if (A == 0) {
        return 0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        CTF_LA_AXPY12(acc, 0.0, A->m[i]);
    }
    for (i = 0; i < CTF_NX; ++i) {
        s += acc[i];
    }
    return ctf_la_isfinite(s);
}

int ctf_la_matw_finite(const ctf_matw_t *A)
{
    int i;
    if (A == 0) {
        return 0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        if (!ctf_la_vec_finite(A->m[i], CTF_NM)) {
            return 0;
        }
    }
    return 1;
}

ctf_status_t ctf_la_zero(ctf_mat_t *C)
{
    int i, j;
    if (C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] = 0.0;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_copy(const ctf_mat_t *A, ctf_mat_t *C)
{
    int i, j;
    if (A == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] = A->m[i][j];
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_mul(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C)
{
    int i, j, k;
    if (A == 0 || B == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double s = 0.0;
            for (k = 0; k < CTF_NX; ++k) {
                s += A->m[i][k] * B->m[k][j];
            }
            C->m[i][j] = s;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_mul_tn(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C)
{
    int i, j, k;
    if (A == 0 || B == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double s = 0.0;
            for (k = 0; k < CTF_NX; ++k) {
                s += A->m[k][i] * B->m[k][j];
            }
            C->m[i][j] = s;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_mul_nt(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C)
{
    int i, j, k;
    if (A == 0 || B == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double s = 0.0;
            for (k = 0; k < CTF_NX; ++k) {
                s += A->m[i][k] * B->m[j][k];
            }
            C->m[i][j] = s;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_wdwt(const ctf_matw_t *A, const double d[CTF_NM], const ctf_matw_t *B,
                         ctf_mat_t *C)
{
    int i, j, k;
    if (A == 0 || d == 0 || B == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double s = 0.0;
            for (k = 0; k < CTF_NM; ++k) {
                s += A->m[i][k] * d[k] * B->m[j][k];
            }
            C->m[i][j] = s;
        }
    }
    return CTF_OK;
}

/* The columns j0 .. j0 + CTF_LA_COLS - 1 of ctf_la_mul_rows' output rows i, i + 1
 * (rows a0, a1 of A). Inlined with a constant j0, so that every access has a constant offset and
 * the partial sums stay in registers. */
static inline void mul_rows_cols(int nk, const double *a0, const double *a1, ptrdiff_t sk,
                                 const double (*B)[CTF_NX], double (*out)[CTF_NX], int i, int skip,
                                 int j0)
{
    double acc0[CTF_LA_COLS] = { 0.0 }, acc1[CTF_LA_COLS] = { 0.0 };
    int j, k;
    for (k = 0; k < nk; ++k) { /* (one loop: gcc -O3 keeps it in vector registers) */
        const double c0 = a0[k * sk], c1 = a1[k * sk];
        if (skip && fabs(c0) <= 0.0 && fabs(c1) <= 0.0) {
            continue;
        }
        CTF_LA_AXPYCOLS(acc0, c0, B[k] + j0);
        CTF_LA_AXPYCOLS(acc1, c1, B[k] + j0);
    }
    for (j = 0; j < CTF_LA_COLS; ++j) {
        out[i][j0 + j] = acc0[j];
        out[i + 1][j0 + j] = acc1[j];
    }
}

ctf_status_t ctf_la_mul_rows(int nout, int nk, const double *A, ptrdiff_t si, ptrdiff_t sk,
                             const double (*B)[CTF_NX], double (*out)[CTF_NX], int skip)
{
    int i;
    if (A == 0 || B == 0 || out == 0 || nout < 0 || nout > CTF_NX || nout % 2 != 0 || nk < 0 ||
        nk > CTF_NX) {
        return CTF_E_ARG;
    }
    for (i = 0; i < nout; i += 2) { /* two output rows per pass over B (per column block) */
        const double *a0 = A + i * si, *a1 = A + (i + 1) * si;
        mul_rows_cols(nk, a0, a1, sk, B, out, i, skip, 0);
#if CTF_LA_COLS == 6
        mul_rows_cols(nk, a0, a1, sk, B, out, i, skip, 6);
#endif
    }
    return CTF_OK;
}

ctf_status_t ctf_la_axpby(double alpha, const ctf_mat_t *A, double beta, const ctf_mat_t *B,
                          ctf_mat_t *C)
{
    int i, j;
    if (A == 0 || B == 0 || C == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] = alpha * A->m[i][j] + beta * B->m[i][j];
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_plus_transpose(const ctf_mat_t *A, ctf_mat_t *C)
{
    int i, j;
    if (A == 0 || C == 0 || A == (const ctf_mat_t *)C) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] = A->m[i][j] + A->m[j][i];
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_symmetrize(ctf_mat_t *A)
{
    int i, j;
    if (A == 0) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = i + 1; j < CTF_NX; ++j) {
            double s = 0.5 * (A->m[i][j] + A->m[j][i]);
            A->m[i][j] = s;
            A->m[j][i] = s;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_la_matvec(const ctf_mat_t *A, const double x[CTF_NX], double y[CTF_NX])
{
    int i, k;
    if (A == 0 || x == 0 || y == 0 || x == y) {
        return CTF_E_ARG;
    }
    for (i = 0; i < CTF_NX; ++i) {
        double s = 0.0;
        for (k = 0; k < CTF_NX; ++k) {
            s += A->m[i][k] * x[k];
        }
        y[i] = s;
    }
    return CTF_OK;
}

double ctf_la_norm_fro(const ctf_mat_t *A)
{
    /* Scaled sum of squares (as LAPACK dlassq) so that entries near 1e154 do not
     * overflow; the table matrices span many orders of magnitude. */
    double scale = ctf_la_maxabs(A);
    double s = 0.0;
    int i, j;
    if (!(scale > 0.0) || !ctf_la_isfinite(scale)) {
        return scale;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double t = A->m[i][j] / scale;
            s += t * t;
        }
    }
    return scale * sqrt(s);
}

double ctf_la_maxabs(const ctf_mat_t *A)
{
    double m = 0.0;
    int i, j;
    if (A == 0) {
        return 0.0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double a = fabs(A->m[i][j]);
            if (!ctf_la_isfinite(a)) {
                return a; /* Inf or NaN: report it, never hide it */
            }
            if (a > m) {
                m = a;
            }
        }
    }
    return m;
}

double ctf_la_asym(const ctf_mat_t *A)
{
    double m = 0.0;
    int i, j;
    if (A == 0) {
        return 0.0;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = i + 1; j < CTF_NX; ++j) {
            double a = fabs(A->m[i][j] - A->m[j][i]);
            if (!ctf_la_isfinite(a)) {
                return a;
            }
            if (a > m) {
                m = a;
            }
        }
    }
    return m;
}
