/*
 * ctf_sensors.c - sensor models of the plant (see ctf_sensors.h, docs/navigation.md §2).
 */
#include "ctf_sensors.h"

#include <math.h>
#include <stddef.h>

#define TWO_PI 6.283185307179586476925286766559
#define TWO_POW_M53 1.1102230246251565404236316680908e-16 /* 2^-53 */

/* Components measured by each group, as indices of X (docs/model.md §1), and whether
 * each is a length (unit l), a rate of a length (l omega) or an angle (1). */
typedef enum { U_LENGTH, U_RATE, U_ANGLE } unit_kind_t;
static const int kSize[CTF_SENSORS_NGROUPS] = { 6, 1, 2 };
static const int kIndex[CTF_SENSORS_NGROUPS][CTF_SENSORS_M_MAX] = { { 0, 1, 2, 6, 7, 8 },
                                                                    { 5, 0, 0, 0, 0, 0 },
                                                                    { 3, 4, 0, 0, 0, 0 } };
static const unit_kind_t kUnit[CTF_SENSORS_NGROUPS][CTF_SENSORS_M_MAX] = {
    { U_LENGTH, U_LENGTH, U_LENGTH, U_RATE, U_RATE, U_RATE },
    { U_LENGTH, U_ANGLE, U_ANGLE, U_ANGLE, U_ANGLE, U_ANGLE },
    { U_ANGLE, U_ANGLE, U_ANGLE, U_ANGLE, U_ANGLE, U_ANGLE }
};

int ctf_sensors_group_size(int g)
{
    return (g >= 0 && g < CTF_SENSORS_NGROUPS) ? kSize[g] : 0;
}

uint64_t ctf_sensors_rng_group(int g)
{
    return (uint64_t)g + 1u; /* docs/navigation.md §1: ids 1 (OD), 2 (range), 3 (angles) */
}

ctf_sim_status_t ctf_sensors_component(const ctf_sensors_config_t *c, int g, int j, int *x_index,
                                       double *unit)
{
    if (c == NULL || x_index == NULL || unit == NULL || j < 0 || j >= ctf_sensors_group_size(g))
        return CTF_SIM_EARG;
    *x_index = kIndex[g][j];
    switch (kUnit[g][j]) {
        case U_LENGTH:
            *unit = c->l_m;
            break;
        case U_RATE:
            *unit = c->l_m * c->omega;
            break;
        case U_ANGLE:
        default:
            *unit = 1.0;
            break;
    }
    return CTF_SIM_OK;
}

uint64_t ctf_sensors_mix(uint64_t z)
{
    z = z + 0x9E3779B97F4A7C15u;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

uint64_t ctf_sensors_key(uint64_t seed, uint64_t g, uint64_t k, uint64_t j)
{
    return ctf_sensors_mix(ctf_sensors_mix(ctf_sensors_mix(ctf_sensors_mix(seed) ^ g) ^ k) ^ j);
}

double ctf_sensors_uniform(uint64_t seed, uint64_t g, uint64_t k, uint64_t j)
{
    /* the top 53 bits and a half: strictly inside (0, 1), so log(u) is finite */
    return ((double)(ctf_sensors_key(seed, g, k, j) >> 11) + 0.5) * TWO_POW_M53;
}

double ctf_sensors_normal(uint64_t seed, uint64_t g, uint64_t k, uint64_t j)
{
    double u1 = ctf_sensors_uniform(seed, g, k, 2u * j);
    double u2 = ctf_sensors_uniform(seed, g, k, 2u * j + 1u);
    return sqrt(-2.0 * log(u1)) * cos(TWO_PI * u2); /* Box-Muller */
}

ctf_sim_status_t ctf_sensors_check(const ctf_sensors_config_t *c)
{
    if (c == NULL || !(c->l_m > 0.0) || !isfinite(c->l_m) || !(c->omega > 0.0) ||
        !isfinite(c->omega))
        return CTF_SIM_EARG;
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        const ctf_sensor_group_t *s = &c->group[g];
        for (int j = 0; j < kSize[g]; ++j) {
            if (!(s->sigma[j] > 0.0) || !isfinite(s->sigma[j]) || !isfinite(s->bias[j]))
                return CTF_SIM_EARG;
        }
        if (s->interval_steps < 1 || s->latency_steps < 0 ||
            s->latency_steps >= s->interval_steps || !(s->dropout >= 0.0) || !(s->dropout < 1.0))
            return CTF_SIM_EARG;
    }
    return CTF_SIM_OK;
}

int ctf_sensors_is_epoch(const ctf_sensors_config_t *c, int g, int64_t k)
{
    if (c == NULL || g < 0 || g >= CTF_SENSORS_NGROUPS || k < 0 || !c->group[g].enabled ||
        c->group[g].interval_steps < 1)
        return 0;
    return (k % c->group[g].interval_steps) == 0;
}

ctf_sim_status_t ctf_sensors_measure(const ctf_sensors_config_t *c, int g, int64_t k, double tau_k,
                                     const double X[CTF_SIM_NX], ctf_sensor_meas_t *out)
{
    if (out == NULL || X == NULL || ctf_sensors_check(c) != CTF_SIM_OK ||
        ctf_sensors_group_size(g) == 0 || k < 0)
        return CTF_SIM_EARG;
    ctf_sensor_meas_t m;
    m.have = 0;
    m.valid = 0;
    m.group = g;
    m.m = kSize[g];
    m.k = k;
    m.deliver_k = k + c->group[g].latency_steps;
    m.tau = tau_k;
    for (int j = 0; j < CTF_SENSORS_M_MAX; ++j)
        m.z[j] = 0.0;
    if (!ctf_sensors_is_epoch(c, g, k)) {
        *out = m;
        return CTF_SIM_OK;
    }
    if (!isfinite(tau_k))
        return CTF_SIM_ENONFINITE;
    const uint64_t gid = ctf_sensors_rng_group(g), kk = (uint64_t)k;
    const ctf_sensor_group_t *s = &c->group[g];
    for (int j = 0; j < m.m; ++j) {
        int xi = 0;
        double unit = 1.0;
        if (ctf_sensors_component(c, g, j, &xi, &unit) != CTF_SIM_OK)
            return CTF_SIM_EARG;
        double n = ctf_sensors_normal(c->seed, gid, kk, (uint64_t)j);
        m.z[j] = X[xi] + (s->bias[j] + s->sigma[j] * n) / unit;
        if (!isfinite(m.z[j]))
            return CTF_SIM_ENONFINITE;
    }
    m.have = 1;
    m.valid = !(ctf_sensors_uniform(c->seed, gid, kk, CTF_SENSORS_DROPOUT_J) < s->dropout);
    *out = m;
    return CTF_SIM_OK;
}
