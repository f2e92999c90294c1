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

#include <stddef.h>

#include "ctf_dims.h"
#include "ctf_status.h"

typedef struct {
    double m[CTF_NX][CTF_NX];
} ctf_mat_t; /* square 12 x 12 (a struct: const-correct in C99) */
typedef struct {
    double m[CTF_NX][CTF_NM];
} ctf_matw_t; /* wide 12 x 18 (Bm) */

/* The two row kernels of the theta-D step and its Lyapunov solve (ctf_thetad.c, ctf_lyap.c),
 * written out over the 12 columns: with constant indices the compiler keeps an accumulator
 * row in registers and pairs the multiply-adds into vector instructions (SSE2 at -O2,
 * docs/performance.md §1), where a loop over the columns would load and store the row at
 * every step of the outer loop.
 *   CTF_LA_AXPY12(acc, c, b):        acc[0..11] += c b[0..11]
 *   CTF_LA_AXPY12ABS(acc, c, b):     acc[0..11] += c |b[0..11]|   (fabs: include math.h)
 *   CTF_LA_AXPY12X2(t, a, x, b, y):  t[0..11] -= a x[0..11] + b y[0..11] */
#define CTF_LA_AXPY1_(acc, c, b, j) (acc)[j] += (c) * (b)[j]
#define CTF_LA_AXPY2_(t, a, x, b, y, j) (t)[j] -= (a) * (x)[j] + (b) * (y)[j]
#define CTF_LA_AXPYA_(acc, c, b, j) (acc)[j] += (c)*fabs((b)[j])
/* M(args..., j) for the six columns j = o..o+5, the written-out loop of every kernel here */
#define CTF_LA_EACH6_(M, o, ...)                                                                   \
    M(__VA_ARGS__, (o) + 0);                                                                       \
    M(__VA_ARGS__, (o) + 1);                                                                       \
    M(__VA_ARGS__, (o) + 2);                                                                       \
    M(__VA_ARGS__, (o) + 3);                                                                       \
    M(__VA_ARGS__, (o) + 4);                                                                       \
    M(__VA_ARGS__, (o) + 5)
#define CTF_LA_AXPY12(acc, c, b)                                                                   \
    do {                                                                                           \
        CTF_LA_EACH6_(CTF_LA_AXPY1_, 0, acc, c, b);                                                \
        CTF_LA_EACH6_(CTF_LA_AXPY1_, 6, acc, c, b);                                                \
    } while (0)
#define CTF_LA_AXPY12X2(t, a, x, b, y)                                                             \
    do {                                                                                           \
        CTF_LA_EACH6_(CTF_LA_AXPY2_, 0, t, a, x, b, y);                                            \
        CTF_LA_EACH6_(CTF_LA_AXPY2_, 6, t, a, x, b, y);                                            \
    } while (0)
#define CTF_LA_AXPY12ABS(acc, c, b)                                                                \
    do {                                                                                           \
        CTF_LA_EACH6_(CTF_LA_AXPYA_, 0, acc, c, b);                                                \
        CTF_LA_EACH6_(CTF_LA_AXPYA_, 6, acc, c, b);                                                \
    } while (0)
/* The column block of the accumulating kernels (ctf_la_mul_rows and the probe's row
 * combinations, ctf_thetad.c): their partial sums are kept for CTF_LA_COLS columns at a
 * time, 12 (one block) or 6 (two blocks, the second after the first). Each entry gets the
 * same operations in the same order either way, so the results are the same bits; what
 * changes is how many partial sums are live. Two output rows of 12 are 24 doubles: on the
 * host 12 SSE2 registers of the 16; on a Cortex-M7 (16 double registers, no vector unit)
 * half of them are spilled to the stack, a load and a store per multiply-add. The target's
 * build sets 6 (FSW_ARM_DEFS, the flag choice in the Makefile, docs/performance.md §3).
 *   CTF_LA_AXPYCOLS(acc, c, b):  acc[0..CTF_LA_COLS-1] += c b[0..CTF_LA_COLS-1]
 *   CTF_LA_AXPYCOLSABS(acc, c, b): the same with |b| */
#ifndef CTF_LA_COLS
#define CTF_LA_COLS 12
#endif
#if CTF_LA_COLS != 12 && CTF_LA_COLS != 6
#error "CTF_LA_COLS must be 12 or 6"
#endif
#define CTF_LA_AXPY6(acc, c, b)                                                                    \
    do {                                                                                           \
        CTF_LA_EACH6_(CTF_LA_AXPY1_, 0, acc, c, b);                                                \
    } while (0)
#define CTF_LA_AXPY6ABS(acc, c, b)                                                                 \
    do {                                                                                           \
        CTF_LA_EACH6_(CTF_LA_AXPYA_, 0, acc, c, b);                                                \
    } while (0)
#if CTF_LA_COLS == 12
#define CTF_LA_AXPYCOLS(acc, c, b) CTF_LA_AXPY12(acc, c, b)
#define CTF_LA_AXPYCOLSABS(acc, c, b) CTF_LA_AXPY12ABS(acc, c, b)
#else
#define CTF_LA_AXPYCOLS(acc, c, b) CTF_LA_AXPY6(acc, c, b)
#define CTF_LA_AXPYCOLSABS(acc, c, b) CTF_LA_AXPY6ABS(acc, c, b)
#endif
CTF_STATIC_ASSERT(CTF_NX == 12, row_kernels_are_12_wide);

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
/* The product kernel of the theta-D step (ctf_thetad.c): out[i][j] = sum_{k<nk} a(i, k) B[k][j]
 * for i < nout and j < 12, with a(i, k) = A[i * si + k * sk] (si, sk select A or A^T), the
 * sum in the order of k from 0. Two output rows per pass over B, each accumulated in
 * CTF_LA_COLS partial sums (CTF_LA_AXPYCOLS, vector registers on the host; with 6 columns,
 * two passes); with skip, a pair a(i, k), a(i + 1, k)
 * that is exactly zero skips row k of B (a NaN is not skipped; exact for a finite B). A
 * function of its own (not inlined into the step): the compiler keeps one tight loop.
 * CTF_E_ARG for a NULL pointer, an odd nout or nout, nk outside 0..12; out must not alias
 * A or B. */
ctf_status_t ctf_la_mul_rows(int nout, int nk, const double *A, ptrdiff_t si, ptrdiff_t sk,
                             const double (*B)[CTF_NX], double (*out)[CTF_NX], int skip);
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
