/*
 * ctf_fsw.c - flight software step (ctf_fsw.h).
 */
#include "ctf_fsw.h"

#include <math.h>

#include "ctf_charge.h"
#include "ctf_linalg.h"

void ctf_fsw_safe_command(ctf_fsw_output_t *out, int32_t flags, ctf_status_t st)
{
    int i;
    for (i = 0; i < CTF_NU; ++i) {
        out->u[i] = 0.0;
    }
    for (i = 0; i < 3; ++i) {
        out->thrust_N[i] = 0.0;
    }
    out->torque_Nm[0] = 0.0;
    out->torque_Nm[1] = 0.0;
    out->coulomb_cmd_N = 0.0;
    out->coulomb_N = 0.0;
    out->q_C[0] = 0.0;
    out->q_C[1] = 0.0;
    out->flags = flags | CTF_FLAG_SAFE;
    out->status = st;
}

/* Clamps *v to [-lim, lim]; returns 1 if it was limited. */
static int clamp(double *v, double lim)
{
    if (*v > lim) {
        *v = lim;
        return 1;
    }
    if (*v < -lim) {
        *v = -lim;
        return 1;
    }
    return 0;
}

ctf_status_t ctf_fsw_init(ctf_fsw_t *ws, const uint8_t *table, size_t len)
{
    ctf_status_t st;
    if (ws == 0) {
        return CTF_E_ARG;
    }
    ws->initialized = 0;
    if (table == 0) {
        return CTF_E_ARG;
    }
    st = ctf_table_load(table, len, &ws->table, &ws->scratch.table);
    if (st == CTF_OK) { /* the step's constants of the table (the load's scratch is gone) */
        st = ctf_thetad_prepare(&ws->table.ctl, &ws->scratch.ctl);
    }
    if (st == CTF_OK) {
        ws->initialized = 1;
    }
    return st;
}

/* The nominal step; any non-OK status makes the caller give the safe command. */
static ctf_status_t nominal(ctf_fsw_t *ws, const ctf_fsw_input_t *in, ctf_fsw_output_t *out)
{
    double U[CTF_NU];
    ctf_status_t st;

    st = ctf_thetad_step(&ws->table.ctl, &ws->scratch.ctl, in->tau, in->X, U);
    if (st != CTF_OK) {
        return st;
    }
    return ctf_fsw_command(&ws->table, in->X, U, out);
}

ctf_status_t ctf_fsw_command(const ctf_table_t *t, const double X[CTF_NX], const double Ufb[CTF_NU],
                             ctf_fsw_output_t *out)
{
    const double l = t->ctl.model.l;
    const double mw2 = t->m * t->omega * t->omega; /* m omega^2 [kg/s^2] */
    const double bmw2 = t->ctl.model.b * mw2;      /* b m omega^2 */
    ctf_charge_config_t qcfg;
    double U[CTF_NU], Ld, tl;
    ctf_status_t st;
    int i, lim;

    for (i = 0; i < CTF_NU; ++i) {
        U[i] = Ufb[i];
    }
    if (t->feedforward != 0u) { /* docs/control.md §7: U_ff = -B^+(Xr) f(Xr) */
        for (i = 0; i < CTF_NU; ++i) {
            U[i] += t->Uff[i];
        }
    }
    if (!ctf_la_vec_finite(U, CTF_NU)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < CTF_NU; ++i) {
        out->u[i] = U[i];
    }

    /* physical commands (docs/control.md §6, inverse of docs/model.md §3) */
    lim = 0;
    for (i = 0; i < 3; ++i) {
        out->thrust_N[i] = mw2 * l * U[i];
        lim |= clamp(&out->thrust_N[i], t->thrust_N);
    }
    if (lim) {
        out->flags |= CTF_FLAG_LIMIT_THRUST;
    }
    lim = 0;
    for (i = 0; i < 2; ++i) {
        out->torque_Nm[i] = bmw2 * U[3 + i];
        lim |= clamp(&out->torque_Nm[i], t->torque_Nm);
    }
    if (lim) {
        out->flags |= CTF_FLAG_LIMIT_TORQUE;
    }
    tl = bmw2 * l * U[5];
    out->coulomb_cmd_N = tl;

    /* charges (docs/model.md §4) with the assumed Debye length and Ld = eps l */
    qcfg = t->charge;
    Ld = X[CTF_IX_EPS] * l;
    st = ctf_charge_from_force(&qcfg, tl, Ld, &out->q_C[0], &out->q_C[1]);
    if (st != CTF_OK) {
        return (st == CTF_E_INPUT_DOMAIN || st == CTF_E_INPUT_NONFINITE) ? CTF_E_NUMERIC : st;
    }
    lim = clamp(&out->q_C[0], t->charge_C);
    lim |= clamp(&out->q_C[1], t->charge_C);
    if (lim) {
        out->flags |= CTF_FLAG_LIMIT_CHARGE;
    }
    st = ctf_charge_force(&qcfg, out->q_C[0], out->q_C[1], Ld, &out->coulomb_N);
    if (st != CTF_OK) {
        return CTF_E_NUMERIC;
    }
    if (!ctf_la_vec_finite(out->thrust_N, 3) || !ctf_la_vec_finite(out->torque_Nm, 2) ||
        !ctf_la_vec_finite(out->q_C, 2) || !ctf_la_isfinite(out->coulomb_N) ||
        !ctf_la_isfinite(out->coulomb_cmd_N)) {
        return CTF_E_NUMERIC;
    }
    return CTF_OK;
}

ctf_status_t ctf_fsw_step(ctf_fsw_t *ws, const ctf_fsw_input_t *in, ctf_fsw_output_t *out)
{
    ctf_status_t st;
    if (out == 0) {
        return CTF_E_ARG;
    }
    if (ws == 0 || in == 0) {
        ctf_fsw_safe_command(out, 0, CTF_E_ARG);
        return CTF_E_ARG;
    }
    if (!ws->initialized) {
        ctf_fsw_safe_command(out, 0, CTF_E_NOT_INIT);
        return CTF_E_NOT_INIT;
    }
    out->flags = 0;
    st = nominal(ws, in, out);
    if (st == CTF_OK) {
        out->status = CTF_OK;
        return CTF_OK;
    }
    ctf_fsw_safe_command(
        out, (st == CTF_E_INPUT_NONFINITE || st == CTF_E_INPUT_DOMAIN) ? CTF_FLAG_INPUT_ERROR : 0,
        st);
    return st;
}
