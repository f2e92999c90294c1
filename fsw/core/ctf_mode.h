/*
 * ctf_mode.h - flight-software modes NOMINAL / HOLD / SAFE and the per-state checks
 * (docs/robustness.md). A layer around ctf_fsw_step: the application calls ctf_mode_step
 * once per control step, with the new state if one arrived, or without one.
 *
 * Checks of each new state, in this order (first failure wins):
 *   sequence  seq > the last accepted seq                 else CTF_E_INPUT_SEQUENCE
 *   time      tau > the last accepted tau (monotonic)     else CTF_E_INPUT_TIME
 *   finite    tau and every X entry finite                else CTF_E_INPUT_NONFINITE
 *   range     tau >= 0, eps > eps_min, |beta| < beta_max, |x| >= x_min
 *                                                         else CTF_E_INPUT_DOMAIN
 * then the controller step (ctf_fsw_step: its own domain checks, non-finite T1, T2, U) and
 * the Lyapunov residual check of T1 and T2 (ctf_mode_residual):  a failure there is an
 * internal numeric failure (CTF_E_NUMERIC, CTF_E_RESIDUAL).
 *
 * Transitions (mode, reason = the ctf_status_t that caused it):
 *   a state failing sequence or time   counts as no new state (it is not used)
 *   no new valid state                 HOLD (last valid command, FLAG_STALE_INPUT) for at
 *                                      most hold_steps consecutive steps; then SAFE with
 *                                      CTF_E_INPUT_TIMEOUT (also SAFE at once if there is
 *                                      no valid command to hold yet)
 *   non-finite / out-of-range state    SAFE at once (FLAG_INPUT_ERROR)
 *   numeric or residual failure        SAFE at once
 *   valid state, mode NOMINAL or HOLD  NOMINAL
 *   valid state, mode SAFE             SAFE (safe command) until recover_steps consecutive
 *                                      valid steps, then NOMINAL on that step
 * The safe command is ctf_fsw.h's: zero thrust, torque and charges, FLAG_SAFE.
 *
 * Pure: the outcome is a function of (config, workspace, input); no statics, no heap.
 */
#ifndef CTF_MODE_H
#define CTF_MODE_H

#include <stdint.h>

#include "ctf_fsw.h"
#include "ctf_status.h"

#define CTF_MODE_NOMINAL 0 /* command_t.MODE_* */
#define CTF_MODE_HOLD 1
#define CTF_MODE_SAFE 2

#define CTF_MODE_HOLD_STEPS_DEFAULT 5u
#define CTF_MODE_RECOVER_STEPS_DEFAULT 10u
#define CTF_MODE_STEPS_MAX 1000000u  /* bound of hold_steps and recover_steps */
#define CTF_MODE_BETA_MAX_DEFAULT 1.5 /* rad: pi/2 - 0.07 (the plant's guard is 1.5 too) */
#define CTF_MODE_EPS_MIN_DEFAULT 0.0  /* eps > 0 */
#define CTF_MODE_X_MIN_DEFAULT 1e-9   /* as CTF_SDC_X_MIN */
#define CTF_MODE_TOL_RESIDUAL 1e-8    /* Lyapunov residual, relative (ctf_mode_residual) */

typedef struct {
    uint32_t hold_steps;    /* HOLD at most this many consecutive steps, 0..STEPS_MAX */
    uint32_t recover_steps; /* valid steps needed to leave SAFE, 1..STEPS_MAX */
    double beta_max;        /* |beta| < beta_max, 0 < beta_max < pi/2 */
    double eps_min;         /* eps > eps_min >= 0 */
    double x_min;           /* |x| >= x_min >= 0 */
} ctf_mode_config_t;

/* One step's input: has_state = 0 when no new state arrived since the last step. */
typedef struct {
    int has_state;
    int64_t seq;
    double tau;
    double X[CTF_NX];
} ctf_mode_input_t;

typedef struct {
    ctf_mode_config_t cfg;
    int mode;               /* CTF_MODE_* */
    ctf_status_t reason;    /* why the mode is not NOMINAL (CTF_OK when it is) */
    int have_last;          /* a state was accepted */
    int64_t last_seq;       /* of the last accepted state */
    double last_tau;
    uint32_t missed;        /* consecutive steps without a new valid state */
    uint32_t good;          /* consecutive valid steps */
    int have_cmd;           /* last_cmd holds a valid nominal command */
    ctf_fsw_output_t last_cmd;
    /* counters (health) */
    uint64_t steps;
    uint64_t rejected_sequence;
    uint64_t rejected_time;
    uint64_t rejected_state;  /* non-finite or out of range */
    uint64_t numeric_errors;  /* controller or residual failures */
    uint64_t hold_steps;      /* steps in HOLD */
    uint64_t safe_steps;      /* steps in SAFE */
    uint64_t transitions;     /* mode changes */
} ctf_mode_t;

/* The default configuration. */
ctf_status_t ctf_mode_config_default(ctf_mode_config_t *cfg);

/* Checks cfg, resets m (mode NOMINAL, no history, counters zero). CTF_E_ARG on a bad cfg. */
ctf_status_t ctf_mode_init(ctf_mode_t *m, const ctf_mode_config_t *cfg);

/* Forgets the sequence and time history (the sender restarted: the next state is accepted
 * whatever its seq); the mode and counters stay. */
ctf_status_t ctf_mode_resync(ctf_mode_t *m);

/* The checks of a new state against m's history and cfg (see the header comment); CTF_OK
 * if it would be accepted. Does not change m. */
ctf_status_t ctf_mode_check(const ctf_mode_t *m, const ctf_mode_input_t *in);

/* The Lyapunov residual check of the controller step just run in fsw (theta-D design): the
 * step measures the residual of each of its two solves S^T Yi + Yi S = Ci (Schur coordinates
 * of the scaled closed loop) along a fixed probe vector v,
 * ||(S^T Yi + Yi S - Ci) v|| against the size of its terms (ctf_thetad_probe_residual,
 * ctf_thetad_work_t
 * lyap_res, O(n^2) each), and this compares them with CTF_MODE_TOL_RESIDUAL (CONTROL.md
 * Sec. 4; paper Appendix B, Eqs. B.9-B.12). CTF_OK, CTF_E_RESIDUAL, or CTF_E_NUMERIC for a
 * non-finite residual. m is not used beyond the check of its pointer. */
ctf_status_t ctf_mode_residual(ctf_mode_t *m, const ctf_fsw_t *fsw);

/* One control step: checks, controller, mode transition. out always holds a finite
 * command; returns the step's status (CTF_OK in NOMINAL, else the reason). */
ctf_status_t ctf_mode_step(ctf_mode_t *m, ctf_fsw_t *fsw, const ctf_mode_input_t *in,
                           ctf_fsw_output_t *out);

#endif /* CTF_MODE_H */
