/*
 * ctf_sim_meas.h - `ctf-sim sensors` and `ctf-sim measure`: the plant's sensor
 * configuration and its measurements of given states (docs/navigation.md §2), for the
 * harness's checks against its own implementation (ctfsil.sensors).
 */
#ifndef CTF_SIM_MEAS_H
#define CTF_SIM_MEAS_H

/* argv[0] is the sub-command; return the process exit status (0, 1 runtime, 2 usage). */
int ctf_sim_sensors_main(int argc, char **argv);
int ctf_sim_measure_main(int argc, char **argv);

#endif /* CTF_SIM_MEAS_H */
