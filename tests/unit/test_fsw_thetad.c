/*
 * test_fsw_thetad.c - the theta-D controller (fsw/core/ctf_thetad.c) on the paper
 * scenario's table (built by the ground tool):
 *  - Riccati residual of T0 (recomputed here) < 1e-10 relative;
 *  - T1, T2 solve their Lyapunov equations (Eqs. B.9-B.12) with the right-hand sides of
 *    docs/control.md §4 evaluated here to < 1e-10 relative;
 *  - at tau = 0 with k_i = 1 (zeta = 0) the command is the LQR law -R^-1 Bm(X)^T T0 e (Eq. 63),
 *    computed here; the LQR design gives it at any tau;
 *  - with zeta = 1 (tau = 100), T0 + T1 + T2 approaches the SDRE solution P(X) (ground
 *    tool's Riccati solver at F(X), Bm(X)) with an error O(delta^3): halving delta divides
 *    the error by ~8.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_ground.h"
#include "ctf_sdc.h"
#include "ctf_test_fsw.h"
#include "ctf_thetad.h"

#define N CTF_NX
#define NN (CTF_NX * CTF_NX)

static ctf_table_t g_table;
static ctf_thetad_work_t g_work;
static ctf_thetad_diag_t g_diag;

static int setup(void **state)
{
    (void)state;
    return ctf_tf_paper_table(&g_table);
}

/* A state away from X0 along a mixed direction (position, angles, length, rates). */
static void direction(const ctf_table_t *t, double d[N])
{
    double e0 = t->X0[CTF_IX_EPS];
    const double dd[N] = { 1e-3, -1e-3, 5e-4,  0.1,  -0.1, 0.2 * e0,
                           1e-3, 1e-3,  -1e-3, 1e-2, 1e-2, 1e-3 * e0 };
    memcpy(d, dd, sizeof dd);
}

static void state_at(const ctf_table_t *t, double delta, double X[N])
{
    double d[N];
    int i;
    direction(t, d);
    for (i = 0; i < N; ++i) {
        X[i] = t->X0[i] + delta * d[i];
    }
}

static void test_riccati_residual_T0(void **state)
{
    double A[NN], G[NN], Q[NN], T[NN], res;
    (void)state;
    res = ctf_tf_table_riccati(&g_table, A, G, Q, T);
    print_message("[ figure ] paper.json: Riccati residual of T0 %.3e (relative to ||Q||_F)\n",
                  res);
    assert_true(res < 1e-10);
}

/* B(X) rows 6..11 diagonal, written here from docs/control.md §1. */
static void bm_here(const ctf_table_t *t, const double X[N], double Bm[N][CTF_NM])
{
    double Ld = X[CTF_IX_EPS] * t->ctl.model.l, cb = cos(X[CTF_IX_BETA]);
    double d[CTF_NU] = { 1, 1, 1, 1.0 / (Ld * Ld * cb * cb), 1.0 / (Ld * Ld), 1 };
    int i;
    memset(Bm, 0, sizeof(double) * N * CTF_NM);
    for (i = 0; i < CTF_NU; ++i) {
        Bm[6 + i][i] = d[i];
        Bm[i][6 + i] = 1.0;
    }
}

/* Right-hand sides of docs/control.md §4 written out with flat arrays and long double. */
static void rhs_here(const ctf_table_t *t, const double X[N], double zeta1, double zeta2,
                     const double *T1, double *C1, double *C2)
{
    const ctf_thetad_config_t *c = &t->ctl;
    double Ad[NN], G1[NN], G2[NN], T0[NN], G0[NN], W1[NN], W2[NN], W3[NN], W4[NN], W5[NN];
    double Bm[N][CTF_NM], Bd[N][CTF_NM];
    ctf_mat_t F;
    int i, j, k;
    assert_int_equal(ctf_sdc_F(&c->model, X, &F), CTF_OK);
    bm_here(t, X, Bm);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            Ad[i * N + j] = F.m[i][j] - c->A0.m[i][j];
        }
        for (j = 0; j < CTF_NM; ++j) {
            Bd[i][j] = Bm[i][j] - c->Bm0.m[i][j];
        }
    }
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            long double g1 = 0.0L, g2 = 0.0L;
            for (k = 0; k < CTF_NM; ++k) {
                g1 += (long double)c->Bm0.m[i][k] * c->Rinv[k] * Bd[j][k] +
                      (long double)Bd[i][k] * c->Rinv[k] * c->Bm0.m[j][k];
                g2 += (long double)Bd[i][k] * c->Rinv[k] * Bd[j][k];
            }
            G1[i * N + j] = (double)g1;
            G2[i * N + j] = (double)g2;
        }
    }
    ctf_tf_from_mat(&c->T0, T0);
    ctf_tf_from_mat(&c->G0, G0);
    /* C1 = zeta1 (-T0 Ad - Ad^T T0 + T0 G1 T0) */
    ctf_tf_mul(N, T0, Ad, W1);
    ctf_tf_mul(N, T0, G1, W2);
    ctf_tf_mul(N, W2, T0, W3);
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            C1[i * N + j] = zeta1 * (-W1[i * N + j] - W1[j * N + i] + W3[i * N + j]);
        }
    }
    if (T1 == NULL || C2 == NULL) {
        return;
    }
    /* C2 = zeta2 (-T1 Ad - Ad^T T1 + T1 G0 T1 + T1 G1 T0 + T0 G1 T1 + T0 G2 T0) */
    ctf_tf_mul(N, T1, Ad, W1);
    ctf_tf_mul(N, T1, G0, W2);
    ctf_tf_mul(N, W2, T1, W3); /* T1 G0 T1 */
    ctf_tf_mul(N, T1, G1, W2);
    ctf_tf_mul(N, W2, T0, W4); /* T1 G1 T0 */
    ctf_tf_mul(N, T0, G1, W2);
    ctf_tf_mul(N, W2, T1, W5); /* T0 G1 T1 */
    ctf_tf_mul(N, T0, G2, W2);
    ctf_tf_mul(N, W2, T0, G1); /* T0 G2 T0 (G1 reused) */
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            int ij = i * N + j;
            C2[ij] = zeta2 * (-W1[ij] - W1[j * N + i] + W3[ij] + W4[ij] + W5[ij] + G1[ij]);
        }
    }
}

static void test_lyapunov_terms(void **state)
{
    double X[N], U[CTF_NU], C1[NN], C2[NN], T1[NN], T2[NN], Acl[NN], tau = 0.05;
    double z1, z2, r1, r2;
    (void)state;
    state_at(&g_table, 1.0, X);
    assert_int_equal(ctf_thetad_step(&g_table.ctl, &g_work, tau, X, U), CTF_OK);
    assert_int_equal(ctf_thetad_diag(&g_table.ctl, &g_work, &g_diag), CTF_OK);
    z1 = 1.0 - g_table.ctl.k[0] * exp(-g_table.ctl.c[0] * tau);
    z2 = 1.0 - g_table.ctl.k[1] * exp(-g_table.ctl.c[1] * tau);
    assert_true(fabs(g_work.zeta[0] - z1) <= 1e-15 && fabs(g_work.zeta[1] - z2) <= 1e-15);
    ctf_tf_from_mat(&g_diag.T1, T1);
    ctf_tf_from_mat(&g_diag.T2, T2);
    ctf_tf_from_mat(&g_table.ctl.Acl, Acl);
    /* the right-hand sides of docs/control.md §4 written here; the step forms them in Schur
     * coordinates from the structure, so T1, T2 solving the equations with THESE
     * right-hand sides checks both the right-hand sides and the solves */
    rhs_here(&g_table, X, z1, z2, T1, C1, C2);
    r1 = ctf_tf_lyap_residual(N, Acl, T1, C1);
    r2 = ctf_tf_lyap_residual(N, Acl, T2, C2);
    print_message("[ figure ] online Lyapunov: residual T1 %.3e, T2 %.3e against the formula "
                  "right-hand sides (relative to ||C||); ||T1||/||T0|| %.3e, ||T2||/||T0|| %.3e\n",
                  r1, r2, ctf_tf_norm(N, T1) / ctf_la_norm_fro(&g_table.ctl.T0),
                  ctf_tf_norm(N, T2) / ctf_la_norm_fro(&g_table.ctl.T0));
    assert_true(r1 < 1e-10);
    assert_true(r2 < 1e-10);
}

/* -R^-1 Bm(X)^T P e, U = first CTF_NU entries, written here. */
static void law_here(const ctf_table_t *t, const double X[N], const double *P, double U[CTF_NU])
{
    double Bm[N][CTF_NM], e[N], Pe[N];
    int i, j;
    bm_here(t, X, Bm);
    for (i = 0; i < N; ++i) {
        e[i] = X[i] - t->ctl.Xr[i];
    }
    for (i = 0; i < N; ++i) {
        long double s = 0.0L;
        for (j = 0; j < N; ++j) {
            s += (long double)P[i * N + j] * e[j];
        }
        Pe[i] = (double)s;
    }
    for (j = 0; j < CTF_NU; ++j) {
        long double s = 0.0L;
        for (i = 0; i < N; ++i) {
            s += (long double)Bm[i][j] * Pe[i];
        }
        U[j] = -t->ctl.Rinv[j] * (double)s;
    }
}

static void check_u(const double *got, const double *want, double tol)
{
    double nmax = 0.0;
    int i;
    for (i = 0; i < CTF_NU; ++i) {
        nmax = fmax(nmax, fabs(want[i]));
    }
    for (i = 0; i < CTF_NU; ++i) {
        if (!(fabs(got[i] - want[i]) <= tol * nmax)) {
            print_error("U[%d] = %.17g, want %.17g\n", i, got[i], want[i]);
            fail();
        }
    }
}

static void test_tau0_is_lqr(void **state)
{
    double X[N], U[CTF_NU], Uw[CTF_NU], T0[NN];
    static ctf_thetad_config_t lqr;
    (void)state;
    assert_true(fabs(g_table.ctl.k[0] - 1.0) <= 0.0 && fabs(g_table.ctl.k[1] - 1.0) <= 0.0);
    state_at(&g_table, 1.0, X);
    ctf_tf_from_mat(&g_table.ctl.T0, T0);
    law_here(&g_table, X, T0, Uw);
    assert_int_equal(ctf_thetad_step(&g_table.ctl, &g_work, 0.0, X, U), CTF_OK);
    check_u(U, Uw, 1e-13);
    /* a little later the nonlinear terms are in: the law differs */
    assert_int_equal(ctf_thetad_step(&g_table.ctl, &g_work, 1.0, X, U), CTF_OK);
    assert_false(fabs(U[0] - Uw[0]) <= 1e-6 * fabs(Uw[0]));
    /* the LQR design is T0 at any time */
    lqr = g_table.ctl;
    lqr.design = CTF_FSW_DESIGN_LQR;
    assert_int_equal(ctf_thetad_step(&lqr, &g_work, 100.0, X, U), CTF_OK);
    check_u(U, Uw, 1e-13);
    print_message("[ figure ] tau = 0 law = LQR: U = (%.6e %.6e %.6e %.6e %.6e %.6e)\n", U[0], U[1],
                  U[2], U[3], U[4], U[5]);
}

static void test_sdre_cube(void **state)
{
    const double deltas[] = { 0.4, 0.2, 0.1, 0.05 };
    double err[4], ratio[3];
    int k, i;
    (void)state;
    for (k = 0; k < 4; ++k) {
        double X[N], U[CTF_NU], Pt[NN], Ps[NN], T0[NN];
        ctf_mat_t P;
        ctf_care_info_t info;
        char msg[512];
        state_at(&g_table, deltas[k], X);
        assert_int_equal(ctf_thetad_step(&g_table.ctl, &g_work, 100.0, X, U), CTF_OK);
        assert_true(fabs(g_work.zeta[0] - 1.0) <= 1e-300 && fabs(g_work.zeta[1] - 1.0) <= 1e-300);
        assert_int_equal(ctf_thetad_diag(&g_table.ctl, &g_work, &g_diag), CTF_OK);
        assert_int_equal(ctf_gen_sdre(&g_table, X, &P, &info, msg, sizeof msg), CTF_GEN_OK);
        assert_true(info.residual < 1e-12);
        ctf_tf_from_mat(&g_diag.P, Pt);
        ctf_tf_from_mat(&P, Ps);
        err[k] = ctf_tf_diff(N, Pt, Ps) / ctf_tf_norm(N, Ps);
        ctf_tf_from_mat(&g_table.ctl.T0, T0);
        print_message("[ figure ] SDRE: delta %.3f  ||T0+T1+T2 - P_SDRE||/||P_SDRE|| = %.6e"
                      "  (||T0 - P_SDRE||/||P_SDRE|| = %.3e)\n",
                      deltas[k], err[k], ctf_tf_diff(N, T0, Ps) / ctf_tf_norm(N, Ps));
    }
    for (i = 0; i < 3; ++i) {
        ratio[i] = err[i] / err[i + 1];
    }
    print_message("[ figure ] SDRE cube ratios (delta halved): %.3f %.3f %.3f\n", ratio[0],
                  ratio[1], ratio[2]);
    for (i = 0; i < 3; ++i) {
        assert_true(ratio[i] > 6.0 && ratio[i] < 10.0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_riccati_residual_T0),
        cmocka_unit_test(test_lyapunov_terms),
        cmocka_unit_test(test_tau0_is_lqr),
        cmocka_unit_test(test_sdre_cube),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
