/*
 * ctf_sim_node.c - `ctf-sim run`: the plant as an LCM node (docs/sil.md).
 *
 * Lockstep (default): publish state k, wait for the command answering k (re-send on
 * timeout, bounded), hold it over one control period while RK4 integrates, publish state
 * k+1 and then truth k (truth is for the log only: published after the next state, it is off
 * the loop's critical path, docs/sil.md §3.1), repeat; end with an END_OF_RUN state answered
 * by the flight software's final health. With --truth-url the truth goes out on a bus of its
 * own (the harness's truth bus, docs/sil.md §2.4): the flight node, which never reads truth,
 * then neither receives nor discards it.
 * Paced (--speed N): publish state k at wall time k dt / N, integrate each period with the
 * latest command received by its end; never wait for the flight software.
 *
 * Run identity (docs/sil.md §2.3): the plant picks a random run_id at its start (or takes
 * --run-id), puts it in every state and truth message, flags the first state of a fresh run
 * START, and takes only commands of its own run (others are counted and ignored): messages
 * left on the bus by another run never drive it.
 *
 * All I/O of the plant lives here; the model is sim/ctf_plant.c.
 */
#include "ctf_sim_node.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_lcmio.h"
#include "ctf_msgcheck.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_run_sensors.h"
#include "ctf_scenario.h"

typedef struct {
    const char *command_chan; /* channel the commands arrive on (default CTF_COMMAND) */
    const char *resume_log;   /* restart: resume from the last state in this LCM log */
    const char *scenario;
    const char *lcm_url;
    const char *truth_url; /* --truth-url: the truth on this bus; NULL: on lcm_url's */
    int timeout_ms;
    int retries;
    double speed;      /* 0: lockstep */
    int64_t run_id;    /* --run-id; 0: a new random one */
    long steps;        /* 0: the scenario's */
    int progress;      /* print "progress k K" lines on stderr */
    int no_truth;      /* --no-truth: publish no truth messages (a benchmark of the loop) */
    ctf_guard_t guard; /* thrust_N, charge_C <= 0: the defaults (ctf_run.h) */
} node_opts_t;

/* What the LCM handlers see: the seq awaited and the last command/health received. */
typedef struct {
    long expect_seq;
    volatile int got;        /* lockstep: the command answering expect_seq arrived */
    volatile int got_health; /* end of run: the final health arrived */
    int have_cmd;            /* paced: at least one command arrived */
    int paced;               /* paced: hold the newest command (by its own seq) */
    ctf_command_t cmd;
    long commands, bad_decodes;
    long other_run; /* valid commands of another run (ignored) */
    int64_t run_id;
} node_io_t;

/* A C99 compile-time assertion: the message arrays have the plant's sizes. */
typedef char
    ctf_sim_assert_state_x[(sizeof(((ctf_state_t *)0)->x) == CTF_SIM_NX * sizeof(double)) ? 1 : -1];
typedef char
    ctf_sim_assert_truth_x[(sizeof(((ctf_truth_t *)0)->x) == CTF_SIM_NX * sizeof(double)) ? 1 : -1];

/* The measurement valid bits are the message's (docs/navigation.md §2). */
typedef char ctf_sim_assert_valid[(CTF_RUN_VALID_OD == (uint32_t)CTF_STATE_T_VALID_OD &&
                                   CTF_RUN_VALID_RANGE == (uint32_t)CTF_STATE_T_VALID_RANGE &&
                                   CTF_RUN_VALID_ANGLES == (uint32_t)CTF_STATE_T_VALID_ANGLES)
                                      ? 1
                                      : -1];

static node_io_t g_io;

static void on_command(const lcm_recv_buf_t *rb, const char *chan, void *user)
{
    (void)chan;
    (void)user;
    ctf_command_t m;
    if (ctf_msg_check_command(rb->data, rb->data_size, &m) != CTF_MSG_OK) {
        g_io.bad_decodes++;
        return;
    }
    if (m.run_id != g_io.run_id) {
        g_io.other_run++;
        return;
    }
    g_io.commands++;
    if (g_io.paced) {
        /* the latest command received, whatever state it answers: a flight software in
         * HOLD or SAFE answers the last state it had (docs/robustness.md) */
        if (!g_io.have_cmd || m.seq > g_io.cmd.seq) {
            g_io.cmd = m;
            g_io.have_cmd = 1;
        }
        return;
    }
    if (m.state_seq == g_io.expect_seq) {
        g_io.cmd = m;
        g_io.got = 1;
        g_io.have_cmd = 1;
    }
}

static void on_health(const lcm_recv_buf_t *rb, const char *chan, void *user)
{
    (void)chan;
    (void)user;
    ctf_health_t m;
    if (ctf_msg_check_health(rb->data, rb->data_size, &m) != CTF_MSG_OK)
        return;
    if (m.flags & CTF_HEALTH_T_FLAG_FINAL)
        g_io.got_health = 1;
}

static void usage(void)
{
    fprintf(stderr,
            "usage: ctf-sim run --scenario FILE [--lcm-url URL] [--timeout-ms MS] [--retries N]\n"
            "                   [--speed N] [--steps K] [--progress]\n"
            "                   [--guard-thrust-n F] [--guard-charge-c Q] [--guard-ld-m MIN MAX]\n"
            "                   [--guard-beta-rad B] [--guard-pos-km D] [--command-chan C]\n"
            "                   [--resume-log LOG] [--run-id ID] [--truth-url URL] [--no-truth]\n"
            "  lockstep by default; --speed N paces the plant at N simulated s per wall s.\n");
}

static int parse_opts(int argc, char **argv, node_opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->command_chan = CTF_CHAN_COMMAND;
    o->timeout_ms = CTF_SIL_PLANT_TIMEOUT_MS;
    o->retries = CTF_SIL_PLANT_RETRIES;
    o->guard.ld_min_m = CTF_SIL_GUARD_LD_MIN_M;
    o->guard.ld_max_m = CTF_SIL_GUARD_LD_MAX_M;
    o->guard.beta_rad = CTF_SIL_GUARD_BETA_RAD;
    o->guard.pos_km = CTF_SIL_GUARD_POS_KM;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        int more = i + 1 < argc;
        double v = 0.0;
        if (strcmp(a, "--scenario") == 0 && more) {
            o->scenario = argv[++i];
        } else if (strcmp(a, "--lcm-url") == 0 && more) {
            o->lcm_url = argv[++i];
        } else if (strcmp(a, "--truth-url") == 0 && more) {
            o->truth_url = argv[++i];
        } else if (strcmp(a, "--command-chan") == 0 && more) {
            o->command_chan = argv[++i];
        } else if (strcmp(a, "--resume-log") == 0 && more) {
            o->resume_log = argv[++i];
        } else if (strcmp(a, "--run-id") == 0 && more) {
            if (ctf_lcmio_parse_run_id(argv[++i], &o->run_id) != 0) {
                fprintf(stderr,
                        "ctf-sim run: --run-id: value '%s': expected an integer in "
                        "[1, 9223372036854775807]\n",
                        argv[i]);
                return -1;
            }
        } else if (strcmp(a, "--no-truth") == 0) {
            o->no_truth = 1;
        } else if (strcmp(a, "--progress") == 0) {
            o->progress = 1;
        } else if (strcmp(a, "--guard-ld-m") == 0 && i + 2 < argc) {
            if (ctf_run_parse_number(argv[i + 1], &o->guard.ld_min_m) != 0 ||
                ctf_run_parse_number(argv[i + 2], &o->guard.ld_max_m) != 0) {
                fprintf(stderr, "ctf-sim run: --guard-ld-m: expected two numbers\n");
                return -1;
            }
            i += 2;
        } else if (more && ctf_run_parse_number(argv[i + 1], &v) == 0 &&
                   (strcmp(a, "--timeout-ms") == 0 || strcmp(a, "--retries") == 0 ||
                    strcmp(a, "--speed") == 0 || strcmp(a, "--steps") == 0 ||
                    strcmp(a, "--guard-thrust-n") == 0 || strcmp(a, "--guard-charge-c") == 0 ||
                    strcmp(a, "--guard-beta-rad") == 0 || strcmp(a, "--guard-pos-km") == 0)) {
            ++i;
            if (v < 0.0) {
                fprintf(stderr, "ctf-sim run: %s: value %g: expected a number >= 0\n", a, v);
                return -1;
            }
            if (strcmp(a, "--timeout-ms") == 0)
                o->timeout_ms = (int)v;
            else if (strcmp(a, "--retries") == 0)
                o->retries = (int)v;
            else if (strcmp(a, "--speed") == 0)
                o->speed = v;
            else if (strcmp(a, "--steps") == 0)
                o->steps = (long)v;
            else if (strcmp(a, "--guard-thrust-n") == 0)
                o->guard.thrust_N = v;
            else if (strcmp(a, "--guard-charge-c") == 0)
                o->guard.charge_C = v;
            else if (strcmp(a, "--guard-beta-rad") == 0)
                o->guard.beta_rad = v;
            else
                o->guard.pos_km = v;
        } else {
            fprintf(stderr, "ctf-sim run: unknown or incomplete option '%s'\n", a);
            return -1;
        }
    }
    if (o->scenario == NULL) {
        fprintf(stderr, "ctf-sim run: --scenario FILE is required\n");
        return -1;
    }
    if (o->timeout_ms < 1)
        o->timeout_ms = 1;
    return 0;
}

static void input_from_command(const ctf_command_t *c, ctf_plant_input_t *in)
{
    memcpy(in->thrust_N, c->thrust_N, sizeof in->thrust_N);
    memcpy(in->torque_Nm, c->torque_Nm, sizeof in->torque_Nm);
    memcpy(in->q_C, c->q_C, sizeof in->q_C);
}

/* tau_k = t_k omega (t_k = k period): the one expression of step k's time, so that the
 * messages, the sensors and a resume's roll-forward see the same bits. */
static double tau_of(const ctf_plant_params_t *p, double period_s, long k)
{
    return (double)k * period_s * p->omega;
}

/* The state message of step k: the perfect state X, or with sensors (meas != NULL,
 * docs/navigation.md §2) FLAG_MEASURED, x[] zero and the measurements delivered at k. */
static void fill_state(ctf_state_t *m, long k, const ctf_plant_params_t *p, double period_s,
                       const double X[CTF_SIM_NX], const ctf_run_meas_t *meas)
{
    memset(m, 0, sizeof *m);
    m->seq = k;
    m->run_id = g_io.run_id;
    m->t_s = (double)k * period_s;
    m->tau = tau_of(p, period_s, k);
    if (meas == NULL) {
        memcpy(m->x, X, sizeof m->x);
        return;
    }
    m->flags = CTF_STATE_T_FLAG_MEASURED;
    m->valid = (int8_t)meas->valid;
    m->od_tau = meas->od_tau;
    memcpy(m->od, meas->od, sizeof m->od);
    m->range_tau = meas->range_tau;
    m->range_eps = meas->range_eps;
    m->angles_tau = meas->angles_tau;
    memcpy(m->angles, meas->angles, sizeof m->angles);
}

static int publish_truth(lcm_t *lc, long k, const ctf_plant_params_t *p, double period_s,
                         const double X[CTF_SIM_NX], const ctf_plant_input_t *in)
{
    ctf_truth_t t;
    ctf_plant_aux_t aux;
    double dX[CTF_SIM_NX];
    memset(&t, 0, sizeof t);
    memset(&aux, 0, sizeof aux);
    t.seq = k;
    t.run_id = g_io.run_id;
    t.t_s = (double)k * period_s;
    t.tau = tau_of(p, period_s, k);
    memcpy(t.x, X, sizeof t.x);
    if (ctf_plant_deriv(p, t.tau, X, in, dX, &aux) != CTF_SIM_OK)
        return -1;
    memcpy(t.srp1_N, aux.srp1_N, sizeof t.srp1_N);
    memcpy(t.srp2_N, aux.srp2_N, sizeof t.srp2_N);
    memcpy(t.d, aux.d, sizeof t.d);
    t.coulomb_N = aux.coulomb_N;
    memcpy(t.q_C, in->q_C, sizeof t.q_C);
    memcpy(t.thrust_N, in->thrust_N, sizeof t.thrust_N);
    memcpy(t.torque_Nm, in->torque_Nm, sizeof t.torque_Nm);
    t.wall_ns = ctf_lcmio_now_ns();
    return ctf_lcmio_publish_truth(lc, CTF_CHAN_TRUTH, &t);
}

/* End of run: publish END_OF_RUN until the flight software's final health arrives. */
static void finish(lcm_t *lc, const node_opts_t *o, long k, const ctf_plant_params_t *p,
                   double period_s, const double X[CTF_SIM_NX], int measured)
{
    ctf_state_t m;
    static const ctf_run_meas_t none; /* with sensors: no truth, no measurement */
    fill_state(&m, k, p, period_s, X, measured ? &none : NULL);
    m.flags = (int8_t)(m.flags | CTF_STATE_T_FLAG_END_OF_RUN);
    g_io.expect_seq = k;
    for (int attempt = 0; attempt <= o->retries && !g_io.got_health; ++attempt) {
        m.resend = attempt;
        m.wall_ns = ctf_lcmio_now_ns();
        (void)ctf_lcmio_publish_state(lc, CTF_CHAN_STATE, &m);
        (void)ctf_lcmio_wait(lc, ctf_lcmio_now_ns() + (int64_t)o->timeout_ms * 1000000LL,
                             &g_io.got_health);
    }
    if (!g_io.got_health) {
        fprintf(
            stderr,
            "ctf-sim: warning: no final health from the flight software after the end of run\n");
    }
}

/* One record of an LCM event log: int32 sync 0xEDA1DA01, int64 event number, int64
 * timestamp, int32 channel length, int32 data length, channel, data (all big-endian).
 * Returns 1 with chan (NUL-terminated) and data, 0 at the end or at a damaged record. */
static int next_log_record(FILE *fp, char *chan, size_t chan_size, uint8_t *data, size_t data_size,
                           uint32_t *dlen)
{
    uint8_t hdr[28];
    if (fread(hdr, 1, sizeof hdr, fp) != sizeof hdr)
        return 0;
    uint32_t sync =
        ((uint32_t)hdr[0] << 24) | ((uint32_t)hdr[1] << 16) | ((uint32_t)hdr[2] << 8) | hdr[3];
    uint32_t clen =
        ((uint32_t)hdr[20] << 24) | ((uint32_t)hdr[21] << 16) | ((uint32_t)hdr[22] << 8) | hdr[23];
    *dlen =
        ((uint32_t)hdr[24] << 24) | ((uint32_t)hdr[25] << 16) | ((uint32_t)hdr[26] << 8) | hdr[27];
    if (sync != 0xEDA1DA01u || clen >= chan_size || *dlen > data_size)
        return 0;
    if (fread(chan, 1, clen, fp) != clen || fread(data, 1, *dlen, fp) != *dlen)
        return 0;
    chan[clen] = '\0';
    return 1;
}

/* What a restart needs from the run's log besides the state it resumes from: truth k0-1 is
 * published after state k0 (off the loop's critical path), so a plant killed between the two
 * leaves state k0 in the log without truth k0-1. The resumed plant publishes that truth
 * again from state k0-1 and the command that answered it, the same numbers the killed plant
 * would have sent. */
typedef struct {
    int truth_missing;    /* truth k0-1 is not in the log */
    int can_rebuild;      /* lockstep, and state k0-1 and its command are known: truth k0-1
                           * can be rebuilt */
    double X[CTF_SIM_NX]; /* state k0-1 */
    ctf_plant_input_t in; /* the command that answered state k0-1 */
} resume_truth_t;

/* The run a restart reads: its log, the plant it resumes. */
typedef struct {
    const char *path;
    const char *command_chan; /* where the plant took its commands */
    int lockstep;             /* commands answer states one by one (not paced) */
    const ctf_sensors_config_t *sc;
    const ctf_plant_params_t *p;
    double period_s;
    long substeps;
} resume_ctx_t;

/* the most steps a restart with sensors rolls forward from the last logged truth */
#define RESUME_ROLL_MAX 8

/* With sensors: the measurements still in flight at step `at` (taken at an epoch before
 * it, delivered at or after it), taken again from the logged truth at their epochs: the
 * same numbers (the generator is keyed by step). */
static void retake_in_flight(const resume_ctx_t *c, ctf_run_sensors_t *rs, const long ep_k[],
                             double ep_X[][CTF_SIM_NX], long at)
{
    ctf_run_sensors_reset(rs);
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        if (ep_k[g] < 0 || ep_k[g] >= at)
            continue; /* the epoch at the resumed step itself is taken in the loop */
        ctf_sensor_meas_t ms;
        if (ctf_sensors_measure(c->sc, g, ep_k[g], tau_of(c->p, c->period_s, ep_k[g]), ep_X[g],
                                &ms) == CTF_SIM_OK &&
            ms.valid && ms.deliver_k >= at) {
            rs->pending[g] = ms;
        }
    }
}

/* Restart (docs/robustness.md, "Restarts"): the plant resumes at the last (highest seq, not
 * END_OF_RUN) state message of its run in an LCM event log (the run's own log, written by
 * the harness's logger), with exactly the state it had there, so that the continued run is
 * the uninterrupted one and the flight software meets no step it has already passed:
 * - perfect state: X is in that state message;
 * - with sensors the state messages carry no state: X is the last logged truth's, rolled
 *   forward over the (one or two) steps after it with the logged commands and the plant's
 *   own period, re-taking the measurements as the killed plant took them. Paced, or
 *   without those commands, the plant resumes at the last truth instead (the flight
 *   software then sees a step again: a warning says so).
 * Returns k0 >= 0, or -1 if the log holds nothing to resume from. */
static long resume_from_log(const resume_ctx_t *c, double X[CTF_SIM_NX], ctf_run_sensors_t *rs,
                            resume_truth_t *rt)
{
    double ep_X[CTF_SENSORS_NGROUPS][CTF_SIM_NX];
    long ep_k[CTF_SENSORS_NGROUPS] = { -1, -1, -1 };
    double truth_X[CTF_SIM_NX], state_X[CTF_SIM_NX];
    ctf_plant_input_t cmd[RESUME_ROLL_MAX];
    int have_cmd[RESUME_ROLL_MAX] = { 0 };
    static uint8_t data[4096];
    char chan[256];
    uint32_t dlen = 0;
    long best = -1, truth_last = -1;
    int truth_prev = 0, have_prev = 0;
    memset(rt, 0, sizeof *rt);
    FILE *fp = fopen(c->path, "rb");
    if (fp == NULL)
        return -1;
    for (long rec = 0;
         rec < 100000000L && next_log_record(fp, chan, sizeof chan, data, sizeof data, &dlen);
         ++rec) {
        ctf_truth_t t;
        ctf_state_t m;
        if (strcmp(chan, CTF_CHAN_TRUTH) == 0 &&
            ctf_msg_check_truth(data, dlen, &t) == CTF_MSG_OK && t.run_id == g_io.run_id &&
            (long)t.seq > truth_last) {
            truth_last = (long)t.seq;
            memcpy(truth_X, t.x, sizeof t.x);
            for (int g = 0; c->sc != NULL && g < CTF_SENSORS_NGROUPS; ++g) {
                if (ctf_sensors_is_epoch(c->sc, g, t.seq)) {
                    ep_k[g] = (long)t.seq;
                    memcpy(ep_X[g], t.x, sizeof t.x);
                }
            }
        } else if (strcmp(chan, CTF_CHAN_STATE) == 0 &&
                   ctf_msg_check_state(data, dlen, &m) == CTF_MSG_OK && m.run_id == g_io.run_id &&
                   !(m.flags & CTF_STATE_T_FLAG_END_OF_RUN) && (long)m.seq > best) {
            best = (long)m.seq;
            memcpy(X, m.x, sizeof m.x);
        }
    }
    const long state_last = best;
    if (c->sc != NULL && (truth_last < 0 || best < truth_last || !c->lockstep ||
                          best - truth_last > RESUME_ROLL_MAX)) {
        best = truth_last; /* the last truth itself, as the roll-forward cannot be had */
    }
    /* the commands of the steps rolled over (sensors) or of step best-1 (the truth rebuild) */
    const long lo = c->sc != NULL ? truth_last : best - 1;
    rewind(fp);
    for (long rec = 0; best > 0 && rec < 100000000L &&
                       next_log_record(fp, chan, sizeof chan, data, sizeof data, &dlen);
         ++rec) {
        ctf_truth_t t;
        ctf_state_t m;
        ctf_command_t cm;
        if (strcmp(chan, CTF_CHAN_TRUTH) == 0 &&
            ctf_msg_check_truth(data, dlen, &t) == CTF_MSG_OK && t.run_id == g_io.run_id &&
            (long)t.seq == best - 1) {
            truth_prev = 1;
        } else if (c->sc == NULL && !have_prev && strcmp(chan, CTF_CHAN_STATE) == 0 &&
                   ctf_msg_check_state(data, dlen, &m) == CTF_MSG_OK && m.run_id == g_io.run_id &&
                   (long)m.seq == best - 1) {
            have_prev = 1;
            memcpy(state_X, m.x, sizeof m.x);
        } else if (strcmp(chan, c->command_chan) == 0 &&
                   ctf_msg_check_command(data, dlen, &cm) == CTF_MSG_OK &&
                   cm.run_id == g_io.run_id && (long)cm.state_seq >= lo &&
                   (long)cm.state_seq < best && (long)cm.state_seq - lo < RESUME_ROLL_MAX &&
                   !have_cmd[cm.state_seq - lo]) {
            /* lockstep: the first command answering the state (a re-sent state's answer
             * repeats it) */
            have_cmd[cm.state_seq - lo] = 1;
            input_from_command(&cm, &cmd[cm.state_seq - lo]);
        }
    }
    (void)fclose(fp);
    if (best < 0)
        return -1;
    if (c->sc != NULL) {
        long k = truth_last;
        while (k < best && have_cmd[k - lo])
            ++k;
        if (k < best) { /* a command is not in the log: resume at the last truth */
            best = truth_last;
            truth_prev = 1; /* truth best-1 was logged before truth best */
        }
        retake_in_flight(c, rs, ep_k, ep_X, truth_last);
        memcpy(X, truth_X, sizeof truth_X);
        for (k = truth_last; k < best; ++k) { /* as the killed plant's loop did */
            ctf_run_meas_t unused;
            memcpy(state_X, X, sizeof state_X);
            have_prev = 1;
            if (ctf_run_sensors_step(c->sc, rs, k, tau_of(c->p, c->period_s, k), X, &unused) !=
                    CTF_SIM_OK ||
                ctf_run_period(c->p, k, c->period_s, c->substeps, &cmd[k - lo], X) != CTF_SIM_OK) {
                return -1; /* the killed plant made this step: the log is not its run's */
            }
        }
        if (best < state_last)
            fprintf(stderr,
                    "ctf-sim: warning: resuming at the last logged truth (step %ld): the flight "
                    "software may meet a step it has passed\n",
                    best);
    }
    if (best > 0 && !truth_prev) {
        rt->truth_missing = 1;
        rt->can_rebuild = c->lockstep && have_prev && best - 1 >= lo && have_cmd[best - 1 - lo];
        if (rt->can_rebuild) {
            memcpy(rt->X, state_X, sizeof state_X);
            rt->in = cmd[best - 1 - lo];
        }
    }
    return best;
}

/* The run of the last state message (not END_OF_RUN) in an LCM event log, or 0: a restart
 * without --run-id continues that run. */
static int64_t last_run_in_log(const char *path)
{
    static uint8_t data[4096];
    char chan[256];
    uint32_t dlen = 0;
    int64_t id = 0;
    FILE *fp = fopen(path, "rb");
    if (fp == NULL)
        return 0;
    for (long rec = 0;
         rec < 100000000L && next_log_record(fp, chan, sizeof chan, data, sizeof data, &dlen);
         ++rec) {
        ctf_state_t m;
        if (strcmp(chan, CTF_CHAN_STATE) == 0 &&
            ctf_msg_check_state(data, dlen, &m) == CTF_MSG_OK &&
            !(m.flags & CTF_STATE_T_FLAG_END_OF_RUN))
            id = m.run_id;
    }
    (void)fclose(fp);
    return id;
}

static void progress(const node_opts_t *o, long k, long n)
{
    long every = n / 100 > 0 ? n / 100 : 1;
    if (o->progress && (k % every == 0 || k == n)) {
        fprintf(stderr, "progress %ld %ld\n", k, n);
        fflush(stderr);
    }
}

int ctf_sim_node_main(int argc, char **argv)
{
    node_opts_t o;
    if (parse_opts(argc, argv, &o) != 0) {
        usage();
        return CTF_SIM_EXIT_USAGE;
    }
    static ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    if (ctf_scenario_load(o.scenario, &s, err, sizeof err) != CTF_SCN_OK) {
        fprintf(stderr, "ctf-sim: %s\n", err);
        return CTF_SIM_EXIT_USAGE;
    }
    ctf_guard_t gdef;
    ctf_guard_defaults(&s, &gdef);
    if (o.guard.thrust_N <= 0.0)
        o.guard.thrust_N = gdef.thrust_N;
    if (o.guard.charge_C <= 0.0)
        o.guard.charge_C = gdef.charge_C;

    ctf_plant_params_t p;
    double X[CTF_SIM_NX];
    if (ctf_run_plant_params(&s, &p) != CTF_SIM_OK ||
        ctf_run_initial_state(&p, &s, X) != CTF_SIM_OK) {
        fprintf(stderr, "ctf-sim: scenario %s: the plant cannot be set up from it\n", o.scenario);
        return CTF_SIM_EXIT_USAGE;
    }
    const double period_s = s.control.period_s;
    const long substeps = ctf_scenario_substeps(&s);
    /* docs/navigation.md §2: with a sensors section the plant sends measurements only */
    static ctf_sensors_config_t sc;
    static ctf_run_sensors_t rs;
    ctf_run_sensors_reset(&rs);
    if (s.has_sensors && ctf_run_sensors_config(&s, &sc) != CTF_SIM_OK) {
        fprintf(stderr, "ctf-sim: scenario %s: the sensors cannot be set up from it\n", o.scenario);
        return CTF_SIM_EXIT_USAGE;
    }
    const ctf_sensors_config_t *scp = s.has_sensors ? &sc : NULL;
    const long n = o.steps > 0 ? o.steps : ctf_scenario_steps(&s);

    lcm_t *lc = lcm_create(o.lcm_url);
    if (lc == NULL) {
        fprintf(stderr, "ctf-sim: cannot open LCM (url %s)\n", o.lcm_url ? o.lcm_url : "(default)");
        return CTF_SIM_EXIT_INTERNAL;
    }
    memset(&g_io, 0, sizeof g_io);
    g_io.paced = o.speed > 0.0;
    g_io.run_id = o.run_id;
    if (g_io.run_id == 0 && o.resume_log != NULL &&
        (g_io.run_id = last_run_in_log(o.resume_log)) != 0) {
        fprintf(stderr,
                "ctf-sim: --resume-log without --run-id: continuing run %lld, the log's "
                "last\n",
                (long long)g_io.run_id);
    }
    if (g_io.run_id == 0 && ctf_lcmio_new_run_id(&g_io.run_id) != 0) {
        fprintf(stderr, "ctf-sim: cannot read /dev/urandom for a run id (give --run-id)\n");
        lcm_destroy(lc);
        return CTF_SIM_EXIT_INTERNAL;
    }
    (void)lcm_subscribe(lc, o.command_chan, on_command, NULL);
    (void)lcm_subscribe(lc, CTF_CHAN_HEALTH, on_health, NULL);

    int status = CTF_SIM_EXIT_OK;
    const char *why = NULL;
    ctf_plant_input_t in;
    memset(&in, 0, sizeof in);
    long k = 0;
    long k0 = 0;
    long resends = 0;
    resume_truth_t rt;
    memset(&rt, 0, sizeof rt);
    if (o.resume_log != NULL) {
        const resume_ctx_t rc = { o.resume_log, o.command_chan, !g_io.paced, scp,
                                  &p,           period_s,       substeps };
        k0 = resume_from_log(&rc, X, &rs, &rt);
        if (k0 < 0) {
            fprintf(stderr,
                    "ctf-sim: --resume-log %s: nothing to resume from: no state message of run "
                    "%lld (with sensors: no truth), or a logged step this plant cannot repeat "
                    "(another scenario's log?)\n",
                    o.resume_log, (long long)g_io.run_id);
            lcm_destroy(lc);
            return CTF_SIM_EXIT_USAGE;
        }
        fprintf(stderr, "ctf-sim: resuming at step %ld from %s\n", k0, o.resume_log);
    }
    const int64_t wall_period = o.speed > 0.0 ? (int64_t)(period_s / o.speed * 1e9) : 0;
    /* truth k waits until state k+1 is out (or the loop ends) */
    int truth_pending = 0, truth_failed = 0;
    long truth_k = 0;
    double truth_X[CTF_SIM_NX];
    ctf_plant_input_t truth_in;
    memset(&truth_in, 0, sizeof truth_in);
    /* the truth's bus: publish-only (no subscription, so LCM opens no receive socket on it) */
    lcm_t *lt = lc;
    if (o.truth_url != NULL && (lt = lcm_create(o.truth_url)) == NULL) {
        fprintf(stderr, "ctf-sim: --truth-url %s: cannot open LCM there\n", o.truth_url);
        lcm_destroy(lc);
        return CTF_SIM_EXIT_USAGE;
    }
    if (rt.truth_missing && !o.no_truth) {
        if (rt.can_rebuild) {
            /* published after state k0, where the killed plant would have sent it */
            truth_pending = 1;
            truth_k = k0 - 1;
            memcpy(truth_X, rt.X, sizeof truth_X);
            truth_in = rt.in;
            fprintf(stderr, "ctf-sim: truth %ld is not in %s: rebuilt from its state and command\n",
                    k0 - 1, o.resume_log);
        } else {
            fprintf(stderr, "ctf-sim: warning: truth %ld is not in %s and cannot be rebuilt (%s)\n",
                    k0 - 1, o.resume_log,
                    g_io.paced ? "paced: the command held over that period is not known"
                               : "its state or its command is not in the log either");
        }
    }
    const int64_t t0 = ctf_lcmio_now_ns();

    for (k = k0; k < n; ++k) {
        progress(&o, k, n);
        ctf_state_t m;
        ctf_run_meas_t meas;
        if (scp != NULL) {
            /* measured once per step: a re-sent message carries the same measurements */
            if (ctf_run_sensors_step(scp, &rs, k, tau_of(&p, period_s, k), X, &meas) !=
                CTF_SIM_OK) {
                status = CTF_SIM_EXIT_INTERNAL;
                why = "sensor model failed (non-finite measurement)";
                break;
            }
        }
        fill_state(&m, k, &p, period_s, X, scp != NULL ? &meas : NULL);
        if (o.resume_log != NULL && k == k0)
            m.flags = (int8_t)(m.flags | CTF_STATE_T_FLAG_RESYNC);
        else if (o.resume_log == NULL && k == 0)
            m.flags = (int8_t)(m.flags | CTF_STATE_T_FLAG_START);
        g_io.expect_seq = k;
        g_io.got = 0;
        if (o.speed > 0.0) {
            /* paced: publish at the period's start, integrate at its end with the latest command */
            ctf_lcmio_sleep_until(t0 + (int64_t)(k - k0) * wall_period);
            m.wall_ns = ctf_lcmio_now_ns();
            if (ctf_lcmio_publish_state(lc, CTF_CHAN_STATE, &m) != 0) {
                status = CTF_SIM_EXIT_INTERNAL;
                why = "lcm_publish failed";
                break;
            }
            if (truth_pending) {
                truth_pending = 0;
                if (publish_truth(lt, truth_k, &p, period_s, truth_X, &truth_in) != 0) {
                    status = CTF_SIM_EXIT_INTERNAL;
                    why = "truth message failed (model or LCM)";
                    break;
                }
            }
            static const int never = 0;
            if (ctf_lcmio_wait(lc, t0 + (int64_t)(k - k0 + 1) * wall_period, &never) < 0) {
                status = CTF_SIM_EXIT_INTERNAL;
                why = "LCM receive failed";
                break;
            }
            if (g_io.have_cmd)
                input_from_command(&g_io.cmd, &in);
        } else {
            int attempt = 0;
            for (; attempt <= o.retries && !g_io.got; ++attempt) {
                m.resend = attempt;
                m.wall_ns = ctf_lcmio_now_ns();
                if (ctf_lcmio_publish_state(lc, CTF_CHAN_STATE, &m) != 0)
                    break;
                if (attempt > 0)
                    resends++;
                if (truth_pending) {
                    truth_pending = 0;
                    if (publish_truth(lt, truth_k, &p, period_s, truth_X, &truth_in) != 0) {
                        truth_failed = 1;
                        break;
                    }
                }
                if (ctf_lcmio_wait(lc, m.wall_ns + (int64_t)o.timeout_ms * 1000000LL, &g_io.got) <
                    0)
                    break;
            }
            if (truth_failed) {
                status = CTF_SIM_EXIT_INTERNAL;
                why = "truth message failed (model or LCM)";
                break;
            }
            if (!g_io.got) {
                fprintf(
                    stderr,
                    "ctf-sim: no command for state seq %ld after %d re-sends (timeout %d ms each); "
                    "last command answered seq %ld\n",
                    k, o.retries, o.timeout_ms, k - 1);
                status = CTF_SIM_EXIT_LOST;
                break;
            }
            input_from_command(&g_io.cmd, &in);
        }
        why = ctf_guard_command(&o.guard, &in);
        if (why != NULL) {
            status = CTF_SIM_EXIT_GUARD;
            break;
        }
        truth_pending = !o.no_truth;
        truth_k = k;
        memcpy(truth_X, X, sizeof truth_X);
        truth_in = in;
        ctf_sim_status_t st = ctf_run_period(&p, k, period_s, substeps, &in, X);
        if (st != CTF_SIM_OK) {
            why = st == CTF_SIM_EDOMAIN ? "state left the model's domain" : "non-finite state";
            status = CTF_SIM_EXIT_GUARD;
            ++k;
            break;
        }
        why = ctf_guard_state(&o.guard, &p, X);
        if (why != NULL) {
            status = CTF_SIM_EXIT_GUARD;
            ++k;
            break;
        }
    }
    if (truth_pending && publish_truth(lt, truth_k, &p, period_s, truth_X, &truth_in) != 0 &&
        status == CTF_SIM_EXIT_OK) {
        status = CTF_SIM_EXIT_INTERNAL;
        why = "truth message failed (model or LCM)";
    }
    if (status == CTF_SIM_EXIT_OK || status == CTF_SIM_EXIT_GUARD) {
        finish(lc, &o, k, &p, period_s, X, scp != NULL);
        progress(&o, k, n);
    }
    if (status == CTF_SIM_EXIT_GUARD) {
        fprintf(stderr,
                "ctf-sim: stopped at the divergence guard at step %ld (t = %.6g days): %s\n", k,
                (double)k * period_s / 86400.0, why);
    } else if (status == CTF_SIM_EXIT_INTERNAL) {
        fprintf(stderr, "ctf-sim: stopped at step %ld: %s\n", k,
                why != NULL ? why : "internal error");
    }
    double wall_s = (double)(ctf_lcmio_now_ns() - t0) * 1e-9;
    fprintf(
        stderr,
        "ctf-sim: %ld steps, %.3f s wall, %ld re-sends, %ld commands received, %ld undecodable, "
        "%ld of another run; run id %lld\n",
        k, wall_s, resends, g_io.commands, g_io.bad_decodes, g_io.other_run,
        (long long)g_io.run_id);
    if (lt != lc)
        lcm_destroy(lt);
    lcm_destroy(lc);
    return status;
}
