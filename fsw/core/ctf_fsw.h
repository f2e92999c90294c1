/*
 * ctf_fsw.h - the controller step: run the theta-D controller, add the optional
 * feed-forward, convert to physical commands, apply the limits, compute the charges
 * (docs/control.md §4-§7, docs/model.md §3-§4).
 *
 * This is the inside of the flight application (ctf_app.h): only ctf_app_update calls
 * ctf_fsw_init and ctf_fsw_step; applications call ctf_app_update (a gate checks that no
 * product code outside fsw/core calls them). ctf_fsw_t is part of the application struct.
 * After ctf_fsw_init the table inside it is read-only; ctf_fsw_step uses the rest as
 * scratch, so a step's output is a pure function of (table, input).
 *
 * Commands from U (docs/control.md §6):
 *   T_X,Y,Z = m omega^2 l U1..3 [N],  T_alpha = b m omega^2 U4,  T_beta = b m omega^2 U5
 *   [N m],  T_L = b m omega^2 l U6 [N];  q1, q2 from T_L by the charge law with the assumed
 *   Debye length and the measured Ld = eps l.
 * Limits: each thrust axis to +-thrust_N, each torque to +-torque_Nm, each charge
 * magnitude to charge_C (signs kept); coulomb_N is the force the limited charges give.
 *
 * Safe command: zero thrust, torque, charges and Coulomb force, u = 0, FLAG_SAFE; given
 * for any rejected input (also FLAG_INPUT_ERROR) and any internal numeric failure. A
 * step never returns a non-finite command.
 */
#ifndef CTF_FSW_H
#define CTF_FSW_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_dims.h"
#include "ctf_status.h"
#include "ctf_table.h"
#include "ctf_thetad.h"

typedef struct {
    double tau;       /* non-dimensional time since the maneuver start (>= 0) */
    double X[CTF_NX]; /* measured state */
} ctf_fsw_input_t;

typedef struct {
    double u[CTF_NU];     /* U before limits (feedback + feed-forward), non-dimensional */
    double thrust_N[3];   /* after limits, rotating frame [N] */
    double torque_Nm[2];  /* T_alpha, T_beta after limits [N m] */
    double coulomb_cmd_N; /* T_L from U6, before the charge limit [N] */
    double coulomb_N;     /* T_L of the limited charges, assumed Debye length [N] */
    double q_C[2];        /* q1, q2 after limits [C] */
    int32_t flags;        /* CTF_FLAG_* (ctf_status.h) */
    ctf_status_t status;  /* status of the step (also returned) */
} ctf_fsw_output_t;

typedef struct {
    ctf_table_t table; /* read-only after init */
    union {            /* never in use at the same time: the RAM of a flight target is small */
        ctf_table_work_t table; /* scratch of the table validation (init only) */
        ctf_thetad_work_t ctl;  /* scratch of the controller (steps only) */
    } scratch;
    int initialized; /* 1 after a successful ctf_fsw_init */
} ctf_fsw_t;

/* Loads and validates the table (ctf_table_load) into ws. On failure ws is left
 * uninitialised (every step gives the safe command with CTF_E_NOT_INIT). */
ctf_status_t ctf_fsw_init(ctf_fsw_t *ws, const uint8_t *table, size_t len);

/* One control step. Returns the status (also in out->status); out always holds a finite
 * command: the nominal one on CTF_OK, the safe command otherwise. */
ctf_status_t ctf_fsw_step(ctf_fsw_t *ws, const ctf_fsw_input_t *in, ctf_fsw_output_t *out);

/* The safe command: zero U, thrust, torques, Coulomb force and charges; flags | SAFE and
 * the status st (used by the step on an error and by the modes, ctf_app.h). */
void ctf_fsw_safe_command(ctf_fsw_output_t *out, int32_t flags, ctf_status_t st);

/* The command of one feedback U (CTF_NU, non-dimensional) at state X: U + U_ff when the table
 * says, the physical thrust and torques with their limits, the charges from the Coulomb
 * force by the charge law (assumed Debye length, Ld = eps l) with their limit, and the
 * flags of the limits (out->flags is OR-ed, out->status not touched). The second half of
 * ctf_fsw_step, public so that a host-only baseline (the SDRE of fsw/ground) commands the
 * plant exactly as the flight software does. CTF_E_NUMERIC for a non-finite result. */
ctf_status_t ctf_fsw_command(const ctf_table_t *t, const double X[CTF_NX], const double Ufb[CTF_NU],
                             ctf_fsw_output_t *out);

#endif /* CTF_FSW_H */
