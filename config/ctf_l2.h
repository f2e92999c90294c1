/*
 * ctf_l2.h - the Earth-Moon L2 point of the circular restricted three-body problem: the
 * one implementation used by the plant's set-up (sim/run) and the ground tool (fsw/ground).
 *
 * x_L2 is the root x > 0 of the x equation of motion at rest with y = z = 0 (paper Eq. 18
 * without the tether terms, docs/model.md §6), x measured from the Moon in units of l:
 *   f(x)  = (1-nu+x) - (1-nu)/(1+x)^2 - nu/x^2,
 *   f'(x) = 1 + 2(1-nu)/(1+x)^3 + 2 nu/x^3 > 0,   f''(x) < 0 on x > 0.
 * f is increasing and concave, so Newton started left of the root (Hill's estimate
 * (nu/3)^(1/3) is) climbs monotonically to it; a step that would leave x > 0 is halved
 * towards 0 instead (not reached from the Hill guess, kept as a guard).
 */
#ifndef CTF_L2_H
#define CTF_L2_H

#include "ctf_scenario.h"

/* Newton converges in about 5 iterations; the bound only stops a broken input. */
#define CTF_L2_MAX_ITER 60

/* x_L2 for 0 < nu < 1. CTF_SCN_EARG for a NULL x_l2, CTF_SCN_ERANGE for a non-finite nu or
 * one outside (0, 1), CTF_SCN_ENOCONV if Newton does not converge. */
ctf_scn_status_t ctf_l2_x(double nu, double *x_l2);

#endif /* CTF_L2_H */
