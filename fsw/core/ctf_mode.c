/*
 * ctf_mode.c - flight-software modes and per-state checks (ctf_mode.h).
 */
#include "ctf_mode.h"

#include <math.h>

#include "ctf_linalg.h"

#define HALF_PI 1.57079632679489661923

ctf_status_t ctf_mode_config_default(ctf_mode_config_t *cfg)
{
    if (cfg == 0) {
        return CTF_E_ARG;
    }
    cfg->hold_steps = CTF_MODE_HOLD_STEPS_DEFAULT;
    cfg->recover_steps = CTF_MODE_RECOVER_STEPS_DEFAULT;
    cfg->beta_max = CTF_MODE_BETA_MAX_DEFAULT;
    cfg->eps_min = CTF_MODE_EPS_MIN_DEFAULT;
    cfg->x_min = CTF_MODE_X_MIN_DEFAULT;
    return CTF_OK;
}

ctf_status_t ctf_mode_init(ctf_mode_t *m, const ctf_mode_config_t *cfg)
{
    if (m == 0 || cfg == 0) {
        return CTF_E_ARG;
    }
    if (cfg->hold_steps > CTF_MODE_STEPS_MAX || cfg->recover_steps < 1u ||
        cfg->recover_steps > CTF_MODE_STEPS_MAX || !(cfg->beta_max > 0.0) ||
        !(cfg->beta_max < HALF_PI) || !(cfg->eps_min >= 0.0) || !ctf_la_isfinite(cfg->eps_min) ||
        !(cfg->x_min >= 0.0) || !ctf_la_isfinite(cfg->x_min)) {
        return CTF_E_ARG;
    }
    m->cfg = *cfg;
    m->mode = CTF_MODE_NOMINAL;
    m->reason = CTF_OK;
    m->have_last = 0;
    m->last_seq = 0;
    m->last_tau = 0.0;
    m->missed = 0u;
    m->good = 0u;
    m->have_cmd = 0;
    m->steps = 0u;
    m->rejected_sequence = 0u;
    m->rejected_time = 0u;
    m->rejected_state = 0u;
    m->numeric_errors = 0u;
    m->hold_steps = 0u;
    m->safe_steps = 0u;
    m->transitions = 0u;
    return CTF_OK;
}

ctf_status_t ctf_mode_resync(ctf_mode_t *m)
{
    if (m == 0) {
        return CTF_E_ARG;
    }
    m->have_last = 0;
    return CTF_OK;
}

ctf_status_t ctf_mode_check(const ctf_mode_t *m, const ctf_mode_input_t *in)
{
    const double *X;
    if (m == 0 || in == 0) {
        return CTF_E_ARG;
    }
    X = in->X;
    if (m->have_last && in->seq <= m->last_seq) {
        return CTF_E_INPUT_SEQUENCE;
    }
    if (m->have_last && !(in->tau > m->last_tau)) {
        return CTF_E_INPUT_TIME; /* also a NaN tau after a valid one */
    }
    if (!ctf_la_isfinite(in->tau) || !ctf_la_vec_finite(X, CTF_NX)) {
        return CTF_E_INPUT_NONFINITE;
    }
    /* the design model's domain (CONTROL.md Sec. 3: 1/eps, tan beta, 1/x in F) with the
     * configured margins */
    if (!(in->tau >= 0.0) || !(X[CTF_IX_EPS] > m->cfg.eps_min) ||
        !(fabs(X[CTF_IX_BETA]) < m->cfg.beta_max) || !(fabs(X[CTF_IX_X]) >= m->cfg.x_min)) {
        return CTF_E_INPUT_DOMAIN;
    }
    return CTF_OK;
}

ctf_status_t ctf_mode_residual(ctf_mode_t *m, const ctf_fsw_t *fsw)
{
    int i;
    if (m == 0 || fsw == 0) {
        return CTF_E_ARG;
    }
    if (fsw->table.ctl.design != CTF_FSW_DESIGN_THETA_D) {
        return CTF_OK; /* LQR: T1 = T2 = 0, nothing solved online */
    }
    for (i = 0; i < 2; ++i) {
        const double r = fsw->scratch.ctl.lyap_res[i];
        if (!ctf_la_isfinite(r)) {
            return CTF_E_NUMERIC;
        }
        if (!(r <= CTF_MODE_TOL_RESIDUAL)) {
            return CTF_E_RESIDUAL;
        }
    }
    return CTF_OK;
}

static void set_mode(ctf_mode_t *m, int mode, ctf_status_t reason)
{
    if (mode != m->mode) {
        m->transitions++;
    }
    m->mode = mode;
    m->reason = reason;
}

/* No new valid state this step (none arrived, or it failed the sequence/time check). */
static ctf_status_t no_state(ctf_mode_t *m, ctf_status_t why, ctf_fsw_output_t *out)
{
    if (m->missed < CTF_MODE_STEPS_MAX) {
        m->missed++;
    }
    m->good = 0u;
    if (m->mode != CTF_MODE_SAFE && m->have_cmd && m->missed <= m->cfg.hold_steps) {
        *out = m->last_cmd; /* zero-order hold of the last valid command */
        out->flags |= CTF_FLAG_STALE_INPUT;
        out->status = why;
        set_mode(m, CTF_MODE_HOLD, why);
        m->hold_steps++;
        return why;
    }
    if (m->mode != CTF_MODE_SAFE || m->reason == CTF_OK) {
        set_mode(m, CTF_MODE_SAFE, CTF_E_INPUT_TIMEOUT);
    }
    ctf_fsw_safe_command(out, CTF_FLAG_STALE_INPUT, CTF_E_INPUT_TIMEOUT);
    m->safe_steps++;
    return CTF_E_INPUT_TIMEOUT;
}

ctf_status_t ctf_mode_step(ctf_mode_t *m, ctf_fsw_t *fsw, const ctf_mode_input_t *in,
                           ctf_fsw_output_t *out)
{
    ctf_fsw_input_t fin;
    ctf_status_t st;
    int i;
    if (out == 0) {
        return CTF_E_ARG;
    }
    if (m == 0 || fsw == 0 || in == 0) {
        ctf_fsw_safe_command(out, 0, CTF_E_ARG);
        return CTF_E_ARG;
    }
    m->steps++;
    if (!in->has_state) {
        return no_state(m, CTF_E_INPUT_STALE, out);
    }
    st = ctf_mode_check(m, in);
    if (st == CTF_E_INPUT_SEQUENCE || st == CTF_E_INPUT_TIME) {
        if (st == CTF_E_INPUT_SEQUENCE) {
            m->rejected_sequence++;
        } else {
            m->rejected_time++;
        }
        return no_state(m, st, out);
    }
    m->missed = 0u;
    if (st != CTF_OK) { /* non-finite or out of range: SAFE at once */
        m->rejected_state++;
        m->good = 0u;
        set_mode(m, CTF_MODE_SAFE, st);
        ctf_fsw_safe_command(out, CTF_FLAG_INPUT_ERROR, st);
        m->safe_steps++;
        return st;
    }
    m->have_last = 1;
    m->last_seq = in->seq;
    m->last_tau = in->tau;
    fin.tau = in->tau;
    for (i = 0; i < CTF_NX; ++i) {
        fin.X[i] = in->X[i];
    }
    fin.stale = 0;
    st = ctf_fsw_step(fsw, &fin, out);
    if (st == CTF_OK) {
        st = ctf_mode_residual(m, fsw);
    }
    if (st != CTF_OK) { /* internal numeric failure (or the core's own input checks) */
        if (st == CTF_E_INPUT_DOMAIN || st == CTF_E_INPUT_NONFINITE) {
            m->rejected_state++;
        } else {
            m->numeric_errors++;
        }
        m->good = 0u;
        set_mode(m, CTF_MODE_SAFE, st);
        ctf_fsw_safe_command(out, (st == CTF_E_INPUT_DOMAIN || st == CTF_E_INPUT_NONFINITE)
                             ? CTF_FLAG_INPUT_ERROR : 0, st);
        m->safe_steps++;
        return st;
    }
    m->last_cmd = *out;
    m->have_cmd = 1;
    if (m->good < CTF_MODE_STEPS_MAX) {
        m->good++;
    }
    if (m->mode == CTF_MODE_SAFE && m->good < m->cfg.recover_steps) {
        ctf_fsw_safe_command(out, 0, m->reason); /* recovering: valid inputs, still SAFE */
        m->safe_steps++;
        return m->reason;
    }
    set_mode(m, CTF_MODE_NOMINAL, CTF_OK);
    return CTF_OK;
}
