/*
 * test_fsw_lyap.c - the flight core's quasi-triangular Bartels-Stewart Lyapunov solver
 * (fsw/core/ctf_lyap.c) against LAPACKE_dtrsyl and an independent Kronecker-product
 * solve (I (x) A^T + A^T (x) I) vec(T) = vec(C) with LAPACKE_dgesv, on random stable
 * 12 x 12 systems with complex eigenvalue pairs (so 2x2 Schur blocks occur), with
 * symmetric and non-symmetric right-hand sides; plus the block-structure checks.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include <lapacke.h>

#include "ctf_lyap.h"
#include "ctf_test_fsw.h"

#define N CTF_NX
#define NN (CTF_NX * CTF_NX)

/* A = V L V^-1 with L block diagonal: npairs 2x2 blocks [a b; -b a] (a < 0) and real
 * negative eigenvalues; V = I + 0.15 R (R uniform in [-1, 1)): non-normal but well enough
 * conditioned (cond(V) ~ 3) that a 1e-12 agreement is meaningful. Eigenvalue real parts
 * span [-spread, -0.05 spread]. */
static void random_stable(ctf_tf_rng_t *r, int npairs, double spread, double *A)
{
    double L[NN] = { 0 }, V[NN], Vi[NN], W[NN];
    lapack_int ipiv[N];
    int i, k = 0;
    for (i = 0; i < NN; ++i) {
        V[i] = 0.15 * ctf_tf_uniform(r, -1.0, 1.0);
    }
    for (i = 0; i < N; ++i) {
        V[i * N + i] += 1.0;
    }
    for (i = 0; i < npairs; ++i, k += 2) {
        double a = -spread * ctf_tf_uniform(r, 0.05, 1.0), b = spread * ctf_tf_uniform(r, 0.1, 2.0);
        L[k * N + k] = a;
        L[(k + 1) * N + (k + 1)] = a;
        L[k * N + k + 1] = b;
        L[(k + 1) * N + k] = -b;
    }
    for (; k < N; ++k) {
        L[k * N + k] = -spread * ctf_tf_uniform(r, 0.05, 1.0);
    }
    memcpy(Vi, V, sizeof Vi);
    assert_int_equal(LAPACKE_dgetrf(LAPACK_ROW_MAJOR, N, N, Vi, N, ipiv), 0);
    assert_int_equal(LAPACKE_dgetri(LAPACK_ROW_MAJOR, N, Vi, N, ipiv), 0);
    ctf_tf_mul(N, V, L, W);
    ctf_tf_mul(N, W, Vi, A);
}

/* Real Schur form by LAPACKE_dgees (as the ground tool stores it). */
static void schur(const double *A, ctf_mat_t *Z, ctf_mat_t *S, int *n2x2)
{
    double s[NN], z[NN], wr[N], wi[N];
    lapack_int sdim = 0;
    int i;
    memcpy(s, A, sizeof s);
    assert_int_equal(LAPACKE_dgees(LAPACK_ROW_MAJOR, 'V', 'N', NULL, N, s, N, &sdim, wr, wi, z, N),
                     0);
    ctf_tf_to_mat(s, S);
    ctf_tf_to_mat(z, Z);
    *n2x2 = 0;
    for (i = 0; i + 1 < N; ++i) {
        if (fabs(S->m[i + 1][i]) > 0.0) {
            ++*n2x2;
        }
    }
}

static void run_case(ctf_tf_rng_t *r, int npairs, double spread, int symmetric, double *worst_k,
                     double *worst_t, double *worst_res, int *blocks_seen)
{
    double A[NN], C[NN], Tk[NN], Tt[NN], T[NN];
    ctf_mat_t Z, S, Cm, Tm;
    ctf_lyap_work_t w;
    int i, j, n2;
    double ek, et, res;

    random_stable(r, npairs, spread, A);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            C[i * N + j] = ctf_tf_uniform(r, -1.0, 1.0);
        }
    }
    if (symmetric) {
        for (i = 0; i < N; ++i) {
            for (j = 0; j < i; ++j) {
                C[i * N + j] = C[j * N + i];
            }
        }
    }
    schur(A, &Z, &S, &n2);
    *blocks_seen += n2;
    ctf_tf_to_mat(C, &Cm);
    assert_int_equal(ctf_lyap_solve(&S, &Z, &Cm, &Tm, &w), CTF_OK);
    ctf_tf_from_mat(&Tm, T);
    assert_int_equal(ctf_tf_lyap_kron(N, A, C, Tk), 0);
    assert_int_equal(ctf_tf_lyap_trsyl(N, A, C, Tt), 0);
    ek = ctf_tf_diff(N, T, Tk) / ctf_tf_norm(N, Tk);
    et = ctf_tf_diff(N, T, Tt) / ctf_tf_norm(N, Tt);
    /* backward error: ||A^T T + T A - C|| / (2 ||A|| ||T|| + ||C||) */
    res = ctf_tf_lyap_residual(N, A, T, C) * ctf_tf_norm(N, C) /
          (2.0 * ctf_tf_norm(N, A) * ctf_tf_norm(N, T) + ctf_tf_norm(N, C));
    if (ek > *worst_k) {
        *worst_k = ek;
    }
    if (et > *worst_t) {
        *worst_t = et;
    }
    if (res > *worst_res) {
        *worst_res = res;
    }
    if (!(ek <= 1e-12 && et <= 1e-12 && res <= 1e-14)) {
        print_error("pairs %d spread %g sym %d: vs Kronecker %.3e, vs dtrsyl %.3e, residual "
                    "%.3e\n",
                    npairs, spread, symmetric, ek, et, res);
        fail();
    }
}

static void test_lyap_random_against_lapack(void **state)
{
    ctf_tf_rng_t r;
    double wk = 0.0, wt = 0.0, wr = 0.0;
    int blocks = 0, n, npairs;
    (void)state;
    ctf_tf_rng_seed(&r, 777u);
    for (n = 0; n < 60; ++n) {
        npairs = n % 7; /* 0..6 complex pairs */
        run_case(&r, npairs,
                 (n % 3 == 0)   ? 1.0
                 : (n % 3 == 1) ? 1e3
                                : 1e-2,
                 n % 2, &wk, &wt, &wr, &blocks);
    }
    assert_true(blocks > 100); /* 2x2 blocks did occur */
    print_message("[ figure ] Lyapunov (60 random stable 12x12, %d 2x2 blocks): max rel diff "
                  "vs Kronecker/dgesv %.3e, vs dtrsyl %.3e, max backward error %.3e\n",
                  blocks, wk, wt, wr);
}

static void test_blocks_structure(void **state)
{
    ctf_mat_t S;
    ctf_lyap_blocks_t b;
    int i, j;
    (void)state;
    memset(&S, 0, sizeof S);
    for (i = 0; i < N; ++i) {
        S.m[i][i] = -1.0 - i;
        for (j = i + 1; j < N; ++j) {
            S.m[i][j] = 0.1 * (i + j);
        }
    }
    S.m[1][0] = 0.5; /* 2x2 at 0 */
    S.m[0][1] = -0.7;
    S.m[5][4] = 0.2;   /* 2x2 at 4 */
    S.m[11][10] = 0.3; /* 2x2 at 10 */
    assert_int_equal(ctf_lyap_blocks(&S, &b), CTF_OK);
    assert_int_equal(b.nblk, 9);
    assert_int_equal(b.start[0], 0);
    assert_int_equal(b.size[0], 2);
    assert_int_equal(b.start[1], 2);
    assert_int_equal(b.size[1], 1);
    assert_int_equal(b.start[3], 4);
    assert_int_equal(b.size[3], 2);
    assert_int_equal(b.start[8], 10);
    assert_int_equal(b.size[8], 2);
    /* two consecutive subdiagonals: a 3x3 block, rejected */
    S.m[2][1] = 0.1;
    assert_int_equal(ctf_lyap_blocks(&S, &b), CTF_E_TABLE_SCHUR);
    S.m[2][1] = 0.0;
    /* an entry below the subdiagonal: not quasi-triangular */
    S.m[7][3] = 1e-300;
    assert_int_equal(ctf_lyap_blocks(&S, &b), CTF_E_TABLE_SCHUR);
    S.m[7][3] = 0.0;
    S.m[3][3] = NAN;
    assert_int_equal(ctf_lyap_blocks(&S, &b), CTF_E_TABLE_SCHUR);
}

/* lambda_i + lambda_j = 0 makes the equation singular: reported, never a NaN result. */
static void test_lyap_singular(void **state)
{
    ctf_mat_t S, Z, C, T;
    ctf_lyap_work_t w;
    int i;
    (void)state;
    memset(&S, 0, sizeof S);
    memset(&Z, 0, sizeof Z);
    memset(&C, 0, sizeof C);
    for (i = 0; i < N; ++i) {
        S.m[i][i] = -1.0;
        Z.m[i][i] = 1.0;
        C.m[i][i] = 1.0;
    }
    S.m[3][3] = 1.0; /* -1 + 1 = 0 */
    assert_int_equal(ctf_lyap_solve(&S, &Z, &C, &T, &w), CTF_E_NUMERIC);
    S.m[3][3] = 0.0; /* 0 + 0 */
    assert_int_equal(ctf_lyap_solve(&S, &Z, &C, &T, &w), CTF_E_NUMERIC);
    /* 2x2 block with eigenvalues +-i b: lambda + conj(lambda) = 0 */
    S.m[3][3] = 0.0;
    S.m[4][4] = 0.0;
    S.m[3][4] = 2.0;
    S.m[4][3] = -2.0;
    assert_int_equal(ctf_lyap_solve(&S, &Z, &C, &T, &w), CTF_E_NUMERIC);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lyap_random_against_lapack),
        cmocka_unit_test(test_blocks_structure),
        cmocka_unit_test(test_lyap_singular),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
