/*
 * ctf_nav.h - the flight navigation filter: an extended Kalman filter that turns the
 * sensors' measurements (ctf_meas.h) into the state estimate the controller and the charge
 * law use (docs/navigation.md §3, the contract this module implements exactly).
 *
 * Filter state xi = [X (12); a (6)] (CTF_NAV_NXI = 18): the model state of docs/model.md §1
 * and empirical accelerations a, first-order Gauss-Markov processes added to the rows
 * x'' .. eps'' of the design model (docs/navigation.md §3.1). For applying an OD product at
 * its epoch the state carries a clone c (6) of [x y z x' y' z'] (stochastic cloning): the
 * full state is [xi; c], CTF_NAV_N = 24. The covariance is kept scaled,
 * P = D^-1 P_phys D^-1, D = diag(p0_sigma (18), p0_sigma of the cloned components (6)).
 *
 * One step (ctf_nav_step), at an accepted measured state of time tau:
 *   1. first step: xi = [X0; 0], P = I, no clone (§3.2); else the prediction from the
 *      previous step's tau in n_s = ceil(Delta / T - 1e-9) substeps (at least 1) of one RK4
 *      step of the mean and Phi_s = I + J_s h + (J_s h)^2 / 2 of the exact Jacobian
 *      (ctf_nav_jacobian), P = Phi_s P Phi_s^T + Qd_s (§3.3); n_s > CTF_NAV_SUBSTEPS_MAX
 *      re-initialises (counted in resets);
 *   2. the clone at an OD epoch (|tau - j T_od| <= T/2);
 *   3. the updates in the order OD, range, angles, each if its valid bit is set: gate on
 *      the NIS, Joseph form, P symmetrised; the persistent-rejection counters (§3.4).
 * The command held over the prediction is the one the flight software output last
 * (ctf_nav_cmd_t: thrust and torques held, the charges held so that the Coulomb force
 * follows eps inside the period with the assumed Debye length, docs/model.md §4).
 *
 * Static, fixed size: no heap, no recursion, every loop bounded by the sizes below. Pure:
 * the outcome is a function of (config, filter struct, inputs); no I/O.
 */
#ifndef CTF_NAV_H
#define CTF_NAV_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_charge.h"
#include "ctf_dims.h"
#include "ctf_meas.h"
#include "ctf_sdc.h"
#include "ctf_status.h"

#define CTF_NAV_NXI 18 /* xi = [X (12); a (6)] */
#define CTF_NAV_NA 6   /* empirical accelerations, one per axis */
#define CTF_NAV_NC 6   /* clone of x y z x' y' z' */
#define CTF_NAV_N 24   /* [xi; c] */
#define CTF_NAV_IA 12  /* index of a_0 in xi */
#define CTF_NAV_IC 18  /* index of c_0 in [xi; c] */
#define CTF_NAV_NP 171 /* upper triangle of the 18 x 18 block of P */
#define CTF_NAV_SUBSTEPS_MAX 64u
#define CTF_NAV_REJECT_MAX 1000000.0 /* bound of reject_hold and reject_safe */

/* Per-group status of one step (nav_t.status, docs/navigation.md §3.6). */
#define CTF_NAV_GROUP_NONE 0     /* no valid measurement of the group this step */
#define CTF_NAV_GROUP_ACCEPTED 1 /* updated */
#define CTF_NAV_GROUP_REJECTED 2 /* NIS above the gate: not applied, counted */
#define CTF_NAV_GROUP_UNMATCHED                                                                    \
    3 /* OD without a clone at its epoch, or an epoch outside
                                     [tau - latency_max - T/2, tau + T/2]: dropped */

/* The filter's constants in the parameter table (ctf_table.h, docs/control.md §11): every
 * entry a real, non-dimensional (docs/model.md §1 units; ctf-gen converts the scenario's
 * physical `sensors` and `nav` values). enabled = 0: every other entry is 0. */
typedef struct {
    double enabled;                       /* 1: the filter flies (a scenario with `sensors`) */
    double od_interval;                   /* T_od, interval of the OD products [tau] */
    double latency_max[CTF_MEAS_NGROUPS]; /* the configured latency of each group [tau] */
    double p0_sigma[CTF_NAV_NXI];         /* initial sigma of xi, also the scales D (> 0) */
    double tau_a;                         /* Gauss-Markov time constant [tau] (> 0) */
    double sigma_a[CTF_NAV_NA];           /* Gauss-Markov steady-state sigma (>= 0) */
    double q[CTF_NAV_NA];                 /* white acceleration noise density (>= 0) */
    double r_sigma[CTF_MEAS_NZ];    /* sensor sigma per component (> 0): OD 6, range, angles 2 */
    double bias_sigma[CTF_MEAS_NZ]; /* the filter's assumed bias sigma (>= 0) */
    double gate[CTF_MEAS_NGROUPS];  /* NIS gate per group (> 0) */
    double reject_hold;             /* consecutive rejections -> HOLD (integer >= 1) */
    double reject_safe;             /* -> SAFE (integer, reject_hold < reject_safe <= MAX) */
} ctf_nav_table_t;
#define CTF_NAV_TABLE_NREAL 59u
CTF_STATIC_ASSERT(sizeof(ctf_nav_table_t) == (size_t)8 * CTF_NAV_TABLE_NREAL, nav_table_bytes);

/* Everything the filter needs: the table's nav block and the design model's constants
 * (the rest of the table: ctf_app builds it at init). */
typedef struct {
    ctf_nav_table_t tab;
    ctf_sdc_params_t model;     /* nu, l, b */
    double m;                   /* total mass [kg] */
    double omega;               /* [rad/s] */
    double period;              /* T, the control period [tau] */
    ctf_charge_config_t charge; /* kc and the assumed Debye length */
    double X0[CTF_NX];          /* the nominal initial state (§3.2) */
} ctf_nav_config_t;

/* The command held over the prediction: what the flight software output last. */
typedef struct {
    double thrust_N[3];  /* rotating frame [N] */
    double torque_Nm[2]; /* T_alpha, T_beta [N m] */
    double q_C[2];       /* charges [C] */
} ctf_nav_cmd_t;

/* The held command in the model's units (ctf_nav_inputs, docs/model.md §3.1): U1..U5
 * constant, U6(eps) = T_L(q1, q2, Ld = eps l) / (b m omega^2 l) by the charge law's force
 * (ctf_charge_force, assumed Debye length, docs/model.md §4). */
typedef struct {
    double U[5];
    double q_C[2];
    double u6_per_N; /* 1 / (b m omega^2 l) */
} ctf_nav_u_t;

/* One step's output (nav_t, docs/navigation.md §3.6). */
typedef struct {
    double tau;
    double xhat[CTF_NAV_NXI];              /* xi after the updates */
    double p[CTF_NAV_NP];                  /* scaled P of xi, upper triangle row-major */
    double scale[CTF_NAV_NXI];             /* D */
    int32_t status[CTF_MEAS_NGROUPS];      /* CTF_NAV_GROUP_* */
    double nis[CTF_MEAS_NGROUPS];          /* 0 unless accepted or rejected */
    double innov[CTF_MEAS_NZ];             /* r = z - z_hat (model units), 0 if not computed */
    double innov_sigma[CTF_MEAS_NZ];       /* sqrt(C_jj) in model units */
    uint32_t reject_run[CTF_MEAS_NGROUPS]; /* consecutive rejections of each group */
    uint32_t resets;                       /* re-initialisations since init */
    uint32_t substeps;                     /* n_s of this step's prediction (0: none) */
} ctf_nav_output_t;

/* The filter: its state between steps and its scratch. */
typedef struct {
    int initialized; /* xi, P hold an estimate (after the first step) */
    int have_clone;  /* c holds the clone taken at clone_tau */
    double tau;      /* epoch of xi */
    double clone_tau;
    double x[CTF_NAV_N];            /* [xi; c] */
    double D[CTF_NAV_N];            /* scales */
    double P[CTF_NAV_N][CTF_NAV_N]; /* scaled covariance */
    uint32_t reject_run[CTF_MEAS_NGROUPS];
    uint32_t resets;
    uint64_t accepted[CTF_MEAS_NGROUPS]; /* counters since init */
    uint64_t rejected[CTF_MEAS_NGROUPS];
    uint64_t unmatched[CTF_MEAS_NGROUPS];
    /* scratch of one step (no meaning between steps): the prediction's and the updates'
     * never in use at the same time (the RAM of a flight target is small) */
    union {
        struct {
            double A[CTF_NAV_NXI][CTF_NAV_NXI];   /* J, then J_s h in place */
            double Phi[CTF_NAV_NXI][CTF_NAV_NXI]; /* Phi_s */
            double T[CTF_NAV_NXI][CTF_NAV_N];     /* rows 0..17 of Phi_s P */
        } pred;
        struct {
            double Hs[CTF_MEAS_M_MAX][CTF_NAV_N];  /* H D */
            double PHt[CTF_NAV_N][CTF_MEAS_M_MAX]; /* P H_s^T */
            double K[CTF_NAV_N][CTF_MEAS_M_MAX];   /* K_s */
            double U[CTF_NAV_N][CTF_MEAS_M_MAX];   /* (I - K_s H_s) P H_s^T */
            double C[CTF_MEAS_M_MAX][CTF_MEAS_M_MAX];
            double L[CTF_MEAS_M_MAX][CTF_MEAS_M_MAX]; /* Cholesky of C */
        } upd;
    } w;
} ctf_nav_filter_t;

/* Checks a table nav block: enabled 0 with every other entry 0, or enabled 1 with
 * od_interval > 0, latency_max >= 0, p0_sigma > 0, tau_a > 0, sigma_a >= 0, q >= 0,
 * r_sigma > 0, bias_sigma >= 0, gate > 0, reject_hold and reject_safe integers with
 * 1 <= reject_hold < reject_safe <= CTF_NAV_REJECT_MAX, all finite. CTF_E_TABLE_VALUE
 * otherwise. */
ctf_status_t ctf_nav_table_check(const ctf_nav_table_t *t);

/* Resets the filter (no estimate, counters zero). cfg->tab must pass ctf_nav_table_check
 * with enabled = 1 and the model constants must be valid (CTF_E_ARG otherwise). */
ctf_status_t ctf_nav_init(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav);

/* The held command in model units (ctf_nav_u_t). */
ctf_status_t ctf_nav_inputs(const ctf_nav_config_t *cfg, const ctf_nav_cmd_t *cmd, ctf_nav_u_t *u);

/* g(xi) = dxi/dtau of the design model with the held command (§3.3 item 1):
 * X' = f(X) + B(X) U(X) + [0 (6); a], a' = -a / tau_a. Domain errors of ctf_sdc_accel. */
ctf_status_t ctf_nav_deriv(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u,
                           const double xi[CTF_NAV_NXI], double g[CTF_NAV_NXI]);

/* J = dg/dxi (18 x 18, physical units), analytic (the equations: docs/navigation.md §3.7).
 * Domain errors as ctf_sdc_check_state; CTF_E_NUMERIC for a non-finite entry. */
ctf_status_t ctf_nav_jacobian(const ctf_nav_config_t *cfg, const ctf_nav_u_t *u,
                              const double xi[CTF_NAV_NXI], double J[CTF_NAV_NXI][CTF_NAV_NXI]);

/* One filter step at the accepted measured state of time tau with the measurements meas and
 * the command output last (cmd). out receives the step's output. Returns CTF_OK;
 * CTF_E_NAV_REJECT when a group's consecutive rejections are at least reject_hold (the
 * application flies HOLD), CTF_E_NAV_LOST when at least reject_safe (SAFE); CTF_E_NUMERIC
 * for a non-finite or indefinite intermediate, or a domain error of the design model on
 * the estimate (the filter is then re-initialised at its next step). CTF_E_ARG for NULL. */
ctf_status_t ctf_nav_step(const ctf_nav_config_t *cfg, ctf_nav_filter_t *nav, double tau,
                          const ctf_meas_t *meas, const ctf_nav_cmd_t *cmd, ctf_nav_output_t *out);

#endif /* CTF_NAV_H */
