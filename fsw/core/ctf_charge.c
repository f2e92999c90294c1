/*
 * ctf_charge.c - Coulomb charge command law (ctf_charge.h; docs/model.md §4, Eqs. 25-28).
 */
#include "ctf_charge.h"

#include "ctf_linalg.h"

#include <math.h>

static int config_ok(const ctf_charge_config_t *cfg)
{
    return cfg != 0 && ctf_la_isfinite(cfg->kc) && cfg->kc > 0.0 && ctf_la_isfinite(cfg->debye_m) &&
           cfg->debye_m > 0.0;
}

ctf_status_t ctf_charge_from_force(const ctf_charge_config_t *cfg, double TL_N, double Ld_m,
                                   double *q1_C, double *q2_C)
{
    double ratio, qq, q;
    if (!config_ok(cfg) || q1_C == 0 || q2_C == 0) {
        return CTF_E_ARG;
    }
    if (!ctf_la_isfinite(TL_N) || !ctf_la_isfinite(Ld_m)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (!(Ld_m > 0.0)) {
        return CTF_E_INPUT_DOMAIN;
    }
    ratio = Ld_m / cfg->debye_m;
    /* Eq. 28: |q1 q2| = |T_L| Ld^2 e^(Ld/lambda) / (kc (1 + Ld/lambda)) */
    qq = fabs(TL_N) * Ld_m * Ld_m * exp(ratio) / (cfg->kc * (1.0 + ratio));
    q = sqrt(qq);
    if (!ctf_la_isfinite(q)) {
        return CTF_E_NUMERIC;
    }
    *q1_C = q;
    *q2_C = (TL_N >= 0.0) ? q : -q; /* like charges repel (T_L > 0) */
    return CTF_OK;
}

ctf_status_t ctf_charge_force(const ctf_charge_config_t *cfg, double q1_C, double q2_C, double Ld_m,
                              double *TL_N)
{
    double ratio, f;
    if (!config_ok(cfg) || TL_N == 0) {
        return CTF_E_ARG;
    }
    if (!ctf_la_isfinite(q1_C) || !ctf_la_isfinite(q2_C) || !ctf_la_isfinite(Ld_m)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (!(Ld_m > 0.0)) {
        return CTF_E_INPUT_DOMAIN;
    }
    ratio = Ld_m / cfg->debye_m;
    /* Eq. 25-27: T_L = kc q1 q2 e^(-Ld/lambda) (1 + Ld/lambda) / Ld^2 */
    f = cfg->kc * q1_C * q2_C * exp(-ratio) * (1.0 + ratio) / (Ld_m * Ld_m);
    if (!ctf_la_isfinite(f)) {
        return CTF_E_NUMERIC;
    }
    *TL_N = f;
    return CTF_OK;
}
