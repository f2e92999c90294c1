/*
 * ctf_nav_defaults.h - the defaults of a scenario's `sensors` and `nav` sections, defined
 * once (docs/navigation.md §2, §3.5). The scenario loader (ctf_scenario.c) includes this
 * header; the Python loader (ctfsil.scenario) reads the same #defines from it, and a test
 * compares both with what the compiled plant prints (`ctf-sim constants`). Plain numbers
 * only, one per line, physical units (m, m/s, rad, rad/s, s), so that both can read them.
 */
#ifndef CTF_NAV_DEFAULTS_H
#define CTF_NAV_DEFAULTS_H

/* sensors (docs/navigation.md §1 table, §2) */
#define CTF_NAVDEF_SEED 1                   /* the counter RNG's seed */
#define CTF_NAVDEF_OD_SIGMA_POS_M 100.0     /* OD product, per position axis */
#define CTF_NAVDEF_OD_SIGMA_VEL_MPS 0.001   /* OD product, per velocity axis */
#define CTF_NAVDEF_OD_INTERVAL_S 86400.0    /* one product a day */
#define CTF_NAVDEF_OD_LATENCY_S 14400.0     /* delivered 4 h after its epoch */
#define CTF_NAVDEF_RANGE_SIGMA_M 0.01       /* RF inter-satellite ranging */
#define CTF_NAVDEF_RANGE_INTERVAL_PERIODS 1 /* every control period */
#define CTF_NAVDEF_RANGE_LATENCY_S 0.0
#define CTF_NAVDEF_ANGLES_SIGMA_RAD 3e-5     /* relative camera + star tracker */
#define CTF_NAVDEF_ANGLES_INTERVAL_PERIODS 1 /* every control period */
#define CTF_NAVDEF_ANGLES_LATENCY_S 0.0
#define CTF_NAVDEF_BIAS 0.0    /* every group, every component */
#define CTF_NAVDEF_DROPOUT 0.0 /* every group */

/* nav: the filter's tuning (docs/navigation.md §3.5) */
#define CTF_NAVDEF_P0_POS_M 1000.0        /* x y z */
#define CTF_NAVDEF_P0_ANGLE_RAD 1e-3      /* alpha beta */
#define CTF_NAVDEF_P0_EPS_M 0.01          /* eps (as a length) */
#define CTF_NAVDEF_P0_VEL_MPS 1e-3        /* x' y' z' */
#define CTF_NAVDEF_P0_ANGLE_RATE_RPS 1e-6 /* alpha' beta' */
#define CTF_NAVDEF_P0_EPS_RATE_MPS 1e-3   /* eps' (as a velocity) */
/* Gauss-Markov time constant 2 / (ws^2 T_od), ws = omega - omega_B the Sun line's rate in the
 * rotating frame (docs/model.md §5), T_od the OD interval: the walk's spread over one OD
 * interval equals the smooth turn of an SRP bias of size sigma_a (docs/navigation.md §3.5) */
#define CTF_NAVDEF_TAU_A_S 3.816e6
#define CTF_NAVDEF_SIGMA_A_POS_MPS2 7.6e-8   /* SRP on C, per axis */
#define CTF_NAVDEF_SIGMA_A_ANGLE_RPS2 1.2e-9 /* SRP on alpha, beta */
#define CTF_NAVDEF_SIGMA_A_EPS_MPS2 4e-8     /* SRP on the separation */
#define CTF_NAVDEF_Q_POS 1e-14               /* white acceleration density x y z [m^2/s^3] */
#define CTF_NAVDEF_Q_ANGLE 1e-22             /* alpha beta [rad^2/s^3] */
#define CTF_NAVDEF_Q_EPS 1e-15               /* eps [m^2/s^3] */
#define CTF_NAVDEF_BIAS_SIGMA 0.0            /* the filter's assumed bias sigma, every component */
#define CTF_NAVDEF_GATE_OD 22.458            /* chi-square(6) 99.9 % point */
#define CTF_NAVDEF_GATE_RANGE 10.828         /* chi-square(1) 99.9 % point */
#define CTF_NAVDEF_GATE_ANGLES 13.816        /* chi-square(2) 99.9 % point */
#define CTF_NAVDEF_REJECT_HOLD 30            /* consecutive rejections -> HOLD */
#define CTF_NAVDEF_REJECT_SAFE 360           /* consecutive rejections -> SAFE */
#define CTF_NAVDEF_REJECT_MAX 1000000        /* bound of reject_hold and reject_safe */

#endif /* CTF_NAV_DEFAULTS_H */
