/*
 * ctf_run.h - closed-loop run helpers shared by the plant node (`ctf-sim run`,
 * sim/app/ctf_sim_node.c) and the batch runner (`ctf-batch run`, batch/): the
 * divergence guards and the integration of one control period. One implementation, so a
 * batch run and a lockstep SIL run stop at the same step for the same reason and
 * integrate bit for bit the same way (docs/sil.md, docs/performance.md).
 */
#ifndef CTF_RUN_H
#define CTF_RUN_H

#include "ctf_plant.h"
#include "ctf_scenario.h"
#include "ctf_sil_rules.h"
#include "ctf_sim.h"

typedef struct {
    double thrust_N; /* |thrust| per axis beyond this (or non-finite) stops the run */
    double charge_C; /* |q| beyond this */
    double ld_min_m, ld_max_m;
    double beta_rad;
    double pos_km;
} ctf_guard_t;

/* The plant's parameters from a scenario: copies the constants of the paper's Table 1,
 * converts the SRP angles to rad, computes m = m1 + m2, b = m1 m2 / m^2, ws = omega - omega_B
 * and x_l2 (config/ctf_l2.h), then checks the set (ctf_plant_params_check). srp_enabled comes
 * from the scenario (a caller may clear it). The plant_errors section (docs/model.md §11)
 * scales m1, m2 and sets the input errors (input_errors = 0 when all are nominal).
 * CTF_SIM_EARG for NULL or a bad set. */
/* A finite number filling the whole of s (an option value of ctf-sim and ctf-batch):
 * 0 with *out set, or -1 (NULL, empty, trailing characters, not finite). */
int ctf_run_parse_number(const char *s, double *out);

ctf_sim_status_t ctf_run_plant_params(const ctf_scenario_t *s, ctf_plant_params_t *p);

/* The initial state of the scenario (docs/model.md §7): C offset from L2 by
 * initial.dpos_km, the angles in rad, eps = Ld/l (paper Eq. 17), the rates already
 * non-dimensional (d/dtau); checked against the model's domain. */
ctf_sim_status_t ctf_run_initial_state(const ctf_plant_params_t *p, const ctf_scenario_t *s,
                                       double X0[CTF_SIM_NX]);

/* The guard defaults: the SIL rules (config/sil/ctf_sil_rules.h, docs/sil.md "divergence
 * guards"); thrust_N and charge_C = CTF_SIL_GUARD_LIMIT_FACTOR x the scenario's limits. */
void ctf_guard_defaults(const ctf_scenario_t *s, ctf_guard_t *g);

/* The guard on the state reached (non-finite, Ld range, |beta|, distance from L2);
 * returns a reason (a static string) or NULL when the state is inside. */
const char *ctf_guard_state(const ctf_guard_t *g, const ctf_plant_params_t *p,
                            const double X[CTF_SIM_NX]);

/* The guard on a command (non-finite or beyond the thrust / charge guard, non-finite
 * torque); returns a reason or NULL. */
const char *ctf_guard_command(const ctf_guard_t *g, const ctf_plant_input_t *in);

/* Integrates control period k, [tau_k, tau_k + dt] with tau_k = k period_s omega, by
 * `substeps` RK4 steps of h = period_s omega / substeps with the input held (zero-order
 * hold). Stops at the first failing RK4 step and returns its status. */
ctf_sim_status_t ctf_run_period(const ctf_plant_params_t *p, long k, double period_s, long substeps,
                                const ctf_plant_input_t *in, double X[CTF_SIM_NX]);

#endif /* CTF_RUN_H */
