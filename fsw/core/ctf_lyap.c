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

/* 2 x 2 system by Cramer's rule (forward stable for n = 2); CTF_E_NUMERIC if the
 * determinant is below eps times the size of its terms (numerically singular). */
static inline ctf_status_t solve2(double M[SMALL_MAX][SMALL_MAX], const double r[SMALL_MAX],
                                  double y[SMALL_MAX])
{
    const double a = M[0][0] * M[1][1], b = M[0][1] * M[1][0];
    const double det = a - b;
    if (!(fabs(det) > DBL_EPSILON * (fabs(a) + fabs(b))) || !(fabs(det) <= DBL_MAX)) {
        return CTF_E_NUMERIC;
    }
    y[0] = (r[0] * M[1][1] - M[0][1] * r[1]) / det;
    y[1] = (M[0][0] * r[1] - M[1][0] * r[0]) / det;
    return CTF_OK;
}

/* The 2 x 2 by 2 x 2 block, A Y + Y B = R with A = S_II^T, B = S_JJ, by eliminating one
 * column of Y: with P0 = A + b00 I, P1 = A + b11 I (polynomials in A, so they commute),
 *   P0 y0 + b10 y1 = r0,  b01 y0 + P1 y1 = r1
 *   => (P0 P1 - b01 b10 I) y1 = P0 r1 - b01 r0,   P0 y0 = r0 - b10 y1,
 * two 2 x 2 solves (solve2) instead of a 4 x 4 elimination. r, yv row-major 2 x 2. */
static ctf_status_t solve22(const ctf_mat_t *S, int i0, int j0, const double r[SMALL_MAX],
                            double yv[SMALL_MAX])
{
    double P0[SMALL_MAX][SMALL_MAX], M2[SMALL_MAX][SMALL_MAX];
    double rhs[SMALL_MAX], y0[SMALL_MAX], y1[SMALL_MAX];
    const double a00 = S->m[i0][i0], a01 = S->m[i0 + 1][i0];
    const double a10 = S->m[i0][i0 + 1], a11 = S->m[i0 + 1][i0 + 1];
    const double b00 = S->m[j0][j0], b01 = S->m[j0][j0 + 1];
    const double b10 = S->m[j0 + 1][j0], b11 = S->m[j0 + 1][j0 + 1];
    const double r0[2] = { r[0], r[2] }, r1[2] = { r[1], r[3] };
    ctf_status_t st;
    P0[0][0] = a00 + b00;
    P0[0][1] = a01;
    P0[1][0] = a10;
    P0[1][1] = a11 + b00;
    /* M2 = P0 P1 - b01 b10 I with P1 = P0 + (b11 - b00) I */
    M2[0][0] = P0[0][0] * (a00 + b11) + P0[0][1] * a10 - b01 * b10;
    M2[0][1] = P0[0][0] * a01 + P0[0][1] * (a11 + b11);
    M2[1][0] = P0[1][0] * (a00 + b11) + P0[1][1] * a10;
    M2[1][1] = P0[1][0] * a01 + P0[1][1] * (a11 + b11) - b01 * b10;
    rhs[0] = P0[0][0] * r1[0] + P0[0][1] * r1[1] - b01 * r0[0];
    rhs[1] = P0[1][0] * r1[0] + P0[1][1] * r1[1] - b01 * r0[1];
    st = solve2(M2, rhs, y1);
    if (st != CTF_OK) {
        return st;
    }
    rhs[0] = r0[0] - b10 * y1[0];
    rhs[1] = r0[1] - b10 * y1[1];
    st = solve2(P0, rhs, y0);
    if (st != CTF_OK) {
        return st;
    }
    yv[0] = y0[0]; /* (a, c) at a*2 + c: column c of Y is y_c */
    yv[1] = y1[0];
    yv[2] = y0[1];
    yv[3] = y1[1];
    return CTF_OK;
}

/* Solves the p x q block equation S_II^T Y_IJ + Y_IJ S_JJ = r of the blocks at rows i0
 * (size p) and j0 (size q), r its right-hand side (row-major p x q, destroyed), into yv. */
static inline ctf_status_t block_solve(const ctf_mat_t *S, int i0, int p, int j0, int q,
                                       double r[SMALL_MAX], double yv[SMALL_MAX])
{
    double M[SMALL_MAX][SMALL_MAX];
    if (p == 1 && q == 1) { /* (s_ii + s_jj) y = r: no system to build */
        const double den = S->m[i0][i0] + S->m[j0][j0];
        if (!(fabs(den) > 0.0) || !ctf_la_isfinite(den)) {
            return CTF_E_NUMERIC;
        }
        yv[0] = r[0] / den;
        return CTF_OK;
    }
    if (p == 1 && q == 2) { /* Kronecker form: s_ii I + S_JJ^T */
        M[0][0] = S->m[i0][i0] + S->m[j0][j0];
        M[0][1] = S->m[j0 + 1][j0];
        M[1][0] = S->m[j0][j0 + 1];
        M[1][1] = S->m[i0][i0] + S->m[j0 + 1][j0 + 1];
        return solve2(M, r, yv);
    }
    if (p == 2 && q == 1) { /* S_II^T + s_jj I */
        M[0][0] = S->m[i0][i0] + S->m[j0][j0];
        M[0][1] = S->m[i0 + 1][i0];
        M[1][0] = S->m[i0][i0 + 1];
        M[1][1] = S->m[i0 + 1][i0 + 1] + S->m[j0][j0];
        return solve2(M, r, yv);
    }
    return solve22(S, i0, j0, r, yv);
}

/* CTF_E_ARG unless blk describes at most CTF_NX blocks of size 1 or 2 inside the matrix. */
static ctf_status_t check_blocks(const ctf_lyap_blocks_t *blk)
{
    int b;
    if (blk->nblk < 1 || blk->nblk > CTF_NX) {
        return CTF_E_ARG;
    }
    for (b = 0; b < blk->nblk; ++b) {
        const int i0 = blk->start[b], p = blk->size[b];
        if (p < 1 || p > 2 || i0 < 0 || i0 + p > CTF_NX) {
            return CTF_E_ARG;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_lyap_solve_qt(const ctf_mat_t *S, const ctf_lyap_blocks_t *blk, const ctf_mat_t *C,
                               ctf_mat_t *Y)
{
    int bi, bj, a, c, k;
    ctf_status_t st;
    if (S == 0 || blk == 0 || C == 0 || Y == 0 || C == (const ctf_mat_t *)Y) {
        return CTF_E_ARG;
    }
    st = check_blocks(blk);
    if (st != CTF_OK) {
        return st;
    }
    for (bi = 0; bi < blk->nblk; ++bi) {
        const int i0 = blk->start[bi], p = blk->size[bi];
        for (bj = 0; bj < blk->nblk; ++bj) {
            const int j0 = blk->start[bj], q = blk->size[bj];
            double r[SMALL_MAX] = { 0.0, 0.0, 0.0, 0.0 }, yv[SMALL_MAX];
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
            st = block_solve(S, i0, p, j0, q, r, yv);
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

void ctf_lyap_partition(const ctf_mat_t *S, ctf_lyap_blocks_t *blk)
{
    int i = 0, k = 0;
    while (i < CTF_NX) { /* bounded: i grows by 1 or 2 every pass, k by 1 */
        const int two = (i + 1 < CTF_NX && fabs(S->m[i + 1][i]) > 0.0) ? 1 : 0;
        blk->start[k] = i;
        blk->size[k] = 1 + two;
        i += 1 + two;
        ++k;
    }
    blk->nblk = k;
    for (; k < CTF_NX; ++k) {
        blk->start[k] = CTF_NX;
        blk->size[k] = 0;
    }
}

/* t[j] -= a x[j] + b y[j] (row_sub2), t[j] -= a x[j] (row_sub1) and the two-row form
 * (row_sub4) on the columns j >= from rounded down to even, 0 <= from <= 12: the caller
 * passes the row's first column that is still read, the columns before it are never read
 * again. The columns go in pairs with constant indices (one switch entry, falling through
 * the later pairs), so the compiler pairs each into one vector instruction; the rows do not
 * overlap (restrict). Every entry that is computed gets the same operations in the same
 * order as over all 12 columns. */
#define SUB2_(j) t[j] -= a * x[j] + b * y[j]
#define SUB1_(j) t[j] -= a * x[j]
#define SUB4_(j) t[j] -= (a * x[j] + b * y[j]) + (c * u[j] + d * v[j])
#define PAIRS_(OP)                                                                                 \
    switch (from >> 1) {                                                                           \
        case 0:                                                                                    \
            OP(0);                                                                                 \
            OP(1); /* fall through */                                                              \
        case 1:                                                                                    \
            OP(2);                                                                                 \
            OP(3); /* fall through */                                                              \
        case 2:                                                                                    \
            OP(4);                                                                                 \
            OP(5); /* fall through */                                                              \
        case 3:                                                                                    \
            OP(6);                                                                                 \
            OP(7); /* fall through */                                                              \
        case 4:                                                                                    \
            OP(8);                                                                                 \
            OP(9); /* fall through */                                                              \
        case 5:                                                                                    \
            OP(10);                                                                                \
            OP(11);                                                                                \
            break;                                                                                 \
        default:                                                                                   \
            break;                                                                                 \
    }
static inline void row_sub2(double *restrict t, double a, const double *restrict x, double b,
                            const double *restrict y, int from)
{
    PAIRS_(SUB2_)
}

static inline void row_sub1(double *restrict t, double a, const double *restrict x, int from)
{
    PAIRS_(SUB1_)
}

/* row_sub2 for the two rows of a 2x2 block at once (one pass over t). */
static inline void row_sub4(double *restrict t, double a, const double *restrict x, double b,
                            const double *restrict y, double c, const double *restrict u, double d,
                            const double *restrict v, int from)
{
    PAIRS_(SUB4_)
}
#undef PAIRS_
#undef SUB1_
#undef SUB2_
#undef SUB4_

/* Y_ij = Y_ji = y. */
static inline void put_sym(ctf_mat_t *Y, int i, int j, double y)
{
    Y->m[i][j] = y;
    Y->m[j][i] = y;
}

ctf_status_t ctf_lyap_solve_qt_sym(const ctf_mat_t *S, const ctf_lyap_blocks_t *blk, ctf_mat_t *CY,
                                   ctf_mat_t *T)
{
    int bi, bj, a, i, lo[CTF_NX];
    double sd[CTF_NX]; /* the diagonal of S */
    ctf_status_t st;
    if (S == 0 || blk == 0 || CY == 0 || T == 0 || T == CY) {
        return CTF_E_ARG;
    }
    st = check_blocks(blk);
    if (st != CTF_OK) {
        return st;
    }
    /* T = C; T's upper triangle becomes the right-hand side of each entry as the known
     * terms are subtracted from it (right-looking):
     *  - Y_IJ solved: for each column k of block J, rows i of block I lose Y_ik S_kj for all
     *    j (the entries of later blocks J' > J use it, the earlier ones are already read);
     *  - block row I complete (Y_Ij for all j, the columns before I mirrored): every later
     *    row i loses S_ki Y_kj + Y_ki S_kj for k in block I.
     * The row updates start at the row's first column still to be read (rounded down to
     * even: pairs of columns, vector instructions), j0 + q after Y_IJ, the row's block start
     * lo[i] after block row I; what they write before it is never read. Y_JI = Y_IJ^T is
     * written at once. */
    *T = *CY;
    for (i = 0; i < CTF_NX; ++i) {
        sd[i] = S->m[i][i];
    }
    for (bi = 0; bi < blk->nblk; ++bi) { /* lo[i]: the first column row i still reads */
        for (a = 0; a < blk->size[bi]; ++a) {
            lo[blk->start[bi] + a] = blk->start[bi];
        }
    }
    for (bi = 0; bi < blk->nblk; ++bi) {
        const int i0 = blk->start[bi], p = blk->size[bi];
        for (bj = bi; bj < blk->nblk; ++bj) {
            const int j0 = blk->start[bj], q = blk->size[bj];
            double M[SMALL_MAX][SMALL_MAX], r[SMALL_MAX], yv[SMALL_MAX];
            if (p == 1 && q == 1) { /* the common 1x1 case without the block machinery */
                const double den = sd[i0] + sd[j0];
                double y;
                if (!(fabs(den) > 0.0)) {
                    return CTF_E_NUMERIC;
                }
                y = T->m[i0][j0] / den;
                CY->m[i0][j0] = y;
                CY->m[j0][i0] = y;
                row_sub1(T->m[i0], y, S->m[j0], j0 + 1);
                continue;
            }
            r[0] = T->m[i0][j0];
            if (p == 1) { /* 1x2, Kronecker form: (s_ii I + S_JJ^T) y = r */
                M[0][0] = S->m[i0][i0] + S->m[j0][j0];
                M[0][1] = S->m[j0 + 1][j0];
                M[1][0] = S->m[j0][j0 + 1];
                M[1][1] = S->m[i0][i0] + S->m[j0 + 1][j0 + 1];
                r[1] = T->m[i0][j0 + 1];
                st = solve2(M, r, yv);
                if (st != CTF_OK) {
                    return st;
                }
                put_sym(CY, i0, j0, yv[0]);
                put_sym(CY, i0, j0 + 1, yv[1]);
                row_sub2(T->m[i0], yv[0], S->m[j0], yv[1], S->m[j0 + 1], j0 + 2);
            } else if (q == 1) { /* 2x1: (S_II^T + s_jj I) y = r */
                M[0][0] = S->m[i0][i0] + S->m[j0][j0];
                M[0][1] = S->m[i0 + 1][i0];
                M[1][0] = S->m[i0][i0 + 1];
                M[1][1] = S->m[i0 + 1][i0 + 1] + S->m[j0][j0];
                r[1] = T->m[i0 + 1][j0];
                st = solve2(M, r, yv);
                if (st != CTF_OK) {
                    return st;
                }
                put_sym(CY, i0, j0, yv[0]);
                put_sym(CY, i0 + 1, j0, yv[1]);
                row_sub1(T->m[i0], yv[0], S->m[j0], j0 + 1);
                row_sub1(T->m[i0 + 1], yv[1], S->m[j0], j0 + 1);
            } else { /* 2x2 by 2x2 (row-major r, yv) */
                r[1] = T->m[i0][j0 + 1];
                r[2] = T->m[i0 + 1][j0];
                r[3] = T->m[i0 + 1][j0 + 1];
                st = solve22(S, i0, j0, r, yv);
                if (st != CTF_OK) {
                    return st;
                }
                put_sym(CY, i0, j0, yv[0]);
                put_sym(CY, i0, j0 + 1, yv[1]);
                put_sym(CY, i0 + 1, j0, yv[2]);
                put_sym(CY, i0 + 1, j0 + 1, yv[3]);
                row_sub2(T->m[i0], yv[0], S->m[j0], yv[1], S->m[j0 + 1], j0 + 2);
                row_sub2(T->m[i0 + 1], yv[2], S->m[j0], yv[3], S->m[j0 + 1], j0 + 2);
            }
        }
        if (p == 1) { /* the later rows: S_ki Y_kj + Y_ki S_kj */
            const double *y0 = CY->m[i0], *s0 = S->m[i0];
            for (i = i0 + 1; i < CTF_NX; ++i) {
                row_sub2(T->m[i], s0[i], y0, y0[i], s0, lo[i]);
            }
        } else {
            const double *y0 = CY->m[i0], *s0 = S->m[i0], *y1 = CY->m[i0 + 1], *s1 = S->m[i0 + 1];
            for (i = i0 + 2; i < CTF_NX; ++i) {
                row_sub4(T->m[i], s0[i], y0, y0[i], s0, s1[i], y1, y1[i], s1, lo[i]);
            }
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_lyap_solve(const ctf_mat_t *S, const ctf_mat_t *Z, const ctf_mat_t *C,
                            ctf_mat_t *T, ctf_lyap_work_t *w)
{
    ctf_lyap_blocks_t blk;
    ctf_status_t st;
    if (S == 0 || Z == 0 || C == 0 || T == 0 || w == 0 || C == (const ctf_mat_t *)T) {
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
