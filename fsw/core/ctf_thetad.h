/*
 * ctf_thetad.h - the indirect robust theta-D controller (CONTROL.md Sec. 4; paper
 * Sec. 3.2-3.3, Eqs. 53-54 and Appendix B, Eqs. B.9-B.12).
 *
 * Constant part (ground tool, at the maneuver's initial state X0):
 *     A0 = F(X0), Bm0 = Bm(X0), G0 = Bm0 R^-1 Bm0^T,      (F: the design matrix of the
 *                                                          chosen SDC, ctf_sdc_design)
 *     T0 A0 + A0^T T0 - T0 G0 T0 + Q = 0,   Acl = A0 - G0 T0 = Z S Z^T.
 * Online, every step, at the measured X and time tau since the maneuver start:
 *     Ad = F(X) - A0,  Bd = Bm(X) - Bm0,
 *     G1 = Bm0 R^-1 Bd^T + Bd R^-1 Bm0^T,  G2 = Bd R^-1 Bd^T,
 *     Acl^T T1 + T1 Acl = zeta1 (-T0 Ad - Ad^T T0 + T0 G1 T0)
 *     Acl^T T2 + T2 Acl = zeta2 (-T1 Ad - Ad^T T1 + T1 G0 T1 + T1 G1 T0 + T0 G1 T1 + T0 G2 T0)
 *     zeta_i = 1 - k_i exp(-c_i tau)    (the D_i of Eqs. B.9-B.12)
 *     P = T0 + T1 + T2,  M = -R^-1 Bm(X)^T P (X - Xr),  U = M[0..5].
 * (T1 and T2 are the first- and second-order terms of the expansion of the SDRE solution
 * P(X) in the perturbation (Ad, Bd); with zeta = 1 the error P - P_SDRE is O(|X - X0|^3).)
 * Design LQR uses P = T0 (the theta-D law's own constant part).
 *
 * Layout: ctf_dims.h. The step is a pure function of (config, scratch, tau, X): the work
 * struct holds no state between steps, only scratch and the last intermediate results
 * (for diagnostics and tests).
 */
#ifndef CTF_THETAD_H
#define CTF_THETAD_H

#include <stdint.h>

#include "ctf_dims.h"
#include "ctf_linalg.h"
#include "ctf_lyap.h"
#include "ctf_sdc.h"
#include "ctf_status.h"

/* Controller structure (numeric values match the scenario's ctf_design_t). */
#define CTF_FSW_DESIGN_THETA_D 0u /* T0 + T1 + T2 (paper) */
#define CTF_FSW_DESIGN_LQR 1u     /* T0 only */
#define CTF_FSW_DESIGN_SDRE 2u    /* host-only baseline: not flown by the core */

/* Everything the controller needs; part of the parameter table (ctf_table.h). */
typedef struct {
    ctf_sdc_params_t model; /* design-model constants (nu, l, b) */
    uint32_t design;        /* CTF_FSW_DESIGN_THETA_D or CTF_FSW_DESIGN_LQR */
    uint32_t sdc;           /* CTF_FSW_SDC_MOON (F(X)) or CTF_FSW_SDC_TARGET (F_e(X) about Xr) */
    double k[2], c[2];      /* zeta_i = 1 - k_i exp(-c_i tau) */
    double Rinv[CTF_NM];    /* diagonal of R^-1: 1/R_u[i] for U, 1/rho^2 for v */
    double Xr[CTF_NX];      /* target state */
    ctf_mat_t A0;           /* F(X0) */
    ctf_matw_t Bm0;         /* Bm(X0) */
    ctf_mat_t G0;           /* Bm0 R^-1 Bm0^T */
    ctf_mat_t T0;           /* stabilising solution of the algebraic Riccati equation */
    ctf_mat_t Acl;          /* A0 - G0 T0 (Hurwitz) */
    ctf_mat_t Z;            /* orthogonal Schur vectors: D^-1 Acl D = Z S Z^T */
    ctf_mat_t S;            /* quasi-upper-triangular real Schur form of D^-1 Acl D */
    double D[CTF_NX];       /* state scaling D = diag(Q)^-1/2 (1 where Q_ii = 0); derived from
                             * the table's Q (ctf_thetad_scaling), not stored */
} ctf_thetad_config_t;

/* Scratch and last intermediate results of one step. */
typedef struct {
    ctf_mat_t F;   /* F(X) or F_e(X) (ctf_sdc_design) */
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
} ctf_thetad_work_t;

/* D = diag(Q)^-1/2 (1 where Q_ii <= 0): the state scaling in which the online Lyapunov
 * equations are solved. Acl^T T + T Acl = C is the same equation as
 * At^T Tt + Tt At = Ct with At = D^-1 Acl D, Ct = D C D, T = D^-1 Tt D^-1; with weights over
 * many decades (Bryson's rule, CONTROL.md Sec. 8) the Schur form of Acl itself reproduces
 * Acl only to rounding of its largest entries, and the entries of T1, T2 that the small
 * controls see lose up to 6 digits; in the scaled state every entry keeps its own accuracy. */
ctf_status_t ctf_thetad_scaling(const double Q[CTF_NX], double D[CTF_NX]);

/* One controller evaluation: U (CTF_NU, non-dimensional, feedback only) at time tau >= 0
 * and state X. Errors: CTF_E_INPUT_NONFINITE / CTF_E_INPUT_DOMAIN for a rejected input
 * (ctf_sdc_check_state, tau non-finite or < 0), CTF_E_UNSUPPORTED for a design other than
 * THETA_D or LQR, CTF_E_NUMERIC if any intermediate (P, U) is not finite. On error U is
 * set to zero. */
ctf_status_t ctf_thetad_step(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, double tau,
                             const double X[CTF_NX], double U[CTF_NU]);

#endif /* CTF_THETAD_H */
