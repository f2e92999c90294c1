/*
 * test_robust_inputs.c - bad input of every kind (docs/robustness.md, "bad input" table):
 * each gives its specified mode or error, never a crash (the test runs under ASan+UBSan) and
 * never a non-finite command.
 *
 * States through the flight application's entry point (fsw/core/ctf_app.c), with the paper
 * table:
 *   NaN / Inf in X, non-finite tau, eps = 0, eps < 0, beta = pi/2, |beta| beyond the margin,
 *   x = 0, tau < 0                           -> SAFE at once, FLAG_INPUT_ERROR, zero command
 *   an old or repeated seq, a time that does not increase
 *                                            -> HOLD: the last valid command, reason
 *   no state for more than hold_steps steps  -> SAFE, CTF_E_INPUT_TIMEOUT
 *   a state so large the controller overflows -> SAFE, CTF_E_NUMERIC
 *   a Schur block corrupted after the load   -> the step's own T1, T2 are wrong, its
 *                                               residual check fails: SAFE, CTF_E_RESIDUAL
 *                                               (lyap_res recomputed here independently)
 *   recovery: SAFE until recover_steps valid states, NOMINAL on that step
 *   a bad mode configuration                 -> CTF_E_ARG
 * Messages (lcm_types/ctf_msgcheck.c): one byte too many, truncated, one bit flipped, a
 * foreign fingerprint with a valid CRC, a negative seq, a command with a NaN thrust.
 * Tables: a flipped CRC byte, truncated, a NaN constant with a recomputed CRC -> the load
 * error, and every step after it gives the safe command (CTF_E_NOT_INIT).
 * Scenarios: a negative period, Ld = 0, a string for a number, truncated JSON.
 *
 * The expected outcomes come from the specification in ctf_app.h and ctf_msgcheck.h;
 * the nominal command the HOLD cases must repeat is computed by ctf_fsw_step directly.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "ctf_app.h"
#include "ctf_fsw.h"
#include "ctf_msgcheck.h"
#include "ctf_oracle_thetad.h"
#include "ctf_scenario.h"
#include "ctf_test_fsw.h"

#define PI_D 3.14159265358979323846

static ctf_table_t g_table;
static uint8_t g_tbuf[CTF_TABLE_BYTES];
static size_t g_tlen;
static ctf_app_t g_app;
static ctf_fsw_t g_ref_ws;

static int setup(void **state)
{
    (void)state;
    if (ctf_tf_paper_table(&g_table) != 0)
        return -1;
    return ctf_table_encode(&g_table, g_tbuf, sizeof g_tbuf, &g_tlen) == CTF_OK ? 0 : -1;
}

static void fresh(uint32_t hold, uint32_t recover)
{
    ctf_app_config_t cfg;
    assert_int_equal(ctf_fsw_init(&g_ref_ws, g_tbuf, g_tlen), CTF_OK);
    assert_int_equal(ctf_app_config_default(&cfg), CTF_OK);
    cfg.hold_steps = hold;
    cfg.recover_steps = recover;
    assert_int_equal(ctf_app_init(&g_app, &cfg, g_tbuf, g_tlen), CTF_OK);
}

/* One update through the entry point; the command into *o, and the output's mode and
 * reason checked against the application's. */
static ctf_status_t step(const ctf_app_input_t *in, ctf_fsw_output_t *o)
{
    ctf_app_output_t res;
    ctf_status_t st = ctf_app_update(&g_app, in, &res);
    *o = res.cmd;
    assert_int_equal(res.mode, g_app.mode);
    assert_int_equal(res.reason, g_app.reason);
    assert_int_equal(res.cmd.status, st);
    return st;
}

static void good_input(ctf_app_input_t *in, int64_t seq)
{
    int i;
    memset(in, 0, sizeof *in);
    in->has_state = 1;
    in->seq = seq;
    in->tau = 1e-4 * (double)(seq + 1);
    memcpy(in->X, g_table.X0, sizeof in->X);
    for (i = 6; i < CTF_NX; ++i)
        in->X[i] = 0.0;
}

static void assert_finite(const ctf_fsw_output_t *o)
{
    int i;
    for (i = 0; i < CTF_NU; ++i)
        assert_true(isfinite(o->u[i]));
    for (i = 0; i < 3; ++i)
        assert_true(isfinite(o->thrust_N[i]));
    for (i = 0; i < 2; ++i)
        assert_true(isfinite(o->torque_Nm[i]) && isfinite(o->q_C[i]));
    assert_true(isfinite(o->coulomb_N) && isfinite(o->coulomb_cmd_N));
}

static void assert_zero(const ctf_fsw_output_t *o)
{
    static const ctf_fsw_output_t zero;
    assert_finite(o);
    assert_memory_equal(o->u, zero.u, sizeof o->u);
    assert_memory_equal(o->thrust_N, zero.thrust_N, sizeof o->thrust_N);
    assert_memory_equal(o->torque_Nm, zero.torque_Nm, sizeof o->torque_Nm);
    assert_memory_equal(o->q_C, zero.q_C, sizeof o->q_C);
    assert_true((o->flags & CTF_FLAG_SAFE) != 0);
}

/* The nominal command for in, computed by the core step itself (no mode logic). */
static void nominal_for(const ctf_app_input_t *in, ctf_fsw_output_t *o)
{
    ctf_fsw_input_t f;
    f.tau = in->tau;
    memcpy(f.X, in->X, sizeof f.X);
    assert_int_equal(ctf_fsw_step(&g_ref_ws, &f, o), CTF_OK);
}

/* One valid step (NOMINAL), then the bad state: SAFE at once with `want`. */
static void bad_state_gives_safe(int ix, double value, int set_tau, ctf_status_t want)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    fresh(5u, 3u);
    good_input(&in, 0);
    assert_int_equal(step(&in, &o), CTF_OK);
    assert_int_equal(g_app.mode, CTF_MODE_NOMINAL);
    good_input(&in, 1);
    if (set_tau)
        in.tau = value;
    else
        in.X[ix] = value;
    assert_int_equal(step(&in, &o), want);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_int_equal(g_app.reason, want);
    assert_zero(&o);
    assert_true((o.flags & CTF_FLAG_INPUT_ERROR) != 0);
    assert_int_equal((int)g_app.health.rejected_state, 1);
}

static void test_nan_state(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_EPS, NAN, 0, CTF_E_INPUT_NONFINITE);
}
static void test_inf_state(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_XD, INFINITY, 0, CTF_E_INPUT_NONFINITE);
}
static void test_eps_zero(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_EPS, 0.0, 0, CTF_E_INPUT_DOMAIN);
}
static void test_eps_negative(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_EPS, -1e-9, 0, CTF_E_INPUT_DOMAIN);
}
static void test_beta_half_pi(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_BETA, PI_D / 2.0, 0, CTF_E_INPUT_DOMAIN);
}
static void test_beta_margin(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_BETA, -1.55, 0, CTF_E_INPUT_DOMAIN);
}
static void test_x_zero(void **s)
{
    (void)s;
    bad_state_gives_safe(CTF_IX_X, 0.0, 0, CTF_E_INPUT_DOMAIN);
}

static void test_tau_inf_first(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    (void)s;
    fresh(5u, 3u);
    good_input(&in, 0);
    in.tau = -INFINITY; /* no history yet: the finite check, not the time check */
    assert_int_equal(step(&in, &o), CTF_E_INPUT_NONFINITE);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_zero(&o);
}

static void test_tau_negative_first(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    (void)s;
    fresh(5u, 3u);
    good_input(&in, 0);
    in.tau = -1e-3;
    assert_int_equal(step(&in, &o), CTF_E_INPUT_DOMAIN);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_zero(&o);
}

/* One valid step, then a state failing the sequence/time check: HOLD of the last command. */
static void stale_gives_hold(int64_t seq, double tau, ctf_status_t want)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o, ref;
    fresh(5u, 3u);
    good_input(&in, 7);
    nominal_for(&in, &ref);
    assert_int_equal(step(&in, &o), CTF_OK);
    good_input(&in, seq);
    in.tau = tau;
    in.X[CTF_IX_X] *= 1.001; /* a different state: it must not be used */
    assert_int_equal(step(&in, &o), want);
    assert_int_equal(g_app.mode, CTF_MODE_HOLD);
    assert_int_equal(g_app.reason, want);
    assert_memory_equal(o.thrust_N, ref.thrust_N, sizeof o.thrust_N);
    assert_memory_equal(o.torque_Nm, ref.torque_Nm, sizeof o.torque_Nm);
    assert_memory_equal(o.q_C, ref.q_C, sizeof o.q_C);
    assert_true((o.flags & CTF_FLAG_STALE_INPUT) != 0 && (o.flags & CTF_FLAG_SAFE) == 0);
    assert_finite(&o);
}

/* A restarted sender (resync): an old seq and an earlier time are accepted and used, the
 * mode and counters stay; the same state without resync would be held (test_old_seq). */
static void test_resync_accepts_an_old_seq(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o, ref;
    (void)s;
    fresh(5u, 3u);
    good_input(&in, 7);
    assert_int_equal(step(&in, &o), CTF_OK);
    good_input(&in, 2);
    in.X[CTF_IX_X] *= 1.001;
    nominal_for(&in, &ref);
    in.resync = 1;
    assert_int_equal(step(&in, &o), CTF_OK);
    assert_int_equal(g_app.mode, CTF_MODE_NOMINAL);
    assert_memory_equal(o.thrust_N, ref.thrust_N, sizeof o.thrust_N);
    assert_memory_equal(o.q_C, ref.q_C, sizeof o.q_C);
    assert_int_equal((int)g_app.health.rejected_sequence, 0);
    assert_int_equal((int)g_app.health.steps, 2);
    good_input(&in, 2); /* the history now starts at seq 2: a repeat is old again */
    assert_int_equal(step(&in, &o), CTF_E_INPUT_SEQUENCE);
    assert_int_equal(g_app.mode, CTF_MODE_HOLD);
}

static void test_old_seq(void **s)
{
    (void)s;
    stale_gives_hold(3, 1.0, CTF_E_INPUT_SEQUENCE);
}
static void test_repeated_seq(void **s)
{
    (void)s;
    stale_gives_hold(7, 1.0, CTF_E_INPUT_SEQUENCE);
}
static void test_time_not_increasing(void **s)
{
    (void)s;
    stale_gives_hold(8, 8e-4, CTF_E_INPUT_TIME);
}
static void test_time_nan_after_valid(void **s)
{
    (void)s;
    stale_gives_hold(8, NAN, CTF_E_INPUT_TIME);
}

static void test_timeout_hold_then_safe_then_recover(void **s)
{
    ctf_app_input_t in, none;
    ctf_fsw_output_t o, ref;
    const uint32_t hold = 4u, recover = 3u;
    uint32_t k;
    (void)s;
    fresh(hold, recover);
    memset(&none, 0, sizeof none);
    good_input(&in, 0);
    assert_int_equal(step(&in, &o), CTF_OK);
    for (k = 1; k <= hold; ++k) { /* HOLD for exactly hold steps */
        assert_int_equal(step(&none, &o), CTF_E_INPUT_STALE);
        assert_int_equal(g_app.mode, CTF_MODE_HOLD);
        assert_finite(&o);
    }
    for (k = 0; k < 3u; ++k) { /* then SAFE */
        assert_int_equal(step(&none, &o), CTF_E_INPUT_TIMEOUT);
        assert_int_equal(g_app.mode, CTF_MODE_SAFE);
        assert_zero(&o);
    }
    for (k = 1; k < recover; ++k) { /* valid states: still SAFE until recover of them */
        good_input(&in, (int64_t)k);
        assert_int_equal(step(&in, &o), CTF_E_INPUT_TIMEOUT);
        assert_int_equal(g_app.mode, CTF_MODE_SAFE);
        assert_zero(&o);
    }
    good_input(&in, (int64_t)recover);
    nominal_for(&in, &ref);
    assert_int_equal(step(&in, &o), CTF_OK);
    assert_int_equal(g_app.mode, CTF_MODE_NOMINAL);
    assert_memory_equal(o.thrust_N, ref.thrust_N, sizeof o.thrust_N);
    assert_int_equal((int)g_app.health.hold_steps, (int)hold);
    assert_int_equal((int)g_app.health.safe_steps, (int)(3u + recover - 1u));
    assert_int_equal((int)g_app.health.transitions, 3);
}

static void test_no_state_at_start_is_safe(void **s)
{
    ctf_app_input_t none;
    ctf_fsw_output_t o;
    (void)s;
    fresh(5u, 3u);
    memset(&none, 0, sizeof none);
    assert_int_equal(step(&none, &o), CTF_E_INPUT_TIMEOUT);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_zero(&o);
}

static void test_numeric_overflow_is_safe(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    ctf_status_t st;
    (void)s;
    fresh(5u, 3u);
    good_input(&in, 0);
    in.X[CTF_IX_EPSD] = 1e300; /* finite and in range, but eps'^2/eps overflows in F */
    in.X[CTF_IX_ALPHAD] = 1e300;
    st = step(&in, &o);
    assert_true(st == CTF_E_NUMERIC || st == CTF_E_RESIDUAL);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_int_equal((int)g_app.health.numeric_errors, 1);
    assert_zero(&o);
}

/* Plain dense products for the independent residual below (no product code). */
static void mat_mul(const ctf_mat_t *A, int ta, const ctf_mat_t *B, int tb, ctf_mat_t *C)
{
    int i, j, k;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double acc = 0.0;
            for (k = 0; k < CTF_NX; ++k) {
                acc += (ta ? A->m[k][i] : A->m[i][k]) * (tb ? B->m[j][k] : B->m[k][j]);
            }
            C->m[i][j] = acc;
        }
    }
}

/* C' = Z^T D C D Z: a right-hand side in the scaled Schur coordinates the step solves in
 * (ctf_thetad.h, ctf_thetad_scaling). */
static void to_schur(const ctf_thetad_config_t *c, const ctf_mat_t *C, ctf_mat_t *Cp)
{
    static ctf_mat_t DCD, t;
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            DCD.m[i][j] = c->D[i] * C->m[i][j] * c->D[j];
        }
    }
    mat_mul(&c->Z, 1, &DCD, 0, &t);
    mat_mul(&t, 0, &c->Z, 0, Cp);
}

/* The probe residual of S^T Y + Y S = C as ctf_thetad.h defines it, formed differently from
 * the step: the residual matrix R = S^T Y + Y S - C first, then R v, against
 * (|S|^T |Y| + |Y| |S|) v + |C v| row by row. */
static double probe_residual_dense(const ctf_mat_t *S, const ctf_mat_t *Y, const ctf_mat_t *C)
{
    static ctf_mat_t StY, YS, aS, aY, aStaY, aYaS;
    double worst = 0.0, v[CTF_NX];
    int i, j;
    for (i = 0; i < CTF_NX; ++i) {
        v[i] = 1.0 + 0.1 * (double)i;
        for (j = 0; j < CTF_NX; ++j) {
            aS.m[i][j] = fabs(S->m[i][j]);
            aY.m[i][j] = fabs(Y->m[i][j]);
        }
    }
    mat_mul(S, 1, Y, 0, &StY);
    mat_mul(Y, 0, S, 0, &YS);
    mat_mul(&aS, 1, &aY, 0, &aStaY);
    mat_mul(&aY, 0, &aS, 0, &aYaS);
    for (i = 0; i < CTF_NX; ++i) {
        double r = 0.0, d = 0.0, cv = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            r += (StY.m[i][j] + YS.m[i][j] - C->m[i][j]) * v[j];
            d += (aStaY.m[i][j] + aYaS.m[i][j]) * v[j];
            cv += C->m[i][j] * v[j];
        }
        worst = fmax(worst, fabs(r) / (d + fabs(cv)));
    }
    return worst;
}

/* The two right-hand sides of the step just run by g_app, in the Schur coordinates:
 * C1 from the dense reference (tests/oracle) on the uncorrupted table (C1 does not depend
 * on S); C2 of ctf_thetad.h formed here by dense products with the step's own T1, so that a
 * wrong T1 gives the C2 the step really solved. C2 is formed in the scaled state
 * (T -> D T D, Ad -> D^-1 Ad D, G -> D^-1 G D^-1, the same equation: ctf_thetad_scaling),
 * where the step's D T1 D = Z Y1 Z^T needs no unscaling: in the original state the
 * entries span many decades and the product loses the digits of the small ones. */
static void rhs_of_step(const ctf_app_input_t *in, ctf_mat_t *C1p, ctf_mat_t *C2p)
{
    static ctf_tref_work_t ref;
    static ctf_mat_t T1, T0, Ad, G0, G1, G2, t, a, b, C2;
    const ctf_thetad_config_t *c = &g_app.fsw.table.ctl;
    const ctf_thetad_work_t *w = &g_app.fsw.scratch.ctl;
    double U[CTF_NU];
    int i, j;
    assert_int_equal(ctf_tref_thetad_step(&g_table.ctl, g_table.Q, &ref, in->tau, in->X, U),
                     CTF_OK);
    to_schur(c, &ref.C1, C1p);
    mat_mul(&c->Z, 0, &w->Y1, 0, &t); /* D T1 D = Z Y1 Z^T */
    mat_mul(&t, 0, &c->Z, 1, &T1);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            const double dd = c->D[i] * c->D[j];
            T0.m[i][j] = c->T0.m[i][j] * dd;
            Ad.m[i][j] = ref.Ad.m[i][j] * c->D[j] / c->D[i];
            G0.m[i][j] = c->G0.m[i][j] / dd;
            G1.m[i][j] = ref.G1.m[i][j] / dd;
            G2.m[i][j] = ref.G2.m[i][j] / dd;
        }
    }
    /* C2 / zeta2 = -T1 Ad - Ad^T T1 + T1 G0 T1 + T1 G1 T0 + T0 G1 T1 + T0 G2 T0 */
    mat_mul(&T1, 0, &Ad, 0, &a);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C2.m[i][j] = -a.m[i][j] - a.m[j][i];
        }
    }
    mat_mul(&T1, 0, &G0, 0, &a);
    mat_mul(&a, 0, &T1, 0, &b);
    mat_mul(&T1, 0, &G1, 0, &a);
    mat_mul(&a, 0, &T0, 0, &t);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C2.m[i][j] += b.m[i][j] + t.m[i][j] + t.m[j][i]; /* T0 G1 T1 = (T1 G1 T0)^T */
        }
    }
    mat_mul(&T0, 0, &G2, 0, &a);
    mat_mul(&a, 0, &T0, 0, &b);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            C2.m[i][j] = (C2.m[i][j] + b.m[i][j]) * ref.zeta[1];
        }
    }
    mat_mul(&c->Z, 1, &C2, 0, &t);
    mat_mul(&t, 0, &c->Z, 0, C2p);
}

/* The residual check driven by the step itself. A 2x2 diagonal block of S in a form dgees
 * never returns: real eigenvalues -1 +- sqrt(eta) (Hurwitz, nearly defective) with
 * s00 = +1, so that P0 = S_II^T + s00 I of the 2x2-by-2x2 elimination (ctf_lyap.c, solve22)
 * has determinant -eta: the solve of that block loses about log10(1/eta) digits while every
 * block system stays above the solver's singularity threshold (|det| > eps * terms). The
 * table check at load (Z S Z^T = Acl) would reject such an S; written into the loaded table,
 * as a memory upset after the load would, only the residual check can catch it. */
static void corrupt_schur_block(ctf_mat_t *S, double eta)
{
    /* rows 5..6 hold a 2x2 block of the paper table's S (S[5][4] = S[7][6] = 0) */
    assert_true(fabs(S->m[6][5]) > 0.0 && !(fabs(S->m[5][4]) > 0.0) && !(fabs(S->m[7][6]) > 0.0));
    S->m[5][5] = 1.0;
    S->m[6][6] = -3.0; /* trace -2, det(S_II) = 1 - eta, det(S_II + I) = -eta */
    S->m[5][6] = 2.0;
    S->m[6][5] = -2.0 + 0.5 * eta;
}

static void test_residual_check(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    static ctf_mat_t C1p, C2p;
    const ctf_thetad_work_t *w = &g_app.fsw.scratch.ctl;
    double r0, r1;
    (void)s;
    /* a normal step: the step's lyap_res is at rounding level, and the residual recomputed
     * here from its Y1, Y2 is far below the 1e-8 check. The recomputed one is limited by
     * the rounding of C2 itself: its terms (T1 Ad, T1 G0 T1, ...) are larger than C2 in
     * some rows and the probe's denominator does not include them, so it is bounded at
     * tol / 100, not at a few eps */
    fresh(5u, 3u);
    good_input(&in, 0);
    in.tau = 1.0; /* zeta well away from 0: T1, T2 not negligible */
    in.X[CTF_IX_ALPHAD] = 1e-3;
    assert_int_equal(step(&in, &o), CTF_OK);
    assert_int_equal(g_app.mode, CTF_MODE_NOMINAL);
    rhs_of_step(&in, &C1p, &C2p);
    r0 = probe_residual_dense(&g_app.fsw.table.ctl.S, &w->Y1, &C1p);
    r1 = probe_residual_dense(&g_app.fsw.table.ctl.S, &w->FY2, &C2p);
    assert_true(r0 < 1e-2 * CTF_APP_TOL_RESIDUAL && r1 < 1e-2 * CTF_APP_TOL_RESIDUAL);
    assert_true(w->lyap_res[0] < 1e-13 && w->lyap_res[1] < 1e-13);
    /* a corrupted Schur block: the step's own T1 and T2 are wrong, its residuals exceed the
     * 1e-8 tolerance, and the application goes to SAFE with CTF_E_RESIDUAL, zero command */
    fresh(5u, 3u);
    corrupt_schur_block(&g_app.fsw.table.ctl.S, 1e-14);
    assert_int_equal(step(&in, &o), CTF_E_RESIDUAL);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_int_equal(g_app.reason, CTF_E_RESIDUAL);
    assert_int_equal((int)g_app.health.numeric_errors, 1);
    assert_zero(&o);
    /* and lyap_res is the residual of what the step solved: the same value recomputed here
     * (far above rounding, so the two constructions must agree to many digits) */
    rhs_of_step(&in, &C1p, &C2p);
    r0 = probe_residual_dense(&g_app.fsw.table.ctl.S, &w->Y1, &C1p);
    r1 = probe_residual_dense(&g_app.fsw.table.ctl.S, &w->FY2, &C2p);
    assert_true(fmax(w->lyap_res[0], w->lyap_res[1]) > CTF_APP_TOL_RESIDUAL);
    assert_true(fabs(r0 - w->lyap_res[0]) <= 1e-6 * w->lyap_res[0] + 1e-14);
    assert_true(fabs(r1 - w->lyap_res[1]) <= 1e-6 * w->lyap_res[1] + 1e-14);
    /* the same state with the table as loaded passes: the failure is the corrupted block's */
    fresh(5u, 3u);
    assert_int_equal(step(&in, &o), CTF_OK);
    /* the probe itself on a constructed exact solution: Y and C = S^T Y + Y S formed here */
    {
        static ctf_mat_t Y, C;
        double cv[CTF_NX];
        int i, j;
        const ctf_mat_t *S = &g_table.ctl.S;
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                Y.m[i][j] = 1.0 / (1.0 + (double)(i + j)); /* a symmetric Hilbert-like Y */
            }
        }
        mat_mul(S, 1, &Y, 0, &C);
        mat_mul(&Y, 0, S, 0, &C1p);
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                C.m[i][j] += C1p.m[i][j];
            }
        }
        ctf_thetad_probe_rhs(&C, cv);
        assert_true(ctf_thetad_probe_residual(S, &Y, cv) < 1e-14);
        Y.m[5][5] += 1e-4; /* 5e-5 of ||Y||: a backward error far above rounding */
        assert_true(ctf_thetad_probe_residual(S, &Y, cv) > 1e-8);
        assert_true(probe_residual_dense(S, &Y, &C) > 1e-8);
    }
}

/* An upset below S's subdiagonal after the load (where S is exactly zero): the step reads
 * S's block structure from the subdiagonal alone (ctf_lyap_partition) and its solver never
 * reads the entries below it, so the Y it returns solves the equation without the upset;
 * the probe residuals read all of S, see the difference and exceed the tolerance: SAFE with
 * CTF_E_RESIDUAL and the zero command. The same state with the table as loaded passes. */
static void test_lower_schur_upset_is_caught(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    (void)s;
    good_input(&in, 0);
    in.tau = 1.0; /* zeta well away from 0: T1, T2 not negligible */
    in.X[CTF_IX_ALPHAD] = 1e-3;
    fresh(5u, 3u);
    assert_int_equal(step(&in, &o), CTF_OK);
    fresh(5u, 3u);
    assert_true(!(fabs(g_app.fsw.table.ctl.S.m[9][2]) > 0.0));
    g_app.fsw.table.ctl.S.m[9][2] = 1e-3 * ctf_la_maxabs(&g_app.fsw.table.ctl.S);
    assert_int_equal(step(&in, &o), CTF_E_RESIDUAL);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_int_equal(g_app.reason, CTF_E_RESIDUAL);
    assert_true(fmax(g_app.fsw.scratch.ctl.lyap_res[0], g_app.fsw.scratch.ctl.lyap_res[1]) >
                CTF_APP_TOL_RESIDUAL);
    assert_zero(&o);
}

/* ctf_app_residual_check reads both residuals of the step's work struct, written here
 * directly: either one above the tolerance is CTF_E_RESIDUAL, a non-finite one CTF_E_NUMERIC
 * (the step's corrupted-S tests above make both residuals large at once). */
static void test_residual_check_reads_both(void **s)
{
    ctf_thetad_work_t *w = &g_app.fsw.scratch.ctl;
    (void)s;
    fresh(5u, 3u);
    w->lyap_res[0] = 0.0;
    w->lyap_res[1] = 0.0;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_OK);
    w->lyap_res[1] = 10.0 * CTF_APP_TOL_RESIDUAL;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_E_RESIDUAL);
    w->lyap_res[0] = 10.0 * CTF_APP_TOL_RESIDUAL;
    w->lyap_res[1] = 0.0;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_E_RESIDUAL);
    w->lyap_res[0] = 0.0;
    w->lyap_res[1] = NAN;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_E_NUMERIC);
}

static void test_bad_mode_config(void **s)
{
    ctf_app_config_t cfg;
    (void)s;
    assert_int_equal(ctf_app_config_default(&cfg), CTF_OK);
    cfg.recover_steps = 0u;
    assert_int_equal(ctf_app_init(&g_app, &cfg, g_tbuf, g_tlen), CTF_E_ARG);
    assert_int_equal(ctf_app_config_default(&cfg), CTF_OK);
    cfg.beta_max = PI_D / 2.0;
    assert_int_equal(ctf_app_init(&g_app, &cfg, g_tbuf, g_tlen), CTF_E_ARG);
    assert_int_equal(ctf_app_config_default(&cfg), CTF_OK);
    cfg.eps_min = NAN;
    assert_int_equal(ctf_app_init(&g_app, &cfg, g_tbuf, g_tlen), CTF_E_ARG);
}

/* --- messages ---------------------------------------------------------------------------- */

static size_t encode_state(const ctf_state_t *m, uint8_t *buf, size_t cap)
{
    int n = ctf_state_t_encode(buf, 0, (int)cap, m);
    assert_true(n > 0);
    assert_int_equal(ctf_msg_seal(buf, (size_t)n), 0);
    return (size_t)n;
}

static void test_message_checks(void **s)
{
    static uint8_t buf[1024];
    ctf_state_t m, got;
    size_t n;
    (void)s;
    memset(&m, 0, sizeof m);
    m.seq = 42;
    m.tau = 0.5;
    m.x[5] = 1e-7;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_OK);
    assert_int_equal((int)got.seq, 42);
    /* one byte too many, truncated */
    assert_int_equal(ctf_msg_check_state(buf, n + 1, &got), CTF_MSG_ESIZE);
    assert_int_equal(ctf_msg_check_state(buf, n - 9, &got), CTF_MSG_ESIZE);
    assert_int_equal(ctf_msg_check_state(buf, 0, &got), CTF_MSG_ESIZE);
    /* every single bit flip is caught by the CRC */
    for (size_t b = 0; b < n * 8u; ++b) {
        buf[b / 8u] ^= (uint8_t)(1u << (b % 8u));
        assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_ECRC);
        buf[b / 8u] ^= (uint8_t)(1u << (b % 8u));
    }
    /* a foreign fingerprint with a valid CRC */
    buf[0] ^= 0x55u;
    assert_int_equal(ctf_msg_seal(buf, n), 0);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EDECODE);
    /* a negative seq, and an unknown flag bit */
    m.seq = -1;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.seq = 1;
    m.flags = 16; /* no such flag */
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    /* measurements (docs/navigation.md §2): valid bits only with FLAG_MEASURED, only the
     * three groups', a valid group's epoch and values finite; an invalid group is not read */
    memset(&m, 0, sizeof m);
    m.seq = 3;
    m.tau = 0.25;
    m.flags = CTF_STATE_T_FLAG_MEASURED;
    m.valid = CTF_STATE_T_VALID_OD | CTF_STATE_T_VALID_RANGE | CTF_STATE_T_VALID_ANGLES;
    m.od[0] = 1.0;
    m.range_eps = 9e-8;
    m.angles[1] = 0.1;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_OK);
    assert_int_equal(got.valid, m.valid);
    assert_true(got.range_eps > 8.9e-8 && got.range_eps < 9.1e-8);
    m.flags = 0; /* valid bits without FLAG_MEASURED */
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.flags = CTF_STATE_T_FLAG_MEASURED;
    m.valid = 8; /* an unknown group */
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.valid = CTF_STATE_T_VALID_OD;
    m.od[4] = NAN;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.valid = CTF_STATE_T_VALID_RANGE | CTF_STATE_T_VALID_ANGLES; /* od not valid: not read */
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_OK);
    m.range_tau = INFINITY;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.range_tau = 0.0;
    m.angles[0] = NAN;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
    m.valid = CTF_STATE_T_VALID_RANGE;
    m.angles_tau = NAN;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_OK);
}

static void test_command_nan_is_rejected(void **s)
{
    static uint8_t buf[1024];
    ctf_command_t c, got;
    int n;
    (void)s;
    memset(&c, 0, sizeof c);
    c.thrust_N[1] = NAN;
    n = ctf_command_t_encode(buf, 0, (int)sizeof buf, &c);
    assert_true(n > 0);
    assert_int_equal(ctf_msg_seal(buf, (size_t)n), 0);
    assert_int_equal(ctf_msg_check_command(buf, (size_t)n, &got), CTF_MSG_EFIELD);
    c.thrust_N[1] = 0.0;
    c.mode = 3;
    n = ctf_command_t_encode(buf, 0, (int)sizeof buf, &c);
    assert_int_equal(ctf_msg_seal(buf, (size_t)n), 0);
    assert_int_equal(ctf_msg_check_command(buf, (size_t)n, &got), CTF_MSG_EFIELD);
}

/* --- tables ------------------------------------------------------------------------------ */

static void table_fails_then_safe(const uint8_t *buf, size_t len, ctf_status_t want)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    ctf_app_config_t cfg;
    assert_int_equal(ctf_app_config_default(&cfg), CTF_OK);
    assert_int_equal(ctf_app_init(&g_app, &cfg, buf, len), want);
    assert_int_equal(g_app.health.last_error, want);
    good_input(&in, 0);
    assert_int_equal(step(&in, &o), CTF_E_NOT_INIT);
    assert_int_equal(g_app.mode, CTF_MODE_SAFE);
    assert_int_equal(g_app.reason, CTF_E_NOT_INIT);
    assert_zero(&o);
    good_input(&in, 1); /* and on every update after it */
    assert_int_equal(step(&in, &o), CTF_E_NOT_INIT);
    assert_zero(&o);
}

static void test_corrupted_tables(void **s)
{
    static uint8_t b[CTF_TABLE_BYTES];
    uint32_t crc;
    size_t off;
    double nan = NAN;
    uint64_t bits;
    int i;
    (void)s;
    memcpy(b, g_tbuf, g_tlen);
    b[g_tlen - 1] ^= 0x01u; /* the CRC */
    table_fails_then_safe(b, g_tlen, CTF_E_TABLE_CRC);
    memcpy(b, g_tbuf, g_tlen);
    table_fails_then_safe(b, g_tlen - 100u, CTF_E_TABLE_SIZE);
    /* a NaN in the first real (a scalar constant), with the CRC recomputed */
    memcpy(b, g_tbuf, g_tlen);
    off = CTF_TABLE_HEADER_BYTES;
    memcpy(&bits, &nan, sizeof bits);
    for (i = 0; i < 8; ++i)
        b[off + (size_t)i] = (uint8_t)(bits >> (8 * i));
    crc = ctf_crc32(b, g_tlen - 4u);
    for (i = 0; i < 4; ++i)
        b[g_tlen - 4u + (size_t)i] = (uint8_t)(crc >> (8 * i));
    table_fails_then_safe(b, g_tlen, CTF_E_TABLE_VALUE);
}

/* --- scenarios --------------------------------------------------------------------------- */

static void test_bad_scenarios(void **s)
{
    static ctf_scenario_t scn;
    char err[CTF_SCN_ERRLEN];
    (void)s;
    assert_int_equal(ctf_scenario_load(CTF_TF_PAPER, &scn, err, sizeof err), CTF_SCN_OK);
    assert_int_equal(ctf_scenario_parse("{\"nu\": 0.01", "trunc", &scn, err, sizeof err),
                     CTF_SCN_ESYNTAX);
    assert_int_equal(
        ctf_scenario_parse("{\"nu\": \"x\"}", "str", &scn, err, sizeof err) != CTF_SCN_OK, 1);
    assert_int_equal(ctf_scenario_parse("[]", "arr", &scn, err, sizeof err) != CTF_SCN_OK, 1);
    assert_int_equal(ctf_scenario_parse("", "empty", &scn, err, sizeof err), CTF_SCN_ESYNTAX);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nan_state),
        cmocka_unit_test(test_inf_state),
        cmocka_unit_test(test_eps_zero),
        cmocka_unit_test(test_eps_negative),
        cmocka_unit_test(test_beta_half_pi),
        cmocka_unit_test(test_beta_margin),
        cmocka_unit_test(test_x_zero),
        cmocka_unit_test(test_tau_inf_first),
        cmocka_unit_test(test_tau_negative_first),
        cmocka_unit_test(test_old_seq),
        cmocka_unit_test(test_repeated_seq),
        cmocka_unit_test(test_time_not_increasing),
        cmocka_unit_test(test_time_nan_after_valid),
        cmocka_unit_test(test_resync_accepts_an_old_seq),
        cmocka_unit_test(test_timeout_hold_then_safe_then_recover),
        cmocka_unit_test(test_no_state_at_start_is_safe),
        cmocka_unit_test(test_numeric_overflow_is_safe),
        cmocka_unit_test(test_residual_check),
        cmocka_unit_test(test_lower_schur_upset_is_caught),
        cmocka_unit_test(test_residual_check_reads_both),
        cmocka_unit_test(test_bad_mode_config),
        cmocka_unit_test(test_message_checks),
        cmocka_unit_test(test_command_nan_is_rejected),
        cmocka_unit_test(test_corrupted_tables),
        cmocka_unit_test(test_bad_scenarios),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
