/*
 * test_nav_app.c - the navigation filter inside the flight application (ctf_app_update,
 * docs/navigation.md §3.4, the transitions of fsw/core/ctf_app.h): a closed loop of the
 * plant library (sim/ctf_plant.c) and the application on measured inputs stays NOMINAL
 * with the estimate near the truth; persistent rejection of one group drives HOLD (the last
 * valid command held, reason CTF_E_NAV_REJECT) at reject_hold and SAFE (CTF_E_NAV_LOST) at
 * reject_safe, and an accepted update brings HOLD back to NOMINAL; a measured input with a
 * table without the filter, and a perfect state with a table that flies it, are SAFE
 * (CTF_E_NAV_CONFIG) at once; the health counters count the updates.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_app.h"
#include "ctf_ground.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_test_fsw.h"

static ctf_scenario_t g_scn;
static ctf_table_t g_tab, g_tab_off;
static ctf_gen_report_t g_rep;
static uint8_t g_buf[CTF_TABLE_BYTES], g_buf_off[CTF_TABLE_BYTES];
static size_t g_len, g_len_off;
static ctf_app_t g_app;
static ctf_app_config_t g_cfg;
static ctf_plant_params_t g_pp;

static int setup(void **state)
{
    char err[1024];
    (void)state;
    /* the default design (paper.json's printed weights diverge in the first hour) */
    if (ctf_scenario_load("harness/scenarios/paper-tuned.json", &g_scn, err, sizeof err) !=
            CTF_SCN_OK ||
        ctf_gen_build(&g_scn, &g_tab_off, &g_rep, err, sizeof err) != CTF_GEN_OK ||
        ctf_table_encode(&g_tab_off, g_buf_off, sizeof g_buf_off, &g_len_off) != CTF_OK) {
        return -1;
    }
    /* the same scenario with a sensors section of the defaults (the loader keeps them in
     * the fields when the section is absent) */
    g_scn.has_sensors = 1;
    if (ctf_gen_build(&g_scn, &g_tab, &g_rep, err, sizeof err) != CTF_GEN_OK ||
        ctf_table_encode(&g_tab, g_buf, sizeof g_buf, &g_len) != CTF_OK) {
        fprintf(stderr, "%s\n", err);
        return -1;
    }
    if (ctf_run_plant_params(&g_scn, &g_pp) != CTF_SIM_OK) {
        return -1;
    }
    return ctf_app_config_default(&g_cfg) == CTF_OK ? 0 : -1;
}

/* Noise-free range and angles of the truth at step k (latency 0), as the plant sends them. */
static void measured_in(long k, const double X[CTF_NX], double range_offset, ctf_app_input_t *in)
{
    memset(in, 0, sizeof *in);
    in->has_state = 1;
    in->seq = k;
    in->tau = (double)k * g_tab.period_s * g_tab.omega;
    in->measured = 1;
    in->meas.valid = CTF_MEAS_VALID_RANGE | CTF_MEAS_VALID_ANGLES;
    in->meas.range_tau = in->tau;
    in->meas.eps = X[CTF_IX_EPS] + range_offset;
    in->meas.angles_tau = in->tau;
    in->meas.angles[0] = X[CTF_IX_ALPHA];
    in->meas.angles[1] = X[CTF_IX_BETA];
}

/* One period of the plant with the command held (ctf_run_period, as ctf-batch flies it). */
static void plant_period(long k, const ctf_fsw_output_t *cmd, double X[CTF_NX])
{
    ctf_plant_input_t pin;
    ctf_sim_status_t st;
    memcpy(pin.thrust_N, cmd->thrust_N, sizeof pin.thrust_N);
    memcpy(pin.torque_Nm, cmd->torque_Nm, sizeof pin.torque_Nm);
    memcpy(pin.q_C, cmd->q_C, sizeof pin.q_C);
    st = ctf_run_period(&g_pp, k, g_scn.control.period_s, ctf_scenario_substeps(&g_scn), &pin, X);
    if (st != CTF_SIM_OK) {
        fprintf(stderr, "step %ld: plant status %d, eps %.6e beta %.6e\n", k, (int)st, X[5], X[4]);
    }
    assert_int_equal(st, CTF_SIM_OK);
}

static void test_closed_loop_nominal(void **state)
{
    ctf_app_input_t in;
    ctf_app_output_t out;
    double X[CTF_NX];
    long k;
    (void)state;
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf, g_len), CTF_OK);
    assert_true(g_app.nav_enabled);
    memcpy(X, g_tab.X0, sizeof X);
    for (k = 0; k < 300; ++k) {
        measured_in(k, X, 0.0, &in);
        assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_OK);
        assert_int_equal(out.mode, CTF_MODE_NOMINAL);
        assert_true(out.has_nav);
        plant_period(k, &out.cmd, X);
    }
    assert_int_equal(g_app.health.nav_accepted[CTF_MEAS_RANGE], 300u);
    assert_int_equal(g_app.health.nav_accepted[CTF_MEAS_ANGLES], 300u);
    assert_int_equal(g_app.health.nav_rejected[CTF_MEAS_RANGE], 0u);
}

static void test_estimate_tracks_truth(void **state)
{
    ctf_app_input_t in;
    ctf_app_output_t out;
    double X[CTF_NX], Xk[CTF_NX];
    long k;
    int i;
    (void)state;
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf, g_len), CTF_OK);
    memcpy(X, g_tab.X0, sizeof X);
    for (k = 0; k < 200; ++k) {
        memcpy(Xk, X, sizeof Xk);
        measured_in(k, X, 0.0, &in);
        assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_OK);
        plant_period(k, &out.cmd, X);
    }
    for (i = 0; i < CTF_NX; ++i) {
        const int idx = i * CTF_NAV_NXI - i * (i - 1) / 2;
        const double sig = sqrt(out.nav->p[idx]) * out.nav->scale[i];
        if (!(fabs(out.nav->xhat[i] - Xk[i]) <= 5.0 * sig)) {
            fprintf(stderr, "component %d: error %.3e, sigma %.3e\n", i, out.nav->xhat[i] - Xk[i],
                    sig);
        }
        assert_true(fabs(out.nav->xhat[i] - Xk[i]) <= 5.0 * sig);
    }
}

static void test_persistent_rejection_hold_then_safe(void **state)
{
    const long hold = (long)g_tab.nav.reject_hold, safe = (long)g_tab.nav.reject_safe;
    ctf_app_input_t in;
    ctf_app_output_t out;
    ctf_fsw_output_t last;
    double X[CTF_NX];
    long k, n;
    (void)state;
    assert_true(hold >= 1 && safe > hold);
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf, g_len), CTF_OK);
    memcpy(X, g_tab.X0, sizeof X);
    for (k = 0; k < 50; ++k) {
        measured_in(k, X, 0.0, &in);
        assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_OK);
        plant_period(k, &out.cmd, X);
    }
    last = out.cmd;
    /* a range sensor that reads 10 m off: every range update rejected (the angles still
     * accepted), the counter runs */
    for (n = 1; n <= safe; ++n, ++k) {
        ctf_status_t st;
        measured_in(k, X, 10.0 / g_tab.ctl.model.l, &in);
        st = ctf_app_update(&g_app, &in, &out);
        assert_int_equal(out.nav->status[CTF_MEAS_RANGE], CTF_NAV_GROUP_REJECTED);
        assert_int_equal(out.nav->reject_run[CTF_MEAS_RANGE], (uint32_t)n);
        if (n < hold) {
            assert_int_equal(st, CTF_OK);
            assert_int_equal(out.mode, CTF_MODE_NOMINAL);
            last = out.cmd;
        } else if (n < safe) {
            assert_int_equal(st, CTF_E_NAV_REJECT);
            assert_int_equal(out.mode, CTF_MODE_HOLD);
            assert_int_equal(out.reason, CTF_E_NAV_REJECT);
            assert_true((out.cmd.flags & CTF_FLAG_STALE_INPUT) != 0);
            assert_memory_equal(out.cmd.thrust_N, last.thrust_N, sizeof last.thrust_N);
            assert_memory_equal(out.cmd.q_C, last.q_C, sizeof last.q_C);
        } else {
            assert_int_equal(st, CTF_E_NAV_LOST);
            assert_int_equal(out.mode, CTF_MODE_SAFE);
            assert_int_equal(out.reason, CTF_E_NAV_LOST);
            assert_true((out.cmd.flags & CTF_FLAG_SAFE) != 0);
        }
        plant_period(k, &out.cmd, X);
    }
    assert_int_equal(g_app.health.nav_rejected[CTF_MEAS_RANGE], (uint64_t)safe);
}

static void test_hold_back_to_nominal(void **state)
{
    const long hold = (long)g_tab.nav.reject_hold;
    ctf_app_input_t in;
    ctf_app_output_t out;
    double X[CTF_NX];
    long k, n;
    (void)state;
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf, g_len), CTF_OK);
    memcpy(X, g_tab.X0, sizeof X);
    for (k = 0; k < 20; ++k) {
        measured_in(k, X, 0.0, &in);
        assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_OK);
        plant_period(k, &out.cmd, X);
    }
    for (n = 1; n <= hold; ++n, ++k) {
        measured_in(k, X, 10.0 / g_tab.ctl.model.l, &in);
        (void)ctf_app_update(&g_app, &in, &out);
        plant_period(k, &out.cmd, X);
    }
    assert_int_equal(out.mode, CTF_MODE_HOLD);
    /* P += I at reject_hold widened the gate: the true range is accepted again */
    measured_in(k, X, 0.0, &in);
    assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_OK);
    assert_int_equal(out.nav->status[CTF_MEAS_RANGE], CTF_NAV_GROUP_ACCEPTED);
    assert_int_equal(out.mode, CTF_MODE_NOMINAL);
}

static void test_config_mismatch_is_safe(void **state)
{
    ctf_app_input_t in;
    ctf_app_output_t out;
    (void)state;
    /* measured input, table without the filter */
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf_off, g_len_off), CTF_OK);
    assert_false(g_app.nav_enabled);
    measured_in(0, g_tab.X0, 0.0, &in);
    assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_E_NAV_CONFIG);
    assert_int_equal(out.mode, CTF_MODE_SAFE);
    assert_true((out.cmd.flags & CTF_FLAG_SAFE) != 0);
    assert_false(out.has_nav);
    /* perfect state, table with the filter */
    assert_int_equal(ctf_app_init(&g_app, &g_cfg, g_buf, g_len), CTF_OK);
    memset(&in, 0, sizeof in);
    in.has_state = 1;
    memcpy(in.X, g_tab.X0, sizeof in.X);
    assert_int_equal(ctf_app_update(&g_app, &in, &out), CTF_E_NAV_CONFIG);
    assert_int_equal(out.mode, CTF_MODE_SAFE);
    assert_int_equal(g_app.health.rejected_state, 1u);
}

/* A perfect-state table: the nav block is all zeros and the app's commands equal the
 * table-without-sensors build's, bit for bit (the controller part of the two tables is the
 * same build). */
static void test_perfect_state_unchanged(void **state)
{
    uint32_t i;
    (void)state;
    for (i = 0; i < CTF_NAV_TABLE_NREAL; ++i) {
        assert_true(!(fabs((&g_tab_off.nav.enabled)[i]) > 0.0));
    }
    g_tab_off.nav = g_tab.nav;
    assert_memory_equal(&g_tab_off, &g_tab, sizeof g_tab); /* the rest identical */
    memset(&g_tab_off.nav, 0, sizeof g_tab_off.nav);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_closed_loop_nominal),
        cmocka_unit_test(test_estimate_tracks_truth),
        cmocka_unit_test(test_persistent_rejection_hold_then_safe),
        cmocka_unit_test(test_hold_back_to_nominal),
        cmocka_unit_test(test_config_mismatch_is_safe),
        cmocka_unit_test(test_perfect_state_unchanged),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
