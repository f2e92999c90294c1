/*
 * ctf_charge.h - Coulomb charge command law (docs/model.md §4, paper Eqs. 25-28).
 *
 * Force between the satellites (Debye-shielded Coulomb, > 0 repulsive):
 *     T_L = kc q1 q2 exp(-Ld/lambda) (1 + Ld/lambda) / Ld^2
 * Command law (equal magnitudes):
 *     |q1 q2| = |T_L| Ld^2 exp(Ld/lambda) / (kc (1 + Ld/lambda)),
 *     q1 = sqrt(|q1 q2|),  q2 = q1 if T_L >= 0 else -q1.
 * lambda is the Debye length the flight software ASSUMES (from the table); Ld is the
 * measured separation eps l. Pure functions; no state, no I/O.
 */
#ifndef CTF_CHARGE_H
#define CTF_CHARGE_H

#include "ctf_status.h"

typedef struct {
    double kc;      /* Coulomb constant [N m^2 / C^2] */
    double debye_m; /* assumed Debye length lambda [m] */
} ctf_charge_config_t;

/* Charges [C] that give the force TL_N [N] at separation Ld_m [m]. CTF_E_ARG for a bad
 * configuration or NULL; CTF_E_INPUT_DOMAIN for Ld <= 0; CTF_E_INPUT_NONFINITE for a
 * non-finite TL_N or Ld_m; CTF_E_NUMERIC if the result overflows. */
ctf_status_t ctf_charge_from_force(const ctf_charge_config_t *cfg, double TL_N, double Ld_m,
                                   double *q1_C, double *q2_C);

/* The force [N] that charges q1, q2 give at Ld_m with the assumed Debye length. */
ctf_status_t ctf_charge_force(const ctf_charge_config_t *cfg, double q1_C, double q2_C, double Ld_m,
                              double *TL_N);

#endif /* CTF_CHARGE_H */
