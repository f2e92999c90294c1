/*
 * ctf_thetad.h - the indirect robust theta-D controller (docs/control.md §4; paper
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
    double D[CTF_NX];       /* state scaling D = diag(Q)^-1/2 (1 where Q_ii <= 0); derived from
                             * the table's Q (ctf_thetad_scaling), not stored */
} ctf_thetad_config_t;

/* Rows of F(X) - A0 that may be non-zero: 6..11 (rows 0..5 of every SDC factorization
 * are the kinematics x' = x', constant; checked at every step). */
#define CTF_THETAD_AD_ROW0 6
#define CTF_THETAD_AD_ROWS (CTF_NX - CTF_THETAD_AD_ROW0)

/* Scratch and last intermediate results of one step, in the Schur coordinates of Acl
 * (D^-1 Acl D = Z S Z^T; a matrix M there is Z^T M Z), and the table's constants of the step
 * (prep, WT, g0: ctf_thetad_prepare). 6184 bytes (the dense reference's,
 * ctf_tref_work_t in tests/oracle/ctf_oracle_thetad.h, is about three times that), below the
 * table validation's scratch it shares memory with (ctf_fsw.h): the fast path needs no
 * 12 x 18 matrix, no second Lyapunov workspace and no copy of S^T (docs/performance.md). */
typedef struct {
    /* F(X), the design matrix (its ONE call site is in ctf_thetad.c); after (F - A0) Z is
     * formed, the product R of the second-order right-hand side, then Z^T C2 Z, solved in
     * place into Y2 = Z^T T2 Z (ctf_lyap_solve_qt_sym) */
    ctf_mat_t FY2;
    ctf_mat_t Y1; /* the product R of Z^T C1 Z, then Z^T C1 Z, solved in place: Z^T T1 Z */
    /* Z Y1 = T1 Z; before it is formed, the step's scratch (D^-1 Ad D, D T0 D, the first
     * solve's running right-hand sides), and after rhs2 the second solve's */
    ctf_mat_t V;
    /* rows 6..11: (F(X) - A0) Z, then E1 = (Ad Z)6 - 1/2 diag(g1) W^T (rhs1), then the rows
     * 6..11 of E (rhs2); rows 0..5: the rows 0..5 of E (ctf_thetad.c) */
    ctf_mat_t E;
    /* the table's constants of the step, formed by ctf_thetad_prepare for the config *prep:
     * W^T (rows 6..11 of (D T0 D) Z) and, below, g0 */
    const ctf_thetad_config_t *prep;
    double WT[CTF_THETAD_AD_ROWS][CTF_NX];
    double bdiag[CTF_NU];          /* diagonal of B(X) (rows 6..11) */
    double g1[CTF_NU];             /* D^-1 G1 D^-1 = diag(0, g1) (rows 6..11) */
    double g2[CTF_NU];             /* D^-1 G2 D^-1 = diag(0, g2) */
    double g0[CTF_NX];             /* diagonal of D^-1 G0 D^-1 (ctf_thetad_prepare) */
    double sv[CTF_NX], sa[CTF_NX]; /* S v and |S| v of the probe v */
    double zeta[2];
    double e[CTF_NX];   /* X - Xr */
    double ez[CTF_NX];  /* Z^T D^-1 e */
    double Pe[CTF_NX];  /* P e, P = T0 + T1 + T2 */
    double M[CTF_NM];   /* [U; v] */
    double cv[CTF_NX];  /* C v of the probe residual (before the in-place solve) */
    double lyap_res[2]; /* relative residuals of the two solves along the probe v */
} ctf_thetad_work_t;
CTF_STATIC_ASSERT(sizeof(ctf_thetad_work_t) == 6184u, thetad_work_bytes);

/* D = diag(Q)^-1/2 (1 where Q_ii <= 0): the state scaling in which the online Lyapunov
 * equations are solved. Acl^T T + T Acl = C is the same equation as
 * At^T Tt + Tt At = Ct with At = D^-1 Acl D, Ct = D C D, T = D^-1 Tt D^-1; with weights over
 * many decades (Bryson's rule, docs/control.md §8) the Schur form of Acl itself reproduces
 * Acl only to rounding of its largest entries, and the entries of T1, T2 that the small
 * controls see lose up to 6 digits; in the scaled state every entry keeps its own accuracy. */
ctf_status_t ctf_thetad_scaling(const double Q[CTF_NX], double D[CTF_NX]);

/* Forms the step's constants of the config cfg in w: W^T = rows 6..11 of (D T0 D) Z and the
 * diagonal of D^-1 G0 D^-1 (T0, Z, D, G0 of the table: 864 multiply-adds that every step
 * would otherwise repeat), and records cfg in w->prep. ctf_fsw_init calls it after the
 * table is loaded (the load's scratch shares memory with w); ctf_thetad_step calls it when
 * w->prep is not cfg. A caller that changes T0, Z, D or G0 of a config in place calls it
 * again. CTF_E_ARG for a NULL pointer. */
ctf_status_t ctf_thetad_prepare(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w);

/* One controller evaluation: U (CTF_NU, non-dimensional, feedback only) at time tau >= 0
 * and state X. Errors: CTF_E_INPUT_NONFINITE / CTF_E_INPUT_DOMAIN for a rejected input
 * (ctf_sdc_check_state, tau non-finite or < 0), CTF_E_UNSUPPORTED for a design other than
 * THETA_D or LQR (or a design model whose rows 0..5 of F(X) - A0 are not zero),
 * CTF_E_NUMERIC if any intermediate (Y1, Y2, P e, U) is not finite. On error U is set to
 * zero.
 *
 * The computation (equal to the dense formulas of this header's top to rounding; the
 * dense reference is tests/oracle/ctf_oracle_thetad.c, compared by test_fsw_fastpath.c):
 * with Ad = F(X) - A0 zero in rows 0..5 and Bd = Bm(X) - Bm0 non-zero only on B's
 * diagonal (ctf_thetad_check_structure), G0, G1, G2 are diagonal and
 *   Z^T C1 Z = zeta1 (-(K + K^T) + sum_k g1_k w_k w_k^T),  K = W6 (Ad Z)6, W = Z^T T0,
 *   Z^T C2 Z = zeta2 (-(Y1 Adz + Adz^T Y1) + V^T G0 V + sum_k g1_k (Y1 z_k w_k^T + w_k z_k^T Y1)
 *              + sum_k g2_k w_k w_k^T),   Adz = Z^T Ad Z, V = Z Y1, w_k = W e_k, z_k = Z^T e_k,
 * two symmetric quasi-triangular solves S^T Y + Y S = Z^T C Z, and
 *   P e = T0 e + Z (Y1 + Y2) Z^T e   (T1, T2, P are never formed). */
ctf_status_t ctf_thetad_step(const ctf_thetad_config_t *cfg, ctf_thetad_work_t *w, double tau,
                             const double X[CTF_NX], double U[CTF_NU]);

/* The residual check of an online Lyapunov solve, O(n^2): cv = C v for the fixed probe vector
 * v (v_i = 1 + i/10) before the solve; after it, the relative residual of S^T Y + Y S = C
 * along v, max_i |((S^T Y + Y S - C) v)_i| / (|S|^T |Y| v + |Y| |S| v + |C v|)_i (each entry
 * against the size of the terms it sums, so an error in a small entry shows; rounding keeps
 * it near n eps; NaN if Y is not finite).
 * The step stores both in ctf_thetad_work_t.lyap_res (checked by ctf_mode_residual). */
void ctf_thetad_probe_rhs(const ctf_mat_t *C, double cv[CTF_NX]);
double ctf_thetad_probe_residual(const ctf_mat_t *S, const ctf_mat_t *Y, const double cv[CTF_NX]);

/* The structure the fast path relies on, checked once on a table (ctf_table_validate):
 * Bm0 has exactly the pattern of Bm(X) (non-zeros only on B's diagonal, rows 6..11, and
 * the identity block I - B B^+ = diag(I6, 0) exactly 1) and G0 is exactly diagonal.
 * CTF_E_TABLE_MODEL otherwise. */
ctf_status_t ctf_thetad_check_structure(const ctf_thetad_config_t *cfg);

/* T1, T2 and P = T0 + T1 + T2 of the last successful step, in the original coordinates
 * (diagnostics and tests; not used by the flight step). */
typedef struct {
    ctf_mat_t T1, T2, P;
} ctf_thetad_diag_t;
ctf_status_t ctf_thetad_diag(const ctf_thetad_config_t *cfg, const ctf_thetad_work_t *w,
                             ctf_thetad_diag_t *d);

#endif /* CTF_THETAD_H */
