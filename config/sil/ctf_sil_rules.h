/*
 * ctf_sil_rules.h - the rules of a closed-loop run, defined once (docs/sil.md): the
 * divergence guards of the plant (the SIL plant node, the batch closed loop and the
 * Python reference closed loop all stop on them), the plant's lockstep re-send timing and
 * the flight node's idle timeout. The C programs include this header; the Python harness
 * reads the same #defines from it (ctfsil/codes.py) and a test compares both with what the
 * compiled plant prints (`ctf-sim constants`). Plain numbers only, one per line, so that
 * both can read them.
 */
#ifndef CTF_SIL_RULES_H
#define CTF_SIL_RULES_H

/* Divergence guards: a run stops with exit "guard" when one is crossed. */
#define CTF_SIL_GUARD_LD_MIN_M 1.0      /* separation Ld below this [m] */
#define CTF_SIL_GUARD_LD_MAX_M 1000.0   /* separation Ld above this [m] */
#define CTF_SIL_GUARD_BETA_RAD 1.5      /* |beta| beyond this [rad] (pi/2 - 0.07) */
#define CTF_SIL_GUARD_POS_KM 1e5        /* distance of C from L2 beyond this [km] */
#define CTF_SIL_GUARD_LIMIT_FACTOR 10.0 /* |thrust|, |q| beyond this x the scenario's limit */

/* Lockstep: the plant re-sends a state after this long without its command, so often. */
#define CTF_SIL_PLANT_TIMEOUT_MS 1000
#define CTF_SIL_PLANT_RETRIES 10

/* The flight node exits when no state arrives for this long [s]. */
#define CTF_SIL_FSW_IDLE_TIMEOUT_S 60.0
/* The flight node publishes a health message every this many steps. */
#define CTF_SIL_FSW_HEALTH_EVERY 100

#endif /* CTF_SIL_RULES_H */
