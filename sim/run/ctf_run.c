/*
 * ctf_run.c - divergence guards and one control period of integration (ctf_run.h).
 */
#include "ctf_run.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_l2.h"

#define RUN_PI 3.14159265358979323846
#define RUN_DEG2RAD (RUN_PI / 180.0)

void ctf_guard_defaults(const ctf_scenario_t *s, ctf_guard_t *g)
{
    g->thrust_N = CTF_SIL_GUARD_LIMIT_FACTOR * s->limits.thrust_N;
    g->charge_C = CTF_SIL_GUARD_LIMIT_FACTOR * s->limits.charge_C;
    g->ld_min_m = CTF_SIL_GUARD_LD_MIN_M;
    g->ld_max_m = CTF_SIL_GUARD_LD_MAX_M;
    g->beta_rad = CTF_SIL_GUARD_BETA_RAD;
    g->pos_km = CTF_SIL_GUARD_POS_KM;
}

const char *ctf_guard_state(const ctf_guard_t *g, const ctf_plant_params_t *p,
                            const double X[CTF_SIM_NX])
{
    for (int i = 0; i < CTF_SIM_NX; ++i) {
        if (!isfinite(X[i]))
            return "non-finite state";
    }
    double ld = X[5] * p->l;
    if (ld < g->ld_min_m || ld > g->ld_max_m)
        return "separation Ld outside the guard range";
    if (fabs(X[4]) > g->beta_rad)
        return "|beta| beyond the guard";
    double dx = (X[0] - p->x_l2) * p->l, dy = X[1] * p->l, dz = X[2] * p->l;
    if (sqrt(dx * dx + dy * dy + dz * dz) > g->pos_km * 1e3)
        return "position error beyond the guard";
    return NULL;
}

const char *ctf_guard_command(const ctf_guard_t *g, const ctf_plant_input_t *in)
{
    for (int i = 0; i < 3; ++i) {
        if (!isfinite(in->thrust_N[i]) || fabs(in->thrust_N[i]) > g->thrust_N)
            return "thrust beyond the guard";
    }
    for (int i = 0; i < 2; ++i) {
        if (!isfinite(in->torque_Nm[i]))
            return "non-finite torque";
        if (!isfinite(in->q_C[i]) || fabs(in->q_C[i]) > g->charge_C)
            return "charge beyond the guard";
    }
    return NULL;
}

ctf_sim_status_t ctf_run_period(const ctf_plant_params_t *p, long k, double period_s, long substeps,
                                const ctf_plant_input_t *in, double X[CTF_SIM_NX])
{
    double tau_k = (double)k * period_s * p->omega;
    double h = period_s * p->omega / (double)substeps;
    for (long j = 0; j < substeps; ++j) {
        ctf_sim_status_t st = ctf_plant_rk4(p, tau_k + (double)j * h, h, in, X);
        if (st != CTF_SIM_OK)
            return st;
    }
    return CTF_SIM_OK;
}

/* The truth-side input errors of the scenario (docs/model.md §11) into the plant's set:
 * input_errors only when the section is present and one differs from nominal (so the
 * nominal plant runs the very code it ran without the section). The misalignment is the rotation by |r| about r/|r|
 * (Rodrigues): R = cos t I + sin t [n]x + (1 - cos t) n n^T. */
static void run_input_errors(const ctf_scenario_t *s, ctf_plant_params_t *p)
{
    const double *k = s->plant_errors.thrust_scale;
    const double *r = s->plant_errors.thrust_rot_rad;
    const double *kt = s->plant_errors.torque_scale;
    double t = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    double n[3] = { 0.0, 0.0, 0.0 };
    int off = 0;

    for (int i = 0; i < 3; ++i)
        off |= fabs(k[i] - 1.0) > 0.0;
    off |= t > 0.0 || fabs(kt[0] - 1.0) > 0.0 || fabs(kt[1] - 1.0) > 0.0 ||
           fabs(s->plant_errors.coulomb_scale - 1.0) > 0.0;
    p->input_errors = off && s->plant_errors.present;
    if (!p->input_errors)
        return;
    if (t > 0.0) {
        for (int i = 0; i < 3; ++i)
            n[i] = r[i] / t;
    }
    double c = cos(t), sn = sin(t);
    double cx[3][3] = { { 0.0, -n[2], n[1] }, { n[2], 0.0, -n[0] }, { -n[1], n[0], 0.0 } };
    for (int i = 0; i < 3; ++i) {
        p->thrust_scale[i] = k[i];
        for (int j = 0; j < 3; ++j)
            p->thrust_rot[i][j] = (i == j ? c : 0.0) + sn * cx[i][j] + (1.0 - c) * n[i] * n[j];
    }
    p->torque_scale[0] = kt[0];
    p->torque_scale[1] = kt[1];
    p->coulomb_scale = s->plant_errors.coulomb_scale;
}

ctf_sim_status_t ctf_run_plant_params(const ctf_scenario_t *s, ctf_plant_params_t *p)
{
    ctf_plant_params_t out;
    ctf_sim_status_t st;
    ctf_scn_status_t sst;

    if (s == NULL || p == NULL) {
        return CTF_SIM_EARG;
    }
    memset(&out, 0, sizeof out);
    out.nu = s->nu;
    out.l = s->l_m;
    out.omega = s->omega;
    out.omega_B = s->omega_B;
    /* the plant's masses: the table's (s->m1, s->m2) times the mass errors (§11) */
    out.m1 = s->plant_errors.present ? s->m1 * s->plant_errors.mass_scale[0] : s->m1;
    out.m2 = s->plant_errors.present ? s->m2 * s->plant_errors.mass_scale[1] : s->m2;
    out.m = out.m1 + out.m2;
    out.b = (out.m > 0.0) ? out.m1 * out.m2 / (out.m * out.m) : 0.0;
    out.kc = s->kc;
    out.debye = s->debye_m;
    out.srp_enabled = s->srp.enabled ? 1 : 0;
    out.A1 = s->srp.A1;
    out.A2 = s->srp.A2;
    out.Cr = s->Cr;
    out.flux = s->solar_flux;
    out.c_light = s->c_light;
    out.gamma = s->srp.cone_deg * RUN_DEG2RAD;
    out.delta = s->srp.clock_deg * RUN_DEG2RAD;
    out.ws = s->omega - s->omega_B;
    run_input_errors(s, &out);

    st = ctf_plant_params_check(&out);
    if (st != CTF_SIM_OK) {
        return st;
    }
    sst = ctf_l2_x(out.nu, &out.x_l2);
    if (sst != CTF_SCN_OK) {
        return sst == CTF_SCN_ENOCONV ? CTF_SIM_ENOCONV : CTF_SIM_EDOMAIN;
    }
    *p = out;
    return CTF_SIM_OK;
}

ctf_sim_status_t ctf_run_initial_state(const ctf_plant_params_t *p, const ctf_scenario_t *s,
                                       double X0[CTF_SIM_NX])
{
    double X[CTF_SIM_NX];
    ctf_sim_status_t st;
    int k;

    if (p == NULL || s == NULL || X0 == NULL) {
        return CTF_SIM_EARG;
    }
    st = ctf_plant_params_check(p);
    if (st != CTF_SIM_OK) {
        return st;
    }
    if (!isfinite(p->x_l2)) {
        return CTF_SIM_ENONFINITE;
    }
    /* docs/model.md §7: C offset from L2 by dpos (km), angles in rad, eps = Ld/l (Eq. 17);
     * the rates are already non-dimensional (d/dtau). */
    X[0] = p->x_l2 + s->initial.dpos_km[0] * 1e3 / p->l;
    X[1] = s->initial.dpos_km[1] * 1e3 / p->l;
    X[2] = s->initial.dpos_km[2] * 1e3 / p->l;
    X[3] = s->initial.alpha;
    X[4] = s->initial.beta;
    X[5] = s->initial.Ld_m / p->l;
    for (k = 0; k < CTF_SIM_NQ; ++k) {
        X[CTF_SIM_NQ + k] = s->initial.rates[k];
    }
    st = ctf_plant_state_check(X);
    if (st != CTF_SIM_OK) {
        return st;
    }
    memcpy(X0, X, sizeof X);
    return CTF_SIM_OK;
}

int ctf_run_parse_number(const char *s, double *out)
{
    char *end = NULL;
    double v;
    if (s == NULL || *s == '\0' || out == NULL)
        return -1;
    v = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}
