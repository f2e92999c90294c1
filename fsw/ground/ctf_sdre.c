/*
 * ctf_sdre.c - the SDRE baseline controller (ctf_sdre.h).
 */
#include "ctf_sdre.h"

#include <stdio.h>
#include <string.h>

#include "ctf_sdc.h"

static void safe(ctf_fsw_output_t *out, ctf_status_t st)
{
    memset(out, 0, sizeof *out);
    out->flags = CTF_FLAG_SAFE;
    out->status = st;
}

ctf_gen_status_t ctf_sdre_step(const ctf_table_t *t, ctf_sdre_work_t *w, const double X[CTF_NX],
                               ctf_fsw_output_t *out, char *err, size_t errlen)
{
    ctf_gen_status_t gs;
    ctf_status_t st;
    double Pe[CTF_NX];
    int i, j;

    if (t == NULL || w == NULL || X == NULL || out == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    w->solves++;
    gs = ctf_gen_sdre(t, X, &w->P, &w->info, err, errlen);
    if (gs != CTF_GEN_OK) {
        w->failures++;
        safe(out, CTF_E_NUMERIC);
        return gs;
    }
    st = ctf_sdc_Bm(&t->ctl.model, X, &w->Bm);
    if (st != CTF_OK) {
        snprintf(err, errlen, "SDRE: Bm(X): %s", ctf_status_str(st));
        w->failures++;
        safe(out, st);
        return CTF_GEN_EINPUT;
    }
    for (i = 0; i < CTF_NX; ++i) {
        w->e[i] = X[i] - t->ctl.Xr[i];
    }
    for (i = 0; i < CTF_NX; ++i) {
        double s = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            s += w->P.m[i][j] * w->e[j];
        }
        Pe[i] = s;
    }
    /* M = -R^-1 Bm^T P e; only U = M[0..5] is applied */
    for (i = 0; i < CTF_NU; ++i) {
        double s = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            s += w->Bm.m[j][i] * Pe[j];
        }
        w->U[i] = -t->ctl.Rinv[i] * s;
    }
    out->flags = 0;
    st = ctf_fsw_command(t, X, w->U, out);
    if (st != CTF_OK) {
        snprintf(err, errlen, "SDRE: command: %s", ctf_status_str(st));
        w->failures++;
        safe(out, st);
        return CTF_GEN_ECHECK;
    }
    out->status = CTF_OK;
    return CTF_GEN_OK;
}
