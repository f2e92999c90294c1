/*
 * ctf_run_sensors.h - the plant's sensors in a closed-loop run (docs/navigation.md §2),
 * shared by the plant node (`ctf-sim run`) and the batch loop (`ctf-batch run`) so that both
 * send the flight software bit for bit the same measurements: the sensor configuration from
 * a scenario, and per control step the measurements taken at it and those delivered in its
 * state message (at most one in flight per group, since the latency is below the interval).
 */
#ifndef CTF_RUN_SENSORS_H
#define CTF_RUN_SENSORS_H

#include <stdint.h>

#include "ctf_scenario.h"
#include "ctf_sensors.h"
#include "ctf_sim.h"

/* Bits of ctf_run_meas_t.valid: state_t.VALID_* and fsw/core/ctf_meas.h's CTF_MEAS_VALID_*
 * (tied by static assertions where both are seen). */
#define CTF_RUN_VALID_OD 1u
#define CTF_RUN_VALID_RANGE 2u
#define CTF_RUN_VALID_ANGLES 4u

/* What one state message carries: the measurements delivered at its step. */
typedef struct {
    uint32_t valid;
    double od_tau;
    double od[6];
    double range_tau;
    double range_eps;
    double angles_tau;
    double angles[2];
} ctf_run_meas_t;

/* The measurements in flight, one slot per group. */
typedef struct {
    ctf_sensor_meas_t pending[CTF_SENSORS_NGROUPS];
} ctf_run_sensors_t;

/* The sensor configuration of a scenario (physical sigma and bias, steps from the control
 * period, the plant's l and omega); CTF_SIM_EARG if it is not usable. */
ctf_sim_status_t ctf_run_sensors_config(const ctf_scenario_t *s, ctf_sensors_config_t *c);

/* Nothing in flight. */
void ctf_run_sensors_reset(ctf_run_sensors_t *r);

/* Step k (time tau_k, true state X_k at its start): measures every group with an epoch at
 * k, then fills out with the measurements delivered at k (a measurement with latency 0 is
 * delivered in the same step). A lost measurement (dropout) is never delivered. */
ctf_sim_status_t ctf_run_sensors_step(const ctf_sensors_config_t *c, ctf_run_sensors_t *r,
                                      int64_t k, double tau_k, const double X[CTF_SIM_NX],
                                      ctf_run_meas_t *out);

#endif /* CTF_RUN_SENSORS_H */
