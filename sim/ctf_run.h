/*
 * ctf_run.h - closed-loop run helpers shared by the plant node (`ctf-sim run`,
 * sim/app/ctf_sim_node.c) and the batch runner (`ctf-batch run`, harness/batch): the
 * divergence guards and the integration of one control period. One implementation, so a
 * batch run and a lockstep SIL run stop at the same step for the same reason and
 * integrate bit for bit the same way (docs/sil.md, docs/performance.md).
 */
#ifndef CTF_RUN_H
#define CTF_RUN_H

#include "ctf_plant.h"
#include "ctf_scenario.h"
#include "ctf_sim.h"

/* Guard defaults (docs/sil.md "divergence guards"). */
#define CTF_GUARD_LD_MIN_M 1.0      /* separation Ld below this stops the run */
#define CTF_GUARD_LD_MAX_M 1000.0   /* ... and above this */
#define CTF_GUARD_BETA_RAD 1.5      /* |beta| beyond this */
#define CTF_GUARD_POS_KM 1e5        /* distance of C from L2 beyond this */
#define CTF_GUARD_LIMIT_FACTOR 10.0 /* thrust / charge guard = factor x the scenario limit */

typedef struct {
    double thrust_N;   /* |thrust| per axis beyond this (or non-finite) stops the run */
    double charge_C;   /* |q| beyond this */
    double ld_min_m, ld_max_m;
    double beta_rad;
    double pos_km;
} ctf_guard_t;

/* The defaults above; thrust_N and charge_C from the scenario's limits. */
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
ctf_sim_status_t ctf_run_period(const ctf_plant_params_t *p, long k, double period_s,
                                long substeps, const ctf_plant_input_t *in,
                                double X[CTF_SIM_NX]);

#endif /* CTF_RUN_H */
