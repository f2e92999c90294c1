/*
 * test_fsw_fastpath.c - the structure-exploiting theta-D step (fsw/core/ctf_thetad.c)
 * against the dense reference of its own (tests/oracle/ctf_oracle_thetad.c: no product
 * function, its own F(X) / F_e(X), Bm(X) and state check from the docs, dense products, two
 * Lyapunov solves by LAPACKE dgees + dtrsyl on its own Schur form, P = T0 + T1 + T2):
 *  - on three tables (paper.json; the stable Bryson-weight variant of tests/py/test_sil.py,
 *    whose T0 spans 12 decades; the default design paper-tuned.json with F_e), at 2000 states
 *    spread from 1e-4 to 1 of a mixed perturbation of X0 and at times tau from 0 to 100:
 *    U agrees to 1e-13 of the size of its terms (R^-1 |B| |P| |e|) and of max|U| on the
 *    tables with the closed-form F(X); with F_e to 1e-11, the rounding of the divided
 *    differences (see U_TOL_FE); P to 1e-12 relative; T1 and T2 to 1e-8 of their norms (see
 *    T_TOL);
 *  - the LQR design agrees exactly in structure (P = T0);
 *  - rejected inputs give the same status and U = 0;
 *  - the step's table constants (ctf_thetad_prepare): W^T against the product written out,
 *    and a work struct prepared for another table is prepared again by the step;
 *  - the structure the fast path relies on is enforced by the table validation: a Bm0
 *    entry off B's pattern or a G0 off-diagonal entry is CTF_E_TABLE_MODEL.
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
#include "ctf_test_fsw.h"
#include "ctf_oracle_thetad.h"
#include "ctf_thetad.h"

#define N CTF_NX
#define TOL 1e-12
/* U against the reference, relative to the size of its terms, with the closed-form F(X): two
 * roundings of the same sums (n eps of the terms, n = 12..18) */
#define U_TOL 1e-13
/* With F_e (docs/design.md §3) each column is a difference of accelerations whose terms are
 * O(1) divided by the offset X_j - Xr_j: two independent evaluations of a(X) that differ by
 * one rounding of those terms (2.2e-16) give columns that differ by 2.2e-16 / |X_j - Xr_j|,
 * 2e-12 for the smallest long offsets of paper-tuned.json (x', y': 1e-4); the same relative
 * size reaches U through T1. The flight code's own F_e carries this rounding, so no
 * independent reference can agree more closely. */
#define U_TOL_FE 1e-11
/* T1 and T2 of two backward-stable Lyapunov solvers in different Schur bases (the table's
 * Z, S against the reference's own dgees): the closed loop is far from normal (eigenvalues
 * from -3.4 to -9e3 with weights over 12 to 40 decades), so the operator's condition number
 * times the rounding of its entries is well above n eps; what flies, U, is held above. */
#define T_TOL 1e-8
#define NSTATES 2000

static ctf_table_t g_paper, g_stable, g_tuned;
static ctf_thetad_work_t g_fast;
static ctf_thetad_diag_t g_diag;
static ctf_tref_work_t g_ref;

static void close_or_fail(double got, double want, double tol)
{
    if (!(fabs(got - want) <= tol * fabs(want))) {
        print_error("got %.17g, want %.17g\n", got, want);
        fail();
    }
}

/* The stable scenario of tests/py/test_sil.py (stable_scenario): Bryson-rule weights on
 * physical scales, small initial offset, zero rates, feed-forward on. */
static int stable_table(ctf_table_t *t)
{
    static ctf_scenario_t s, p;
    static ctf_gen_report_t rep;
    static char sets[40][160];
    const char *ptr[40];
    char err[1024];
    int n = 0, i;
    if (ctf_tf_paper_scenario(&p) != 0) {
        return -1;
    }
    {
        const double l = p.l_m, w = p.omega, m = p.m1 + p.m2, b = p.m1 * p.m2 / (m * m);
        const double mw2 = m * w * w;
        const double pos = 20e3 / l, vel = 0.06 / (w * l), ang = 0.0065, angr = 1.2e-6 / w;
        const double eps = 0.075 / l, epsr = 5e-5 / (w * l);
        const double thr = 1e-3 / (mw2 * l), tq = 9e-6 / (b * mw2), cf = 1.2e-4 / (b * mw2 * l);
        const double q[N] = { pos, pos, pos, ang, ang, eps, vel, vel, vel, angr, angr, epsr };
        const double r[CTF_NU] = { thr, thr, thr, tq, tq, cf };
        for (i = 0; i < N; ++i) {
            (void)snprintf(sets[n++], sizeof sets[0], "control.Q[%d]=%.17g", i,
                           1.0 / (q[i] * q[i]));
        }
        for (i = 0; i < CTF_NU; ++i) {
            (void)snprintf(sets[n++], sizeof sets[0], "control.R_u[%d]=%.17g", i,
                           1.0 / (r[i] * r[i]));
        }
    }
    (void)snprintf(sets[n++], sizeof sets[0], "control.rho=1800");
    (void)snprintf(sets[n++], sizeof sets[0], "control.feedforward=true");
    (void)snprintf(sets[n++], sizeof sets[0],
                   "initial={\"dpos_km\": [-5, 3, -3], \"alpha\": 0.01, \"beta\": 0.01, "
                   "\"Ld_m\": 34.5, \"rates\": [0, 0, 0, 0, 0, 0]}");
    for (i = 0; i < n; ++i) {
        ptr[i] = sets[i];
    }
    if (ctf_scenario_load_overrides(CTF_TF_PAPER, ptr, n, &s, err, sizeof err) != CTF_SCN_OK ||
        ctf_gen_build(&s, t, &rep, err, sizeof err) != CTF_GEN_OK) {
        fprintf(stderr, "stable_table: %s\n", err);
        return -1;
    }
    return 0;
}

/* The default design, harness/scenarios/paper-tuned.json: Bryson weights over 40 decades,
 * the design matrix F_e about the target (docs/design.md). */
static int tuned_table(ctf_table_t *t)
{
    static ctf_scenario_t s;
    static ctf_gen_report_t rep;
    char err[1024];
    if (ctf_scenario_load("harness/scenarios/paper-tuned.json", &s, err, sizeof err) !=
            CTF_SCN_OK ||
        ctf_gen_build(&s, t, &rep, err, sizeof err) != CTF_GEN_OK) {
        fprintf(stderr, "tuned_table: %s\n", err);
        return -1;
    }
    return 0;
}

static int setup(void **state)
{
    (void)state;
    if (ctf_tf_paper_table(&g_paper) != 0 || tuned_table(&g_tuned) != 0) {
        return -1;
    }
    return stable_table(&g_stable);
}

static double rel(const double *a, const double *b, int n)
{
    double d = 0.0, m = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        d = fmax(d, fabs(a[i] - b[i]));
        m = fmax(m, fabs(b[i]));
    }
    return m > 0.0 ? d / m : d;
}

static double rel_mat(const ctf_mat_t *a, const ctf_mat_t *b)
{
    return rel(&a->m[0][0], &b->m[0][0], N * N);
}

/* max_j |Uf_j - Ur_j| / s_j with s_j = R^-1_j |B_jj| sum_k |P_{6+j,k} e_k| (reference P,
 * e): the size of the terms whose sum is U_j, the yardstick of its rounding (U itself can
 * be much smaller than its terms near the target). */
static double u_err(const ctf_thetad_config_t *c, const double *Uf, const double *Ur)
{
    double worst = 0.0;
    int j, k;
    for (j = 0; j < CTF_NU; ++j) {
        double sc = 0.0;
        for (k = 0; k < N; ++k) {
            sc += fabs(g_ref.P.m[6 + j][k] * g_ref.e[k]);
        }
        sc *= c->Rinv[j] * fabs(g_ref.Bm.m[6 + j][j]);
        worst = fmax(worst, sc > 0.0 ? fabs(Uf[j] - Ur[j]) / sc : fabs(Uf[j] - Ur[j]));
    }
    return worst;
}

/* Fast vs dense at NSTATES states of table t; returns the worst relative differences. */
static void compare_on(const ctf_table_t *t, const char *name, double utol)
{
    static const double taus[] = { 0.0, 1e-3, 0.05, 0.3, 1.0, 100.0 };
    const double e0 = t->X0[CTF_IX_EPS];
    ctf_tf_rng_t rng;
    double wu = 0.0, wur = 0.0, wp = 0.0, wt1 = 0.0, wt2 = 0.0;
    int k, i;
    ctf_tf_rng_seed(&rng, 7u);
    for (k = 0; k < NSTATES; ++k) {
        const double scale[N] = { 1e-3, 1e-3, 1e-3, 0.1,  0.1,  0.2 * e0,
                                  1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-3 * e0 };
        const double delta = pow(10.0, ctf_tf_uniform(&rng, -4.0, 0.0));
        const double tau = taus[k % 6];
        double X[N], Uf[CTF_NU], Ur[CTF_NU];
        for (i = 0; i < N; ++i) {
            X[i] = t->X0[i] + delta * scale[i] * ctf_tf_uniform(&rng, -1.0, 1.0);
        }
        assert_int_equal(ctf_thetad_step(&t->ctl, &g_fast, tau, X, Uf), CTF_OK);
        assert_int_equal(ctf_tref_thetad_step(&t->ctl, t->Q, &g_ref, tau, X, Ur), CTF_OK);
        assert_int_equal(ctf_thetad_diag(&t->ctl, &g_fast, &g_diag), CTF_OK);
        wu = fmax(wu, u_err(&t->ctl, Uf, Ur));
        wur = fmax(wur, rel(Uf, Ur, CTF_NU));
        wp = fmax(wp, rel_mat(&g_diag.P, &g_ref.P));
        if (tau > 0.0) { /* at tau = 0 with k = 1, zeta = 0: T1 = T2 = 0 in both */
            wt1 = fmax(wt1, rel_mat(&g_diag.T1, &g_ref.T1));
            wt2 = fmax(wt2, rel_mat(&g_diag.T2, &g_ref.T2));
        }
        assert_true(fabs(g_fast.zeta[0] - g_ref.zeta[0]) <= 0.0);
    }
    print_message("[ figure ] fast vs dense (%s, %d states): U %.3e of its terms (%.3e of max|U|), "
                  "P %.3e, T1 %.3e, T2 %.3e (max relative)\n",
                  name, NSTATES, wu, wur, wp, wt1, wt2);
    assert_true(wu <= utol);
    assert_true(wur <= utol);
    assert_true(wp <= TOL);
    assert_true(wt1 <= T_TOL); /* relative to ||T1||, which is ~1e-3 ||T0|| or less */
    assert_true(wt2 <= T_TOL);
}

static void test_paper_table(void **state)
{
    (void)state;
    compare_on(&g_paper, "paper.json", U_TOL);
}

static void test_tuned_table(void **state)
{
    (void)state;
    assert_int_equal((int)g_tuned.ctl.sdc, (int)CTF_FSW_SDC_TARGET);
    compare_on(&g_tuned, "paper-tuned.json (F_e)", U_TOL_FE);
}

static void test_stable_table(void **state)
{
    (void)state;
    compare_on(&g_stable, "stable Bryson weights", U_TOL);
}

static void test_lqr_design(void **state)
{
    ctf_thetad_config_t lqr = g_paper.ctl;
    double X[N], Uf[CTF_NU], Ur[CTF_NU];
    int i;
    (void)state;
    lqr.design = CTF_FSW_DESIGN_LQR;
    for (i = 0; i < N; ++i) {
        X[i] = g_paper.X0[i] * (1.0 + 1e-3 * (double)(i + 1));
    }
    assert_int_equal(ctf_thetad_step(&lqr, &g_fast, 5.0, X, Uf), CTF_OK);
    assert_int_equal(ctf_tref_thetad_step(&lqr, g_paper.Q, &g_ref, 5.0, X, Ur), CTF_OK);
    assert_true(rel(Uf, Ur, CTF_NU) <= U_TOL);
    assert_int_equal(ctf_thetad_diag(&lqr, &g_fast, &g_diag), CTF_OK);
    assert_true(ctf_la_maxabs(&g_diag.T1) <= 0.0 && ctf_la_maxabs(&g_diag.T2) <= 0.0);
}

static void test_rejections_match(void **state)
{
    double X[N], Uf[CTF_NU], Ur[CTF_NU];
    ctf_thetad_config_t bad = g_paper.ctl;
    int i;
    (void)state;
    memcpy(X, g_paper.X0, sizeof X);
    X[CTF_IX_EPS] = -1e-8;
    assert_int_equal(ctf_thetad_step(&g_paper.ctl, &g_fast, 1.0, X, Uf),
                     ctf_tref_thetad_step(&g_paper.ctl, g_paper.Q, &g_ref, 1.0, X, Ur));
    X[CTF_IX_EPS] = NAN;
    assert_int_equal(ctf_thetad_step(&g_paper.ctl, &g_fast, 1.0, X, Uf), CTF_E_INPUT_NONFINITE);
    memcpy(X, g_paper.X0, sizeof X);
    assert_int_equal(ctf_thetad_step(&g_paper.ctl, &g_fast, -1.0, X, Uf), CTF_E_INPUT_DOMAIN);
    /* a non-Hurwitz closed loop is a numeric failure: the flight step solves with the
     * table's S (a zero diagonal entry: s_ii + s_ii = 0), the reference with its own Schur
     * form of the table's Acl (here the zero matrix) */
    bad.S.m[N - 1][N - 1] = 0.0;
    assert_int_equal(ctf_thetad_step(&bad, &g_fast, 1.0, X, Uf), CTF_E_NUMERIC);
    memset(&bad.Acl, 0, sizeof bad.Acl);
    assert_int_equal(ctf_tref_thetad_step(&bad, g_paper.Q, &g_ref, 1.0, X, Ur), CTF_E_NUMERIC);
    for (i = 0; i < CTF_NU; ++i) {
        assert_true(fabs(Uf[i]) <= 0.0);
    }
}

/* The step's table constants (ctf_thetad_prepare): W^T against the product written out here,
 * rows 6..11 of (D T0 D) Z, relative to the size of its terms; a work struct prepared for
 * one table and then stepped with another re-prepares (the same U, bit for bit, as a work
 * struct used with that table alone); a NULL argument is CTF_E_ARG. */
static void test_prepared_constants(void **state)
{
    static ctf_thetad_work_t w1, w2;
    const ctf_thetad_config_t *c = &g_tuned.ctl;
    double X[N], U1[CTF_NU], U2[CTF_NU], worst = 0.0;
    int r, j, k, i;
    (void)state;
    assert_int_equal(ctf_thetad_prepare(NULL, &w1), CTF_E_ARG);
    assert_int_equal(ctf_thetad_prepare(c, NULL), CTF_E_ARG);
    assert_int_equal(ctf_thetad_prepare(c, &w1), CTF_OK);
    assert_ptr_equal(w1.prep, c);
    for (r = 0; r < CTF_THETAD_AD_ROWS; ++r) {
        for (j = 0; j < N; ++j) {
            double sum = 0.0, size = 0.0;
            for (k = 0; k < N; ++k) {
                const double t = c->D[k] * c->T0.m[k][CTF_THETAD_AD_ROW0 + r] *
                                 c->D[CTF_THETAD_AD_ROW0 + r] * c->Z.m[k][j];
                sum += t;
                size += fabs(t);
            }
            worst = fmax(worst, fabs(w1.WT[r][j] - sum) / size);
        }
    }
    for (i = 0; i < N; ++i) {
        close_or_fail(w1.g0[i], c->G0.m[i][i] / (c->D[i] * c->D[i]), 1e-15);
    }
    print_message("[ figure ] prepared W^T vs the product written out: %.3e of its terms\n", worst);
    assert_true(worst <= 1e-15);
    for (i = 0; i < N; ++i) {
        X[i] = g_tuned.X0[i] + 1e-3 * (double)(i + 1) * (fabs(g_tuned.X0[i]) + 1e-3);
    }
    assert_int_equal(ctf_thetad_prepare(&g_paper.ctl, &w2), CTF_OK);
    assert_int_equal(ctf_thetad_step(c, &w1, 2.0, X, U1), CTF_OK);
    assert_int_equal(ctf_thetad_step(c, &w2, 2.0, X, U2), CTF_OK); /* prepared for paper.json */
    assert_ptr_equal(w2.prep, c);
    assert_memory_equal(U1, U2, sizeof U1);
}

static void test_structure_is_validated(void **state)
{
    static ctf_table_t t;
    static ctf_table_work_t w;
    (void)state;
    assert_int_equal(ctf_thetad_check_structure(&g_paper.ctl), CTF_OK);
    assert_int_equal(ctf_table_validate(&g_paper, &w), CTF_OK);
    t = g_paper;
    t.ctl.Bm0.m[9][4] = 1e-30; /* off B's diagonal: the model check's tolerance passes it */
    assert_int_equal(ctf_thetad_check_structure(&t.ctl), CTF_E_TABLE_MODEL);
    assert_int_equal(ctf_table_validate(&t, &w), CTF_E_TABLE_MODEL);
    t = g_paper;
    t.ctl.Bm0.m[2][8] = 1.0 + 1e-15; /* the identity block, not exactly 1 */
    assert_int_equal(ctf_thetad_check_structure(&t.ctl), CTF_E_TABLE_MODEL);
    t = g_paper;
    t.ctl.G0.m[3][4] = 1e-300; /* G0 not exactly diagonal (symmetric, tiny) */
    t.ctl.G0.m[4][3] = 1e-300;
    assert_int_equal(ctf_thetad_check_structure(&t.ctl), CTF_E_TABLE_MODEL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_paper_table),
        cmocka_unit_test(test_stable_table),
        cmocka_unit_test(test_tuned_table),
        cmocka_unit_test(test_lqr_design),
        cmocka_unit_test(test_rejections_match),
        cmocka_unit_test(test_prepared_constants),
        cmocka_unit_test(test_structure_is_validated),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
