/*
 * ctf_run.c - divergence guards and one control period of integration (ctf_run.h).
 */
#include "ctf_run.h"

#include <math.h>
#include <stddef.h>

void ctf_guard_defaults(const ctf_scenario_t *s, ctf_guard_t *g)
{
    g->thrust_N = CTF_GUARD_LIMIT_FACTOR * s->limits.thrust_N;
    g->charge_C = CTF_GUARD_LIMIT_FACTOR * s->limits.charge_C;
    g->ld_min_m = CTF_GUARD_LD_MIN_M;
    g->ld_max_m = CTF_GUARD_LD_MAX_M;
    g->beta_rad = CTF_GUARD_BETA_RAD;
    g->pos_km = CTF_GUARD_POS_KM;
}

const char *ctf_guard_state(const ctf_guard_t *g, const ctf_plant_params_t *p,
                            const double X[CTF_SIM_NX])
{
    for (int i = 0; i < CTF_SIM_NX; ++i) {
        if (!isfinite(X[i])) return "non-finite state";
    }
    double ld = X[5] * p->l;
    if (ld < g->ld_min_m || ld > g->ld_max_m) return "separation Ld outside the guard range";
    if (fabs(X[4]) > g->beta_rad) return "|beta| beyond the guard";
    double dx = (X[0] - p->x_l2) * p->l, dy = X[1] * p->l, dz = X[2] * p->l;
    if (sqrt(dx * dx + dy * dy + dz * dz) > g->pos_km * 1e3) return "position error beyond the guard";
    return NULL;
}

const char *ctf_guard_command(const ctf_guard_t *g, const ctf_plant_input_t *in)
{
    for (int i = 0; i < 3; ++i) {
        if (!isfinite(in->thrust_N[i]) || fabs(in->thrust_N[i]) > g->thrust_N) return "thrust beyond the guard";
    }
    for (int i = 0; i < 2; ++i) {
        if (!isfinite(in->torque_Nm[i])) return "non-finite torque";
        if (!isfinite(in->q_C[i]) || fabs(in->q_C[i]) > g->charge_C) return "charge beyond the guard";
    }
    return NULL;
}

ctf_sim_status_t ctf_run_period(const ctf_plant_params_t *p, long k, double period_s,
                                long substeps, const ctf_plant_input_t *in,
                                double X[CTF_SIM_NX])
{
    double tau_k = (double)k * period_s * p->omega;
    double h = period_s * p->omega / (double)substeps;
    for (long j = 0; j < substeps; ++j) {
        ctf_sim_status_t st = ctf_plant_rk4(p, tau_k + (double)j * h, h, in, X);
        if (st != CTF_SIM_OK) return st;
    }
    return CTF_SIM_OK;
}
