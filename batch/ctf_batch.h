/*
 * ctf_batch.h - the batch closed loop: plant and flight software linked in one process,
 * no LCM (docs/performance.md, docs/sil.md). `ctf-batch run` (ctf_batch_main.c) is a thin
 * command line around it; a campaign runner may call the library directly.
 *
 * The same library code as the SIL nodes: the scenario loader (config/ctf_scenario.c, with
 * overrides), the plant (sim/ctf_plant.c) and its guards and period integration
 * (sim/run/ctf_run.c, shared with `ctf-sim run`), the ground tool's table builder
 * (fsw/ground/ctf_gen.c) or a table file, and the flight application through its one
 * entry point (ctf_app_init / ctf_app_update: input checks, modes, controller, residual
 * check, limits, charges, health), as the LCM node flies it. Step k: state X_k at
 * t_k = k period_s, tau_k = t_k omega, sequence number k; the flight software's command for
 * it; the command guard; RK4 over the period with the command held; the state guard. This
 * is the lockstep SIL loop without the messages, so a batch run reproduces a lockstep run's
 * states, commands and modes bit for bit.
 *
 * --inject-state K:NAME=VALUE replaces one entry of the state the flight software is given
 * at step K (the plant's truth is unchanged), e.g. 40:eps=nan or 40:beta=1.6: a fault
 * that drives the flight software's modes.
 *
 * The design "sdre" (a host-only baseline, fsw/ground/ctf_sdre.h) is not flight software:
 * its Riccati step replaces the flight application, with no modes (mode SAFE only when the
 * baseline gives the safe command).
 *
 * History file (--history), little-endian throughout:
 *   offset size  field
 *   0      8     magic "CTFHIST1"
 *   8      4     uint32 format version (CTF_BATCH_HIST_VERSION = 2)
 *   12     4     uint32 header size in bytes (CTF_BATCH_HIST_HEADER = 64)
 *   16     4     uint32 float64 fields per record (CTF_BATCH_HIST_FIELDS = 25)
 *   20     4     uint32 every: a record every N-th control step
 *   24     8     uint64 number of records (written at the end of the run)
 *   32     8     float64 control period [s]
 *   40     8     float64 omega [rad/s]
 *   48     8     float64 l [m]
 *   56     8     reserved, 0
 *   64     ...   records of 25 float64 each, for steps k = 0, N, 2N, ... that were run:
 *                tau, t_s, X[12] (the true state at the step's start), U[6] = thrust_N[3],
 *                torque_Nm[2], coulomb_N (the physical commands held over the step; the
 *                Coulomb force the plant applies at the step's start, true Debye length),
 *                q1, q2 [C], mode (CTF_MODE_*), flags (CTF_FLAG_*), reason (a ctf_status_t,
 *                0 in NOMINAL) (fsw/core/ctf_status.h, lcm_types/command_t.lcm).
 *
 * Navigation history file (--nav-history, a scenario with `sensors`), little-endian, the
 * same header layout with magic "CTFNAVH1", version CTF_BATCH_NAVH_VERSION = 1 and
 * CTF_BATCH_NAVH_FIELDS = 214 float64 per record; a record for every step k = 0, N, 2N, ...
 * at which the filter ran (docs/navigation.md §3.6, the filter's output after the updates):
 *                tau, xhat[18], the scaled covariance P of xhat (upper triangle of 18 x 18,
 *                row-major: 171; P_phys = D P D with D = the table's nav.p0_sigma),
 *                status[3] (0 none, 1 accepted, 2 rejected, 3 unmatched; OD, range,
 *                angles), nis[3], innov[9] and innov_sigma[9] (OD 6, range, angles 2; model
 *                units). The true state of the same step is the --history record.
 */
#ifndef CTF_BATCH_H
#define CTF_BATCH_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "ctf_app.h"
#include "ctf_ground.h"
#include "ctf_run.h"
#include "ctf_scenario.h"
#include "ctf_sdre.h"
#include "ctf_sim.h"

#define CTF_BATCH_MAX_SETS 64
#define CTF_BATCH_MAX_INJECT 16
#define CTF_BATCH_ERRLEN 768
#define CTF_BATCH_HIST_VERSION 2u
#define CTF_BATCH_HIST_HEADER 64u
#define CTF_BATCH_HIST_FIELDS 25u
#define CTF_BATCH_NAVH_VERSION 1u
#define CTF_BATCH_NAVH_FIELDS 214u /* 1 + 18 + 171 + 3 + 3 + 9 + 9 */

/* Exit statuses (the same meaning as `ctf-sim run`'s). */
#define CTF_BATCH_EXIT_OK 0       /* the scenario's end (or --steps) was reached */
#define CTF_BATCH_EXIT_USAGE 2    /* bad arguments, scenario or table */
#define CTF_BATCH_EXIT_GUARD 4    /* stopped at a divergence guard */
#define CTF_BATCH_EXIT_INTERNAL 5 /* ground tool, model or I/O failure */

typedef struct {
    const char *scenario;                 /* required */
    const char *table;                    /* NULL: built in process by ctf_gen_build */
    const char *sets[CTF_BATCH_MAX_SETS]; /* "key.path=value" scenario overrides */
    int nsets;
    const char *history;      /* NULL: none */
    const char *nav_history;  /* NULL: none (--nav-history) */
    long every;               /* history decimation, >= 1 */
    const char *metrics_json; /* NULL: none */
    long steps;               /* 0: the scenario's */
    ctf_guard_t guard;        /* <= 0 entries: the defaults (ctf_guard_defaults) */
    struct {
        long step; /* control step k */
        int index; /* state entry, 0..CTF_SIM_NX-1 */
        double value;
    } inject[CTF_BATCH_MAX_INJECT]; /* --inject-state */
    int ninject;
} ctf_batch_opts_t;

/* Everything a run uses, in one struct the application allocates once (statically):
 * the library itself keeps no state between calls. */
typedef struct {
    ctf_scenario_t scn;
    ctf_scenario_t scn_gen; /* the scenario the table is built from */
    ctf_table_t table;      /* the in-process table (the SDRE baseline reads it) */
    ctf_gen_report_t gen_report;
    uint8_t table_buf[CTF_TABLE_BYTES + 1];
    ctf_app_t app;        /* the flight application */
    ctf_sdre_work_t sdre; /* design sdre: the baseline's work */
    int sdre_on;
} ctf_batch_t;

typedef struct {
    int exit_status;               /* CTF_BATCH_EXIT_* */
    const char *exit;              /* "ok", "guard", "usage", "internal" */
    char reason[CTF_BATCH_ERRLEN]; /* guard reason or error message ("" when ok) */
    long steps;                    /* control steps run (commands applied) */
    long steps_requested;
    double wall_s;  /* wall time of the loop (table build and load excluded) */
    double setup_s; /* scenario, table build/load, fsw init */
    double steps_per_s;
    double t_s, tau;      /* time of the final state */
    double X[CTF_SIM_NX]; /* final state */
    /* metrics over the steps run */
    double max_thrust_N, max_torque_Nm, max_charge_C;
    double impulse_Ns; /* sum over steps of |thrust|_1 * period [N s] */
    double final_pos_err_m, final_ld_err_m, final_alpha, final_beta;
    long limited_steps, safe_steps, hold_steps;
    long mode_transitions; /* the flight application's mode changes */
    int final_mode;        /* CTF_MODE_* of the last step */
    int final_reason;      /* its reason (ctf_status_t) */
} ctf_batch_result_t;

/* Parses the options after "run" (argv[0] is the first option). 0, or -1 with a message. */
int ctf_batch_parse(int argc, char **argv, ctf_batch_opts_t *o, char *err, size_t errlen);

/* One run with the work struct b; fills r (always) and returns r->exit_status. */
int ctf_batch_run(ctf_batch_t *b, const ctf_batch_opts_t *o, ctf_batch_result_t *r);

/* The one-line JSON summary (and the metrics object of --metrics-json). */
void ctf_batch_print_summary(FILE *f, const ctf_batch_result_t *r);
void ctf_batch_print_metrics(FILE *f, const ctf_batch_opts_t *o, const ctf_batch_result_t *r);

#endif /* CTF_BATCH_H */
