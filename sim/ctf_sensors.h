/*
 * ctf_sensors.h - the sensor models of the plant (docs/navigation.md §2): which control
 * steps a sensor group measures at, the measurement of a group from the true state with
 * noise, bias, unit conversion and dropout, and the step it is delivered at.
 *
 * Pure functions of (configuration, group, step, true state): the noise comes from a
 * counter-based generator keyed by (seed, group, step, component), so a measurement never
 * depends on timing or on the order it is drawn in. The caller keeps the measurement in
 * flight (at most one per group, since the latency is below the interval) and puts it into
 * the state message of its delivery step.
 *
 * Plant side only: the flight software shares none of this (it has ctf_meas.h for the
 * record it is given). Units: the state is the model's (docs/model.md §1); sigma and bias
 * are physical (m, m/s, rad) and divided by each component's unit (l, l omega, 1).
 */
#ifndef CTF_SENSORS_H
#define CTF_SENSORS_H

#include <stdint.h>

#include "ctf_sim.h"

/* Groups, in the order of the state message and of the filter (docs/navigation.md §3.4). */
#define CTF_SENSORS_OD 0     /* ground orbit determination: x y z x' y' z' */
#define CTF_SENSORS_RANGE 1  /* inter-satellite ranging: eps */
#define CTF_SENSORS_ANGLES 2 /* relative camera and star tracker: alpha, beta */
#define CTF_SENSORS_NGROUPS 3
#define CTF_SENSORS_M_MAX 6
/* The uniform draw that decides a dropout has component number 1000 (docs/navigation.md
 * §2), far from the normals' 2j, 2j + 1 (j < 6). */
#define CTF_SENSORS_DROPOUT_J 1000u

typedef struct {
    int enabled;
    double sigma[CTF_SENSORS_M_MAX]; /* physical 1-sigma per component (> 0) */
    double bias[CTF_SENSORS_M_MAX];  /* physical bias per component */
    int64_t interval_steps;          /* N_g >= 1: epochs at k mod N_g = 0 */
    int64_t latency_steps;           /* 0 <= L_g < N_g: delivered at k + L_g */
    double dropout;                  /* in [0, 1) */
} ctf_sensor_group_t;

typedef struct {
    uint64_t seed;
    double l_m;   /* length unit l [m] */
    double omega; /* rate unit: l omega [m/s] */
    ctf_sensor_group_t group[CTF_SENSORS_NGROUPS];
} ctf_sensors_config_t;

/* One measurement of a group. */
typedef struct {
    int have;          /* 1: a measurement was taken (a scheduled epoch), lost or not */
    int valid;         /* 1: it arrives (not dropped out) */
    int group;         /* CTF_SENSORS_* */
    int m;             /* components */
    int64_t k;         /* epoch step */
    int64_t deliver_k; /* step whose state message delivers it (k + L_g) */
    double tau;        /* epoch time (the state message tau of step k) */
    double z[CTF_SENSORS_M_MAX];
} ctf_sensor_meas_t;

/* Components of group g (6, 1, 2), 0 for a bad g. */
int ctf_sensors_group_size(int g);

/* The group's number in the generator's key: its id of docs/navigation.md §1 (1, 2, 3). */
uint64_t ctf_sensors_rng_group(int g);

/* Index in X of component j of group g and its unit c_j (l, l omega or 1); CTF_SIM_EARG for
 * a bad g or j or a bad config. */
ctf_sim_status_t ctf_sensors_component(const ctf_sensors_config_t *c, int g, int j, int *x_index,
                                       double *unit);

/* The counter generator (docs/navigation.md §2, SplitMix64's finaliser). */
uint64_t ctf_sensors_mix(uint64_t z);
uint64_t ctf_sensors_key(uint64_t seed, uint64_t g, uint64_t k, uint64_t j);
double ctf_sensors_uniform(uint64_t seed, uint64_t g, uint64_t k, uint64_t j); /* in (0, 1) */
double ctf_sensors_normal(uint64_t seed, uint64_t g, uint64_t k, uint64_t j);

/* CTF_SIM_OK if the configuration is usable (sigma > 0 and finite over the group's
 * components, bias finite, 1 <= N_g, 0 <= L_g < N_g, dropout in [0, 1), l and omega > 0). */
ctf_sim_status_t ctf_sensors_check(const ctf_sensors_config_t *c);

/* 1 if group g is enabled and step k (>= 0) is one of its epochs, else 0. */
int ctf_sensors_is_epoch(const ctf_sensors_config_t *c, int g, int64_t k);

/* The measurement of group g at epoch step k, time tau_k, of the true state X (the state at
 * the start of step k): z_j = h_j(X) + (bias_j + sigma_j n_j) / c_j, valid unless
 * uniform(seed, g, k, 1000) < dropout. out->have = 0 (and CTF_SIM_OK) when k is not an epoch
 * of g. CTF_SIM_EARG for bad arguments, CTF_SIM_ENONFINITE for a non-finite state or
 * result. */
ctf_sim_status_t ctf_sensors_measure(const ctf_sensors_config_t *c, int g, int64_t k, double tau_k,
                                     const double X[CTF_SIM_NX], ctf_sensor_meas_t *out);

#endif /* CTF_SENSORS_H */
