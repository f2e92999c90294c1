/*
 * ctf_sim.h - status codes and sizes shared by the plant modules (sim/).
 *
 * The plant and the flight software share no code: the flight software has its own
 * ctf_status_t (fsw/core/ctf_status.h); the plant's is ctf_sim_status_t.
 */
#ifndef CTF_SIM_H
#define CTF_SIM_H

#define CTF_SIM_NX 12 /* state X = [x y z alpha beta eps x' y' z' alpha' beta' eps'] */
#define CTF_SIM_NQ 6  /* generalised coordinates */

typedef enum {
    CTF_SIM_OK = 0,
    CTF_SIM_EARG = 1, /* NULL or invalid argument */
    CTF_SIM_EDOMAIN =
        2, /* state outside the model's domain (r1 or r2 = 0, eps <= 0, cos beta = 0) */
    CTF_SIM_ENONFINITE = 3, /* a non-finite input or result */
    CTF_SIM_ENOCONV = 4     /* an iteration did not converge */
} ctf_sim_status_t;

#endif /* CTF_SIM_H */
