/*
 * test_nav.c - the flight navigation filter (fsw/core/ctf_nav.c, docs/navigation.md §3)
 * against independent results:
 *  - the analytic Jacobian against central differences of g at several states (the
 *    transient start X0, the target Xr, random states about them) with a command held, and
 *    the differences' error shrinking as h^2 (an exact Jacobian; a wrong term leaves an error
 *    that does not shrink); the gravity-gradient entries of the x'', y'', z'' rows along
 *    alpha, beta, eps (below the rounding of g there) against central differences of the
 *    gradient force written here from docs/model.md §3 (Gk with S2);
 *  - Phi_s = I + J_s h + (J_s h)^2 / 2 against exp(J_s h) by RK4 of dPhi/dt = J_s Phi at
 *    small steps, within 1e-8;
 *  - the closed forms: the first step's update (P = I: P+ = R / (D^2 + R) on a measured
 *    component, x+ = x + D^2 r / (D^2 + R)), the Gauss-Markov block's predict-only
 *    recursion (a geometric series), to 1e-12;
 *  - predict only (no valid measurement): the estimate equals the plant library's own
 *    propagation (sim/ctf_plant.c, SRP off, the same held command), P's diagonal grows;
 *  - Joseph form: P symmetric and positive definite over a run with updates;
 *  - the gate rejects an outlier, counts it and leaves the state as without it; persistent
 *    rejections set the counters and P += I at reject_hold;
 *  - an OD product of latency 0 through the clone equals the direct update on the state.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_nav.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_test_fsw.h"

#define NXI CTF_NAV_NXI
#define NN CTF_NAV_N

static ctf_table_t g_tab;
static ctf_nav_config_t g_cfg;
static ctf_nav_filter_t g_nav, g_nav2;

/* The nav block from the physical defaults of docs/navigation.md §1 and §3.5, converted
 * here (lengths / l, rates / (l omega), accelerations / (l omega^2), time * omega). */
static void make_config(ctf_nav_config_t *c)
{
    const double l = g_tab.ctl.model.l, w = g_tab.omega;
    const double lv = l * w, la = l * w * w;
    ctf_nav_table_t *t = &c->tab;
    int i;
    memset(c, 0, sizeof *c);
    c->model = g_tab.ctl.model;
    c->m = g_tab.m;
    c->omega = w;
    c->period = g_tab.period_s * w;
    c->charge = g_tab.charge;
    for (i = 0; i < CTF_NX; ++i) {
        c->X0[i] = g_tab.X0[i];
    }
    t->enabled = 1.0;
    t->od_interval = 86400.0 * w;
    t->latency_max[0] = 14400.0 * w;
    for (i = 0; i < 3; ++i) {
        t->p0_sigma[i] = 1000.0 / l;
        t->p0_sigma[6 + i] = 1e-3 / lv;
        t->sigma_a[i] = 7.6e-8 / la;
        t->q[i] = 1e-14 / (l * l) / (w * w * w);
        t->r_sigma[i] = 100.0 / l;
        t->r_sigma[3 + i] = 1e-3 / lv;
    }
    t->p0_sigma[3] = t->p0_sigma[4] = 1e-3;
    t->p0_sigma[5] = 0.01 / l;
    t->p0_sigma[9] = t->p0_sigma[10] = 1e-6 / w;
    t->p0_sigma[11] = 1e-3 / lv;
    t->sigma_a[3] = t->sigma_a[4] = 1.2e-9 / (w * w);
    t->sigma_a[5] = 4e-8 / la;
    t->q[3] = t->q[4] = 1e-22 / (w * w * w);
    t->q[5] = 1e-15 / (l * l) / (w * w * w);
    for (i = 0; i < CTF_NAV_NA; ++i) {
        t->p0_sigma[12 + i] = t->sigma_a[i];
    }
    t->tau_a = 86400.0 * w;
    t->r_sigma[6] = 0.01 / l;
    t->r_sigma[7] = t->r_sigma[8] = 3e-5;
    t->gate[0] = 22.458;
    t->gate[1] = 10.828;
    t->gate[2] = 13.816;
    t->reject_hold = 5.0;
    t->reject_safe = 12.0;
}

static int setup(void **state)
{
    (void)state;
    if (ctf_tf_paper_table(&g_tab) != 0) {
        return -1;
    }
    make_config(&g_cfg);
    return 0;
}

/* A command of the size the transient start asks for: mN thrust, micro-N m torques, a
 * repulsive pair of charges. */
static void some_cmd(ctf_nav_cmd_t *c)
{
    c->thrust_N[0] = 2e-3;
    c->thrust_N[1] = -1e-3;
    c->thrust_N[2] = 5e-4;
    c->torque_Nm[0] = 3e-6;
    c->torque_Nm[1] = -2e-6;
    c->q_C[0] = 2e-7;
    c->q_C[1] = 1.5e-7;
}

static void some_xi(const double X[CTF_NX], ctf_tf_rng_t *r, double spread, double xi[NXI])
{
    int i;
    for (i = 0; i < NXI; ++i) {
        double base = (i < CTF_NX) ? X[i] : 0.0;
        xi[i] = base + spread * g_cfg.tab.p0_sigma[i] * ctf_tf_uniform(r, -1.0, 1.0);
    }
    /* a tether that turns and stretches: the rate terms of the angle rows matter */
    xi[CTF_IX_ALPHAD] += spread * 3e-3;
    xi[CTF_IX_BETAD] += spread * 2e-3;
    xi[CTF_IX_EPSD] += spread * 1e-9;
    xi[CTF_IX_BETA] += spread * 0.3;
    xi[CTF_IX_ALPHA] += spread * 0.5;
}

/* Scaled central difference (D^-1 dg/dxi D) with scaled step h in every column. */
static void central(const ctf_nav_u_t *u, const double xi[NXI], double h, double Cs[NXI][NXI])
{
    const double *D = g_cfg.tab.p0_sigma;
    double xp[NXI], xm[NXI], gp[NXI], gm[NXI];
    int i, j;
    for (j = 0; j < NXI; ++j) {
        memcpy(xp, xi, sizeof xp);
        memcpy(xm, xi, sizeof xm);
        xp[j] += h * D[j];
        xm[j] -= h * D[j];
        assert_int_equal(ctf_nav_deriv(&g_cfg, u, xp, gp), CTF_OK);
        assert_int_equal(ctf_nav_deriv(&g_cfg, u, xm, gm), CTF_OK);
        for (i = 0; i < NXI; ++i) {
            Cs[i][j] = (gp[i] - gm[i]) / (2.0 * h) / D[i];
        }
    }
}

static void test_jacobian_central_differences(void **state)
{
    const double *D = g_cfg.tab.p0_sigma;
    static double J[NXI][NXI], Js[NXI][NXI], C1[NXI][NXI], C2[NXI][NXI], C3[NXI][NXI];
    ctf_nav_cmd_t cmd;
    ctf_nav_u_t u;
    ctf_tf_rng_t r;
    double worst = 0.0, worst_rich = 0.0;
    int n, i, j, checked_order = 0;
    (void)state;
    some_cmd(&cmd);
    assert_int_equal(ctf_nav_inputs(&g_cfg, &cmd, &u), CTF_OK);
    ctf_tf_rng_seed(&r, 77u);
    for (n = 0; n < 12; ++n) {
        double xi[NXI];
        const double *base = (n % 2 == 0) ? g_tab.X0 : g_tab.ctl.Xr;
        some_xi(base, &r, (n < 2) ? 0.0 : 1.0, xi); /* n = 0: X0 itself, the transient start */
        if (n < 2) {
            for (i = CTF_NX; i < NXI; ++i) {
                xi[i] = 0.0;
            }
        } else {
            for (i = CTF_NX; i < NXI; ++i) {
                xi[i] = 3.0 * D[i] * ctf_tf_uniform(&r, -1.0, 1.0);
            }
        }
        assert_int_equal(ctf_nav_jacobian(&g_cfg, &u, xi, J), CTF_OK);
        for (i = 0; i < NXI; ++i) {
            for (j = 0; j < NXI; ++j) {
                Js[i][j] = J[i][j] * D[j] / D[i];
            }
        }
        /* accuracy at steps of 0.2 sigma; the order at 100 and 50 sigma (0.1 and 0.05 rad in
         * the angles, where the truncation is well above rounding) */
        central(&u, xi, 0.2, C3);
        central(&u, xi, 100.0, C1);
        central(&u, xi, 50.0, C2);
        for (i = 0; i < NXI; ++i) {
            double rowmax = 0.0;
            for (j = 0; j < NXI; ++j) {
                rowmax = fmax(rowmax, fabs(Js[i][j]));
            }
            for (j = 0; j < NXI; ++j) {
                double e1 = fabs(Js[i][j] - C1[i][j]) / rowmax;
                double e2 = fabs(Js[i][j] - C2[i][j]) / rowmax;
                double rich = (4.0 * C2[i][j] - C1[i][j]) / 3.0; /* fourth-order */
                worst = fmax(worst, fabs(Js[i][j] - C3[i][j]) / rowmax);
                worst_rich = fmax(worst_rich, fabs(Js[i][j] - rich) / rowmax);
                /* second order: where the truncation error is well above rounding, halving
                 * h divides it by 4 (3.2 .. 4.8 allows the h^4 term) */
                if (e1 > 1e-6) {
                    double ratio = e1 / e2;
                    if (!(ratio > 3.2 && ratio < 4.8)) {
                        fprintf(stderr, "J[%d][%d]: error %.3e -> %.3e (ratio %.3f)\n", i, j, e1,
                                e2, ratio);
                    }
                    assert_true(ratio > 3.2 && ratio < 4.8);
                    checked_order++;
                }
            }
        }
    }
    printf("jacobian: worst scaled |J - CD(h=0.2)| / row max = %.3e, Richardson (100, 50) %.3e, %d "
           "entries checked for h^2 convergence\n",
           worst, worst_rich, checked_order);
    assert_true(worst < 1e-9);
    assert_true(worst_rich < 1e-5);
    assert_true(checked_order >= 10);
}

/* b eps^2 G_k of docs/model.md §3, written from the page (S2, the shape function). */
static void gradient_force(const double X[CTF_NX], double G[3])
{
    const double nu = g_cfg.model.nu, b = g_cfg.model.b;
    const double x = X[0], y = X[1], z = X[2], al = X[3], be = X[4], eps = X[5];
    const double u1[3] = { cos(be) * cos(al), cos(be) * sin(al), sin(be) };
    const double p1[3] = { 1.0 + x, y, z }, p2[3] = { x, y, z };
    const double r1 = sqrt(p1[0] * p1[0] + y * y + z * z), r2 = sqrt(x * x + y * y + z * z);
    const double d1 = p1[0] * u1[0] + y * u1[1] + z * u1[2], d2 = x * u1[0] + y * u1[1] + z * u1[2];
    const double c1 = d1 / r1, c2 = d2 / r2;
    const double S1 = 1.5 * (5.0 * c1 * c1 - 1.0), S2 = 1.5 * (5.0 * c2 * c2 - 1.0);
    const double k1 = (1.0 - nu) / pow(r1, 5.0), k2 = nu / pow(r2, 5.0);
    int k;
    for (k = 0; k < 3; ++k) {
        G[k] = b * eps * eps *
               (k1 * (3.0 * d1 * u1[k] - p1[k] * S1) + k2 * (3.0 * d2 * u1[k] - p2[k] * S2));
    }
}

static void test_jacobian_gravity_gradient_columns(void **state)
{
    static double J[NXI][NXI];
    ctf_nav_cmd_t cmd;
    ctf_nav_u_t u;
    ctf_tf_rng_t r;
    double worst = 0.0;
    int n, k, c;
    (void)state;
    some_cmd(&cmd);
    assert_int_equal(ctf_nav_inputs(&g_cfg, &cmd, &u), CTF_OK);
    ctf_tf_rng_seed(&r, 91u);
    for (n = 0; n < 8; ++n) {
        double xi[NXI];
        some_xi(g_tab.X0, &r, (n == 0) ? 0.0 : 1.0, xi);
        assert_int_equal(ctf_nav_jacobian(&g_cfg, &u, xi, J), CTF_OK);
        for (c = CTF_IX_ALPHA; c <= CTF_IX_EPS; ++c) {
            const double h = (c == CTF_IX_EPS) ? 1e-4 * xi[c] : 1e-5;
            double xp[CTF_NX], xm[CTF_NX], Gp[3], Gm[3];
            memcpy(xp, xi, sizeof xp);
            memcpy(xm, xi, sizeof xm);
            xp[c] += h;
            xm[c] -= h;
            gradient_force(xp, Gp);
            gradient_force(xm, Gm);
            for (k = 0; k < 3; ++k) {
                double cd = (Gp[k] - Gm[k]) / (2.0 * h);
                double scale = fabs(Gp[0]) + fabs(Gp[1]) + fabs(Gp[2]);
                if (c == CTF_IX_EPS) {
                    scale /= xi[c];
                }
                worst = fmax(worst, fabs(J[CTF_NU + k][c] - cd) / scale);
            }
        }
    }
    printf("jacobian: gravity-gradient columns, worst relative error %.3e\n", worst);
    assert_true(worst < 1e-7);
}

static void test_phi_against_exponential(void **state)
{
    const double *D = g_cfg.tab.p0_sigma;
    static double J[NXI][NXI], A[NXI][NXI], Phi[NXI][NXI], E[NXI][NXI], k1[NXI][NXI], k2[NXI][NXI],
        k3[NXI][NXI], k4[NXI][NXI], Y[NXI][NXI];
    const double h = g_cfg.period;
    const int nsub = 2000;
    ctf_nav_cmd_t cmd;
    ctf_nav_u_t u;
    double xi[NXI], dt = h / nsub, worst = 0.0, rho = 0.0;
    int i, j, k, s, stage;
    (void)state;
    some_cmd(&cmd);
    assert_int_equal(ctf_nav_inputs(&g_cfg, &cmd, &u), CTF_OK);
    for (i = 0; i < NXI; ++i) {
        xi[i] = (i < CTF_NX) ? g_tab.X0[i] : 0.0;
    }
    assert_int_equal(ctf_nav_jacobian(&g_cfg, &u, xi, J), CTF_OK);
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            A[i][j] = J[i][j] * D[j] / D[i]; /* J_s */
        }
    }
    /* the filter's Phi_s for one substep of h: one predict-only step from a fresh filter
     * gives P = Phi_s Phi_s^T + Qd_s; instead form Phi_s here by the page's truncation and
     * check the filter uses the same through the P of a step (below). */
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < NXI; ++j) {
            double sq = 0.0;
            for (k = 0; k < NXI; ++k) {
                sq += A[i][k] * A[k][j] * h * h;
            }
            Phi[i][j] = ((i == j) ? 1.0 : 0.0) + A[i][j] * h + 0.5 * sq;
            E[i][j] = (i == j) ? 1.0 : 0.0;
        }
    }
    /* exp(J_s h) by RK4 of E' = J_s E */
    for (s = 0; s < nsub; ++s) {
        double(*kk[4])[NXI] = { k1, k2, k3, k4 };
        for (stage = 0; stage < 4; ++stage) {
            const double c = (stage == 0) ? 0.0 : (stage == 3 ? 1.0 : 0.5);
            for (i = 0; i < NXI; ++i) {
                for (j = 0; j < NXI; ++j) {
                    Y[i][j] = E[i][j] + ((stage == 0) ? 0.0 : c * dt * kk[stage - 1][i][j]);
                }
            }
            for (i = 0; i < NXI; ++i) {
                for (j = 0; j < NXI; ++j) {
                    double acc = 0.0;
                    for (k = 0; k < NXI; ++k) {
                        acc += A[i][k] * Y[k][j];
                    }
                    kk[stage][i][j] = acc;
                }
            }
        }
        for (i = 0; i < NXI; ++i) {
            for (j = 0; j < NXI; ++j) {
                E[i][j] += dt / 6.0 * (k1[i][j] + 2.0 * k2[i][j] + 2.0 * k3[i][j] + k4[i][j]);
            }
        }
    }
    for (i = 0; i < NXI; ++i) {
        double row = 0.0;
        for (j = 0; j < NXI; ++j) {
            worst = fmax(worst, fabs(Phi[i][j] - E[i][j]));
            row += fabs(A[i][j]) * h;
        }
        rho = fmax(rho, row);
    }
    printf("phi: max |Phi_s - exp(J_s h)| = %.3e (row-sum norm of J_s h %.3e)\n", worst, rho);
    assert_true(worst < 1e-8);

    /* the filter's step uses that Phi_s: from P = I, one predict-only step over h gives
     * P = Phi_s Phi_s^T + Qd_s; Qd_s is diagonal-block (computed here from §3.3 item 3) */
    {
        ctf_meas_t meas;
        ctf_nav_output_t out;
        double worstP = 0.0;
        memset(&meas, 0, sizeof meas);
        assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
        assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, 0.0, &meas, &cmd, &out), CTF_OK);
        assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, h, &meas, &cmd, &out), CTF_OK);
        assert_int_equal(out.substeps, 1u);
        for (i = 0; i < NXI; ++i) {
            for (j = 0; j < NXI; ++j) {
                double s2 = 0.0, q = 0.0;
                for (k = 0; k < NXI; ++k) {
                    s2 += Phi[i][k] * Phi[j][k];
                }
                if (i < 6 && j == i) {
                    q = g_cfg.tab.q[i] * h * h * h / 3.0 / (D[i] * D[i]);
                } else if (i < 6 && j == i + 6) {
                    q = g_cfg.tab.q[i] * h * h / 2.0 / (D[i] * D[j]);
                } else if (j < 6 && i == j + 6) {
                    q = g_cfg.tab.q[j] * h * h / 2.0 / (D[i] * D[j]);
                } else if (i >= 6 && i < 12 && j == i) {
                    q = g_cfg.tab.q[i - 6] * h / (D[i] * D[i]);
                } else if (i >= 12 && j == i) {
                    double sa = g_cfg.tab.sigma_a[i - 12];
                    q = sa * sa * (1.0 - exp(-2.0 * h / g_cfg.tab.tau_a)) / (D[i] * D[i]);
                }
                worstP = fmax(worstP, fabs(g_nav.P[i][j] - (s2 + q)));
            }
        }
        printf("phi: the filter's predicted P vs Phi_s Phi_s^T + Qd_s: %.3e\n", worstP);
        assert_true(worstP < 1e-12);
    }
}

/* The first step has no prediction (§3.2): P = I, so a range update is the scalar Kalman
 * update P+ = R_s / (D^2 + R_s)... in scaled form P+_55 = R / (D5^2 + R), x+ = x + D5^2 r /
 * (D5^2 + R). */
static void test_first_update_closed_form(void **state)
{
    const double D5 = g_cfg.tab.p0_sigma[5];
    const double sr = g_cfg.tab.r_sigma[6], R = sr * sr;
    ctf_meas_t meas;
    ctf_nav_cmd_t cmd;
    ctf_nav_output_t out;
    double r = 2.0 * sr, Pexp, xexp;
    int i, j;
    (void)state;
    memset(&meas, 0, sizeof meas);
    memset(&cmd, 0, sizeof cmd);
    meas.valid = CTF_MEAS_VALID_RANGE;
    meas.range_tau = 0.0;
    meas.eps = g_tab.X0[5] + r;
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, 0.0, &meas, &cmd, &out), CTF_OK);
    Pexp = R / (D5 * D5 + R);
    xexp = g_tab.X0[5] + D5 * D5 * r / (D5 * D5 + R);
    assert_int_equal(out.status[CTF_MEAS_RANGE], CTF_NAV_GROUP_ACCEPTED);
    assert_true(fabs(g_nav.P[5][5] - Pexp) <= 1e-12 * Pexp);
    assert_true(fabs(out.xhat[5] - xexp) <= 1e-12 * fabs(xexp));
    assert_true(fabs(out.nis[1] - r * r / (D5 * D5 + R)) <= 1e-12);
    for (i = 0; i < NXI; ++i) { /* the rest of xi's block untouched: identity */
        for (j = 0; j < NXI; ++j) {
            if (i != 5 || j != 5) {
                assert_true(fabs(g_nav.P[i][j] - ((i == j) ? 1.0 : 0.0)) <= 1e-15);
            }
        }
    }
}

/* Predict only: a_i's row of J is -1/tau_a alone, so its block of P follows
 * P_n = phi^2 P_{n-1} + s, phi = 1 - h/tau_a + (h/tau_a)^2 / 2, s = sigma_a^2 (1 - e^(-2h/tau_a))
 * / D^2: P_n = phi^(2n) + s (1 - phi^(2n)) / (1 - phi^2). The estimate is the plant
 * library's propagation of the same held command (SRP off, the same Debye length). */
static void test_predict_only(void **state)
{
    static ctf_scenario_t scn;
    ctf_plant_params_t pp;
    ctf_plant_input_t pin;
    ctf_meas_t meas;
    ctf_nav_cmd_t cmd;
    ctf_nav_output_t out;
    const double h = g_cfg.period;
    const int nsteps = 200;
    double X[CTF_NX], tr0 = 0.0, tr1 = 0.0, worst = 0.0;
    int n, i;
    (void)state;
    assert_int_equal(ctf_tf_paper_scenario(&scn), 0);
    assert_int_equal(ctf_run_plant_params(&scn, &pp), CTF_SIM_OK);
    pp.srp_enabled = 0;
    pp.debye = g_cfg.charge.debye_m;
    some_cmd(&cmd);
    memcpy(pin.thrust_N, cmd.thrust_N, sizeof pin.thrust_N);
    memcpy(pin.torque_Nm, cmd.torque_Nm, sizeof pin.torque_Nm);
    memcpy(pin.q_C, cmd.q_C, sizeof pin.q_C);
    memset(&meas, 0, sizeof meas);
    memcpy(X, g_tab.X0, sizeof X);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, 0.0, &meas, &cmd, &out), CTF_OK);
    for (i = 0; i < NXI; ++i) {
        tr0 += g_nav.P[i][i];
    }
    for (n = 1; n <= nsteps; ++n) {
        assert_int_equal(ctf_plant_rk4(&pp, (n - 1) * h, h, &pin, X), CTF_SIM_OK);
        assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, n * h, &meas, &cmd, &out), CTF_OK);
        for (i = 0; i < CTF_NX; ++i) {
            worst = fmax(worst, fabs(out.xhat[i] - X[i]) / g_cfg.tab.p0_sigma[i]);
        }
    }
    printf("predict only: worst |xhat - plant| / p0_sigma over %d steps = %.3e\n", nsteps, worst);
    assert_true(worst < 1e-6);
    for (i = 0; i < CTF_NAV_NA; ++i) {
        const double x = h / g_cfg.tab.tau_a, phi = 1.0 - x + 0.5 * x * x;
        const double D = g_cfg.tab.p0_sigma[12 + i];
        const double s =
            g_cfg.tab.sigma_a[i] * g_cfg.tab.sigma_a[i] * (1.0 - exp(-2.0 * x)) / (D * D);
        const double p2n = pow(phi * phi, nsteps);
        const double expect = p2n + s * (1.0 - p2n) / (1.0 - phi * phi);
        assert_true(fabs(g_nav.P[12 + i][12 + i] - expect) <= 1e-12 * expect);
        assert_true(fabs(out.xhat[12 + i]) <= 0.0); /* a = 0 stays 0 */
    }
    /* P grows: its trace, and the position and separation variances */
    for (i = 0; i < NXI; ++i) {
        tr1 += g_nav.P[i][i];
    }
    assert_true(tr1 > tr0);
    assert_true(g_nav.P[0][0] > 1.0 && g_nav.P[5][5] > 1.0);
}

/* Cholesky of the leading n x n block of P + jitter I (positive definite). The clone's rows
 * copy the state's when it is taken, so the full P is only semi-definite until an OD update
 * (a jitter of 1e-12, far below P's entries, then suffices). */
static int spd(const double P[NN][NN], int n, double jitter)
{
    static double L[NN][NN];
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double d = P[j][j] + jitter;
        for (k = 0; k < j; ++k) {
            d -= L[j][k] * L[j][k];
        }
        if (!(d > 0.0)) {
            return 0;
        }
        L[j][j] = sqrt(d);
        for (i = j + 1; i < n; ++i) {
            double s = P[i][j];
            for (k = 0; k < j; ++k) {
                s -= L[i][k] * L[j][k];
            }
            L[i][j] = s / L[j][j];
        }
    }
    return 1;
}

/* Perfect measurements of the plant's truth each step (noise-free: the test is the
 * algebra, not the statistics). */
static void truth_meas(const double X[CTF_NX], double tau, ctf_meas_t *m)
{
    memset(m, 0, sizeof *m);
    m->valid = CTF_MEAS_VALID_RANGE | CTF_MEAS_VALID_ANGLES;
    m->range_tau = tau;
    m->eps = X[5];
    m->angles_tau = tau;
    m->angles[0] = X[3];
    m->angles[1] = X[4];
}

static void test_joseph_symmetric_positive_definite(void **state)
{
    ctf_meas_t meas;
    ctf_nav_cmd_t cmd;
    ctf_nav_output_t out;
    const double h = g_cfg.period;
    int n, i, j;
    (void)state;
    memset(&cmd, 0, sizeof cmd);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
    for (n = 0; n < 400; ++n) {
        truth_meas(g_tab.X0, n * h, &meas);
        if (n % 50 == 0) { /* OD at its epoch, latency 0 */
            meas.valid |= CTF_MEAS_VALID_OD;
            meas.od_tau = n * h;
            meas.od[0] = g_tab.X0[0];
            meas.od[1] = g_tab.X0[1];
            meas.od[2] = g_tab.X0[2];
            meas.od[3] = g_tab.X0[6];
            meas.od[4] = g_tab.X0[7];
            meas.od[5] = g_tab.X0[8];
        }
        (void)ctf_nav_step(&g_cfg, &g_nav, n * h, &meas, &cmd, &out);
        for (i = 0; i < NN; ++i) {
            for (j = 0; j < NN; ++j) {
                assert_true(!(fabs(g_nav.P[i][j] - g_nav.P[j][i]) > 0.0));
            }
        }
        assert_true(spd((const double(*)[NN])g_nav.P, NXI, 0.0));
        assert_true(spd((const double(*)[NN])g_nav.P, NN, 1e-12));
    }
    assert_true(g_nav.accepted[CTF_MEAS_RANGE] > 300u);
}

static void test_gate_rejects_outlier(void **state)
{
    ctf_meas_t meas, meas2;
    ctf_nav_cmd_t cmd;
    ctf_nav_output_t out, out2;
    const double h = g_cfg.period;
    int n, i;
    (void)state;
    memset(&cmd, 0, sizeof cmd);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav2), CTF_OK);
    for (n = 0; n < 20; ++n) {
        truth_meas(g_tab.X0, n * h, &meas);
        assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, n * h, &meas, &cmd, &out), CTF_OK);
        assert_int_equal(ctf_nav_step(&g_cfg, &g_nav2, n * h, &meas, &cmd, &out2), CTF_OK);
    }
    /* an outlier range (1000 sigma) in one filter, none in the other */
    truth_meas(g_tab.X0, n * h, &meas);
    meas2 = meas;
    meas.eps += 1000.0 * g_cfg.tab.r_sigma[6];
    meas2.valid &= ~CTF_MEAS_VALID_RANGE;
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, n * h, &meas, &cmd, &out), CTF_OK);
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav2, n * h, &meas2, &cmd, &out2), CTF_OK);
    assert_int_equal(out.status[CTF_MEAS_RANGE], CTF_NAV_GROUP_REJECTED);
    assert_int_equal(out2.status[CTF_MEAS_RANGE], CTF_NAV_GROUP_NONE);
    assert_true(out.nis[CTF_MEAS_RANGE] > g_cfg.tab.gate[CTF_MEAS_RANGE]);
    assert_int_equal(g_nav.rejected[CTF_MEAS_RANGE], 1u);
    assert_int_equal(out.reject_run[CTF_MEAS_RANGE], 1u);
    for (i = 0; i < NXI; ++i) {
        assert_true(!(fabs(out.xhat[i] - out2.xhat[i]) > 0.0));
    }
    /* persistent: the counter runs, P += I once at reject_hold, CTF_E_NAV_REJECT from
     * reject_hold on, CTF_E_NAV_LOST at reject_safe */
    for (++n; n < 60; ++n) {
        ctf_status_t st;
        truth_meas(g_tab.X0, n * h, &meas);
        meas.eps += 1e6 * g_cfg.tab.r_sigma[6];
        st = ctf_nav_step(&g_cfg, &g_nav, n * h, &meas, &cmd, &out);
        if (out.reject_run[1] < 5u) {
            assert_int_equal(st, CTF_OK);
        } else if (out.reject_run[1] < 12u) {
            assert_int_equal(st, CTF_E_NAV_REJECT);
        } else {
            assert_int_equal(st, CTF_E_NAV_LOST);
            break;
        }
        if (out.reject_run[1] == 5u) {
            assert_true(g_nav.P[0][0] > 1.0); /* I added */
        }
    }
    assert_int_equal(out.reject_run[1], 12u);
    /* an accepted update clears it */
    truth_meas(g_tab.X0, (n + 1) * h, &meas);
    meas.eps = out.xhat[5];
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, (n + 1) * h, &meas, &cmd, &out), CTF_OK);
    assert_int_equal(out.reject_run[1], 0u);
}

/* OD with latency 0 at an OD epoch: the clone is the state, so the update through the clone
 * equals the direct update of x y z x' y' z' (computed here, dense, from the prior that a
 * twin filter without the OD gives). */
static void test_clone_latency0_equals_direct(void **state)
{
    static double P[NN][NN], H[6][NN], PHt[NN][6], C[6][6], Ci[6][6], K[NN][6], Pp[NN][NN];
    static const int idx[6] = { 0, 1, 2, 6, 7, 8 };
    const double h = g_cfg.period, *D = g_nav2.D;
    ctf_meas_t meas, meas2;
    ctf_nav_cmd_t cmd;
    ctf_nav_output_t out, out2;
    double x[NN], r[6], worstx = 0.0, worstP = 0.0;
    const double tau = g_cfg.tab.od_interval;
    int i, j, k;
    (void)state;
    some_cmd(&cmd);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav), CTF_OK);
    assert_int_equal(ctf_nav_init(&g_cfg, &g_nav2), CTF_OK);
    memset(&meas, 0, sizeof meas);
    /* start one period before an OD epoch: one prediction step, then the epoch */
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, tau - h, &meas, &cmd, &out), CTF_OK);
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav2, tau - h, &meas, &cmd, &out), CTF_OK);
    meas2 = meas;
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav2, tau, &meas2, &cmd, &out2), CTF_OK);
    meas.valid = CTF_MEAS_VALID_OD;
    meas.od_tau = tau;
    for (i = 0; i < 6; ++i) {
        /* about the prior (whose x' is about 100 m/s: the paper's initial rates) */
        meas.od[i] = g_nav2.x[idx[i]] + 1.5 * g_cfg.tab.r_sigma[i] * ((i % 2) ? 1.0 : -1.0);
    }
    assert_int_equal(ctf_nav_step(&g_cfg, &g_nav, tau, &meas, &cmd, &out), CTF_OK);
    assert_int_equal(out.status[CTF_MEAS_OD], CTF_NAV_GROUP_ACCEPTED);
    /* the direct update on the twin's prior (18 x 18 block, H selects the components) */
    memcpy(P, g_nav2.P, sizeof P);
    memcpy(x, g_nav2.x, sizeof x);
    memset(H, 0, sizeof H);
    for (i = 0; i < 6; ++i) {
        H[i][idx[i]] = D[idx[i]];
        r[i] = meas.od[i] - x[idx[i]];
    }
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < 6; ++j) {
            double s = 0.0;
            for (k = 0; k < NXI; ++k) {
                s += P[i][k] * H[j][k];
            }
            PHt[i][j] = s;
        }
    }
    for (i = 0; i < 6; ++i) {
        for (j = 0; j < 6; ++j) {
            double s = 0.0;
            for (k = 0; k < NXI; ++k) {
                s += H[i][k] * PHt[k][j];
            }
            C[i][j] = s + ((i == j) ? g_cfg.tab.r_sigma[i] * g_cfg.tab.r_sigma[i] : 0.0);
        }
    }
    /* C^-1 by Gauss-Jordan (6 x 6, positive definite) */
    {
        double M[6][12];
        for (i = 0; i < 6; ++i) {
            for (j = 0; j < 6; ++j) {
                M[i][j] = C[i][j];
                M[i][6 + j] = (i == j) ? 1.0 : 0.0;
            }
        }
        for (k = 0; k < 6; ++k) {
            double piv = M[k][k];
            for (j = 0; j < 12; ++j) {
                M[k][j] /= piv;
            }
            for (i = 0; i < 6; ++i) {
                if (i != k) {
                    double f = M[i][k];
                    for (j = 0; j < 12; ++j) {
                        M[i][j] -= f * M[k][j];
                    }
                }
            }
        }
        for (i = 0; i < 6; ++i) {
            for (j = 0; j < 6; ++j) {
                Ci[i][j] = M[i][6 + j];
            }
        }
    }
    for (i = 0; i < NXI; ++i) {
        for (j = 0; j < 6; ++j) {
            double s = 0.0;
            for (k = 0; k < 6; ++k) {
                s += PHt[i][k] * Ci[k][j];
            }
            K[i][j] = s;
        }
    }
    for (i = 0; i < NXI; ++i) {
        double s = 0.0;
        for (j = 0; j < 6; ++j) {
            s += K[i][j] * r[j];
        }
        worstx = fmax(worstx, fabs(out.xhat[i] - (x[i] + D[i] * s)) / D[i]);
        for (j = 0; j < NXI; ++j) {
            double kp = 0.0;
            for (k = 0; k < 6; ++k) {
                kp += K[i][k] * PHt[j][k];
            }
            Pp[i][j] = P[i][j] - kp; /* the standard form: P - K C K^T */
            worstP = fmax(worstP, fabs(g_nav.P[i][j] - Pp[i][j]));
        }
    }
    printf("clone latency 0 vs direct: x %.3e, P %.3e (scaled)\n", worstx, worstP);
    assert_true(worstx < 1e-12);
    assert_true(worstP < 1e-12);
}

static void test_table_check(void **state)
{
    ctf_nav_table_t t;
    (void)state;
    memset(&t, 0, sizeof t);
    assert_int_equal(ctf_nav_table_check(&t), CTF_OK); /* disabled: zeros */
    t.gate[0] = 1.0;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE); /* disabled, not zero */
    t = g_cfg.tab;
    assert_int_equal(ctf_nav_table_check(&t), CTF_OK);
    t.r_sigma[3] = 0.0;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE);
    t = g_cfg.tab;
    t.reject_safe = t.reject_hold;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE);
    t = g_cfg.tab;
    t.reject_hold = 2.5;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE);
    t = g_cfg.tab;
    t.gate[2] = -1.0;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE);
    t = g_cfg.tab;
    t.p0_sigma[17] = NAN;
    assert_int_equal(ctf_nav_table_check(&t), CTF_E_TABLE_VALUE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jacobian_central_differences),
        cmocka_unit_test(test_jacobian_gravity_gradient_columns),
        cmocka_unit_test(test_phi_against_exponential),
        cmocka_unit_test(test_first_update_closed_form),
        cmocka_unit_test(test_predict_only),
        cmocka_unit_test(test_joseph_symmetric_positive_definite),
        cmocka_unit_test(test_gate_rejects_outlier),
        cmocka_unit_test(test_clone_latency0_equals_direct),
        cmocka_unit_test(test_table_check),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
