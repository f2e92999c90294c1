/*
 * ctf_app.h - the flight application: the one entry point of the flight software
 * (docs/robustness.md, docs/sil.md). Every place that flies the flight software calls
 * ctf_app_update and nothing else of the core: the LCM node (`ctf-fsw run`), `ctf-fsw eval`,
 * the batch closed loop (`ctf-batch`) and the Cortex-M7 target. One application struct
 * ctf_app_t holds all of its mutable state (in the manner of a cFS app's app-data struct):
 * the validated parameter table, the controller's scratch, the mode logic and the one set
 * of health counters. The application allocates exactly one, statically.
 *
 * One update, in this order:
 *   1. no new state this step (has_state = 0)           -> HOLD or SAFE (below)
 *   2. checks of the new state (first failure wins):
 *        sequence  seq > the last accepted seq           else CTF_E_INPUT_SEQUENCE
 *        time      tau > the last accepted tau           else CTF_E_INPUT_TIME
 *        finite    tau and every X entry finite (perfect state), or tau and the epoch
 *                  and values of every group whose valid bit is set (measured = 1)
 *                                                        else CTF_E_INPUT_NONFINITE
 *        setting   measured = 1 exactly when the table flies the filter
 *                                                        else CTF_E_NAV_CONFIG
 *        range     tau >= 0, and (perfect state) eps > eps_min, |beta| < beta_max,
 *                  |x| >= x_min                          else CTF_E_INPUT_DOMAIN
 *   2a. measured = 1: the navigation filter (ctf_nav_step, docs/navigation.md §3): the
 *      prediction from the previous accepted state with the command output last (whatever
 *      the mode), the clone, the updates; its estimate X = xhat[0..11] replaces the state
 *      and passes the range check above (else CTF_E_INPUT_DOMAIN). Persistent rejection
 *      (a group's consecutive rejections >= reject_hold): CTF_E_NAV_REJECT; >= reject_safe:
 *      CTF_E_NAV_LOST; a numeric failure of the filter: CTF_E_NUMERIC.
 *   3. the controller and the command (ctf_fsw_step: theta-D law, feed-forward, limits,
 *      charges; docs/control.md §4-§7) and the Lyapunov residual check of its two online
 *      solves (ctf_app_residual_check; paper Appendix B, Eqs. B.9-B.12): a failure there is
 *      an internal numeric failure (CTF_E_NUMERIC, CTF_E_RESIDUAL).
 *
 * Transitions (mode, reason = the ctf_status_t that caused it):
 *   a state failing sequence or time   counts as no new state (it is not used)
 *   no new valid state                 HOLD (last valid command, FLAG_STALE_INPUT) for at
 *                                      most hold_steps consecutive steps; then SAFE with
 *                                      CTF_E_INPUT_TIMEOUT (also SAFE at once if there is
 *                                      no valid command to hold yet)
 *   non-finite / out-of-range state    SAFE at once (FLAG_INPUT_ERROR)
 *   measured state, filter not in the  SAFE at once, CTF_E_NAV_CONFIG (FLAG_INPUT_ERROR)
 *   table (or the reverse)
 *   filter: persistent rejection       HOLD (last valid command, reason CTF_E_NAV_REJECT;
 *                                      SAFE if there is none) while the run lasts; the
 *                                      filter keeps running; NOMINAL once an update of the
 *                                      group is accepted
 *   filter: rejection too long         SAFE, CTF_E_NAV_LOST (recovery as below)
 *   numeric or residual failure        SAFE at once
 *   no valid table (init failed)       SAFE, CTF_E_NOT_INIT, on every update
 *   valid state, mode NOMINAL or HOLD  NOMINAL
 *   valid state, mode SAFE             SAFE (safe command) until recover_steps consecutive
 *                                      valid steps, then NOMINAL on that step
 * The safe command (ctf_fsw_safe_command): zero thrust, torque and charges, FLAG_SAFE.
 *
 * Pure: the outcome is a function of (config, table, app state, input); no statics, no heap,
 * no I/O. The codes (modes, flags, reasons) are ctf_status.h's.
 */
#ifndef CTF_APP_H
#define CTF_APP_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_fsw.h"
#include "ctf_meas.h"
#include "ctf_nav.h"
#include "ctf_status.h"

#define CTF_APP_HOLD_STEPS_DEFAULT 5u
#define CTF_APP_RECOVER_STEPS_DEFAULT 10u
#define CTF_APP_STEPS_MAX 1000000u   /* bound of hold_steps and recover_steps */
#define CTF_APP_BETA_MAX_DEFAULT 1.5 /* rad: pi/2 - 0.07 (the plant's guard is 1.5 too) */
#define CTF_APP_EPS_MIN_DEFAULT 0.0  /* eps > 0 */
#define CTF_APP_X_MIN_DEFAULT 1e-9   /* as CTF_SDC_X_MIN */
#define CTF_APP_TOL_RESIDUAL 1e-8    /* Lyapunov probe residual, relative */

typedef struct {
    uint32_t hold_steps;    /* HOLD at most this many consecutive steps, 0..STEPS_MAX */
    uint32_t recover_steps; /* valid steps needed to leave SAFE, 1..STEPS_MAX */
    double beta_max;        /* |beta| < beta_max, 0 < beta_max < pi/2 */
    double eps_min;         /* eps > eps_min >= 0 */
    double x_min;           /* |x| >= x_min >= 0 */
} ctf_app_config_t;

/* One step's input: has_state = 0 when no new state arrived since the last step; resync = 1
 * when the sender restarted: the sequence and time history is forgotten and the state is
 * accepted whatever its seq and tau (the mode and counters stay). */
typedef struct {
    int has_state;
    int resync;
    int64_t seq;
    double tau;       /* non-dimensional time since the maneuver start */
    double X[CTF_NX]; /* the perfect state (measured = 0; docs/model.md §3, paper Eq. 33) */
    int measured;     /* 1: X is not given; meas carries the sensors' measurements, which
                         the navigation filter turns into the state (docs/navigation.md) */
    ctf_meas_t meas;  /* measured = 1 only */
} ctf_app_input_t;

typedef struct {
    ctf_fsw_output_t cmd;        /* the command (always finite); cmd.status = the step's status */
    int32_t mode;                /* CTF_MODE_* after this step */
    ctf_status_t reason;         /* why mode != NOMINAL (CTF_OK in NOMINAL) */
    int has_nav;                 /* 1: the filter ran this step (a measured state accepted) */
    const ctf_nav_output_t *nav; /* its output (nav_t, docs/navigation.md §3.6), inside the
                                    application struct, valid until the next update; NULL
                                    when has_nav = 0 */
} ctf_app_output_t;

/* The one set of health counters of the flight software (health_t carries them). */
typedef struct {
    uint64_t steps;             /* updates run, one command each */
    uint64_t limited;           /* nominal commands with a thrust, torque or charge limit hit */
    uint64_t rejected_sequence; /* states with a seq not newer than the last accepted */
    uint64_t rejected_time;     /* states whose time did not increase */
    uint64_t rejected_state;    /* non-finite or out of range (-> SAFE) */
    uint64_t numeric_errors;    /* controller or residual failures */
    uint64_t hold_steps;        /* steps in HOLD */
    uint64_t safe_steps;        /* steps in SAFE */
    uint64_t transitions;       /* mode changes */
    ctf_status_t last_error;    /* the last non-OK status of an update (CTF_OK: none yet) */
    uint64_t nav_accepted[CTF_MEAS_NGROUPS]; /* filter updates applied, per sensor group */
    uint64_t nav_rejected[CTF_MEAS_NGROUPS]; /* rejected by the gate, per group */
    uint64_t nav_unmatched_od;               /* OD products without a clone at their epoch */
    uint64_t nav_resets; /* filter re-initialisations (a gap, a numeric failure) */
} ctf_app_health_t;

typedef struct {
    ctf_app_config_t cfg;
    ctf_fsw_t fsw;       /* the table (read-only after init) and the controller scratch */
    int32_t mode;        /* CTF_MODE_* */
    ctf_status_t reason; /* why the mode is not NOMINAL (CTF_OK when it is) */
    int have_last;       /* a state was accepted */
    int64_t last_seq;    /* of the last accepted state */
    double last_tau;
    uint32_t missed; /* consecutive steps without a new valid state */
    uint32_t good;   /* consecutive valid steps */
    int have_cmd;    /* last_cmd holds a valid nominal command */
    ctf_fsw_output_t last_cmd;
    ctf_app_health_t health;
    int nav_enabled;          /* the table flies the filter (table.nav.enabled) */
    ctf_nav_config_t navcfg;  /* built from the table at init */
    ctf_nav_filter_t nav;     /* the filter's state and scratch */
    ctf_nav_output_t nav_out; /* the filter's output of the last update that ran it */
    ctf_nav_cmd_t nav_cmd;    /* the command output last (whatever the mode): the filter's
                                prediction holds it */
} ctf_app_t;

/* The default configuration. */
ctf_status_t ctf_app_config_default(ctf_app_config_t *cfg);

/* Checks cfg (CTF_E_ARG on a bad one, app untouched), loads and validates the table
 * (ctf_table_load) and resets the modes and counters. On a table failure the app is still
 * usable: every update gives the safe command with CTF_E_NOT_INIT, and the table's status
 * is returned (and kept in health.last_error). */
ctf_status_t ctf_app_init(ctf_app_t *app, const ctf_app_config_t *cfg, const uint8_t *table,
                          size_t len);

/* Back to the state right after init (mode NOMINAL, no history, counters zero); the table
 * is kept. For evaluating independent states one by one (`ctf-fsw eval --independent`). */
ctf_status_t ctf_app_reset(ctf_app_t *app);

/* The checks of a new state against the app's history and configuration (step 2 above);
 * CTF_OK if it would be accepted. Does not change app. (in->resync is acted on by
 * ctf_app_update, which forgets the history before the checks.) */
ctf_status_t ctf_app_check(const ctf_app_t *app, const ctf_app_input_t *in);

/* The residual check of the controller step just run (theta-D design): the step measures
 * the residual of each of its two solves S^T Yi + Yi S = Ci (Schur coordinates of the scaled
 * closed loop) along a fixed probe vector v, ||(S^T Yi + Yi S - Ci) v|| against the size of
 * its terms (ctf_thetad_probe_residual, ctf_thetad_work_t lyap_res), and this compares them
 * with CTF_APP_TOL_RESIDUAL (docs/control.md §4; paper Eqs. B.9-B.12). CTF_OK,
 * CTF_E_RESIDUAL, or CTF_E_NUMERIC for a non-finite residual. */
ctf_status_t ctf_app_residual_check(const ctf_app_t *app);

/* One control step: checks, controller, residual check, mode transition, counters. out
 * always holds a finite command; returns the step's status (CTF_OK in NOMINAL, else the
 * reason). CTF_E_ARG (and the safe command when out is given) for NULL arguments. */
ctf_status_t ctf_app_update(ctf_app_t *app, const ctf_app_input_t *in, ctf_app_output_t *out);

#endif /* CTF_APP_H */
