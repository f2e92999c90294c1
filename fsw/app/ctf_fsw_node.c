/*
 * ctf_fsw_node.c - `ctf-fsw run`: the flight software as an LCM node (docs/sil.md).
 *
 * Data flows one way: state message -> ctf_app_update -> command message. This file does
 * all the I/O (table file, LCM, clocks); the flight application is fsw/core/ctf_app.c.
 * Everything is static: one application struct, one cached command, fixed buffers.
 *
 * Lockstep (default): one step per new state; a re-sent state (same seq) is answered with
 * the cached command, bit for bit; an older seq is rejected.
 * Paced (--speed N): steps at the fixed period dt / N on CLOCK_MONOTONIC with absolute
 * deadlines, on the latest state; overruns, deadline slips and stale inputs are counted.
 * Every step goes through the flight application's one entry point (fsw/core/ctf_app.h):
 * a step without a new valid state holds the last command (HOLD), then gives the safe
 * command (SAFE).
 * Every received message passes the integrity check (lcm_types/ctf_msgcheck.h) first.
 * Restart: the node keeps no state across processes; a restarted node re-synchronises on
 * the next state it receives (its own command seq starts at that state's seq), and a state
 * flagged RESYNC (the plant resumed from its log) is accepted whatever its seq.
 * The updates run on the host, or on a flight target through a stepper (ctf_fsw_node.h;
 * `ctf-pil`, docs/pil.md): everything above is the same for both, and a step that measured
 * its instruction count adds it to the statistics in health (insn_*).
 */
#include "ctf_fsw_node.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_fsw_app.h"
#include "ctf_lcmio.h"
#include "ctf_msgcheck.h"
#include "ctf_sil_rules.h"

typedef struct {
    const char *table;
    const char *lcm_url;
    double speed;           /* 0: lockstep */
    double slow_us;         /* artificial extra compute time per step (tests) */
    long health_every;      /* health message every N steps */
    double idle_s;          /* exit if no state arrives for this long */
    const char *state_chan; /* channel the states arrive on (default CTF_STATE) */
    ctf_app_config_t app;   /* --hold-steps, --recover-steps */
} node_opts_t;

typedef struct {
    lcm_t *lc;
    node_opts_t o;
    volatile int end;       /* END_OF_RUN received */
    volatile int any_state; /* any state (or END) received: ends the first wait */
    int have_state;         /* paced: a state has arrived */
    ctf_state_t latest;     /* paced: the latest state */
    int64_t latest_rx_ns;
    int64_t last_rx_ns; /* any state: for the idle timeout */
    long last_seq;      /* seq of the last state stepped on (-1: none) */
    int64_t cmd_seq;    /* own sequence numbers */
    int synced;         /* cmd_seq has been set from the first state */
    int64_t health_seq;
    int64_t nav_seq;
    ctf_command_t cached; /* the command answering last_seq */
    ctf_health_t health;
    int error;        /* an LCM publish failed */
    int64_t old_seqs; /* lockstep: states older than the last answered */
    int64_t corrupt;  /* messages failing the integrity check */
    int resync_next;  /* the next state stepped on was flagged RESYNC */
    const ctf_fsw_stepper_t *stepper;
    ctf_fsw_step_result_t last; /* the last update's result (health, mode) */
    int target_failed;          /* the stepper failed: exit CTF_FSW_EXIT_TARGET */
    int64_t insn_max;
} node_t;

static node_t g_node;

/* the measured instruction counts, for the health statistics: the first INSN_SAMPLES steps
 * (30 simulated days at a 10 s period; the maximum counts every step) */
#define INSN_SAMPLES (1L << 18)
static int64_t g_insn[INSN_SAMPLES];
static int64_t g_insn_sorted[INSN_SAMPLES];
static long g_insn_n;

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* median and nearest-rank p99 of the samples into h */
static void insn_stats(ctf_health_t *h)
{
    h->insn_steps = g_insn_n;
    h->insn_max = g_node.insn_max;
    if (g_insn_n == 0)
        return;
    memcpy(g_insn_sorted, g_insn, (size_t)g_insn_n * sizeof g_insn[0]);
    qsort(g_insn_sorted, (size_t)g_insn_n, sizeof g_insn_sorted[0], cmp_i64);
    h->insn_median = g_insn_sorted[(g_insn_n - 1) / 2];
    long r = (long)ceil(0.99 * (double)g_insn_n); /* nearest rank, 1-based */
    h->insn_p99 = g_insn_sorted[(r < 1 ? 1 : r) - 1];
}

/* the host's update: the program's application struct */
static int host_step(void *ctx, const ctf_app_input_t *in, ctf_fsw_step_result_t *r)
{
    (void)ctx;
    r->ret = ctf_app_update(&g_ctf_fsw_app, in, &r->out);
    r->health = g_ctf_fsw_app.health;
    r->insn = -1;
    return 0;
}

static const ctf_fsw_stepper_t k_host_stepper = { NULL, host_step, NULL, NULL };

static void usage(void)
{
    fprintf(stderr, "usage: ctf-fsw run --table TABLE [--lcm-url URL] [--speed N] [--slow-us US]\n"
                    "                   [--health-every N] [--idle-timeout-s S] [--state-chan C]\n"
                    "                   [--hold-steps N] [--recover-steps N]\n"
                    "  lockstep by default; --speed N runs the step at the table's period / N.\n");
}

static int parse_opts(int argc, char **argv, node_opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->health_every = CTF_SIL_FSW_HEALTH_EVERY;
    o->idle_s = CTF_SIL_FSW_IDLE_TIMEOUT_S;
    o->state_chan = CTF_CHAN_STATE;
    (void)ctf_app_config_default(&o->app);
    for (int i = 0; i < argc; ++i) {
        const char *a = argv[i];
        if (i + 1 >= argc) {
            fprintf(stderr, "ctf-fsw run: option '%s' needs a value or is unknown\n", a);
            return -1;
        }
        const char *val = argv[++i];
        if (strcmp(a, "--table") == 0) {
            o->table = val;
            continue;
        }
        if (strcmp(a, "--lcm-url") == 0) {
            o->lcm_url = val;
            continue;
        }
        if (strcmp(a, "--state-chan") == 0) {
            o->state_chan = val;
            continue;
        }
        char *end = NULL;
        double v = strtod(val, &end);
        if (end == val || *end != '\0' || !isfinite(v) || v < 0.0) {
            fprintf(stderr, "ctf-fsw run: %s: value '%s': expected a number >= 0\n", a, val);
            return -1;
        }
        if (strcmp(a, "--speed") == 0)
            o->speed = v;
        else if (strcmp(a, "--slow-us") == 0)
            o->slow_us = v;
        else if (strcmp(a, "--health-every") == 0)
            o->health_every = v >= 1.0 ? (long)v : 1;
        else if (strcmp(a, "--idle-timeout-s") == 0)
            o->idle_s = v;
        else if (strcmp(a, "--hold-steps") == 0 && v <= (double)CTF_APP_STEPS_MAX)
            o->app.hold_steps = (uint32_t)v;
        else if (strcmp(a, "--recover-steps") == 0 && v >= 1.0 && v <= (double)CTF_APP_STEPS_MAX)
            o->app.recover_steps = (uint32_t)v;
        else {
            fprintf(stderr, "ctf-fsw run: unknown option '%s'\n", a);
            return -1;
        }
    }
    if (o->table == NULL) {
        fprintf(stderr, "ctf-fsw run: --table TABLE is required\n");
        return -1;
    }
    return 0;
}

static void publish_health(int final)
{
    ctf_health_t *h = &g_node.health;
    h->seq = g_node.health_seq++;
    h->flags = final ? CTF_HEALTH_T_FLAG_FINAL : 0;
    const ctf_app_health_t *a = &g_node.last.health;
    h->steps = (int64_t)a->steps;
    h->last_error = (int32_t)a->last_error;
    h->mode = (int8_t)g_node.last.out.mode;
    h->reason = (int32_t)g_node.last.out.reason;
    insn_stats(h);
    h->hold_steps = (int64_t)a->hold_steps;
    h->safe_steps = (int64_t)a->safe_steps;
    h->transitions = (int64_t)a->transitions;
    h->rejected_time = (int64_t)a->rejected_time;
    h->rejected_state = (int64_t)a->rejected_state;
    h->numeric_errors = (int64_t)a->numeric_errors;
    /* in lockstep the node itself drops old seqs before the core sees them */
    h->rejected_sequence = g_node.old_seqs + (int64_t)a->rejected_sequence;
    h->rejected_corrupt = g_node.corrupt;
    h->rejected = h->rejected_sequence + h->rejected_time + h->rejected_state + h->rejected_corrupt;
    for (int g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        h->nav_accepted[g] = (int64_t)a->nav_accepted[g];
        h->nav_rejected[g] = (int64_t)a->nav_rejected[g];
    }
    h->nav_unmatched_od = (int64_t)a->nav_unmatched_od;
    h->nav_resets = (int64_t)a->nav_resets;
    if (ctf_lcmio_publish_health(g_node.lc, CTF_CHAN_HEALTH, h) != 0)
        g_node.error = 1;
}

static void busy_wait_us(double us)
{
    int64_t until = ctf_lcmio_now_ns() + (int64_t)(us * 1e3);
    while (ctf_lcmio_now_ns() < until) {
    }
}

/* The state bits and sizes are the flight input's (docs/navigation.md §2, ctf_meas.h). */
typedef char
    ctf_node_assert_meas[(CTF_STATE_T_VALID_OD == CTF_MEAS_VALID_OD &&
                          CTF_STATE_T_VALID_RANGE == CTF_MEAS_VALID_RANGE &&
                          CTF_STATE_T_VALID_ANGLES == CTF_MEAS_VALID_ANGLES &&
                          sizeof(((ctf_state_t *)0)->od) == sizeof(((ctf_meas_t *)0)->od) &&
                          sizeof(((ctf_state_t *)0)->angles) == sizeof(((ctf_meas_t *)0)->angles))
                             ? 1
                             : -1];

/* FLAG_MEASURED: the plant flies its sensors and x[] is not a state; the measurements of
 * the valid groups go to the application (its filter estimates the state). */
static void decode_meas(const ctf_state_t *m, ctf_app_input_t *in)
{
    in->measured = (m->flags & CTF_STATE_T_FLAG_MEASURED) != 0;
    memset(&in->meas, 0, sizeof in->meas);
    if (!in->measured)
        return;
    in->meas.valid = (uint32_t)(uint8_t)m->valid & CTF_MEAS_VALID_ALL;
    in->meas.od_tau = m->od_tau;
    memcpy(in->meas.od, m->od, sizeof in->meas.od);
    in->meas.range_tau = m->range_tau;
    in->meas.eps = m->range_eps;
    in->meas.angles_tau = m->angles_tau;
    memcpy(in->meas.angles, m->angles, sizeof in->meas.angles);
}

/* nav_t's arrays are the filter's output (docs/navigation.md §3.6, ctf_nav.h). */
typedef char
    ctf_node_assert_nav[(sizeof(((ctf_nav_t *)0)->xhat) == sizeof(double) * CTF_NAV_NXI &&
                         sizeof(((ctf_nav_t *)0)->p) == sizeof(double) * CTF_NAV_NP &&
                         sizeof(((ctf_nav_t *)0)->scale) == sizeof(double) * CTF_NAV_NXI &&
                         sizeof(((ctf_nav_t *)0)->status) == CTF_MEAS_NGROUPS &&
                         sizeof(((ctf_nav_t *)0)->nis) == sizeof(double) * CTF_MEAS_NGROUPS &&
                         sizeof(((ctf_nav_t *)0)->innov) == sizeof(double) * CTF_MEAS_NZ &&
                         sizeof(((ctf_nav_t *)0)->innov_sigma) == sizeof(double) * CTF_MEAS_NZ &&
                         CTF_NAV_T_STATUS_ACCEPTED == CTF_NAV_GROUP_ACCEPTED &&
                         CTF_NAV_T_STATUS_REJECTED == CTF_NAV_GROUP_REJECTED &&
                         CTF_NAV_T_STATUS_UNMATCHED == CTF_NAV_GROUP_UNMATCHED)
                            ? 1
                            : -1];

/* The filter's output of the step just run on state seq (one nav_t per measured state). */
static void publish_nav(int64_t state_seq, const ctf_nav_output_t *nv)
{
    static ctf_nav_t n;
    memset(&n, 0, sizeof n);
    n.seq = g_node.nav_seq++;
    n.state_seq = state_seq;
    n.tau = nv->tau;
    memcpy(n.xhat, nv->xhat, sizeof n.xhat);
    memcpy(n.p, nv->p, sizeof n.p);
    memcpy(n.scale, nv->scale, sizeof n.scale);
    for (int g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        n.status[g] = (int8_t)nv->status[g];
        n.reject_run[g] = (int32_t)nv->reject_run[g];
    }
    memcpy(n.nis, nv->nis, sizeof n.nis);
    memcpy(n.innov, nv->innov, sizeof n.innov);
    memcpy(n.innov_sigma, nv->innov_sigma, sizeof n.innov_sigma);
    n.resets = (int32_t)nv->resets;
    if (ctf_lcmio_publish_nav(g_node.lc, CTF_CHAN_NAV, &n) != 0)
        g_node.error = 1;
}

/* One controller step through the mode logic on state m (NULL: no new state this step);
 * publishes the command and, every N steps, health. */
static void step_and_publish(const ctf_state_t *m)
{
    static ctf_app_input_t in;
    in.has_state = m != NULL;
    in.resync = 0;
    in.meas.valid = 0u; /* a measurement is given once, with its message */
    if (m != NULL) {
        in.seq = m->seq;
        in.tau = m->tau;
        memcpy(in.X, m->x, sizeof in.X);
        in.resync = g_node.resync_next;
        g_node.resync_next = 0;
        decode_meas(m, &in);
    }
    int64_t t0 = ctf_lcmio_now_ns();
    ctf_fsw_step_result_t *r = &g_node.last;
    if (g_node.stepper->step(g_node.stepper->ctx, &in, r) != 0) {
        g_node.target_failed = 1; /* no command: the plant re-sends, then stops */
        g_node.error = 1;
        g_node.end = 1; /* ends the wait of either mode (the exit status is the target's) */
        return;
    }
    const ctf_app_output_t res = r->out;
    const ctf_status_t st = r->ret;
    const ctf_fsw_output_t *out = &res.cmd;
    if (r->insn >= 0) {
        if (g_insn_n < INSN_SAMPLES)
            g_insn[g_insn_n++] = r->insn;
        if (r->insn > g_node.insn_max)
            g_node.insn_max = r->insn;
    }
    if (g_node.o.slow_us > 0.0)
        busy_wait_us(g_node.o.slow_us);
    int64_t dt_ns = ctf_lcmio_now_ns() - t0;

    ctf_command_t *c = &g_node.cached;
    memset(c, 0, sizeof *c);
    c->seq = g_node.cmd_seq++;
    c->state_seq = in.seq; /* no new state: the last one received */
    c->tau = in.tau;
    memcpy(c->u, out->u, sizeof c->u);
    memcpy(c->thrust_N, out->thrust_N, sizeof c->thrust_N);
    memcpy(c->torque_Nm, out->torque_Nm, sizeof c->torque_Nm);
    c->coulomb_N = out->coulomb_N;
    memcpy(c->q_C, out->q_C, sizeof c->q_C);
    c->flags = out->flags;
    c->mode = (int8_t)res.mode;
    c->reason = (int32_t)res.reason;
    c->status = (int32_t)st;
    c->compute_ns = dt_ns;
    if (m != NULL)
        g_node.last_seq = (long)m->seq;
    g_node.health.compute_ns = dt_ns;
    if (g_node.o.speed > 0.0 &&
        (double)dt_ns > g_ctf_fsw_app.fsw.table.period_s / g_node.o.speed * 1e9) {
        g_node.health.overruns++;
    }
    if (ctf_lcmio_publish_command(g_node.lc, CTF_CHAN_COMMAND, c) != 0)
        g_node.error = 1;
    if (m != NULL && res.has_nav && res.nav != NULL)
        publish_nav(m->seq, res.nav);
    if ((long)r->health.steps % g_node.o.health_every == 0)
        publish_health(0);
}

static void on_state(const lcm_recv_buf_t *rb, const char *chan, void *user)
{
    (void)chan;
    (void)user;
    ctf_state_t m;
    if (ctf_msg_check_state(rb->data, rb->data_size, &m) != CTF_MSG_OK) {
        g_node.corrupt++;
        return;
    }
    g_node.last_rx_ns = ctf_lcmio_now_ns();
    g_node.any_state = 1;
    if (m.flags & CTF_STATE_T_FLAG_END_OF_RUN) {
        g_node.end = 1;
        return;
    }
    if (!g_node.synced) { /* a (re)started node: own seqs follow the plant's */
        g_node.cmd_seq = m.seq;
        g_node.synced = 1;
    }
    if (m.flags & CTF_STATE_T_FLAG_RESYNC) { /* the plant resumed from its log */
        g_node.resync_next = 1;              /* the application forgets its seq/time history */
        if (m.seq != g_node.last_seq)
            g_node.last_seq = (long)m.seq - 1;
        if (g_node.o.speed > 0.0)
            g_node.have_state = 0;
    }
    if (g_node.o.speed > 0.0) {
        if (!g_node.have_state || m.seq > g_node.latest.seq) {
            g_node.latest = m;
            g_node.latest_rx_ns = g_node.last_rx_ns;
            g_node.have_state = 1;
        }
        return;
    }
    if (m.seq == g_node.last_seq) { /* a re-send: answer idempotently */
        g_node.health.duplicates++;
        if (ctf_lcmio_publish_command(g_node.lc, CTF_CHAN_COMMAND, &g_node.cached) != 0)
            g_node.error = 1;
        return;
    }
    if (m.seq < g_node.last_seq) {
        g_node.old_seqs++;
        return;
    }
    step_and_publish(&m);
}

static int run_lockstep(void)
{
    while (!g_node.end && !g_node.error) {
        int64_t idle_deadline = g_node.last_rx_ns + (int64_t)(g_node.o.idle_s * 1e9);
        int r = ctf_lcmio_wait(g_node.lc, idle_deadline, &g_node.end);
        if (r < 0)
            return CTF_FSW_EXIT_INTERNAL;
        if (r == 0 && ctf_lcmio_now_ns() >= g_node.last_rx_ns + (int64_t)(g_node.o.idle_s * 1e9)) {
            fprintf(stderr, "ctf-fsw: no state for %.3g s after seq %ld; exiting\n",
                    g_node.o.idle_s, g_node.last_seq);
            return CTF_FSW_EXIT_IDLE;
        }
    }
    return g_node.error ? CTF_FSW_EXIT_INTERNAL : CTF_FSW_EXIT_OK;
}

static int run_paced(void)
{
    const int64_t period = (int64_t)(g_ctf_fsw_app.fsw.table.period_s / g_node.o.speed * 1e9);
    /* wait for the first state, then step half a period after each state's arrival phase */
    while (!g_node.have_state && !g_node.end) {
        int r = ctf_lcmio_wait(g_node.lc, g_node.last_rx_ns + (int64_t)(g_node.o.idle_s * 1e9),
                               &g_node.any_state);
        if (r < 0)
            return CTF_FSW_EXIT_INTERNAL;
        if (r == 0 && !g_node.have_state) {
            fprintf(stderr, "ctf-fsw: no state for %.3g s; exiting\n", g_node.o.idle_s);
            return CTF_FSW_EXIT_IDLE;
        }
    }
    int64_t deadline = g_node.latest_rx_ns + period / 2;
    long stepped_seq = -1;
    while (!g_node.end && !g_node.error) {
        int r = ctf_lcmio_wait(g_node.lc, deadline, &g_node.end);
        if (r < 0)
            return CTF_FSW_EXIT_INTERNAL;
        if (g_node.end)
            break;
        int64_t now = ctf_lcmio_now_ns();
        while (now >= deadline + period) { /* a wake-up past the next deadline: skip it */
            g_node.health.deadline_slips++;
            deadline += period;
        }
        if (now - g_node.last_rx_ns > (int64_t)(g_node.o.idle_s * 1e9)) {
            fprintf(stderr, "ctf-fsw: no state for %.3g s; exiting\n", g_node.o.idle_s);
            return CTF_FSW_EXIT_IDLE;
        }
        int stale = (long)g_node.latest.seq == stepped_seq;
        if (stale)
            g_node.health.stale_inputs++;
        stepped_seq = (long)g_node.latest.seq;
        step_and_publish(stale ? NULL : &g_node.latest);
        deadline += period;
    }
    return g_node.error ? CTF_FSW_EXIT_INTERNAL : CTF_FSW_EXIT_OK;
}

int ctf_fsw_node_main(int argc, char **argv)
{
    return ctf_fsw_node_run(argc, argv, NULL);
}

int ctf_fsw_node_run(int argc, char **argv, const ctf_fsw_stepper_t *stepper)
{
    memset(&g_node, 0, sizeof g_node);
    g_insn_n = 0;
    g_node.stepper = stepper != NULL ? stepper : &k_host_stepper;
    if (parse_opts(argc, argv, &g_node.o) != 0) {
        usage();
        return CTF_FSW_EXIT_USAGE;
    }
    /* the table is checked on the host in any case: a bad file is a usage error, and the
     * paced period is the table's */
    if (ctf_fsw_app_load(g_node.o.table, &g_node.o.app) != 0)
        return CTF_FSW_EXIT_USAGE;
    g_node.last.health = g_ctf_fsw_app.health;
    g_node.last.out.mode = g_ctf_fsw_app.mode;
    g_node.last.out.reason = g_ctf_fsw_app.reason;
    g_node.last_seq = -1;
    if (g_node.stepper->start != NULL &&
        g_node.stepper->start(g_node.stepper->ctx, &g_node.o.app) != 0)
        return CTF_FSW_EXIT_TARGET;
    g_node.lc = lcm_create(g_node.o.lcm_url);
    if (g_node.lc == NULL) {
        fprintf(stderr, "ctf-fsw: cannot open LCM (url %s)\n",
                g_node.o.lcm_url ? g_node.o.lcm_url : "(default)");
        if (g_node.stepper->stop != NULL)
            g_node.stepper->stop(g_node.stepper->ctx);
        return CTF_FSW_EXIT_INTERNAL;
    }
    (void)lcm_subscribe(g_node.lc, g_node.o.state_chan, on_state, NULL);
    g_node.last_rx_ns = ctf_lcmio_now_ns();

    int rc = g_node.o.speed > 0.0 ? run_paced() : run_lockstep();
    if (g_node.target_failed)
        rc = CTF_FSW_EXIT_TARGET;
    if (rc == CTF_FSW_EXIT_OK)
        publish_health(1); /* answers END_OF_RUN: the plant may exit */
    fprintf(stderr,
            "ctf-fsw: %llu steps, %lld duplicates answered, %lld rejected, %lld overruns, "
            "%lld deadline slips, %lld stale inputs, %llu hold, %llu safe, %lld corrupt\n",
            (unsigned long long)g_node.last.health.steps, (long long)g_node.health.duplicates,
            (long long)g_node.health.rejected, (long long)g_node.health.overruns,
            (long long)g_node.health.deadline_slips, (long long)g_node.health.stale_inputs,
            (unsigned long long)g_node.last.health.hold_steps,
            (unsigned long long)g_node.last.health.safe_steps, (long long)g_node.corrupt);
    if (g_insn_n > 0) {
        ctf_health_t h;
        memset(&h, 0, sizeof h);
        insn_stats(&h);
        fprintf(stderr,
                "ctf-fsw: emulated instructions per update over %lld steps: median %lld, "
                "p99 %lld, max %lld\n",
                (long long)h.insn_steps, (long long)h.insn_median, (long long)h.insn_p99,
                (long long)h.insn_max);
    }
    if (g_node.stepper->stop != NULL)
        g_node.stepper->stop(g_node.stepper->ctx);
    lcm_destroy(g_node.lc);
    return rc;
}
