/*
 * ctf_oracle_thetad.c - dense reference theta-D step (ctf_oracle_thetad.h).
 */
#include "ctf_oracle_thetad.h"

#include <math.h>

/* C = zeta * C (in place). */
static void ref_scale_mat(ctf_mat_t *C, double zeta)
{
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C->m[i][j] *= zeta;
        }
    }
}

/* w->G1 = Bm0 R^-1 Bd^T + Bd R^-1 Bm0^T, w->G2 = Bd R^-1 Bd^T. */
static ctf_status_t ref_perturbation_gains(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w)
{
    ctf_status_t st = ctf_la_wdwt(&cfg->Bm0, cfg->Rinv, &w->Bd, &w->t1);
    if (st == CTF_OK) {
        st = ctf_la_plus_transpose(&w->t1, &w->G1);
    }
    if (st == CTF_OK) {
        st = ctf_la_wdwt(&w->Bd, cfg->Rinv, &w->Bd, &w->G2);
    }
    return st;
}

/* w->C1 = zeta1 (-T0 Ad - Ad^T T0 + T0 G1 T0)   (Eq. B.9-B.10, first order) */
static ctf_status_t ref_rhs1(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w)
{
    int i, j;
    ctf_status_t st = ctf_la_mul(&cfg->T0, &w->Ad, &w->t1); /* T0 Ad */
    if (st == CTF_OK) {
        st = ctf_la_mul(&cfg->T0, &w->G1, &w->t2); /* T0 G1 */
    }
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->t2, &cfg->T0, &w->C1); /* T0 G1 T0 */
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->C1.m[i][j] -= w->t1.m[i][j] + w->t1.m[j][i];
        }
    }
    ref_scale_mat(&w->C1, w->zeta[0]);
    return CTF_OK;
}

/* w->C2 = zeta2 (-T1 Ad - Ad^T T1 + T1 G0 T1 + T1 G1 T0 + T0 G1 T1 + T0 G2 T0)
 * (Eq. B.11-B.12, second order). */
static ctf_status_t ref_rhs2(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w)
{
    int i, j;
    ctf_status_t st;
    /* T0 G2 T0 -> C2 */
    st = ctf_la_mul(&cfg->T0, &w->G2, &w->t1);
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->t1, &cfg->T0, &w->C2);
    }
    /* T1 G0 T1 added */
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->T1, &cfg->G0, &w->t1);
    }
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->t1, &w->T1, &w->t2);
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->C2.m[i][j] += w->t2.m[i][j];
        }
    }
    /* T1 G1 T0 + (T1 G1 T0)^T = T1 G1 T0 + T0 G1 T1 (G1 symmetric) */
    st = ctf_la_mul(&w->T1, &w->G1, &w->t1);
    if (st == CTF_OK) {
        st = ctf_la_mul(&w->t1, &cfg->T0, &w->t2);
    }
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->C2.m[i][j] += w->t2.m[i][j] + w->t2.m[j][i];
        }
    }
    /* -(T1 Ad) - (T1 Ad)^T */
    st = ctf_la_mul(&w->T1, &w->Ad, &w->t1);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->C2.m[i][j] -= w->t1.m[i][j] + w->t1.m[j][i];
        }
    }
    ref_scale_mat(&w->C2, w->zeta[1]);
    return CTF_OK;
}

static void ref_zero_u(double U[CTF_NU])
{
    int i;
    for (i = 0; i < CTF_NU; ++i) {
        U[i] = 0.0;
    }
}

/* T of Acl^T T + T Acl = C by the table's Schur factors of D^-1 Acl D (ctf_thetad.h):
 * solve At^T Tt + Tt At = D C D (in w->t1), T = D^-1 Tt D^-1. */
static ctf_status_t ref_lyap_scaled(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w,
                                    const ctf_mat_t *C, ctf_mat_t *T)
{
    ctf_status_t st;
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->t1.m[i][j] = C->m[i][j] * (cfg->D[i] * cfg->D[j]);
        }
    }
    st = ctf_lyap_solve(&cfg->S, &cfg->Z, &w->t1, T, &w->lyap);
    if (st != CTF_OK) {
        return st;
    }
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            T->m[i][j] /= cfg->D[i] * cfg->D[j];
        }
    }
    return CTF_OK;
}

static ctf_status_t ref_step(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w, double tau,
                             const double X[CTF_NX], double U[CTF_NU])
{
    ctf_status_t st;
    int i, j;

    if (!ctf_la_isfinite(tau)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if (!(tau >= 0.0)) {
        return CTF_E_INPUT_DOMAIN;
    }
    if (cfg->design != CTF_FSW_DESIGN_THETA_D && cfg->design != CTF_FSW_DESIGN_LQR) {
        return CTF_E_UNSUPPORTED;
    }
    st = ctf_sdc_check_state(X);
    if (st != CTF_OK) {
        return st;
    }
    st = ctf_sdc_design(&cfg->model, cfg->sdc, X, cfg->Xr, &w->F);
    if (st == CTF_OK) {
        st = ctf_sdc_Bm(&cfg->model, X, &w->Bm);
    }
    if (st != CTF_OK) {
        return st;
    }

    if (cfg->design == CTF_FSW_DESIGN_LQR) {
        (void)ctf_la_copy(&cfg->T0, &w->P);
        w->zeta[0] = 0.0;
        w->zeta[1] = 0.0;
        (void)ctf_la_zero(&w->T1);
        (void)ctf_la_zero(&w->T2);
    } else {
        for (i = 0; i < 2; ++i) {
            w->zeta[i] = 1.0 - cfg->k[i] * exp(-cfg->c[i] * tau);
        }
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                w->Ad.m[i][j] = w->F.m[i][j] - cfg->A0.m[i][j];
            }
            for (j = 0; j < CTF_NM; ++j) {
                w->Bd.m[i][j] = w->Bm.m[i][j] - cfg->Bm0.m[i][j];
            }
        }
        st = ref_perturbation_gains(cfg, w);
        if (st == CTF_OK) {
            st = ref_rhs1(cfg, w);
        }
        if (st == CTF_OK) {
            st = ref_lyap_scaled(cfg, w, &w->C1, &w->T1);
        }
        /* The right-hand sides are symmetric, so are T1 and T2 (the solution is unique);
         * remove the rounding asymmetry before T1 enters the second-order terms. */
        if (st == CTF_OK) {
            st = ctf_la_symmetrize(&w->T1);
        }
        if (st == CTF_OK) {
            st = ref_rhs2(cfg, w);
        }
        if (st == CTF_OK) {
            st = ref_lyap_scaled(cfg, w, &w->C2, &w->T2);
        }
        if (st == CTF_OK) {
            st = ctf_la_symmetrize(&w->T2);
        }
        if (st != CTF_OK) {
            return (st == CTF_E_TABLE_SCHUR) ? CTF_E_NUMERIC : st;
        }
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                w->P.m[i][j] = cfg->T0.m[i][j] + w->T1.m[i][j] + w->T2.m[i][j];
            }
        }
        (void)ctf_la_symmetrize(&w->P); /* T0 is symmetric within the table tolerance */
    }
    if (!ctf_la_mat_finite(&w->P)) {
        return CTF_E_NUMERIC;
    }

    /* M = -R^-1 Bm(X)^T P e,  U = M[0..5]   (Eq. 54 and B.13) */
    for (i = 0; i < CTF_NX; ++i) {
        w->e[i] = X[i] - cfg->Xr[i];
    }
    st = ctf_la_matvec(&w->P, w->e, w->Pe);
    if (st != CTF_OK) {
        return st;
    }
    for (j = 0; j < CTF_NM; ++j) {
        double s = 0.0;
        for (i = 0; i < CTF_NX; ++i) {
            s += w->Bm.m[i][j] * w->Pe[i];
        }
        w->M[j] = -cfg->Rinv[j] * s;
    }
    if (!ctf_la_vec_finite(w->M, CTF_NM)) {
        return CTF_E_NUMERIC;
    }
    for (i = 0; i < CTF_NU; ++i) {
        U[i] = w->M[i];
    }
    return CTF_OK;
}

ctf_status_t ctf_tref_thetad_step(const ctf_thetad_config_t *cfg, ctf_tref_work_t *w, double tau,
                                  const double X[CTF_NX], double U[CTF_NU])
{
    ctf_status_t st = CTF_E_ARG;
    if (U == 0) {
        return CTF_E_ARG;
    }
    if (cfg != 0 && w != 0 && X != 0) {
        st = ref_step(cfg, w, tau, X, U);
    }
    if (st != CTF_OK) {
        ref_zero_u(U);
    }
    return st;
}
