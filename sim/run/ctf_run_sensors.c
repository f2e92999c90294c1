/*
 * ctf_run_sensors.c - the plant's sensors in a closed-loop run (see ctf_run_sensors.h).
 */
#include "ctf_run_sensors.h"

#include <stddef.h>
#include <string.h>

ctf_sim_status_t ctf_run_sensors_config(const ctf_scenario_t *s, ctf_sensors_config_t *c)
{
    if (s == NULL || c == NULL || s->sensors.seed < 0)
        return CTF_SIM_EARG;
    memset(c, 0, sizeof *c);
    c->seed = (uint64_t)s->sensors.seed;
    c->l_m = s->l_m;
    c->omega = s->omega;
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        ctf_sensor_group_t *d = &c->group[g];
        d->enabled = s->sensors.group[g].enabled;
        for (int j = 0; j < CTF_SENSORS_M_MAX; ++j) {
            d->sigma[j] = s->sensors.group[g].sigma[j];
            d->bias[j] = s->sensors.group[g].bias[j];
        }
        d->interval_steps = (int64_t)ctf_scenario_sensor_interval_steps(s, g);
        d->latency_steps = (int64_t)ctf_scenario_sensor_latency_steps(s, g);
        d->dropout = s->sensors.group[g].dropout;
    }
    return ctf_sensors_check(c);
}

void ctf_run_sensors_reset(ctf_run_sensors_t *r)
{
    if (r != NULL)
        memset(r, 0, sizeof *r);
}

static void deliver(const ctf_sensor_meas_t *m, ctf_run_meas_t *out)
{
    switch (m->group) {
        case CTF_SENSORS_OD:
            out->valid |= CTF_RUN_VALID_OD;
            out->od_tau = m->tau;
            for (int j = 0; j < 6; ++j)
                out->od[j] = m->z[j];
            break;
        case CTF_SENSORS_RANGE:
            out->valid |= CTF_RUN_VALID_RANGE;
            out->range_tau = m->tau;
            out->range_eps = m->z[0];
            break;
        case CTF_SENSORS_ANGLES:
        default:
            out->valid |= CTF_RUN_VALID_ANGLES;
            out->angles_tau = m->tau;
            out->angles[0] = m->z[0];
            out->angles[1] = m->z[1];
            break;
    }
}

ctf_sim_status_t ctf_run_sensors_step(const ctf_sensors_config_t *c, ctf_run_sensors_t *r,
                                      int64_t k, double tau_k, const double X[CTF_SIM_NX],
                                      ctf_run_meas_t *out)
{
    if (c == NULL || r == NULL || X == NULL || out == NULL)
        return CTF_SIM_EARG;
    memset(out, 0, sizeof *out);
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        if (ctf_sensors_is_epoch(c, g, k)) {
            ctf_sensor_meas_t m;
            ctf_sim_status_t st = ctf_sensors_measure(c, g, k, tau_k, X, &m);
            if (st != CTF_SIM_OK)
                return st;
            /* latency < interval: the previous one of this group was delivered already */
            r->pending[g] = m;
            r->pending[g].have = m.valid;
        }
        ctf_sensor_meas_t *p = &r->pending[g];
        if (p->have && p->deliver_k == k) {
            deliver(p, out);
            p->have = 0;
        }
    }
    return CTF_SIM_OK;
}
