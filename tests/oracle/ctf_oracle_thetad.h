/*
 * ctf_oracle_thetad.h - the straightforward dense theta-D step (test support): the dense
 * formulas of fsw/core/ctf_thetad.h without the structure-exploiting fast path, the
 * reference the fast path is compared with (test_fsw_fastpath.c).
 * Dense 12 x 12 products (ctf_linalg), G1 and G2 by full Bm products, two Lyapunov solves
 * by ctf_lyap_solve (Z^T C Z, quasi-triangular solve, Z Y Z^T), P = T0 + T1 + T2
 * symmetrised, U = -R^-1 Bm(X)^T P e. The equations: fsw/core/ctf_thetad.h.
 */
#ifndef CTF_ORACLE_THETAD_H
#define CTF_ORACLE_THETAD_H

#include "ctf_thetad.h"

/* Scratch and intermediate results of one dense step. */
typedef struct {
    ctf_mat_t F;   /* F(X) */
    ctf_matw_t Bm; /* Bm(X) */
    ctf_mat_t Ad;  /* F(X) - A0 */
    ctf_matw_t Bd; /* Bm(X) - Bm0 */
    ctf_mat_t G1, G2;
    ctf_mat_t C1, C2; /* the two Lyapunov right-hand sides (with zeta) */
    ctf_mat_t T1, T2;
    ctf_mat_t P;      /* T0 + T1 + T2 (symmetrised) */
    ctf_mat_t t1, t2; /* temporaries */
    double zeta[2];
    double e[CTF_NX];  /* X - Xr */
    double Pe[CTF_NX]; /* P e */
    double M[CTF_NM];  /* [U; v] */
    ctf_lyap_work_t lyap;
} ctf_tref_work_t;
CTF_STATIC_ASSERT(sizeof(ctf_tref_work_t) == 19936u, tref_work_bytes); /* as ctf_thetad.h states */

/* The same contract as ctf_thetad_step. */
ctf_status_t ctf_tref_thetad_step(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w, double tau,
                                  const double X[CTF_NX], double U[CTF_NU]);

#endif /* CTF_ORACLE_THETAD_H */
