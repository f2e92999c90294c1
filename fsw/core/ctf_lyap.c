/*
 * ctf_lyap.c - quasi-triangular Bartels-Stewart Lyapunov solver (ctf_lyap.h).
 */
#include "ctf_lyap.h"

#include <float.h>
#include <math.h>

#define SMALL_MAX 4 /* largest block system: 2x2 block times 2x2 block */

ctf_status_t ctf_lyap_blocks(const ctf_mat_t *S, ctf_lyap_blocks_t *blk)
{
    int i, j, k;
    if (S == 0 || blk == 0) {
        return CTF_E_ARG;
    }
    if (!ctf_la_mat_finite(S)) {
        return CTF_E_TABLE_SCHUR;
    }
    for (i = 2; i < CTF_NX; ++i) {
        for (j = 0; j + 1 < i; ++j) {
            if (fabs(S->m[i][j]) > 0.0) {
                return CTF_E_TABLE_SCHUR; /* not quasi-triangular */
            }
        }
    }
    k = 0;
    i = 0;
    while (i < CTF_NX && k < CTF_NX) { /* bounded: i grows by 1 or 2 every pass */
        blk->start[k] = i;
        if (i + 1 < CTF_NX && fabs(S->m[i + 1][i]) > 0.0) {
            if (i + 2 < CTF_NX && fabs(S->m[i + 2][i + 1]) > 0.0) {
                return CTF_E_TABLE_SCHUR; /* two consecutive subdiagonals: a 3x3 block */
            }
            blk->size[k] = 2;
            i += 2;
        } else {
            blk->size[k] = 1;
            i += 1;
        }
        ++k;
    }
    blk->nblk = k;
    for (; k < CTF_NX; ++k) {
        blk->start[k] = CTF_NX;
        blk->size[k] = 0;
    }
    return CTF_OK;
}

/* Solves the n x n system M y = r (n <= SMALL_MAX) in place by Gaussian elimination with
 * complete pivoting. CTF_E_NUMERIC if a pivot is below eps * max|M| (or zero). */
static ctf_status_t small_solve(int n, double M[SMALL_MAX][SMALL_MAX], double r[SMALL_MAX],
                                double y[SMALL_MAX])
{
    int perm[SMALL_MAX]; /* column permutation: unknown perm[k] sits in column k */
    double mmax = 0.0, tol;
    int i, j, k;
    for (i = 0; i < n; ++i) {
        perm[i] = i;
        for (j = 0; j < n; ++j) {
            if (fabs(M[i][j]) > mmax) {
                mmax = fabs(M[i][j]);
            }
        }
    }
    if (!(mmax > 0.0) || !ctf_la_isfinite(mmax)) {
        return CTF_E_NUMERIC;
    }
    tol = DBL_EPSILON * mmax;
    for (k = 0; k < n; ++k) {
        int pr = k, pc = k;
        double best = -1.0, piv;
        for (i = k; i < n; ++i) {
            for (j = k; j < n; ++j) {
                if (fabs(M[i][j]) > best) {
                    best = fabs(M[i][j]);
                    pr = i;
                    pc = j;
                }
            }
        }
        if (!(best > tol)) {
            return CTF_E_NUMERIC; /* lambda_i + lambda_j ~ 0: Acl not Hurwitz */
        }
        if (pr != k) {
            double t;
            for (j = 0; j < n; ++j) {
                t = M[k][j];
                M[k][j] = M[pr][j];
                M[pr][j] = t;
            }
            t = r[k];
            r[k] = r[pr];
            r[pr] = t;
        }
        if (pc != k) {
            int ti;
            for (i = 0; i < n; ++i) {
                double t = M[i][k];
                M[i][k] = M[i][pc];
                M[i][pc] = t;
            }
            ti = perm[k];
            perm[k] = perm[pc];
            perm[pc] = ti;
        }
        piv = M[k][k];
        for (i = k + 1; i < n; ++i) {
            double f = M[i][k] / piv;
            M[i][k] = 0.0;
            for (j = k + 1; j < n; ++j) {
                M[i][j] -= f * M[k][j];
            }
            r[i] -= f * r[k];
        }
    }
    for (k = n - 1; k >= 0; --k) {
        double s = r[k];
        for (j = k + 1; j < n; ++j) {
            s -= M[k][j] * r[j];
        }
        r[k] = s / M[k][k];
    }
    for (k = 0; k < n; ++k) {
        y[perm[k]] = r[k];
    }
    return CTF_OK;
}

ctf_status_t ctf_lyap_solve_qt(const ctf_mat_t *S, const ctf_lyap_blocks_t *blk,
                               const ctf_mat_t *C, ctf_mat_t *Y)
{
    int bi, bj, a, c, k;
    if (S == 0 || blk == 0 || C == 0 || Y == 0 || C == (const ctf_mat_t *)Y) {
        return CTF_E_ARG;
    }
    if (blk->nblk < 1 || blk->nblk > CTF_NX) {
        return CTF_E_ARG;
    }
    for (bi = 0; bi < blk->nblk; ++bi) {
        const int i0 = blk->start[bi], p = blk->size[bi];
        if (p < 1 || p > 2 || i0 < 0 || i0 + p > CTF_NX) {
            return CTF_E_ARG;
        }
        for (bj = 0; bj < blk->nblk; ++bj) {
            const int j0 = blk->start[bj], q = blk->size[bj];
            double M[SMALL_MAX][SMALL_MAX], r[SMALL_MAX], yv[SMALL_MAX];
            ctf_status_t st;
            if (q < 1 || q > 2 || j0 < 0 || j0 + q > CTF_NX) {
                return CTF_E_ARG;
            }
            /* right-hand side: C'_IJ minus the already known blocks */
            for (a = 0; a < p; ++a) {
                for (c = 0; c < q; ++c) {
                    double s = C->m[i0 + a][j0 + c];
                    for (k = 0; k < i0; ++k) {
                        s -= S->m[k][i0 + a] * Y->m[k][j0 + c];
                    }
                    for (k = 0; k < j0; ++k) {
                        s -= Y->m[i0 + a][k] * S->m[k][j0 + c];
                    }
                    r[a * q + c] = s;
                }
            }
            /* Kronecker form of S_II^T Y_IJ + Y_IJ S_JJ: unknown (a, c) at a*q + c.
             * Equation (a, c): sum_a' S->m[i0+a'][i0+a] Y->m[a'][c] + sum_c' Y->m[a][c'] S->m[j0+c'][j0+c] */
            for (a = 0; a < SMALL_MAX; ++a) {
                for (c = 0; c < SMALL_MAX; ++c) {
                    M[a][c] = 0.0;
                }
            }
            for (a = 0; a < p; ++a) {
                for (c = 0; c < q; ++c) {
                    int row = a * q + c, t;
                    for (t = 0; t < p; ++t) {
                        M[row][t * q + c] += S->m[i0 + t][i0 + a];
                    }
                    for (t = 0; t < q; ++t) {
                        M[row][a * q + t] += S->m[j0 + t][j0 + c];
                    }
                }
            }
            st = small_solve(p * q, M, r, yv);
            if (st != CTF_OK) {
                return st;
            }
            for (a = 0; a < p; ++a) {
                for (c = 0; c < q; ++c) {
                    Y->m[i0 + a][j0 + c] = yv[a * q + c];
                }
            }
        }
    }
    if (!ctf_la_mat_finite(Y)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

ctf_status_t ctf_lyap_solve(const ctf_mat_t *S, const ctf_mat_t *Z, const ctf_mat_t *C,
                            ctf_mat_t *T, ctf_lyap_work_t *w)
{
    ctf_lyap_blocks_t blk;
    ctf_status_t st;
    if (S == 0 || Z == 0 || C == 0 || T == 0 || w == 0 ||
        C == (const ctf_mat_t *)T) {
        return CTF_E_ARG;
    }
    if (!ctf_la_mat_finite(C)) {
        return CTF_E_NUMERIC;
    }
    st = ctf_lyap_blocks(S, &blk);
    if (st != CTF_OK) {
        return st;
    }
    /* C' = Z^T C Z */
    st = ctf_la_mul_tn(Z, C, &w->tmp);
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->tmp, Z, &w->Cp);
    }
    if (st == CTF_OK) {
        st = ctf_lyap_solve_qt(S, &blk, &w->Cp, &w->Y);
    }
    /* T = Z Y Z^T */
    if (st == CTF_OK) {
        st = ctf_la_mul(Z, &w->Y, &w->tmp);
    }
    if (st == CTF_OK) {
        st = ctf_la_mul_nt(&w->tmp, Z, T);
    }
    if (st == CTF_OK && !ctf_la_mat_finite(T)) {
        st = CTF_E_NUMERIC;
    }
    return st;
}
