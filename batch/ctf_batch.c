/*
 * ctf_batch.c - batch closed loop (ctf_batch.h).
 */
#include "ctf_batch.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ctf_meas.h"
#include "ctf_plant.h"
#include "ctf_run_sensors.h"
#include "ctf_table.h"

/* The plant's measurement bits are the flight input's (docs/navigation.md §2). */
typedef char ctf_batch_assert_valid[(CTF_RUN_VALID_OD == CTF_MEAS_VALID_OD &&
                                     CTF_RUN_VALID_RANGE == CTF_MEAS_VALID_RANGE &&
                                     CTF_RUN_VALID_ANGLES == CTF_MEAS_VALID_ANGLES)
                                        ? 1
                                        : -1];

/* the plant's, the scenario's and the flight software's state sizes are one size */
CTF_STATIC_ASSERT(CTF_SIM_NX == CTF_NX, sim_nx);
CTF_STATIC_ASSERT(CTF_SCN_NX == CTF_NX, scn_nx);
CTF_STATIC_ASSERT(CTF_SCN_NU == CTF_NU, scn_nu);

/* State entry names of --inject-state, in the order of X (docs/model.md §3). */
static const char *const k_state_names[CTF_SIM_NX] = {
    "x", "y", "z", "alpha", "beta", "eps", "xd", "yd", "zd", "alphad", "betad", "epsd"
};

static double now_s(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* "K:NAME=VALUE" (VALUE may be nan or inf) into injection i; 0 or -1 with a message. */
static int parse_inject(const char *val, ctf_batch_opts_t *o, char *err, size_t errlen)
{
    char *end = NULL;
    long k = strtol(val, &end, 10);
    if (o->ninject >= CTF_BATCH_MAX_INJECT) {
        (void)snprintf(err, errlen, "--inject-state: at most %d injections", CTF_BATCH_MAX_INJECT);
        return -1;
    }
    if (end == val || *end != ':' || k < 0) {
        (void)snprintf(err, errlen,
                       "--inject-state: value '%s': expected STEP:NAME=VALUE with "
                       "STEP an integer >= 0",
                       val);
        return -1;
    }
    const char *name = end + 1;
    const char *eq = strchr(name, '=');
    int idx = -1;
    for (int i = 0; eq != NULL && i < CTF_SIM_NX; ++i) {
        if (strlen(k_state_names[i]) == (size_t)(eq - name) &&
            strncmp(name, k_state_names[i], (size_t)(eq - name)) == 0) {
            idx = i;
        }
    }
    if (idx < 0) {
        (void)snprintf(err, errlen,
                       "--inject-state: value '%s': expected NAME one of x y z "
                       "alpha beta eps xd yd zd alphad betad epsd",
                       val);
        return -1;
    }
    double v = strtod(eq + 1, &end);
    if (end == eq + 1 || *end != '\0') {
        (void)snprintf(err, errlen, "--inject-state: value '%s': VALUE is not a number", val);
        return -1;
    }
    o->inject[o->ninject].step = k;
    o->inject[o->ninject].index = idx;
    o->inject[o->ninject].value = v;
    o->ninject++;
    return 0;
}

int ctf_batch_parse(int argc, char **argv, ctf_batch_opts_t *o, char *err, size_t errlen)
{
    memset(o, 0, sizeof *o);
    o->every = 1;
    for (int i = 0; i < argc; ++i) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        double v = 0.0;
        if (val == NULL) {
            (void)snprintf(err, errlen, "option '%s': missing value or unknown option", a);
            return -1;
        }
        ++i;
        if (strcmp(a, "--scenario") == 0) {
            o->scenario = val;
        } else if (strcmp(a, "--table") == 0) {
            o->table = val;
        } else if (strcmp(a, "--history") == 0) {
            o->history = val;
        } else if (strcmp(a, "--nav-history") == 0) {
            o->nav_history = val;
        } else if (strcmp(a, "--metrics-json") == 0) {
            o->metrics_json = val;
        } else if (strcmp(a, "--set") == 0) {
            if (o->nsets >= CTF_BATCH_MAX_SETS) {
                (void)snprintf(err, errlen, "--set: at most %d overrides", CTF_BATCH_MAX_SETS);
                return -1;
            }
            o->sets[o->nsets++] = val;
        } else if (strcmp(a, "--inject-state") == 0) {
            if (parse_inject(val, o, err, errlen) != 0)
                return -1;
        } else if (strcmp(a, "--guard-ld-m") == 0) {
            if (i + 1 >= argc || ctf_run_parse_number(val, &o->guard.ld_min_m) != 0 ||
                ctf_run_parse_number(argv[i + 1], &o->guard.ld_max_m) != 0) {
                (void)snprintf(err, errlen, "--guard-ld-m: expected two numbers MIN MAX");
                return -1;
            }
            ++i;
        } else if (ctf_run_parse_number(val, &v) == 0 && v >= 0.0 &&
                   (strcmp(a, "--every") == 0 || strcmp(a, "--steps") == 0 ||
                    strcmp(a, "--guard-thrust-n") == 0 || strcmp(a, "--guard-charge-c") == 0 ||
                    strcmp(a, "--guard-beta-rad") == 0 || strcmp(a, "--guard-pos-km") == 0)) {
            if (strcmp(a, "--every") == 0) {
                if (v < 1.0 || v > 1e12 || floor(v) < v) {
                    (void)snprintf(err, errlen, "--every: value %s: expected an integer >= 1", val);
                    return -1;
                }
                o->every = (long)v;
            } else if (strcmp(a, "--steps") == 0) {
                if (v > 1e12 || floor(v) < v) {
                    (void)snprintf(err, errlen, "--steps: value %s: expected an integer >= 0", val);
                    return -1;
                }
                o->steps = (long)v;
            } else if (strcmp(a, "--guard-thrust-n") == 0) {
                o->guard.thrust_N = v;
            } else if (strcmp(a, "--guard-charge-c") == 0) {
                o->guard.charge_C = v;
            } else if (strcmp(a, "--guard-beta-rad") == 0) {
                o->guard.beta_rad = v;
            } else {
                o->guard.pos_km = v;
            }
        } else {
            (void)snprintf(err, errlen,
                           "option '%s' (value '%s'): unknown option or not a number >= 0", a, val);
            return -1;
        }
    }
    if (o->scenario == NULL) {
        (void)snprintf(err, errlen, "--scenario FILE is required");
        return -1;
    }
    return 0;
}

/* --- history file ----------------------------------------------------------------------- */

static void put_u32(uint8_t *b, uint32_t v)
{
    for (int i = 0; i < 4; ++i)
        b[i] = (uint8_t)(v >> (8 * i));
}

static void put_u64(uint8_t *b, uint64_t v)
{
    for (int i = 0; i < 8; ++i)
        b[i] = (uint8_t)(v >> (8 * i));
}

static void put_f64(uint8_t *b, double d)
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    put_u64(b, v);
}

static void hist_header_of(uint8_t h[CTF_BATCH_HIST_HEADER], const uint8_t magic[8],
                           uint32_t version, uint32_t fields, long every, uint64_t nrec,
                           double period_s, double omega, double l)
{
    memset(h, 0, CTF_BATCH_HIST_HEADER);
    memcpy(h, magic, 8);
    put_u32(h + 8, version);
    put_u32(h + 12, CTF_BATCH_HIST_HEADER);
    put_u32(h + 16, fields);
    put_u32(h + 20, (uint32_t)every);
    put_u64(h + 24, nrec);
    put_f64(h + 32, period_s);
    put_f64(h + 40, omega);
    put_f64(h + 48, l);
}

static void hist_header(uint8_t h[CTF_BATCH_HIST_HEADER], long every, uint64_t nrec,
                        double period_s, double omega, double l)
{
    static const uint8_t magic[8] = { 'C', 'T', 'F', 'H', 'I', 'S', 'T', '1' };
    hist_header_of(h, magic, CTF_BATCH_HIST_VERSION, CTF_BATCH_HIST_FIELDS, every, nrec, period_s,
                   omega, l);
}

static void navh_header(uint8_t h[CTF_BATCH_HIST_HEADER], long every, uint64_t nrec,
                        double period_s, double omega, double l)
{
    static const uint8_t magic[8] = { 'C', 'T', 'F', 'N', 'A', 'V', 'H', '1' };
    hist_header_of(h, magic, CTF_BATCH_NAVH_VERSION, CTF_BATCH_NAVH_FIELDS, every, nrec, period_s,
                   omega, l);
}

/* One --nav-history record (ctf_batch.h). */
static int navh_record(FILE *f, const ctf_nav_output_t *nv)
{
    double v[CTF_BATCH_NAVH_FIELDS];
    uint8_t b[8u * CTF_BATCH_NAVH_FIELDS] = { 0 };
    size_t n = 0;
    v[n++] = nv->tau;
    for (int i = 0; i < CTF_NAV_NXI; ++i)
        v[n++] = nv->xhat[i];
    for (int i = 0; i < CTF_NAV_NP; ++i)
        v[n++] = nv->p[i];
    for (int i = 0; i < CTF_MEAS_NGROUPS; ++i)
        v[n++] = (double)nv->status[i];
    for (int i = 0; i < CTF_MEAS_NGROUPS; ++i)
        v[n++] = nv->nis[i];
    for (int i = 0; i < CTF_MEAS_NZ; ++i)
        v[n++] = nv->innov[i];
    for (int i = 0; i < CTF_MEAS_NZ; ++i)
        v[n++] = nv->innov_sigma[i];
    for (size_t i = 0; i < n; ++i)
        put_f64(b + 8u * i, v[i]);
    return (n == CTF_BATCH_NAVH_FIELDS && fwrite(b, 8u, n, f) == n) ? 0 : -1;
}

static int hist_record(FILE *f, double tau, double t_s, const double X[CTF_SIM_NX],
                       const ctf_plant_input_t *in, double coulomb_N, double mode, double flags,
                       double reason)
{
    double v[CTF_BATCH_HIST_FIELDS];
    uint8_t b[8u * CTF_BATCH_HIST_FIELDS] = { 0 };
    size_t n = 0;
    v[n++] = tau;
    v[n++] = t_s;
    for (int i = 0; i < CTF_SIM_NX; ++i)
        v[n++] = X[i];
    for (int i = 0; i < 3; ++i)
        v[n++] = in->thrust_N[i];
    v[n++] = in->torque_Nm[0];
    v[n++] = in->torque_Nm[1];
    v[n++] = coulomb_N;
    v[n++] = in->q_C[0];
    v[n++] = in->q_C[1];
    v[n++] = mode;
    v[n++] = flags;
    v[n++] = reason;
    for (size_t i = 0; i < n; ++i)
        put_f64(b + 8u * i, v[i]);
    return fwrite(b, 8u, n, f) == n ? 0 : -1;
}

/* --- the run ------------------------------------------------------------------------------ */

static int finish_err(ctf_batch_result_t *r, int status, const char *exit, const char *msg)
{
    r->exit_status = status;
    r->exit = exit;
    (void)snprintf(r->reason, sizeof r->reason, "%.*s", (int)sizeof r->reason - 1, msg);
    return status;
}

/* Reads a table file into buf (at most cap bytes); returns the length or -1. */
static long read_table(const char *path, uint8_t *buf, size_t cap, char *err, size_t errlen)
{
    FILE *fp = fopen(path, "rb");
    if (fp == NULL) {
        (void)snprintf(err, errlen, "table %s: cannot open", path);
        return -1;
    }
    size_t n = fread(buf, 1, cap, fp);
    int bad = ferror(fp);
    (void)fclose(fp);
    if (bad) {
        (void)snprintf(err, errlen, "table %s: read error", path);
        return -1;
    }
    return (long)n;
}

/* Scenario, plant, table and flight application set up; returns 0 or an exit status. */
static int setup(ctf_batch_t *b, const ctf_batch_opts_t *o, ctf_plant_params_t *p,
                 double X[CTF_SIM_NX], ctf_batch_result_t *r)
{
    ctf_scenario_t *s = &b->scn;
    ctf_table_t *tp = &b->table;
    uint8_t *buf = b->table_buf;
    char err[CTF_BATCH_ERRLEN];
    ctf_app_config_t cfg;
    size_t len = 0;

    if (ctf_scenario_load_overrides(o->scenario, o->sets, o->nsets, s, err, sizeof err) !=
        CTF_SCN_OK) {
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
    }
    if (ctf_run_plant_params(s, p) != CTF_SIM_OK || ctf_run_initial_state(p, s, X) != CTF_SIM_OK) {
        (void)snprintf(err, sizeof err, "scenario %s: the plant cannot be set up from it",
                       o->scenario);
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
    }
    if (s->has_sensors && s->control.design == CTF_DESIGN_SDRE) {
        (void)snprintf(err, sizeof err,
                       "scenario %s: key control.design: value \"sdre\": expected "
                       "theta_d or lqr with a sensors section (the SDRE baseline has no "
                       "navigation filter)",
                       o->scenario);
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
    }
    if (o->table != NULL && s->control.design == CTF_DESIGN_SDRE) {
        (void)snprintf(err, sizeof err,
                       "scenario %s: key control.design: value \"sdre\": expected "
                       "no --table (the SDRE baseline builds its table in process)",
                       o->scenario);
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
    }
    if (o->table != NULL) {
        long n = read_table(o->table, buf, sizeof b->table_buf, err, sizeof err);
        if (n < 0)
            return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
        len = (size_t)n;
    } else {
        /* design sdre: the table of the same scenario with theta_d (its Q, R, Xr, limits,
         * charge law), and the SDRE baseline (fsw/ground/ctf_sdre.h) in place of the step */
        b->scn_gen = *s;
        b->sdre_on = (s->control.design == CTF_DESIGN_SDRE);
        if (b->sdre_on)
            b->scn_gen.control.design = CTF_DESIGN_THETA_D;
        ctf_gen_status_t gs = ctf_gen_build(&b->scn_gen, tp, &b->gen_report, err, sizeof err);
        if (gs != CTF_GEN_OK) {
            char msg[CTF_BATCH_ERRLEN + 64];
            (void)snprintf(msg, sizeof msg, "table from %s: %s", o->scenario, err);
            return finish_err(r,
                              gs == CTF_GEN_EINPUT ? CTF_BATCH_EXIT_USAGE : CTF_BATCH_EXIT_INTERNAL,
                              gs == CTF_GEN_EINPUT ? "usage" : "internal", msg);
        }
        if (ctf_table_encode(tp, buf, sizeof b->table_buf, &len) != CTF_OK) {
            return finish_err(r, CTF_BATCH_EXIT_INTERNAL, "internal", "table encoding failed");
        }
    }
    (void)ctf_app_config_default(&cfg);
    ctf_status_t st = ctf_app_init(&b->app, &cfg, buf, len);
    if (st != CTF_OK) {
        (void)snprintf(err, sizeof err, "table %s: %s (status %d, %zu bytes)",
                       o->table != NULL ? o->table : "(built in process)", ctf_status_str(st),
                       (int)st, len);
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", err);
    }
    return 0;
}

static void final_metrics(const ctf_scenario_t *s, const ctf_plant_params_t *p,
                          ctf_batch_result_t *r)
{
    double dx = (r->X[0] - p->x_l2) * p->l, dy = r->X[1] * p->l, dz = r->X[2] * p->l;
    r->final_pos_err_m = sqrt(dx * dx + dy * dy + dz * dz);
    r->final_ld_err_m = r->X[5] * p->l - s->target.Ld_m;
    r->final_alpha = r->X[3];
    r->final_beta = r->X[4];
}

/* With sensors (docs/navigation.md §2): the flight input of step k carries the
 * measurements delivered at k and no state, exactly as the plant node's state message. */
static void measured_input(const ctf_run_meas_t *m, ctf_app_input_t *in)
{
    memset(in->X, 0, sizeof in->X);
    in->measured = 1;
    in->meas.valid = m->valid;
    in->meas.od_tau = m->od_tau;
    memcpy(in->meas.od, m->od, sizeof in->meas.od);
    in->meas.range_tau = m->range_tau;
    in->meas.eps = m->range_eps;
    in->meas.angles_tau = m->angles_tau;
    memcpy(in->meas.angles, m->angles, sizeof in->meas.angles);
}

/* The state the flight software is given at step k: the truth with the injections. */
static void measured_state(const ctf_batch_opts_t *o, long k, const double X[CTF_SIM_NX],
                           double Xm[CTF_SIM_NX])
{
    memcpy(Xm, X, sizeof(double) * CTF_SIM_NX);
    for (int i = 0; i < o->ninject; ++i) {
        if (o->inject[i].step == k)
            Xm[o->inject[i].index] = o->inject[i].value;
    }
}

int ctf_batch_run(ctf_batch_t *b, const ctf_batch_opts_t *o, ctf_batch_result_t *r)
{
    const ctf_scenario_t *sp = &b->scn;
    ctf_plant_params_t p;
    ctf_guard_t g;
    double X[CTF_SIM_NX];
    FILE *hist = NULL;
    FILE *navh = NULL;
    uint64_t nnav = 0u;
    uint64_t nrec = 0;
    uint8_t hdr[CTF_BATCH_HIST_HEADER];

    memset(r, 0, sizeof *r);
    r->exit = "ok";
    double t_setup = now_s();
    b->sdre_on = 0;
    int rc = setup(b, o, &p, X, r);
    if (rc != 0)
        return rc;
    r->setup_s = now_s() - t_setup;

    ctf_guard_defaults(sp, &g);
    if (o->guard.thrust_N > 0.0)
        g.thrust_N = o->guard.thrust_N;
    if (o->guard.charge_C > 0.0)
        g.charge_C = o->guard.charge_C;
    if (o->guard.ld_min_m > 0.0 || o->guard.ld_max_m > 0.0) {
        g.ld_min_m = o->guard.ld_min_m;
        g.ld_max_m = o->guard.ld_max_m;
    }
    if (o->guard.beta_rad > 0.0)
        g.beta_rad = o->guard.beta_rad;
    if (o->guard.pos_km > 0.0)
        g.pos_km = o->guard.pos_km;

    const double period_s = sp->control.period_s;
    const long substeps = ctf_scenario_substeps(sp);
    const long n = o->steps > 0 ? o->steps : ctf_scenario_steps(sp);
    ctf_sensors_config_t sc;
    ctf_run_sensors_t rs;
    ctf_run_sensors_reset(&rs);
    if (sp->has_sensors && ctf_run_sensors_config(sp, &sc) != CTF_SIM_OK) {
        char msg[CTF_BATCH_ERRLEN];
        (void)snprintf(msg, sizeof msg, "scenario %s: the sensors cannot be set up from it",
                       o->scenario);
        return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", msg);
    }
    const long every = o->every >= 1 ? o->every : 1;
    r->steps_requested = n;

    if (o->nav_history != NULL) {
        navh = fopen(o->nav_history, "wb");
        if (navh == NULL) {
            char msg[CTF_BATCH_ERRLEN];
            (void)snprintf(msg, sizeof msg, "nav history %s: cannot open for writing",
                           o->nav_history);
            return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", msg);
        }
        navh_header(hdr, every, 0u, period_s, p.omega, p.l);
        if (fwrite(hdr, 1, sizeof hdr, navh) != sizeof hdr)
            rc = -1;
    }
    if (o->history != NULL) {
        hist = fopen(o->history, "wb");
        if (hist == NULL) {
            char msg[CTF_BATCH_ERRLEN];
            (void)snprintf(msg, sizeof msg, "history %s: cannot open for writing", o->history);
            return finish_err(r, CTF_BATCH_EXIT_USAGE, "usage", msg);
        }
        hist_header(hdr, every, 0u, period_s, p.omega, p.l);
        if (fwrite(hdr, 1, sizeof hdr, hist) != sizeof hdr)
            rc = -1;
    }

    const char *why = NULL;
    int status = CTF_BATCH_EXIT_OK;
    long k = 0;
    const double t0 = now_s();
    for (k = 0; k < n && rc == 0; ++k) {
        ctf_app_input_t in;
        ctf_app_output_t res;
        const ctf_fsw_output_t *cmd = &res.cmd;
        ctf_plant_input_t pin;
        const double t_s = (double)k * period_s;
        memset(&in, 0, sizeof in);
        in.has_state = 1;
        in.resync = 0;
        in.seq = k; /* as the plant's state message: seq k, tau = t_s omega */
        in.tau = t_s * p.omega;
        if (sp->has_sensors) {
            ctf_run_meas_t meas;
            if (ctf_run_sensors_step(&sc, &rs, k, in.tau, X, &meas) != CTF_SIM_OK) {
                why = "sensor model failed (non-finite measurement)";
                status = CTF_BATCH_EXIT_INTERNAL;
                break;
            }
            measured_input(&meas, &in);
        } else {
            measured_state(o, k, X, in.X);
        }
        if (b->sdre_on) {
            char serr[CTF_BATCH_ERRLEN];
            ctf_gen_status_t gs =
                ctf_sdre_step(&b->table, &b->sdre, in.X, &res.cmd, serr, sizeof serr);
            res.mode = (res.cmd.flags & CTF_FLAG_SAFE) != 0 ? CTF_MODE_SAFE : CTF_MODE_NOMINAL;
            res.reason = gs == CTF_GEN_OK ? CTF_OK : CTF_E_NUMERIC;
        } else {
            (void)ctf_app_update(&b->app, &in, &res); /* the outcome: mode, reason, flags */
        }
        memcpy(pin.thrust_N, cmd->thrust_N, sizeof pin.thrust_N);
        memcpy(pin.torque_Nm, cmd->torque_Nm, sizeof pin.torque_Nm);
        memcpy(pin.q_C, cmd->q_C, sizeof pin.q_C);
        r->final_mode = (int)res.mode;
        r->final_reason = (int)res.reason;
        why = ctf_guard_command(&g, &pin);
        if (why != NULL) {
            status = CTF_BATCH_EXIT_GUARD;
            break;
        }
        if (res.mode == CTF_MODE_SAFE)
            r->safe_steps++;
        if (res.mode == CTF_MODE_HOLD)
            r->hold_steps++;
        if ((cmd->flags & CTF_FLAG_LIMITS) != 0)
            r->limited_steps++;
        for (int i = 0; i < 3; ++i) {
            double a = fabs(pin.thrust_N[i]);
            r->impulse_Ns += a * period_s;
            if (a > r->max_thrust_N)
                r->max_thrust_N = a;
        }
        for (int i = 0; i < 2; ++i) {
            if (fabs(pin.torque_Nm[i]) > r->max_torque_Nm)
                r->max_torque_Nm = fabs(pin.torque_Nm[i]);
            if (fabs(pin.q_C[i]) > r->max_charge_C)
                r->max_charge_C = fabs(pin.q_C[i]);
        }
        if (navh != NULL && k % every == 0 && !b->sdre_on && res.has_nav && res.nav != NULL) {
            if (navh_record(navh, res.nav) != 0) {
                rc = -1;
                break;
            }
            nnav++;
        }
        if (hist != NULL && k % every == 0) {
            double tl = 0.0;
            if (ctf_plant_coulomb(&p, X[5] * p.l, pin.q_C[0], pin.q_C[1], &tl) != CTF_SIM_OK)
                tl = NAN;
            if (hist_record(hist, in.tau, t_s, X, &pin, tl, (double)res.mode, (double)cmd->flags,
                            (double)res.reason) != 0) {
                rc = -1;
                break;
            }
            nrec++;
        }
        ctf_sim_status_t st = ctf_run_period(&p, k, period_s, substeps, &pin, X);
        if (st != CTF_SIM_OK) {
            why = st == CTF_SIM_EDOMAIN ? "state left the model's domain" : "non-finite state";
            status = CTF_BATCH_EXIT_GUARD;
            ++k;
            break;
        }
        why = ctf_guard_state(&g, &p, X);
        if (why != NULL) {
            status = CTF_BATCH_EXIT_GUARD;
            ++k;
            break;
        }
    }
    r->wall_s = now_s() - t0;
    r->steps = k;
    r->steps_per_s = r->wall_s > 0.0 ? (double)k / r->wall_s : 0.0;
    r->t_s = (double)k * period_s;
    r->tau = r->t_s * p.omega;
    memcpy(r->X, X, sizeof r->X);
    r->mode_transitions = b->sdre_on ? 0 : (long)b->app.health.transitions;
    final_metrics(sp, &p, r);
    if (navh != NULL) {
        navh_header(hdr, every, nnav, period_s, p.omega, p.l);
        if (rc == 0 &&
            (fseek(navh, 0L, SEEK_SET) != 0 || fwrite(hdr, 1, sizeof hdr, navh) != sizeof hdr))
            rc = -1;
        if (fclose(navh) != 0)
            rc = -1;
    }
    if (hist != NULL) {
        hist_header(hdr, every, nrec, period_s, p.omega, p.l);
        if (rc == 0 &&
            (fseek(hist, 0L, SEEK_SET) != 0 || fwrite(hdr, 1, sizeof hdr, hist) != sizeof hdr))
            rc = -1;
        if (fclose(hist) != 0)
            rc = -1;
    }
    if (rc != 0) {
        char msg[CTF_BATCH_ERRLEN];
        (void)snprintf(msg, sizeof msg, "history %s: write error", o->history);
        return finish_err(r, CTF_BATCH_EXIT_INTERNAL, "internal", msg);
    }
    if (status == CTF_BATCH_EXIT_INTERNAL) {
        char msg[CTF_BATCH_ERRLEN];
        (void)snprintf(msg, sizeof msg, "step %ld: %s", k, why);
        return finish_err(r, status, "internal", msg);
    }
    if (status == CTF_BATCH_EXIT_GUARD) {
        char msg[CTF_BATCH_ERRLEN];
        (void)snprintf(msg, sizeof msg, "divergence guard at step %ld (t = %.6g days): %s", k,
                       r->t_s / 86400.0, why);
        return finish_err(r, status, "guard", msg);
    }
    r->exit_status = CTF_BATCH_EXIT_OK;
    return CTF_BATCH_EXIT_OK;
}

/* A JSON string of s (printable ASCII; quotes, backslashes and control bytes escaped). */
static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s != '\0'; ++s) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') {
            fprintf(f, "\\%c", ch);
        } else if (ch < 0x20u) {
            fprintf(f, "\\u%04x", ch);
        } else {
            fputc(ch, f);
        }
    }
    fputc('"', f);
}

static void json_num(FILE *f, double v)
{
    if (isfinite(v)) {
        fprintf(f, "%.17g", v);
    } else {
        fputs("null", f);
    }
}

/* ", \"name\": value" for each of n named reals (JSON null for a non-finite one). */
typedef struct {
    const char *name;
    double v;
} json_real_t;

static void json_reals(FILE *f, const json_real_t *kv, int n)
{
    for (int i = 0; i < n; ++i) {
        fprintf(f, ", \"%s\": ", kv[i].name);
        json_num(f, kv[i].v);
    }
}

void ctf_batch_print_summary(FILE *f, const ctf_batch_result_t *r)
{
    const json_real_t kv[] = { { "wall_s", r->wall_s },
                               { "setup_s", r->setup_s },
                               { "steps_per_s", r->steps_per_s },
                               { "t_s", r->t_s },
                               { "tau", r->tau } };
    fprintf(f, "{\"steps\": %ld, \"steps_requested\": %ld", r->steps, r->steps_requested);
    json_reals(f, kv, (int)(sizeof kv / sizeof kv[0]));
    fputs(", \"X\": [", f);
    for (int i = 0; i < CTF_SIM_NX; ++i) {
        if (i)
            fputs(", ", f);
        json_num(f, r->X[i]);
    }
    fprintf(f, "], \"exit\": \"%s\", \"exit_status\": %d, \"reason\": ", r->exit, r->exit_status);
    json_str(f, r->reason);
    fputs("}\n", f);
}

void ctf_batch_print_metrics(FILE *f, const ctf_batch_opts_t *o, const ctf_batch_result_t *r)
{
    const json_real_t kv[] = {
        { "t_s", r->t_s },
        { "final_pos_err_m", r->final_pos_err_m },
        { "final_ld_err_m", r->final_ld_err_m },
        { "final_alpha_rad", r->final_alpha },
        { "final_beta_rad", r->final_beta },
        { "max_thrust_N", r->max_thrust_N },
        { "max_torque_Nm", r->max_torque_Nm },
        { "max_charge_C", r->max_charge_C },
        { "impulse_Ns", r->impulse_Ns },
        { "wall_s", r->wall_s },
    };
    fputs("{\"scenario\": ", f);
    json_str(f, o->scenario);
    fputs(", \"overrides\": [", f);
    for (int i = 0; i < o->nsets; ++i) {
        if (i)
            fputs(", ", f);
        json_str(f, o->sets[i]);
    }
    fprintf(f,
            "], \"exit\": \"%s\", \"steps\": %ld, \"limited_steps\": %ld, \"safe_steps\": %ld, "
            "\"hold_steps\": %ld, \"mode_transitions\": %ld, \"final_mode\": %d, "
            "\"final_reason\": %d",
            r->exit, r->steps, r->limited_steps, r->safe_steps, r->hold_steps, r->mode_transitions,
            r->final_mode, r->final_reason);
    json_reals(f, kv, (int)(sizeof kv / sizeof kv[0]));
    fputs(", \"reason\": ", f);
    json_str(f, r->reason);
    fputs("}\n", f);
}
