/*
 * ctf_status.h - the codes of the flight software, defined once: status codes (which are
 * also the reasons of a mode), the modes and the command flags.
 *
 * Every core function returns a ctf_status_t; the caller checks it. The plant (sim/) has
 * its own ctf_sim_status_t: the two are never mixed (docs/sil.md: no shared code).
 * 0 is success; the numeric values are part of the command and health messages
 * (command_t.status, command_t.reason, health_t.last_error) and of the ground tool's
 * messages, so they are fixed: append new codes at the end. The modes and flags are the
 * MODE_* and FLAG_* constants of lcm_types/command_t.lcm; fsw/app/ctf_fsw_codes.c ties the
 * two with static assertions, and `ctf-fsw constants` prints all of them for the harness.
 */
#ifndef CTF_STATUS_H
#define CTF_STATUS_H

typedef enum {
    CTF_OK = 0,
    CTF_E_ARG = 1,             /* NULL pointer or invalid argument (programming error) */
    CTF_E_NOT_INIT = 2,        /* step before a successful init */
    CTF_E_INPUT_NONFINITE = 3, /* the state or tau contains NaN or Inf */
    CTF_E_INPUT_DOMAIN = 4,    /* state outside the design model's domain: eps <= 0,
                                  |cos beta| < margin, |x| < margin, r1 < margin, tau < 0 */
    CTF_E_NUMERIC = 5,         /* internal numeric failure: non-finite intermediate or
                                  result, singular Sylvester block */
    CTF_E_TABLE_SIZE = 6,      /* buffer too short, or size field != buffer length */
    CTF_E_TABLE_MAGIC = 7,     /* not a parameter table */
    CTF_E_TABLE_VERSION = 8,   /* unknown format version */
    CTF_E_TABLE_CRC = 9,       /* CRC-32 mismatch */
    CTF_E_TABLE_DIMS = 10,     /* nx, nu, nv differ from the compiled sizes */
    CTF_E_TABLE_VALUE = 11,    /* non-finite, non-positive or inconsistent constant */
    CTF_E_TABLE_SYMMETRY = 12, /* T0 or G0 not symmetric within tolerance */
    CTF_E_TABLE_SCHUR = 13,    /* Z not orthogonal, S not quasi-triangular or not stable,
                                  or Z S Z^T != Acl */
    CTF_E_TABLE_MODEL = 14,    /* A0 != F(X0), Bm0 != Bm(X0), G0, Acl or the Riccati
                                  residual of T0 inconsistent */
    CTF_E_UNSUPPORTED = 15,    /* design or SDC variant the flight core does not fly */
    CTF_E_INPUT_STALE = 16,    /* no new valid state this step: last command held (HOLD) */
    CTF_E_INPUT_TIMEOUT = 17,  /* no new valid state for more than hold_steps (SAFE) */
    CTF_E_INPUT_SEQUENCE = 18, /* state sequence number not newer than the last accepted */
    CTF_E_INPUT_TIME = 19,     /* state time not increasing with its sequence number */
    CTF_E_INPUT_CORRUPT = 20,  /* message failed the integrity check (size, CRC, decode) */
    CTF_E_RESIDUAL = 21,       /* Lyapunov residual of T1 or T2 above its tolerance */
    CTF_E_NAV_REJECT = 22,     /* a sensor group's updates rejected reject_hold times in a
                                  row: last command held (HOLD, docs/navigation.md §3.4) */
    CTF_E_NAV_LOST = 23,       /* rejected reject_safe times in a row (SAFE) */
    CTF_E_NAV_CONFIG = 24      /* a measured state with a table without the filter, or a
                                  perfect state with a table that flies it (SAFE) */
} ctf_status_t;

#define CTF_STATUS_COUNT 25

/* Modes (command_t.MODE_*, docs/robustness.md; transitions: ctf_app.h). */
#define CTF_MODE_NOMINAL 0
#define CTF_MODE_HOLD 1
#define CTF_MODE_SAFE 2
#define CTF_MODE_COUNT 3

/* Command flags (command_t.FLAG_*): bits of ctf_fsw_output_t.flags. */
#define CTF_FLAG_LIMIT_THRUST 1 /* a thrust component was limited */
#define CTF_FLAG_LIMIT_TORQUE 2 /* a libration torque was limited */
#define CTF_FLAG_LIMIT_CHARGE 4 /* a charge was limited */
#define CTF_FLAG_STALE_INPUT 8  /* no new valid state: the last command held, or SAFE */
#define CTF_FLAG_SAFE 16        /* safe command (zero thrust, torque and charge) */
#define CTF_FLAG_INPUT_ERROR 32 /* the state failed validation */
#define CTF_FLAG_LIMITS (CTF_FLAG_LIMIT_THRUST | CTF_FLAG_LIMIT_TORQUE | CTF_FLAG_LIMIT_CHARGE)

/* A short constant English description of s (never NULL; "unknown status" if out of
 * range). No I/O: the caller prints it. */
const char *ctf_status_str(ctf_status_t s);

/* The enumerator's name without the CTF_ prefix ("OK", "E_ARG", ...; "UNKNOWN" if out of
 * range): the key the harness uses for a reason. */
const char *ctf_status_name(ctf_status_t s);

#endif /* CTF_STATUS_H */
