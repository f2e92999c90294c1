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
 *   a corrupted T1 in the workspace          -> the residual check fails (CTF_E_RESIDUAL)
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

static void test_residual_check(void **s)
{
    ctf_app_input_t in;
    ctf_fsw_output_t o;
    double d;
    (void)s;
    fresh(5u, 3u);
    good_input(&in, 0);
    in.tau = 1.0; /* zeta well away from 0: T1, T2 not negligible */
    assert_int_equal(step(&in, &o), CTF_OK);
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_OK);
    assert_true(g_app.fsw.scratch.ctl.lyap_res[0] < 1e-12 &&
                g_app.fsw.scratch.ctl.lyap_res[1] < 1e-12);
    g_app.fsw.scratch.ctl.lyap_res[1] = 1e-6;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_E_RESIDUAL);
    g_app.fsw.scratch.ctl.lyap_res[1] = NAN;
    assert_int_equal(ctf_app_residual_check(&g_app), CTF_E_NUMERIC);
    /* the probe catches a wrong solution: Y and C = S^T Y + Y S formed here */
    {
        static ctf_mat_t Y, C;
        double cv[CTF_NX];
        int i, j, k;
        const ctf_mat_t *S = &g_table.ctl.S;
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                Y.m[i][j] = 1.0 / (1.0 + (double)(i + j)); /* a symmetric Hilbert-like Y */
            }
        }
        for (i = 0; i < CTF_NX; ++i) {
            for (j = 0; j < CTF_NX; ++j) {
                double acc = 0.0;
                for (k = 0; k < CTF_NX; ++k) {
                    acc += S->m[k][i] * Y.m[k][j] + Y.m[i][k] * S->m[k][j];
                }
                C.m[i][j] = acc;
            }
        }
        ctf_thetad_probe_rhs(&C, cv);
        d = ctf_thetad_probe_residual(S, &Y, cv);
        assert_true(d < 1e-14);
        Y.m[5][5] += 1e-4; /* 5e-5 of ||Y||: a backward error far above rounding */
        print_message("[ figure ] probe residual: exact Y %.3e, perturbed %.3e\n", d,
                      ctf_thetad_probe_residual(S, &Y, cv));
        assert_true(ctf_thetad_probe_residual(S, &Y, cv) > 1e-8);
    }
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
    m.flags = 4;
    n = encode_state(&m, buf, sizeof buf);
    assert_int_equal(ctf_msg_check_state(buf, n, &got), CTF_MSG_EFIELD);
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
        cmocka_unit_test(test_bad_mode_config),
        cmocka_unit_test(test_message_checks),
        cmocka_unit_test(test_command_nan_is_rejected),
        cmocka_unit_test(test_corrupted_tables),
        cmocka_unit_test(test_bad_scenarios),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
