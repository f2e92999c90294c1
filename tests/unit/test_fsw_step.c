/*
 * test_fsw_step.c - the flight software step (fsw/core/ctf_fsw.c): conversion to physical
 * commands (docs/control.md §6, written out here), charges by the closed form of docs/model.md
 * §4, limits and their flags, the feed-forward, the input validation (NaN, Inf,
 * eps <= 0, beta = pi/2, x = 0, tau < 0 -> error status and the all-zero safe command),
 * an internal numeric failure, a step before init.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_fsw.h"
#include "ctf_test_fsw.h"

#define PI_D 3.14159265358979323846

static ctf_table_t g_table;
static ctf_fsw_t g_ws;
static ctf_thetad_work_t g_tw;

static int setup(void **state)
{
    (void)state;
    return ctf_tf_paper_table(&g_table);
}

static void init_with(const ctf_table_t *t)
{
    static uint8_t buf[CTF_TABLE_BYTES];
    size_t len = 0;
    assert_int_equal(ctf_table_encode(t, buf, sizeof buf, &len), CTF_OK);
    assert_int_equal(ctf_fsw_init(&g_ws, buf, len), CTF_OK);
}

static void x0_at_rest(double X[CTF_NX])
{
    int i;
    memcpy(X, g_table.X0, sizeof(double) * CTF_NX);
    for (i = 6; i < 12; ++i) {
        X[i] = 0.0;
    }
}

static void assert_safe(const ctf_fsw_output_t *o)
{
    int i;
    for (i = 0; i < CTF_NU; ++i) {
        assert_true(fabs(o->u[i]) <= 0.0);
    }
    for (i = 0; i < 3; ++i) {
        assert_true(fabs(o->thrust_N[i]) <= 0.0);
    }
    assert_true(fabs(o->torque_Nm[0]) <= 0.0 && fabs(o->torque_Nm[1]) <= 0.0);
    assert_true(fabs(o->q_C[0]) <= 0.0 && fabs(o->q_C[1]) <= 0.0);
    assert_true(fabs(o->coulomb_N) <= 0.0 && fabs(o->coulomb_cmd_N) <= 0.0);
    assert_true((o->flags & CTF_FLAG_SAFE) != 0);
}

static void close_rel(double got, double want, double tol)
{
    if (!(fabs(got - want) <= tol * fabs(want))) {
        print_error("got %.17g, want %.17g\n", got, want);
        fail();
    }
}

static void test_nominal_conversion(void **state)
{
    ctf_fsw_input_t in;
    ctf_fsw_output_t o;
    double U[CTF_NU], m = g_table.m1 + g_table.m2, w2 = g_table.omega * g_table.omega;
    double l = g_table.ctl.model.l, b = g_table.m1 * g_table.m2 / (m * m), Ld, TL, q;
    int i;
    (void)state;
    init_with(&g_table);
    x0_at_rest(in.X);
    in.X[CTF_IX_ALPHAD] = 1e-3;
    in.tau = 0.3;
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_OK);
    assert_int_equal(o.status, CTF_OK);
    assert_int_equal(o.flags, 0);
    assert_int_equal(ctf_thetad_step(&g_table.ctl, &g_tw, in.tau, in.X, U), CTF_OK);
    for (i = 0; i < CTF_NU; ++i) {
        close_rel(o.u[i], U[i], 0.0);
    }
    for (i = 0; i < 3; ++i) {
        close_rel(o.thrust_N[i], m * w2 * l * U[i], 1e-15);
    }
    close_rel(o.torque_Nm[0], b * m * w2 * U[3], 1e-15);
    close_rel(o.torque_Nm[1], b * m * w2 * U[4], 1e-15);
    TL = b * m * w2 * l * U[5];
    close_rel(o.coulomb_cmd_N, TL, 1e-15);
    Ld = in.X[CTF_IX_EPS] * l;
    q = sqrt(fabs(TL) * Ld * Ld * exp(Ld / 20.0) / (8.99e9 * (1.0 + Ld / 20.0)));
    close_rel(o.q_C[0], q, 1e-14);
    close_rel(o.q_C[1], (TL >= 0) ? q : -q, 1e-14);
    close_rel(o.coulomb_N, TL, 1e-13);
    print_message("[ figure ] X0 at rest: T = (%.4e %.4e %.4e) N, T_alpha %.3e, T_beta %.3e "
                  "N m, T_L %.4e N, q1 %.4e C\n",
                  o.thrust_N[0], o.thrust_N[1], o.thrust_N[2], o.torque_Nm[0], o.torque_Nm[1],
                  o.coulomb_N, o.q_C[0]);
}

/* v clipped to [-lim, lim] with its sign (docs/control.md §6); *hit set if it was. */
static double clip(double v, double lim, int *hit)
{
    if (fabs(v) > lim) {
        *hit = 1;
        return v > 0.0 ? lim : -lim;
    }
    return v;
}

static void test_limits(void **state)
{
    static ctf_table_t t;
    ctf_fsw_input_t in;
    ctf_fsw_output_t o, free_o;
    double l = g_table.ctl.model.l, Ld, f;
    int i, hit_t = 0, hit_q = 0, hit_c = 0, want = 0;
    (void)state;
    x0_at_rest(in.X);
    in.tau = 0.0;
    /* the unlimited command of the paper table (limits far above it) ... */
    init_with(&g_table);
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &free_o), CTF_OK);
    assert_int_equal(free_o.flags, 0);
    /* ... and limits at a fraction of it: each axis must come out as the clip of its
     * unlimited value, flagged exactly when one of its axes was clipped */
    t = g_table;
    t.thrust_N = 0.5 * fmax(fabs(free_o.thrust_N[0]), fabs(free_o.thrust_N[2]));
    t.torque_Nm = 0.5 * fabs(free_o.torque_Nm[1]);
    t.charge_C = 0.5 * fabs(free_o.q_C[0]);
    init_with(&t);
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_OK);
    for (i = 0; i < 3; ++i) {
        close_rel(o.thrust_N[i], clip(free_o.thrust_N[i], t.thrust_N, &hit_t), 0.0);
    }
    for (i = 0; i < 2; ++i) {
        close_rel(o.torque_Nm[i], clip(free_o.torque_Nm[i], t.torque_Nm, &hit_q), 0.0);
    }
    /* charges: both clipped to the limit with the unlimited charges' signs */
    for (i = 0; i < 2; ++i) {
        close_rel(o.q_C[i], clip(free_o.q_C[i], t.charge_C, &hit_c), 0.0);
    }
    assert_true(hit_t && hit_q && hit_c); /* the limits above were active */
    want = CTF_FLAG_LIMIT_THRUST * hit_t + CTF_FLAG_LIMIT_TORQUE * hit_q +
           CTF_FLAG_LIMIT_CHARGE * hit_c;
    assert_int_equal(o.flags, want);
    /* coulomb_N is what the limited charges give (assumed Debye length) */
    Ld = in.X[CTF_IX_EPS] * l;
    f = 8.99e9 * o.q_C[0] * o.q_C[1] * exp(-Ld / 20.0) * (1.0 + Ld / 20.0) / (Ld * Ld);
    close_rel(o.coulomb_N, f, 1e-14);
    assert_true(fabs(o.coulomb_cmd_N) > fabs(o.coulomb_N));
    /* u is before limits: the same as the unlimited step's */
    for (i = 0; i < CTF_NU; ++i) {
        close_rel(o.u[i], free_o.u[i], 0.0);
    }
    close_rel(o.u[0] * g_table.m * g_table.omega * g_table.omega * l, free_o.thrust_N[0], 1e-14);
}

static void test_feedforward(void **state)
{
    static ctf_table_t t;
    ctf_fsw_input_t in;
    ctf_fsw_output_t o;
    int i;
    (void)state;
    t = g_table;
    t.feedforward = 1u;
    init_with(&t);
    memcpy(in.X, g_table.ctl.Xr, sizeof in.X);
    in.tau = 5.0;
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_OK);
    for (i = 0; i < CTF_NU; ++i) {
        close_rel(o.u[i], g_table.Uff[i], 0.0); /* e = 0: feedback is 0 */
    }
    assert_true(o.coulomb_N < 0.0 && o.q_C[1] < 0.0); /* attraction at the target */
    /* without feed-forward the command at the target is zero */
    init_with(&g_table);
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_OK);
    for (i = 0; i < CTF_NU; ++i) {
        assert_true(fabs(o.u[i]) <= 0.0);
    }
}

static void expect_rejected(const ctf_fsw_input_t *in, ctf_status_t want)
{
    ctf_fsw_output_t o;
    memset(&o, 0x7F, sizeof o); /* garbage in the output beforehand */
    assert_int_equal(ctf_fsw_step(&g_ws, in, &o), want);
    assert_int_equal(o.status, want);
    assert_safe(&o);
    assert_int_equal(o.flags, CTF_FLAG_SAFE | CTF_FLAG_INPUT_ERROR);
}

static void test_input_validation(void **state)
{
    ctf_fsw_input_t in, bad;
    const double nonfinite[] = { NAN, INFINITY, -INFINITY };
    int i;
    size_t k;
    (void)state;
    init_with(&g_table);
    x0_at_rest(in.X);
    in.tau = 1.0;
    for (i = 0; i < CTF_NX; ++i) {
        for (k = 0; k < 3; ++k) {
            bad = in;
            bad.X[i] = nonfinite[k];
            expect_rejected(&bad, CTF_E_INPUT_NONFINITE);
        }
    }
    bad = in;
    bad.tau = NAN;
    expect_rejected(&bad, CTF_E_INPUT_NONFINITE);
    bad.tau = -1.0;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    bad = in;
    bad.X[CTF_IX_EPS] = 0.0;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    bad.X[CTF_IX_EPS] = -6e-8;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    bad = in;
    bad.X[CTF_IX_BETA] = PI_D / 2.0;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    bad.X[CTF_IX_BETA] = -PI_D / 2.0;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    bad = in;
    bad.X[CTF_IX_X] = 0.0;
    expect_rejected(&bad, CTF_E_INPUT_DOMAIN);
    /* a good input afterwards is served normally (no latched state) */
    {
        ctf_fsw_output_t o;
        assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_OK);
        assert_int_equal(o.flags, 0);
    }
}

static void test_numeric_failure_and_not_init(void **state)
{
    static ctf_fsw_t fresh;
    ctf_fsw_input_t in;
    ctf_fsw_output_t o;
    static uint8_t junk[CTF_TABLE_BYTES];
    (void)state;
    init_with(&g_table);
    x0_at_rest(in.X);
    in.tau = 1.0;
    in.X[CTF_IX_EPS] = 1e-300; /* valid sign, but 1/(eps l)^2 overflows */
    assert_int_equal(ctf_fsw_step(&g_ws, &in, &o), CTF_E_NUMERIC);
    assert_safe(&o);
    assert_int_equal(o.flags, CTF_FLAG_SAFE);
    /* never initialised / failed init */
    x0_at_rest(in.X);
    assert_int_equal(ctf_fsw_step(&fresh, &in, &o), CTF_E_NOT_INIT);
    assert_safe(&o);
    memset(junk, 0, sizeof junk);
    assert_int_equal(ctf_fsw_init(&fresh, junk, sizeof junk), CTF_E_TABLE_MAGIC);
    assert_int_equal(ctf_fsw_step(&fresh, &in, &o), CTF_E_NOT_INIT);
    assert_safe(&o);
    assert_int_equal(ctf_fsw_step(NULL, &in, &o), CTF_E_ARG);
    assert_safe(&o);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nominal_conversion),
        cmocka_unit_test(test_limits),
        cmocka_unit_test(test_feedforward),
        cmocka_unit_test(test_input_validation),
        cmocka_unit_test(test_numeric_failure_and_not_init),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
