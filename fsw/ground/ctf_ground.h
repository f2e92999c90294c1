/*
 * ctf_ground.h - the ground tool's library (host only: stdio, LAPACKE, the scenario
 * loader). ctf-gen (ctf_gen_main.c) is a thin command line around it; unit tests call it
 * directly.
 *
 * It turns a scenario (config/ctf_scenario.h) into the flight parameter table
 * (fsw/core/ctf_table.h, docs/control.md §5): target and initial state, A0 = F(X0) with the
 * flight core's own design model, Bm0, R^-1, G0, the Riccati solution T0 (Schur method on
 * the Hamiltonian, with state scaling and Newton refinement), Acl = A0 - G0 T0 and its
 * real Schur form, the feed-forward; it checks its own result. It also solves the SDRE at
 * any state (the project's SDRE baseline and a test oracle).
 *
 * Matrices are the core's fixed-size row-major ctf_mat_t / ctf_matw_t (ctf_dims.h).
 */
#ifndef CTF_GROUND_H
#define CTF_GROUND_H

#include <stddef.h>
#include <stdio.h>

#include "ctf_scenario.h"
#include "ctf_table.h"

/* Return codes of the ground functions; ctf-gen uses them as its exit status. */
typedef enum {
    CTF_GEN_OK = 0,
    CTF_GEN_EINPUT = 2, /* scenario, table file or argument problem (also I/O) */
    CTF_GEN_ECHECK = 3  /* a numerical check of the result failed */
} ctf_gen_status_t;

/* Acceptance thresholds of the ground tool's own checks. */
#define CTF_GEN_RICCATI_TOL 1e-10 /* ||T A + A^T T - T G T + Q||_F / ||Q||_F */
#define CTF_GEN_NEWTON_MAX 6      /* Newton refinement steps at most */

/* What the Riccati solver measured. */
typedef struct {
    double residual_schur; /* relative residual of the Schur (Hamiltonian) solution */
    double residual;       /* relative residual of the returned T */
    double cond_u11;       /* reciprocal condition number of U11 (1-norm, dgecon) */
    int newton_steps;      /* accepted Newton steps */
    int scaled;            /* 1 if the state scaling D = diag(Q)^-1/2 was used */
} ctf_care_info_t;

/* Real Schur form A = Z S Z^T (LAPACKE_dgees, no ordering); wr, wi the eigenvalues. */
ctf_gen_status_t ctf_gen_schur(const ctf_mat_t *A, ctf_mat_t *Z, ctf_mat_t *S, double wr[CTF_NX],
                               double wi[CTF_NX]);

/* Relative Riccati residual ||T A + A^T T - T G T + Q||_F / ||Q||_F. */
double ctf_care_residual(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                         const ctf_mat_t *T);

/* Stabilising solution of T A + A^T T - T G T + Q = 0 (G, Q symmetric PSD): ordered real
 * Schur form of the Hamiltonian H = [A, -G; -Q, -A^T] (24 x 24, LAPACKE_dgees, stable
 * eigenvalues first), T = U21 U11^-1, symmetrised; computed in the scaled state
 * xi = D^-1 X with D = diag(Q)^-1/2 (Q_ii > 0; else 1) when that lowers the residual;
 * then Newton (Kleinman) refinement (A - G T)^T dT + dT (A - G T) = -Res(T) (dgees +
 * dtrsyl), each step kept only if it lowers the residual. CTF_GEN_ECHECK (with a message
 * in err) if the Hamiltonian has no 12-dimensional stable invariant subspace or U11 is
 * singular. */
ctf_gen_status_t ctf_care_solve(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                ctf_mat_t *T, ctf_care_info_t *info, char *err, size_t errlen);

/* One ordered Schur solve of the Hamiltonian in the state scaled by D = diag(Q)^-1/2
 * (entries with Q_ii = 0 unscaled), T = U21 U11^-1 symmetrised: the core of
 * ctf_care_solve without its unscaled alternative and Newton refinement (the minimal
 * SDRE step of `make bench`). */
ctf_gen_status_t ctf_care_schur_scaled(const ctf_mat_t *A, const ctf_mat_t *G, const ctf_mat_t *Q,
                                       ctf_mat_t *T, char *err, size_t errlen);

/* SDRE solution P(X): the same Riccati equation with F(X), G(X) = Bm(X) R^-1 Bm(X)^T of the
 * table's design model and weights (the SDRE baseline, docs/control.md §7). */
ctf_gen_status_t ctf_gen_sdre(const ctf_table_t *t, const double X[CTF_NX], ctf_mat_t *P,
                              ctf_care_info_t *info, char *err, size_t errlen);

/* Report of a table build. */
typedef struct {
    ctf_care_info_t care;
    double eig_re[CTF_NX], eig_im[CTF_NX]; /* eigenvalues of Acl, fastest first */
    double t0_norm_fro, t0_min_eig_bound;  /* ||T0||_F, min pivot^2 of the Cholesky */
    double schur_residual;                 /* ||Z S Z^T - Acl||_F / ||Acl||_F */
    double orth_residual;                  /* ||Z^T Z - I||_F */
    size_t table_bytes;
} ctf_gen_report_t;

/* Builds the table from a loaded scenario and runs the checks (Riccati residual below
 * CTF_GEN_RICCATI_TOL, T0 SPD by LAPACKE_dpotrf, Acl Hurwitz, and the flight core's own
 * ctf_table_validate of the encoded table). CTF_GEN_EINPUT for a scenario the flight
 * core cannot fly (design sdre), CTF_GEN_ECHECK for a failed check; err says
 * which and by how much. */
ctf_gen_status_t ctf_gen_build(const ctf_scenario_t *s, ctf_table_t *t, ctf_gen_report_t *rep,
                               char *err, size_t errlen);

/* The navigation filter's table block from the scenario's `sensors` and `nav` (physical
 * units) in the model's units (docs/navigation.md §3.5): all zeros without `sensors`.
 * ctf_gen_build calls it. */
ctf_gen_status_t ctf_gen_nav(const ctf_scenario_t *s, ctf_nav_table_t *nav);

/* The nav block of t as one JSON object on f (`ctf-gen --scenario FILE --nav-json`): the
 * table's nav.* fields by name, for the Python side to test its own derivation. */
void ctf_gen_nav_json(FILE *f, const ctf_table_t *t);

/* Re-runs the checks of ctf_gen_build on a table (rep filled). */
ctf_gen_status_t ctf_gen_check(const ctf_table_t *t, ctf_gen_report_t *rep, char *err,
                               size_t errlen);

/* Writes / reads a table file (encode + write; read + decode + validate). */
ctf_gen_status_t ctf_gen_write(const char *path, const ctf_table_t *t, char *err, size_t errlen);
ctf_gen_status_t ctf_gen_read(const char *path, ctf_table_t *t, char *err, size_t errlen);

/* Prints a table readably: header, constants, vectors, eigenvalues of Acl, norms and
 * residuals, the binary layout; all matrices with full != 0. */
void ctf_gen_dump(FILE *f, const ctf_table_t *t, int full);

#endif /* CTF_GROUND_H */
