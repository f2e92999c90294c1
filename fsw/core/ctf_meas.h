/*
 * ctf_meas.h - the measurements one state message carries when the plant flies its sensors
 * (docs/navigation.md §2): the sensor groups, their sizes and the measured record the
 * flight application is given (ctf_app_input_t.meas). Units are the model's (docs/model.md
 * §1): lengths divided by l, rates by l omega, time tau = omega t, angles in rad.
 *
 * A group's bit in `valid` is set only in the message that brings a new measurement of
 * that group; a measurement is never repeated. Each group has its own epoch (the time it
 * refers to): an OD product arrives hours after its epoch, ranging and angles at it
 * (or after their configured latency).
 */
#ifndef CTF_MEAS_H
#define CTF_MEAS_H

#include <stdint.h>

/* Sensor groups, in the order the filter applies them (docs/navigation.md §3.4). */
#define CTF_MEAS_OD 0     /* ground orbit determination of C: x y z x' y' z' */
#define CTF_MEAS_RANGE 1  /* inter-satellite ranging: eps */
#define CTF_MEAS_ANGLES 2 /* relative camera and star tracker: alpha, beta */
#define CTF_MEAS_NGROUPS 3

#define CTF_MEAS_OD_M 6 /* components of each group */
#define CTF_MEAS_RANGE_M 1
#define CTF_MEAS_ANGLES_M 2
#define CTF_MEAS_M_MAX 6
#define CTF_MEAS_NZ 9 /* all components: OD, range, angles back to back */

/* Bits of ctf_meas_t.valid (state_t.VALID_*). */
#define CTF_MEAS_VALID_OD 1u
#define CTF_MEAS_VALID_RANGE 2u
#define CTF_MEAS_VALID_ANGLES 4u
#define CTF_MEAS_VALID_ALL 7u

typedef struct {
    uint32_t valid;                   /* CTF_MEAS_VALID_* bits */
    double od_tau;                    /* epoch of the OD product */
    double od[CTF_MEAS_OD_M];         /* x y z x' y' z' of C at od_tau */
    double range_tau;                 /* epoch of the ranging measurement */
    double eps;                       /* Ld / l at range_tau */
    double angles_tau;                /* epoch of the angle measurement */
    double angles[CTF_MEAS_ANGLES_M]; /* alpha, beta at angles_tau [rad] */
} ctf_meas_t;

#endif /* CTF_MEAS_H */
