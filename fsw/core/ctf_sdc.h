/*
 * ctf_sdc.h - the design model: state-dependent coefficient (SDC) form of the plant
 * (CONTROL.md Sec. 1 and 3; paper Eqs. 33-34, 53 and Appendix A as corrected in MODEL.md
 * Sec. 8):
 *
 *     X' = f(X) + B(X) U + d,   f(X) = F(X) X,   Bm(X) = [ B(X), I12 - B(X) B^+(X) ].
 *
 * F is the factorization "from the Moon" (CTF_FSW_SDC_MOON): F(X) X equals the right-hand side
 * of MODEL.md Sec. 3 without U and d, to rounding, wherever x != 0, eps != 0, cos beta != 0.
 * Layout: ctf_dims.h. Pure functions of (params, X); no state, no I/O.
 */
#ifndef CTF_SDC_H
#define CTF_SDC_H

#include "ctf_dims.h"
#include "ctf_linalg.h"
#include "ctf_status.h"

/* Domain margins of the design model (input validation, CONTROL.md Sec. 3):
 * F has 1/x, 1/eps, tan beta; B has 1/(eps^2 cos^2 beta); r1 = 0 is the Earth's centre. */
#define CTF_SDC_COSB_MIN 1e-6 /* |cos beta| below this is rejected */
#define CTF_SDC_X_MIN 1e-9    /* |x| below this (0.4 m from the Moon's centre) is rejected */
#define CTF_SDC_R1_MIN 1e-9   /* r1 below this is rejected */
/* |beta| below this uses the series of sin(beta)/beta in F[10][4] (no 0/0). */
#define CTF_SDC_SINC_SERIES 1e-4

/* SDC variants (numeric values match the scenario's ctf_sdc_t). */
#define CTF_FSW_SDC_MOON 0u   /* Appendix A (the only one the flight core implements) */
#define CTF_FSW_SDC_TARGET 1u /* error dynamics about the target: not implemented here */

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

/* F(X), CONTROL.md Sec. 3 (12 x 12). Domain errors as ctf_sdc_check_state; CTF_E_NUMERIC
 * if an entry overflows. */
ctf_status_t ctf_sdc_F(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_mat_t *F);

/* The non-zero diagonal of B (rows 6..11, column i = row 6+i):
 * (1, 1, 1, 1/(eps^2 l^2 cos^2 beta), 1/(eps^2 l^2), 1). */
ctf_status_t ctf_sdc_Bdiag(const ctf_sdc_params_t *p, const double X[CTF_NX],
                           double d[CTF_NU]);

/* Bm(X) = [B, I - B B^+] (12 x 18). I - B B^+ = diag(I6, 0): B has full column rank with
 * its range = rows 6..11, whatever the diagonal. */
ctf_status_t ctf_sdc_Bm(const ctf_sdc_params_t *p, const double X[CTF_NX], ctf_matw_t *Bm);

/* f(X) = F(X) X. */
ctf_status_t ctf_sdc_f(const ctf_sdc_params_t *p, const double X[CTF_NX], double f[CTF_NX]);

/* Equilibrium feed-forward U_ff = -B^+(X) f(X) (CONTROL.md Sec. 7); B^+ = (B^T B)^-1 B^T is
 * the diagonal inverse on rows 6..11: U_ff[i] = -f[6+i] / d[i]. */
ctf_status_t ctf_sdc_feedforward(const ctf_sdc_params_t *p, const double X[CTF_NX],
                                 double Uff[CTF_NU]);

#endif /* CTF_SDC_H */
