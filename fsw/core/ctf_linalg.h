/*
 * ctf_linalg.h - small fixed-size dense linear algebra for the flight core.
 *
 * Sizes and layout: ctf_dims.h (row-major, A[i][j] = row i, column j). Square matrices are
 * CTF_NX x CTF_NX; "wide" matrices are CTF_NX x CTF_NM (the shape of Bm). Outputs must not
 * alias inputs unless a function says otherwise. No heap, no I/O, bounded loops; the only
 * library functions used are fabs and sqrt.
 *
 * Every function returns CTF_OK, or CTF_E_ARG for a NULL pointer.
 */
#ifndef CTF_LINALG_H
#define CTF_LINALG_H

#include "ctf_dims.h"
#include "ctf_status.h"

typedef struct {
    double m[CTF_NX][CTF_NX];
} ctf_mat_t; /* square 12 x 12 (a struct: const-correct in C99) */
typedef struct {
    double m[CTF_NX][CTF_NM];
} ctf_matw_t; /* wide 12 x 18 (Bm) */

/* 1 if |v| <= DBL_MAX (finite, not NaN), else 0. */
int ctf_la_isfinite(double v);
/* 1 if all n entries of v are finite. */
int ctf_la_vec_finite(const double *v, int n);
/* 1 if all entries of the square (wide) matrix are finite. */
int ctf_la_mat_finite(const ctf_mat_t *A);
int ctf_la_matw_finite(const ctf_matw_t *A);

ctf_status_t ctf_la_zero(ctf_mat_t *C);
ctf_status_t ctf_la_copy(const ctf_mat_t *A, ctf_mat_t *C);
/* C = A B, C = A^T B, C = A B^T (C must not alias A or B). */
ctf_status_t ctf_la_mul(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C);
ctf_status_t ctf_la_mul_tn(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C);
ctf_status_t ctf_la_mul_nt(const ctf_mat_t *A, const ctf_mat_t *B, ctf_mat_t *C);
/* C = A diag(d) B^T, A and B wide (12 x 18), d of length CTF_NM. */
ctf_status_t ctf_la_wdwt(const ctf_matw_t *A, const double d[CTF_NM], const ctf_matw_t *B,
                         ctf_mat_t *C);
/* C = alpha A + beta B (C may alias A or B). */
ctf_status_t ctf_la_axpby(double alpha, const ctf_mat_t *A, double beta, const ctf_mat_t *B,
                          ctf_mat_t *C);
/* C = A + A^T (C must not alias A). */
ctf_status_t ctf_la_plus_transpose(const ctf_mat_t *A, ctf_mat_t *C);
/* A = (A + A^T)/2 in place. */
ctf_status_t ctf_la_symmetrize(ctf_mat_t *A);
/* y = A x. */
ctf_status_t ctf_la_matvec(const ctf_mat_t *A, const double x[CTF_NX], double y[CTF_NX]);
/* Frobenius norm and largest |entry| (Inf or NaN if an entry is not finite). */
double ctf_la_norm_fro(const ctf_mat_t *A);
double ctf_la_maxabs(const ctf_mat_t *A);
/* Largest |A[i][j] - A[j][i]|. */
double ctf_la_asym(const ctf_mat_t *A);

#endif /* CTF_LINALG_H */
