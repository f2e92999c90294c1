/*
 * ctf_oracle_thetad.h - the dense theta-D step written independently of the flight code
 * (test support): the reference the structure-exploiting flight step is compared with
 * (tests/unit/test_fsw_fastpath.c, docs/control.md §13).
 *
 * It calls no function of the product (tests/py/test_gates.py checks its objects with nm):
 * from fsw/core it takes the types and the sizes only (ctf_thetad_config_t, ctf_mat_t,
 * ctf_dims.h, ctf_status.h) and reads the parameter table's data (A0, Bm0, G0, T0, Acl, R^-1,
 * Xr, k, c, the model constants). Everything else is its own code, written from the docs:
 *  - the state check of docs/control.md §6.1;
 *  - F(X) of docs/control.md §3 (sdc "moon") or F_e(X) by the path-wise divided differences
 *    of docs/design.md §3 (sdc "target") of the accelerations of docs/model.md §3;
 *  - B(X) and Bm(X) = [B, I - B B^+] of docs/control.md §1;
 *  - the dense right-hand sides of the theta-D series (docs/control.md §4) by full 12 x 12 and
 *    12 x 18 products;
 *  - the two Lyapunov equations Acl^T T + T Acl = C solved by LAPACKE: the table's Acl
 *    scaled, Ab = E^-1 Acl E with E = diag(Q)^-1/2 (docs/control.md §5.2), its own real
 *    Schur form Ab = Zs Ss Zs^T by dgees (not the table's Z, S), the quasi-triangular solve
 *    Ss^T Y + Y Ss = Zs^T (E C E) Zs by dtrsyl (Bartels-Stewart), T = E^-1 Zs Y Zs^T E^-1;
 *  - P = T0 + T1 + T2, M = -R^-1 Bm(X)^T P e, U = M[0..5].
 */
#ifndef CTF_ORACLE_THETAD_H
#define CTF_ORACLE_THETAD_H

#include "ctf_thetad.h"

/* Scratch and intermediate results of one dense step (row-major 12 x 12 / 12 x 18). */
typedef struct {
    ctf_mat_t F;   /* F(X) or F_e(X) */
    ctf_matw_t Bm; /* Bm(X) */
    ctf_mat_t Ad;  /* F(X) - A0 */
    ctf_matw_t Bd; /* Bm(X) - Bm0 */
    ctf_mat_t G1, G2;
    ctf_mat_t C1, C2; /* the two Lyapunov right-hand sides (with zeta) */
    ctf_mat_t T1, T2;
    ctf_mat_t P;      /* T0 + T1 + T2 (symmetrised) */
    ctf_mat_t t1, t2; /* temporaries */
    ctf_mat_t Zs, Ss; /* real Schur form of the scaled closed loop (dgees) */
    double E[CTF_NX]; /* the scaling diag(Q)^-1/2 */
    double zeta[2];
    double e[CTF_NX];  /* X - Xr */
    double Pe[CTF_NX]; /* P e */
    double M[CTF_NM];  /* [U; v] */
} ctf_tref_work_t;

/* The same contract as ctf_thetad_step (statuses, U = 0 on error), with the table's diagonal
 * state weight Q (the scaling of the Lyapunov solves); a closed loop Acl with an eigenvalue of
 * non-negative real part, or a failed LAPACK call, is CTF_E_NUMERIC. */
ctf_status_t ctf_tref_thetad_step(const ctf_thetad_config_t *cfg, const double Q[CTF_NX],
                                  ctf_tref_work_t *w, double tau, const double X[CTF_NX],
                                  double U[CTF_NU]);

#endif /* CTF_ORACLE_THETAD_H */
