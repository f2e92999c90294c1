/*
 * ctf_test_fsw.h - test support for the flight-software and ground-tool unit tests
 * (test_fsw_*.c, test_gen_*.c): a deterministic RNG, the paper scenario's table, and
 * LAPACKE-based oracles written here independently of fsw/ (plain loops, no core
 * linear algebra): matrix products, the Riccati residual, Lyapunov solutions by dtrsyl
 * and by the Kronecker form with dgesv.
 *
 * Matrices are flat row-major double arrays of n x n (n <= CTF_TF_NMAX).
 */
#ifndef CTF_TEST_FSW_H
#define CTF_TEST_FSW_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_scenario.h"
#include "ctf_table.h"

#define CTF_TF_NMAX 24
#define CTF_TF_PAPER "harness/scenarios/paper.json"

typedef struct {
    uint64_t s;
} ctf_tf_rng_t;

void ctf_tf_rng_seed(ctf_tf_rng_t *r, uint64_t seed);
double ctf_tf_uniform(ctf_tf_rng_t *r, double lo, double hi); /* [lo, hi) */

/* The paper scenario (CTF_TF_PAPER, run from the repository root) and its table built by
 * ctf_gen_build; returns 0 on success (prints the reason otherwise). */
int ctf_tf_paper_scenario(ctf_scenario_t *s);
int ctf_tf_paper_table(ctf_table_t *t);

/* C = A B, C = A^T B, C = A B^T (n x n). */
void ctf_tf_mul(int n, const double *A, const double *B, double *C);
void ctf_tf_mul_tn(int n, const double *A, const double *B, double *C);
void ctf_tf_mul_nt(int n, const double *A, const double *B, double *C);
double ctf_tf_norm(int n, const double *A);                  /* Frobenius */
double ctf_tf_diff(int n, const double *A, const double *B); /* ||A - B||_F */

/* Copies between the core's ctf_mat_t and flat arrays. */
void ctf_tf_from_mat(const ctf_mat_t *M, double *a);
void ctf_tf_to_mat(const double *a, ctf_mat_t *M);

/* ||T A + A^T T - T G T + Q||_F / ||Q||_F. */
double ctf_tf_riccati_residual(int n, const double *A, const double *G, const double *Q,
                               const double *T);
/* A table's A0, G0, diag(Q), T0 as flat 12 x 12 arrays (Q zero off the diagonal), and the
 * Riccati residual of T0 recomputed from them (ctf_tf_riccati_residual). */
double ctf_tf_table_riccati(const ctf_table_t *t, double *A, double *G, double *Q, double *T);
/* ||A^T T + T A - C||_F / ||C||_F. */
double ctf_tf_lyap_residual(int n, const double *A, const double *T, const double *C);

/* Solution of A^T T + T A = C by the Kronecker form (I (x) A^T + A^T (x) I) vec(T) = vec(C)
 * (row-major vec) with LAPACKE_dgesv. Returns 0 on success. */
int ctf_tf_lyap_kron(int n, const double *A, const double *C, double *T);
/* The same by LAPACKE_dgees + LAPACKE_dtrsyl (Schur of A computed here). */
int ctf_tf_lyap_trsyl(int n, const double *A, const double *C, double *T);

#endif /* CTF_TEST_FSW_H */
