/*
 * ctf_app.c - the flight application: checks, modes, controller, health (ctf_app.h).
 */
#include "ctf_app.h"

#include <math.h>

#include "ctf_linalg.h"

#define HALF_PI 1.57079632679489661923

static const ctf_app_health_t k_health_zero; /* all counters 0 */

static void nav_cmd_zero(ctf_nav_cmd_t *c)
{
    int i;
    for (i = 0; i < 3; ++i) {
        c->thrust_N[i] = 0.0;
    }
    c->torque_Nm[0] = c->torque_Nm[1] = 0.0;
    c->q_C[0] = c->q_C[1] = 0.0;
}

/* The measured groups' epochs and values are finite (only those whose bit is set). */
static int meas_finite(const ctf_meas_t *m)
{
    if ((m->valid & ~CTF_MEAS_VALID_ALL) != 0u) {
        return 0;
    }
    if ((m->valid & CTF_MEAS_VALID_OD) != 0u &&
        (!ctf_la_isfinite(m->od_tau) || !ctf_la_vec_finite(m->od, CTF_MEAS_OD_M))) {
        return 0;
    }
    if ((m->valid & CTF_MEAS_VALID_RANGE) != 0u &&
        (!ctf_la_isfinite(m->range_tau) || !ctf_la_isfinite(m->eps))) {
        return 0;
    }
    if ((m->valid & CTF_MEAS_VALID_ANGLES) != 0u &&
        (!ctf_la_isfinite(m->angles_tau) || !ctf_la_vec_finite(m->angles, CTF_MEAS_ANGLES_M))) {
        return 0;
    }
    return 1;
}

/* The design model's domain with the configured margins (docs/control.md §3: 1/eps,
 * tan beta, 1/x in F), for the given state or the filter's estimate. */
static int in_domain(const ctf_app_t *app, const double X[CTF_NX])
{
    return X[CTF_IX_EPS] > app->cfg.eps_min && fabs(X[CTF_IX_BETA]) < app->cfg.beta_max &&
           fabs(X[CTF_IX_X]) >= app->cfg.x_min;
}

ctf_status_t ctf_app_config_default(ctf_app_config_t *cfg)
{
    if (cfg == 0) {
        return CTF_E_ARG;
    }
    cfg->hold_steps = CTF_APP_HOLD_STEPS_DEFAULT;
    cfg->recover_steps = CTF_APP_RECOVER_STEPS_DEFAULT;
    cfg->beta_max = CTF_APP_BETA_MAX_DEFAULT;
    cfg->eps_min = CTF_APP_EPS_MIN_DEFAULT;
    cfg->x_min = CTF_APP_X_MIN_DEFAULT;
    return CTF_OK;
}

static int config_ok(const ctf_app_config_t *cfg)
{
    return cfg->hold_steps <= CTF_APP_STEPS_MAX && cfg->recover_steps >= 1u &&
           cfg->recover_steps <= CTF_APP_STEPS_MAX && cfg->beta_max > 0.0 &&
           cfg->beta_max < HALF_PI && cfg->eps_min >= 0.0 && ctf_la_isfinite(cfg->eps_min) &&
           cfg->x_min >= 0.0 && ctf_la_isfinite(cfg->x_min);
}

ctf_status_t ctf_app_reset(ctf_app_t *app)
{
    if (app == 0) {
        return CTF_E_ARG;
    }
    app->mode = CTF_MODE_NOMINAL;
    app->reason = CTF_OK;
    app->have_last = 0;
    app->last_seq = 0;
    app->last_tau = 0.0;
    app->missed = 0u;
    app->good = 0u;
    app->have_cmd = 0;
    ctf_fsw_safe_command(&app->last_cmd, 0, CTF_OK);
    app->health = k_health_zero;
    app->health.last_error = app->fsw.initialized ? CTF_OK : CTF_E_NOT_INIT;
    app->nav_enabled = app->fsw.initialized && app->fsw.table.nav.enabled > 0.0;
    nav_cmd_zero(&app->nav_cmd);
    if (app->nav_enabled) {
        const ctf_table_t *t = &app->fsw.table;
        int i;
        app->navcfg.tab = t->nav;
        app->navcfg.model = t->ctl.model;
        app->navcfg.m = t->m;
        app->navcfg.omega = t->omega;
        app->navcfg.period = t->period_s * t->omega;
        app->navcfg.charge = t->charge;
        for (i = 0; i < CTF_NX; ++i) {
            app->navcfg.X0[i] = t->X0[i];
        }
        if (ctf_nav_init(&app->navcfg, &app->nav) != CTF_OK) {
            app->nav_enabled = 0; /* not reached: the table's nav block was validated */
            app->fsw.initialized = 0;
            app->health.last_error = CTF_E_TABLE_VALUE;
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_app_init(ctf_app_t *app, const ctf_app_config_t *cfg, const uint8_t *table,
                          size_t len)
{
    ctf_status_t st;
    if (app == 0 || cfg == 0 || !config_ok(cfg)) {
        return CTF_E_ARG;
    }
    app->cfg = *cfg;
    st = ctf_fsw_init(&app->fsw, table, len);
    (void)ctf_app_reset(app);
    if (st != CTF_OK) {
        app->health.last_error = st;
    }
    return st;
}

ctf_status_t ctf_app_check(const ctf_app_t *app, const ctf_app_input_t *in)
{
    const double *X;
    if (app == 0 || in == 0) {
        return CTF_E_ARG;
    }
    X = in->X;
    if (app->have_last && in->seq <= app->last_seq) {
        return CTF_E_INPUT_SEQUENCE;
    }
    if (app->have_last && !(in->tau > app->last_tau)) {
        return CTF_E_INPUT_TIME; /* also a NaN tau after a valid one */
    }
    if (in->measured) { /* X is not given: the measurements are (docs/navigation.md §2) */
        if (!ctf_la_isfinite(in->tau) || !meas_finite(&in->meas)) {
            return CTF_E_INPUT_NONFINITE;
        }
    } else if (!ctf_la_isfinite(in->tau) || !ctf_la_vec_finite(X, CTF_NX)) {
        return CTF_E_INPUT_NONFINITE;
    }
    if ((in->measured != 0) != (app->nav_enabled != 0)) {
        return CTF_E_NAV_CONFIG;
    }
    if (!(in->tau >= 0.0) || (!in->measured && !in_domain(app, X))) {
        return CTF_E_INPUT_DOMAIN;
    }
    return CTF_OK;
}

ctf_status_t ctf_app_residual_check(const ctf_app_t *app)
{
    int i;
    if (app == 0) {
        return CTF_E_ARG;
    }
    if (app->fsw.table.ctl.design != CTF_FSW_DESIGN_THETA_D) {
        return CTF_OK; /* LQR: T1 = T2 = 0, nothing solved online */
    }
    for (i = 0; i < 2; ++i) {
        const double r = app->fsw.scratch.ctl.lyap_res[i];
        if (!ctf_la_isfinite(r)) {
            return CTF_E_NUMERIC;
        }
        if (!(r <= CTF_APP_TOL_RESIDUAL)) {
            return CTF_E_RESIDUAL;
        }
    }
    return CTF_OK;
}

static void set_mode(ctf_app_t *app, int32_t mode, ctf_status_t reason)
{
    if (mode != app->mode) {
        app->health.transitions++;
    }
    app->mode = mode;
    app->reason = reason;
}

/* SAFE at once for reason st: the safe command with flags. */
static ctf_status_t go_safe(ctf_app_t *app, ctf_status_t st, int32_t flags, ctf_fsw_output_t *cmd)
{
    app->good = 0u;
    set_mode(app, CTF_MODE_SAFE, st);
    ctf_fsw_safe_command(cmd, flags, st);
    app->health.safe_steps++;
    return st;
}

/* No new valid state this step (none arrived, or it failed the sequence/time check). */
static ctf_status_t no_state(ctf_app_t *app, ctf_status_t why, ctf_fsw_output_t *cmd)
{
    if (app->missed < CTF_APP_STEPS_MAX) {
        app->missed++;
    }
    app->good = 0u;
    if (app->mode != CTF_MODE_SAFE && app->have_cmd && app->missed <= app->cfg.hold_steps) {
        *cmd = app->last_cmd; /* zero-order hold of the last valid command */
        cmd->flags |= CTF_FLAG_STALE_INPUT;
        cmd->status = why;
        set_mode(app, CTF_MODE_HOLD, why);
        app->health.hold_steps++;
        return why;
    }
    if (app->mode != CTF_MODE_SAFE || app->reason == CTF_OK) {
        set_mode(app, CTF_MODE_SAFE, CTF_E_INPUT_TIMEOUT);
    }
    ctf_fsw_safe_command(cmd, CTF_FLAG_STALE_INPUT, CTF_E_INPUT_TIMEOUT);
    app->health.safe_steps++;
    return CTF_E_INPUT_TIMEOUT;
}

static int is_input_error(ctf_status_t st)
{
    return st == CTF_E_INPUT_DOMAIN || st == CTF_E_INPUT_NONFINITE || st == CTF_E_NAV_CONFIG;
}

static void nav_health(ctf_app_t *app)
{
    int g;
    for (g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        app->health.nav_accepted[g] = app->nav.accepted[g];
        app->health.nav_rejected[g] = app->nav.rejected[g];
    }
    app->health.nav_unmatched_od = app->nav.unmatched[CTF_MEAS_OD];
    app->health.nav_resets = app->nav.resets;
}

/* Persistent rejection (docs/navigation.md §3.4): the last valid command held while the
 * run lasts (SAFE if there is none, or already SAFE). */
static ctf_status_t nav_hold(ctf_app_t *app, ctf_fsw_output_t *cmd)
{
    app->good = 0u;
    if (app->mode != CTF_MODE_SAFE && app->have_cmd) {
        *cmd = app->last_cmd;
        cmd->flags |= CTF_FLAG_STALE_INPUT;
        cmd->status = CTF_E_NAV_REJECT;
        set_mode(app, CTF_MODE_HOLD, CTF_E_NAV_REJECT);
        app->health.hold_steps++;
        return CTF_E_NAV_REJECT;
    }
    return go_safe(
        app, (app->mode == CTF_MODE_SAFE && app->reason != CTF_OK) ? app->reason : CTF_E_NAV_REJECT,
        CTF_FLAG_STALE_INPUT, cmd);
}

/* The update without the bookkeeping common to every outcome. */
static ctf_status_t update(ctf_app_t *app, const ctf_app_input_t *in, ctf_app_output_t *out)
{
    ctf_fsw_output_t *cmd = &out->cmd;
    ctf_fsw_input_t fin;
    ctf_status_t st;
    int i;

    if (!app->fsw.initialized) {
        return go_safe(app, CTF_E_NOT_INIT, 0, cmd);
    }
    if (!in->has_state) {
        return no_state(app, CTF_E_INPUT_STALE, cmd);
    }
    st = ctf_app_check(app, in);
    if (st == CTF_E_INPUT_SEQUENCE) {
        app->health.rejected_sequence++;
        return no_state(app, st, cmd);
    }
    if (st == CTF_E_INPUT_TIME) {
        app->health.rejected_time++;
        return no_state(app, st, cmd);
    }
    app->missed = 0u;
    if (st != CTF_OK) { /* non-finite or out of range: SAFE at once */
        app->health.rejected_state++;
        return go_safe(app, st, CTF_FLAG_INPUT_ERROR, cmd);
    }
    app->have_last = 1;
    app->last_seq = in->seq;
    app->last_tau = in->tau;
    fin.tau = in->tau;
    for (i = 0; i < CTF_NX; ++i) {
        fin.X[i] = in->X[i];
    }
    if (in->measured) { /* the filter gives the state (docs/navigation.md §3) */
        st =
            ctf_nav_step(&app->navcfg, &app->nav, in->tau, &in->meas, &app->nav_cmd, &app->nav_out);
        out->has_nav = 1;
        out->nav = &app->nav_out;
        nav_health(app);
        if (st == CTF_E_NAV_LOST) {
            return go_safe(app, st, 0, cmd);
        }
        if (st != CTF_OK && st != CTF_E_NAV_REJECT) {
            app->health.numeric_errors++;
            return go_safe(app, st, 0, cmd);
        }
        for (i = 0; i < CTF_NX; ++i) {
            fin.X[i] = app->nav_out.xhat[i];
        }
        if (!in_domain(app, fin.X)) { /* the estimate is checked as a given state is */
            app->health.rejected_state++;
            return go_safe(app, CTF_E_INPUT_DOMAIN, CTF_FLAG_INPUT_ERROR, cmd);
        }
        if (st == CTF_E_NAV_REJECT) {
            return nav_hold(app, cmd);
        }
    }
    st = ctf_fsw_step(&app->fsw, &fin, cmd);
    if (st == CTF_OK) {
        st = ctf_app_residual_check(app);
    }
    if (st != CTF_OK) { /* internal numeric failure (or the core's own input checks) */
        if (is_input_error(st)) {
            app->health.rejected_state++;
        } else {
            app->health.numeric_errors++;
        }
        return go_safe(app, st, is_input_error(st) ? CTF_FLAG_INPUT_ERROR : 0, cmd);
    }
    app->last_cmd = *cmd;
    app->have_cmd = 1;
    if (app->good < CTF_APP_STEPS_MAX) {
        app->good++;
    }
    if (app->mode == CTF_MODE_SAFE && app->good < app->cfg.recover_steps) {
        ctf_fsw_safe_command(cmd, 0, app->reason); /* recovering: valid inputs, still SAFE */
        app->health.safe_steps++;
        return app->reason;
    }
    if ((cmd->flags & CTF_FLAG_LIMITS) != 0) {
        app->health.limited++;
    }
    set_mode(app, CTF_MODE_NOMINAL, CTF_OK);
    return CTF_OK;
}

ctf_status_t ctf_app_update(ctf_app_t *app, const ctf_app_input_t *in, ctf_app_output_t *out)
{
    ctf_status_t st;
    int i;
    if (out == 0) {
        return CTF_E_ARG;
    }
    if (app == 0 || in == 0) {
        ctf_fsw_safe_command(&out->cmd, 0, CTF_E_ARG);
        out->mode = CTF_MODE_SAFE;
        out->reason = CTF_E_ARG;
        return CTF_E_ARG;
    }
    app->health.steps++;
    if (in->has_state && in->resync) {
        app->have_last = 0; /* the sender restarted: forget the seq/time history */
    }
    out->has_nav = 0;
    out->nav = 0;
    st = update(app, in, out);
    /* the command the plant flies until the next step: the filter's next prediction holds
     * it (docs/navigation.md §3.3) */
    for (i = 0; i < 3; ++i) {
        app->nav_cmd.thrust_N[i] = out->cmd.thrust_N[i];
    }
    app->nav_cmd.torque_Nm[0] = out->cmd.torque_Nm[0];
    app->nav_cmd.torque_Nm[1] = out->cmd.torque_Nm[1];
    app->nav_cmd.q_C[0] = out->cmd.q_C[0];
    app->nav_cmd.q_C[1] = out->cmd.q_C[1];
    out->cmd.status = st;
    out->mode = app->mode;
    out->reason = app->reason;
    if (st != CTF_OK) {
        app->health.last_error = st;
    }
    return st;
}
