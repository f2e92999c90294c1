/*
 * ctf_l2.c - x_L2 by Newton's method (ctf_l2.h).
 */
#include "ctf_l2.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

/* Stop when a step is below a few ulps of the root. */
#define L2_REL_TOL (4.0 * DBL_EPSILON)

ctf_scn_status_t ctf_l2_x(double nu, double *x_l2)
{
    double x;
    int it;

    if (x_l2 == NULL) {
        return CTF_SCN_EARG;
    }
    if (!isfinite(nu) || !(nu > 0.0 && nu < 1.0)) {
        return CTF_SCN_ERANGE;
    }
    x = cbrt(nu / 3.0);
    for (it = 0; it < CTF_L2_MAX_ITER; ++it) {
        const double mu1 = 1.0 - nu;
        const double x1 = 1.0 + x;
        const double f = (mu1 + x) - mu1 / (x1 * x1) - nu / (x * x);
        const double fp = 1.0 + 2.0 * mu1 / (x1 * x1 * x1) + 2.0 * nu / (x * x * x);
        const double dx = -f / fp;
        double x_new;

        if (!isfinite(dx)) {
            return CTF_SCN_ERANGE;
        }
        x_new = x + dx;
        if (!(x_new > 0.0)) {
            x_new = 0.5 * x;
        }
        if (fabs(x_new - x) <= L2_REL_TOL * x_new) {
            *x_l2 = x_new;
            return CTF_SCN_OK;
        }
        x = x_new;
    }
    return CTF_SCN_ENOCONV;
}
