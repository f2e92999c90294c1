/*
 * ctf_sdre.h - the SDRE baseline controller (docs/control.md §7), host only (LAPACKE).
 *
 * At every step P(X) solves the Riccati equation of the design model at X,
 *     P F(X) + F(X)^T P - P Bm(X) R^-1 Bm(X)^T P + Q = 0       (ctf_gen_sdre),
 * with F the table's SDC (F or F_e), then M = -R^-1 Bm(X)^T P e, U = M[0..5], and the command
 * exactly as the flight software forms it (ctf_fsw_command: feed-forward, limits, charge
 * law). It is what the theta-D series approximates; it is not flight code (a Riccati solve
 * per step, LAPACK).
 */
#ifndef CTF_SDRE_H
#define CTF_SDRE_H

#include <stddef.h>

#include "ctf_fsw.h"
#include "ctf_ground.h"

typedef struct {
    ctf_mat_t P;           /* last P(X) */
    ctf_matw_t Bm;         /* Bm(X) */
    ctf_care_info_t info;  /* the last Riccati solve */
    double e[CTF_NX];      /* X - Xr */
    double U[CTF_NU];      /* feedback U */
    long solves, failures; /* counters */
} ctf_sdre_work_t;

/* One SDRE step at state X with the table t (its Q, R, Xr, limits, charge law). On a
 * rejected state or a failed Riccati solve: the safe command (zero thrust, torque and charge,
 * CTF_FLAG_SAFE) and CTF_GEN_EINPUT / CTF_GEN_ECHECK with a message in err. */
ctf_gen_status_t ctf_sdre_step(const ctf_table_t *t, ctf_sdre_work_t *w, const double X[CTF_NX],
                               ctf_fsw_output_t *out, char *err, size_t errlen);

#endif /* CTF_SDRE_H */
