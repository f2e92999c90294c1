/*
 * ctf_lyap.h - Lyapunov solver for the online theta-D equations (docs/control.md §4-§5,
 * paper Eqs. B.9-B.12): real quasi-triangular Bartels-Stewart.
 *
 * Given the real Schur form Acl = Z S Z^T (Z orthogonal, S quasi-upper-triangular with
 * 1x1 and 2x2 diagonal blocks, as LAPACK dgees returns it; both precomputed by the ground
 * tool), solve
 *
 *     Acl^T T + T Acl = C                      (C any 12 x 12, not only symmetric)
 *
 * as C' = Z^T C Z, S^T Y + Y S = C', T = Z Y Z^T. (Substituting Acl = Z S Z^T and
 * Y = Z^T T Z gives Z (S^T Y + Y S) Z^T = C.)
 *
 * The quasi-triangular equation is solved block by block: with S^T block-lower and S
 * block-upper triangular, block (I, J) of S^T Y + Y S = C' reads
 *     S_II^T Y_IJ + Y_IJ S_JJ = C'_IJ - sum_{K<I} S_KI^T Y_KJ - sum_{K<J} Y_IK S_KJ,
 * so the blocks are found in increasing I, then increasing J; each is a 1x1 .. 4x4 linear
 * system (Kronecker form): 1x1 by a division, 2x2 by Cramer's rule (forward stable for
 * n = 2), 4x4 (two 2x2 blocks) by eliminating one column of Y_IJ, which leaves two 2x2
 * systems (ctf_lyap.c, solve22). It is
 * non-singular when lambda_i + lambda_j != 0 for all eigenvalue pairs, true for a Hurwitz
 * Acl (every sum has a negative real part).
 *
 * The block structure is read from S: S[i+1][i] != 0 starts a 2x2 block. Layout:
 * ctf_dims.h. No heap, no I/O, bounded loops (at most CTF_NX blocks).
 */
#ifndef CTF_LYAP_H
#define CTF_LYAP_H

#include "ctf_dims.h"
#include "ctf_linalg.h"
#include "ctf_status.h"

/* Block structure of a quasi-triangular S. */
typedef struct {
    int nblk;          /* number of diagonal blocks */
    int start[CTF_NX]; /* first row of block k */
    int size[CTF_NX];  /* 1 or 2 */
} ctf_lyap_blocks_t;

/* Scratch of one solve (the caller owns it; no state is kept between calls). */
typedef struct {
    ctf_mat_t tmp;
    ctf_mat_t Cp; /* C' = Z^T C Z */
    ctf_mat_t Y;
} ctf_lyap_work_t;

/* Reads the block structure of S and checks that S is quasi-upper-triangular in the
 * form dgees returns: S[i][j] = 0 exactly for i > j + 1, no two consecutive non-zero
 * subdiagonal entries, finite entries. CTF_E_TABLE_SCHUR otherwise. */
ctf_status_t ctf_lyap_blocks(const ctf_mat_t *S, ctf_lyap_blocks_t *blk);

/* Solves S^T Y + Y S = C (S quasi-upper-triangular). CTF_E_NUMERIC if a block system is
 * (numerically) singular or the result is not finite. Y must not alias C. */
ctf_status_t ctf_lyap_solve_qt(const ctf_mat_t *S, const ctf_lyap_blocks_t *blk, const ctf_mat_t *C,
                               ctf_mat_t *Y);

/* The block structure of an S already checked by ctf_lyap_blocks, read from its
 * subdiagonal only (the step's per-call partition; about a sixth of ctf_lyap_blocks'
 * cost): S[i+1][i] != 0 starts a 2x2 block unless row i is the second row of one. Always a
 * valid partition of 0..11 into blocks of 1 or 2, whatever S holds (so a change of S after
 * its check cannot make the solver index outside the matrix; the probe residual of the
 * theta-D step, which reads all of S, shows what it does to the solution). */
void ctf_lyap_partition(const ctf_mat_t *S, ctf_lyap_blocks_t *blk);

/* Solves S^T Y + Y S = C for a SYMMETRIC C in place (CY holds C on entry, Y on return):
 * only the upper triangle of C is read, only the blocks on and above the block diagonal
 * are solved and Y_JI = Y_IJ^T is copied (the solution of a symmetric right-hand side is
 * symmetric: it is unique, and its transpose solves the same equation). T is scratch (the
 * running right-hand sides; must not be CY). The theta-D fast path's solver (ctf_thetad.c).
 * CTF_E_NUMERIC if a block system is (numerically) singular. Unlike ctf_lyap_solve_qt the
 * result is not checked for finiteness here: its one caller, the theta-D step, checks it
 * through P e and the probe residuals (a non-finite Y makes both non-finite). */
ctf_status_t ctf_lyap_solve_qt_sym(const ctf_mat_t *S, const ctf_lyap_blocks_t *blk, ctf_mat_t *CY,
                                   ctf_mat_t *T);

/* Solves Acl^T T + T Acl = C from the Schur factors (Z, S) of Acl. T must not alias C. */
ctf_status_t ctf_lyap_solve(const ctf_mat_t *S, const ctf_mat_t *Z, const ctf_mat_t *C,
                            ctf_mat_t *T, ctf_lyap_work_t *w);

#endif /* CTF_LYAP_H */
