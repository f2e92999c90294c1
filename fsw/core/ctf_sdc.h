/*
 * ctf_sdc.h - the design model: state-dependent coefficient (SDC) form of the plant
 * (docs/control.md §1 and §3; paper Eqs. 33-34, 53 and Appendix A as corrected in docs/model.md
 * §8):
 *
 *     X' = f(X) + B(X) U + d,   f(X) = F(X) X,   Bm(X) = [ B(X), I12 - B(X) B^+(X) ].
 *
 * F is the factorization "from the Moon" (CTF_FSW_SDC_MOON): F(X) X equals the right-hand side
 * of docs/model.md §3 without U and d, to rounding, wherever x != 0, eps != 0, cos beta != 0.
 * Layout: ctf_dims.h. Pure functions of (params, X); no state, no I/O.
 */
#ifndef CTF_SDC_H
#define CTF_SDC_H

#include <stdint.h>

#include "ctf_dims.h"
#include "ctf_linalg.h"
#include "ctf_status.h"

/* Domain margins of the design model (input validation, docs/control.md §3):
 * F has 1/x, 1/eps, tan beta; B has 1/(eps^2 cos^2 beta); r1 = 0 is the Earth's centre. */
#define CTF_SDC_COSB_MIN 1e-6 /* |cos beta| below this is rejected */
#define CTF_SDC_X_MIN 1e-9    /* |x| below this (0.4 m from the Moon's centre) is rejected */
#define CTF_SDC_R1_MIN 1e-9   /* r1 below this is rejected */
/* |beta| below this uses the series of sin(beta)/beta in F[10][4] (no 0/0). */
#define CTF_SDC_SINC_SERIES 1e-4

/* SDC variants (numeric values match the scenario's ctf_sdc_t). */
#define CTF_FSW_SDC_MOON 0u   /* Appendix A: f(X) = F(X) X */
#define CTF_FSW_SDC_TARGET 1u /* error dynamics about the target: f(X) - f(Xr) = F_e(X) e */

/* F_e's divided-difference step (ctf_sdc_Fe): a column j whose offset |X_j - Xr_j| is at most
 * h_j = CTF_SDC_FE_HREL * s_j is a central difference of step h_j instead, with the state
 * scales s_j = CTF_SDC_FE_SPOS for x, y, z and their rates, CTF_SDC_FE_SANG for the angles
 * and their rates, and Xr's eps for eps and eps'. The step balances rounding (eps_mach |a| / h,
 * 2e-10 of the largest term for h = 1e-6 in position) against truncation (h^2 |a"'|/24, of
 * the same order); a is linear in eps and in the position rates and quadratic in the angle
 * rates, where the central difference is exact. */
#define CTF_SDC_FE_HREL 1e-2
#define CTF_SDC_FE_SPOS 1e-4 /* h = 1e-6: 389 m, 1 mm/s */
#define CTF_SDC_FE_SANG 1e-2 /* h = 1e-4 rad, 2.7e-10 rad/s */

/* Constants of the design model (SI, l in metres). */
typedef struct {
    double nu; /* M2 / (M1 + M2) */
    double l;  /* Earth-Moon distance [m] */
    double b;  /* mass factor m1 m2 / m^2 */
} ctf_sdc_params_t;

/* CTF_OK if X is inside the domain; CTF_E_INPUT_NONFINITE if an entry of X is NaN/Inf;
 * CTF_E_INPUT_DOMAIN if eps <= 0, |cos beta| < CTF_SDC_COSB_MIN, |x| < CTF_SDC_X_MIN or
 * r1 < CTF_SDC_R1_MIN; CTF_E_ARG for NULL. */
ctf_status_t ctf_sdc_check_state(const double X[CTF_NX]);

/* F(X), docs/control.md §3 (12 x 12). Domain errors as ctf_sdc_check_state; CTF_E_NUMERIC
 * if an entry overflows. */
ctf_status_t ctf_sdc_F(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_mat_t *F);

/* The non-zero diagonal of B (rows 6..11, column i = row 6+i):
 * (1, 1, 1, 1/(eps^2 l^2 cos^2 beta), 1/(eps^2 l^2), 1). */
ctf_status_t ctf_sdc_Bdiag(const ctf_sdc_params_t *p, const double X[CTF_NX], double d[CTF_NU]);

/* Bm(X) = [B, I - B B^+] (12 x 18). I - B B^+ = diag(I6, 0): B has full column rank with
 * its range = rows 6..11, whatever the diagonal. */
ctf_status_t ctf_sdc_Bm(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_matw_t *Bm);

/* f(X) = F(X) X. */
ctf_status_t ctf_sdc_f(const ctf_sdc_params_t *p, const double X[CTF_NX], double f[CTF_NX]);

/* The accelerations a(X) = f(X)[6..11] written directly from docs/model.md §3 (Eqs. 18-23
 * without U and d); no F(X). Domain errors as ctf_sdc_check_state. */
ctf_status_t ctf_sdc_accel(const ctf_sdc_params_t *p, const double X[CTF_NX], double a[CTF_NU]);

/* F_e(X) for the error dynamics about the target Xr (docs/control.md §8, sdc "target"):
 *
 *     f(X) - f(Xr) = F_e(X) (X - Xr)        exactly (to rounding) by construction.
 *
 * Rows 0..5: F_e[i][i+6] = 1 (f's rows 0..5 are the rates). Rows 6..11, column j: the divided
 * difference of a() along the path that changes one component at a time, in the order 0..11:
 * with Z_0 = Xr and Z_{j+1} = Z_j with component j set to X_j,
 *
 *     F_e[6..11][j] = (a(Z_{j+1}) - a(Z_j)) / (X_j - Xr_j),
 *
 * so that the columns telescope to a(X) - a(Xr). If |X_j - Xr_j| <= h_j (CTF_SDC_FE_HREL) the
 * column is the central difference of step h_j at the midpoint of Z_j and Z_{j+1} (the same
 * limit, without 0/0). At X = Xr, F_e is the Jacobian of f there (the linearization about the
 * target). The order puts the rates last, so eps'/eps never appears as a coefficient: the
 * products like (eps'/eps)(1 + alpha') land in the eps' column as (1 + alpha')/eps. Both X
 * and Xr must be inside the domain (ctf_sdc_check_state); CTF_E_NUMERIC if an entry is not
 * finite. */
ctf_status_t ctf_sdc_Fe(const ctf_sdc_params_t *p, const double X[CTF_NX], const double Xr[CTF_NX],
                        ctf_mat_t *F);

/* The design matrix of the chosen factorization: F(X) for CTF_FSW_SDC_MOON, F_e(X) about Xr
 * for CTF_FSW_SDC_TARGET; CTF_E_UNSUPPORTED for another value. */
ctf_status_t ctf_sdc_design(const ctf_sdc_params_t *p, uint32_t sdc, const double X[CTF_NX],
                            const double Xr[CTF_NX], ctf_mat_t *F);

/* ctf_sdc_design and ctf_sdc_Bdiag for an X that has passed ctf_sdc_check_state and, for
 * F_e, a target Xr inside the domain (the table's, checked at load): the same results
 * without checking them again (the theta-D step checks its state once, ctf_thetad.c).
 * CTF_E_ARG for NULL or invalid p; CTF_E_NUMERIC for a non-finite result as the checked
 * functions. */
ctf_status_t ctf_sdc_design_checked(const ctf_sdc_params_t *p, uint32_t sdc, const double X[CTF_NX],
                                    const double Xr[CTF_NX], ctf_mat_t *F);
ctf_status_t ctf_sdc_Bdiag_checked(const ctf_sdc_params_t *p, const double X[CTF_NX],
                                   double d[CTF_NU]);

/* Equilibrium feed-forward U_ff = -B^+(X) f(X) (docs/control.md §7); B^+ = (B^T B)^-1 B^T is
 * the diagonal inverse on rows 6..11: U_ff[i] = -f[6+i] / d[i]. */
ctf_status_t ctf_sdc_feedforward(const ctf_sdc_params_t *p, const double X[CTF_NX],
                                 double Uff[CTF_NU]);

#endif /* CTF_SDC_H */
