/*
 * test_gen_care.c - the ground tool (fsw/ground): the Riccati solver against closed forms
 * (decoupled scalar Riccati equations hidden by a random orthogonal change of basis, with
 * coefficients spanning many decades); the paper table's checks recomputed here with
 * LAPACKE (residual, dpotrf, dgeev); x_L2 against the plant library and Table 1's check
 * value; the SDRE at X0 equals T0; scenario variants the flight core cannot fly; check
 * failures; table files.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lapacke.h>

#include "ctf_ground.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_test_fsw.h"

#define N CTF_NX
#define NN (CTF_NX * CTF_NX)

static ctf_table_t g_table;

static int setup(void **state)
{
    (void)state;
    return ctf_tf_paper_table(&g_table);
}

/* Random orthogonal U (QR of a random matrix). */
static void random_orthogonal(ctf_tf_rng_t *r, double *U)
{
    double tau[N];
    int i;
    for (i = 0; i < NN; ++i) {
        U[i] = ctf_tf_uniform(r, -1.0, 1.0);
    }
    assert_int_equal(LAPACKE_dgeqrf(LAPACK_ROW_MAJOR, N, N, U, N, tau), 0);
    assert_int_equal(LAPACKE_dorgqr(LAPACK_ROW_MAJOR, N, N, N, U, N, tau), 0);
}

/* U diag(d) U^T */
static void conj_diag(const double *U, const double *d, double *M)
{
    int i, j, k;
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            long double s = 0.0L;
            for (k = 0; k < N; ++k) {
                s += (long double)U[i * N + k] * d[k] * U[j * N + k];
            }
            M[i * N + j] = (double)s;
        }
    }
}

/* Closed-form test problems: n decoupled scalar equations 2 a t - g t^2 + q = 0 (stabilising
 * root t = (a + sqrt(a^2 + g q)) / g), mixed by a random orthogonal U, then state-scaled by
 * D (d_i over `dspan` decades, like eps ~ 1e-7 in the flight problem):
 *   A = D A_b D^-1, G = D G_b D, Q = D^-1 Q_b D^-1  =>  T = D^-1 T_b D^-1.
 * The error is measured in the scaled norm ||D (T - T_exact) D|| / ||T_b||. */
static void test_care_closed_form(void **state)
{
    ctf_tf_rng_t r;
    double worst = 0.0, worst_res = 0.0;
    int n;
    (void)state;
    ctf_tf_rng_seed(&r, 99u);
    for (n = 0; n < 30; ++n) {
        double U[NN], a[N], g[N], q[N], t[N], d[N], Ab[NN], Gb[NN], Qb[NN], Tb[NN], Tg[NN];
        double span = (n < 10) ? 1.0 : 2.0, dspan = (n < 20) ? 0.0 : 8.0;
        ctf_mat_t A, G, Q, T;
        ctf_care_info_t info;
        char err[256];
        double e;
        int i, j;
        random_orthogonal(&r, U);
        for (i = 0; i < N; ++i) {
            a[i] = ctf_tf_uniform(&r, -3.0, 3.0); /* unstable modes too */
            g[i] = pow(10.0, ctf_tf_uniform(&r, -span, span));
            q[i] = pow(10.0, ctf_tf_uniform(&r, -span, span));
            t[i] = (a[i] + sqrt(a[i] * a[i] + g[i] * q[i])) / g[i];
            d[i] = pow(10.0, ctf_tf_uniform(&r, -dspan, 0.0));
        }
        conj_diag(U, a, Ab);
        conj_diag(U, g, Gb);
        conj_diag(U, q, Qb);
        conj_diag(U, t, Tb);
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                A.m[i][j] = d[i] * Ab[i * N + j] / d[j];
                G.m[i][j] = d[i] * Gb[i * N + j] * d[j];
                Q.m[i][j] = Qb[i * N + j] / (d[i] * d[j]);
            }
        }
        (void)ctf_la_symmetrize(&G);
        (void)ctf_la_symmetrize(&Q);
        assert_int_equal(ctf_care_solve(&A, &G, &Q, &T, &info, err, sizeof err), CTF_GEN_OK);
        for (i = 0; i < N; ++i) {
            for (j = 0; j < N; ++j) {
                Tg[i * N + j] = d[i] * T.m[i][j] * d[j];
            }
        }
        e = ctf_tf_diff(N, Tg, Tb) / ctf_tf_norm(N, Tb);
        if (e > worst) {
            worst = e;
        }
        if (info.residual > worst_res) {
            worst_res = info.residual;
        }
        if (!(e < 1e-10 && info.residual < 1e-10)) {
            print_error("case %d: ||T - T_exact|| / ||T_exact|| = %.3e (residual %.3e, Schur "
                        "%.3e, %d Newton, scaled %d, rcond %.3e)\n",
                        n, e, info.residual, info.residual_schur, info.newton_steps, info.scaled,
                        info.cond_u11);
            fail();
        }
    }
    print_message("[ figure ] CARE vs closed form (30 cases, g, q over 4 decades, state scales "
                  "over 8 decades): worst rel error %.3e, worst residual %.3e\n",
                  worst, worst_res);
}

/* A system with an uncontrollable unstable mode has no stabilising solution. */
static void test_care_not_stabilisable(void **state)
{
    ctf_mat_t A, G, Q, T;
    ctf_care_info_t info;
    char err[256] = "";
    int i;
    (void)state;
    (void)ctf_la_zero(&A);
    (void)ctf_la_zero(&G);
    (void)ctf_la_zero(&Q);
    for (i = 0; i < N; ++i) {
        A.m[i][i] = -1.0;
        G.m[i][i] = 1.0;
        Q.m[i][i] = 1.0;
    }
    A.m[4][4] = 0.0; /* an uncontrollable mode on the imaginary axis */
    G.m[4][4] = 0.0;
    assert_int_equal(ctf_care_solve(&A, &G, &Q, &T, &info, err, sizeof err), CTF_GEN_ECHECK);
    assert_non_null(strstr(err, "Riccati"));
}

static void test_paper_table_checks(void **state)
{
    double A[NN], G[NN], Q[NN], T[NN], Acl[NN], wr[N], wi[N], vl[1], vr[1];
    double res, xl2p, fast = 0.0, slow = -HUGE_VAL;
    int i, ifast = 0, islow = 0;
    ctf_plant_params_t pp;
    static ctf_scenario_t s;
    (void)state;
    res = ctf_tf_table_riccati(&g_table, A, G, Q, T);
    assert_true(res < 1e-10);
    /* Acl = A0 - G0 T0 (recomputed), Hurwitz by dgeev */
    ctf_tf_mul(N, G, T, Acl);
    for (i = 0; i < NN; ++i) {
        Acl[i] = A[i] - Acl[i];
    }
    assert_int_equal(LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'N', N, Acl, N, wr, wi, vl, 1, vr, 1), 0);
    for (i = 0; i < N; ++i) {
        assert_true(wr[i] < 0.0);
        if (wr[i] < fast) {
            fast = wr[i];
            ifast = i;
        }
        if (wr[i] > slow) {
            slow = wr[i];
            islow = i;
        }
    }
    /* T0 SPD */
    assert_int_equal(LAPACKE_dpotrf(LAPACK_ROW_MAJOR, 'L', N, T, N), 0);
    /* the table's x_L2 is a root of the x equation at rest (docs/model.md §6, f(x) = 0 to
     * rounding of its O(1) terms) and Table 1's check value */
    {
        const double nu = g_table.ctl.model.nu, x = g_table.x_l2;
        xl2p = (1.0 - nu + x) - (1.0 - nu) / ((1.0 + x) * (1.0 + x)) - nu / (x * x);
        assert_true(fabs(xl2p) <= 1e-14);
    }
    assert_true(fabs(g_table.x_l2 - 0.16789) <= 1e-3 * 0.16789);
    /* X0 against the plant's initial state */
    assert_int_equal(ctf_tf_paper_scenario(&s), 0);
    assert_int_equal(ctf_run_plant_params(&s, &pp), CTF_SIM_OK);
    {
        double X0p[N];
        assert_int_equal(ctf_run_initial_state(&pp, &s, X0p), CTF_SIM_OK);
        for (i = 0; i < N; ++i) {
            assert_true(fabs(X0p[i] - g_table.X0[i]) <= 1e-15 * (fabs(X0p[i]) + 1e-300));
        }
    }
    print_message("[ figure ] paper.json: Riccati residual %.3e; eig(Acl) fastest %.6e %+.6e i "
                  "(tc %.1f s), slowest %.6e %+.6e i (tc %.3g s); x_L2 %.12f\n",
                  res, wr[ifast], wi[ifast], 1.0 / (-wr[ifast] * g_table.omega), wr[islow],
                  wi[islow], 1.0 / (-wr[islow] * g_table.omega), g_table.x_l2);
}

static void test_sdre_at_x0_is_t0(void **state)
{
    ctf_mat_t P;
    ctf_care_info_t info;
    char err[256];
    double a[NN], b[NN];
    (void)state;
    assert_int_equal(ctf_gen_sdre(&g_table, g_table.X0, &P, &info, err, sizeof err), CTF_GEN_OK);
    ctf_tf_from_mat(&P, a);
    ctf_tf_from_mat(&g_table.ctl.T0, b);
    assert_true(ctf_tf_diff(N, a, b) / ctf_tf_norm(N, b) < 1e-12);
}

/* The single scaled Schur solve (the minimal SDRE of make bench) at X0: the table's
 * Riccati equation, residual recomputed here (independent loops) below 1e-8 and T0 to
 * 1e-8; on a badly scaled problem a wrong scaling would show as a large residual. */
static void test_schur_scaled_at_x0(void **state)
{
    ctf_mat_t T, Q;
    char err[256];
    double A[NN], G[NN], Qf[NN], T0[NN], Tf[NN];
    int i;
    (void)state;
    (void)ctf_la_zero(&Q);
    for (i = 0; i < N; ++i) {
        Q.m[i][i] = g_table.Q[i];
    }
    assert_int_equal(
        ctf_care_schur_scaled(&g_table.ctl.A0, &g_table.ctl.G0, &Q, &T, err, sizeof err),
        CTF_GEN_OK);
    (void)ctf_tf_table_riccati(&g_table, A, G, Qf, T0);
    ctf_tf_from_mat(&T, Tf);
    print_message("[ figure ] one scaled Schur solve at X0: residual %.3e, vs T0 %.3e\n",
                  ctf_tf_riccati_residual(N, A, G, Qf, Tf),
                  ctf_tf_diff(N, Tf, T0) / ctf_tf_norm(N, T0));
    assert_true(ctf_tf_riccati_residual(N, A, G, Qf, Tf) < 1e-8);
    assert_true(ctf_tf_diff(N, Tf, T0) / ctf_tf_norm(N, T0) < 1e-8);
}

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *s;
    assert_non_null(f);
    assert_int_equal(fseek(f, 0, SEEK_END), 0);
    n = ftell(f);
    rewind(f);
    s = malloc((size_t)n + 1);
    assert_non_null(s);
    assert_int_equal(fread(s, 1, (size_t)n, f), (size_t)n);
    s[n] = '\0';
    fclose(f);
    return s;
}

/* paper.json with one "key": "value" replaced (the test fails if the text is absent). */
static ctf_gen_status_t build_variant(const char *from, const char *to, ctf_table_t *t, char *err,
                                      size_t errlen)
{
    static ctf_scenario_t s;
    static ctf_gen_report_t rep;
    char *txt = read_text(CTF_TF_PAPER), *p, *out;
    char perr[CTF_SCN_ERRLEN];
    ctf_gen_status_t st;
    p = strstr(txt, from);
    assert_non_null(p);
    {
        size_t head = (size_t)(p - txt), nto = strlen(to), tail = strlen(p + strlen(from));
        out = malloc(head + nto + tail + 1);
        assert_non_null(out);
        snprintf(out, head + nto + tail + 1, "%.*s%s%s", (int)head, txt, to, p + strlen(from));
    }
    assert_int_equal(ctf_scenario_parse(out, "variant", &s, perr, sizeof perr), CTF_SCN_OK);
    st = ctf_gen_build(&s, t, &rep, err, errlen);
    free(txt);
    free(out);
    return st;
}

static void test_variants(void **state)
{
    static ctf_table_t t;
    char err[1024];
    (void)state;
    assert_int_equal(build_variant("\"theta_d\"", "\"sdre\"", &t, err, sizeof err), CTF_GEN_EINPUT);
    assert_non_null(strstr(err, "control.design"));
    assert_int_equal(build_variant("\"moon\"", "\"target\"", &t, err, sizeof err), CTF_GEN_OK);
    assert_int_equal(t.ctl.sdc, CTF_FSW_SDC_TARGET);
    assert_int_equal(build_variant("\"theta_d\"", "\"lqr\"", &t, err, sizeof err), CTF_GEN_OK);
    assert_int_equal(t.ctl.design, CTF_FSW_DESIGN_LQR);
    assert_int_equal(
        build_variant("\"feedforward\": false", "\"feedforward\": true", &t, err, sizeof err),
        CTF_GEN_OK);
    assert_int_equal(t.feedforward, 1u);
}

static void test_check_failures(void **state)
{
    static ctf_table_t t;
    ctf_gen_report_t rep;
    char err[512];
    int i;
    (void)state;
    t = g_table;
    for (i = 0; i < N; ++i) {
        t.ctl.T0.m[i][i] *= 1.0 + 1e-6;
    }
    assert_int_equal(ctf_gen_check(&t, &rep, err, sizeof err), CTF_GEN_ECHECK);
    assert_non_null(strstr(err, "Riccati residual"));
    t = g_table;
    t.ctl.S.m[N - 1][N - 1] = fabs(t.ctl.S.m[N - 1][N - 1]);
    if (fabs(t.ctl.S.m[N - 1][N - 2]) > 0.0) { /* last block 2x2: make its trace positive */
        t.ctl.S.m[N - 2][N - 2] = fabs(t.ctl.S.m[N - 2][N - 2]);
    }
    assert_int_equal(ctf_gen_check(&t, &rep, err, sizeof err), CTF_GEN_ECHECK);
    assert_non_null(strstr(err, "Hurwitz"));
    assert_int_equal(ctf_gen_check(&g_table, &rep, err, sizeof err), CTF_GEN_OK);
}

static void test_table_files(void **state)
{
    static ctf_table_t back;
    char path[] = "/tmp/ctf_test_gen_XXXXXX";
    char err[512];
    int fd;
    FILE *f;
    (void)state;
    fd = mkstemp(path);
    assert_true(fd >= 0);
    assert_int_equal(ctf_gen_write(path, &g_table, err, sizeof err), CTF_GEN_OK);
    assert_int_equal(ctf_gen_read(path, &back, err, sizeof err), CTF_GEN_OK);
    assert_memory_equal(&back.ctl.T0, &g_table.ctl.T0, sizeof back.ctl.T0);
    /* corrupt one byte in the file: the read names the file and the CRC */
    f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, 5000, SEEK_SET), 0);
    fputc(0x55, f);
    fclose(f);
    assert_int_equal(ctf_gen_read(path, &back, err, sizeof err), CTF_GEN_EINPUT);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "CRC"));
    remove(path);
    assert_int_equal(ctf_gen_read(path, &back, err, sizeof err), CTF_GEN_EINPUT);
    (void)fd;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_care_closed_form),   cmocka_unit_test(test_care_not_stabilisable),
        cmocka_unit_test(test_paper_table_checks), cmocka_unit_test(test_sdre_at_x0_is_t0),
        cmocka_unit_test(test_schur_scaled_at_x0), cmocka_unit_test(test_variants),
        cmocka_unit_test(test_check_failures),     cmocka_unit_test(test_table_files),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
