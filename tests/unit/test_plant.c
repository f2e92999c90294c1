/*
 * test_plant.c - the truth model (sim/ctf_plant.c) against independent results:
 * closed forms (L2, SRP magnitude, Coulomb law), finite differences of the Lagrangian of
 * docs/model.md §2 (written here, not taken from the plant), finite differences of the
 * virtual work of the SRP forces, the convergence order of RK4 and the conservation of the
 * Jacobi-type energy. Run from the repository root (make unit does) for the scenario test.
 *
 * Figures worth reporting are printed with print_message ("[ figure ] ...").
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <float.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_l2.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_scenario.h"

#define PAPER "harness/scenarios/paper.json"
#define T_PI 3.14159265358979323846

/* Table 1 (docs/model.md §6), typed in here independently of paper.json. */
#define T_NU 0.012150585
#define T_L 3.89e8
#define T_OMEGA 2.662e-6
#define T_OMEGA_B 1.991e-7
#define T_KC 8.99e9
#define T_CR 1.3
#define T_FLUX 1372.5398
#define T_CLIGHT 2.997e8
#define T_CONE_DEG 15.0
#define T_CLOCK_DEG 30.0

/* ---------------------------------------------------------------------------------------- */
/* helpers */

static void check_close(const char *what, double got, double want, double tol)
{
    if (!(fabs(got - want) <= tol)) {
        print_error("%s: got %.17g, want %.17g, |diff| %.3g > tol %.3g\n", what, got, want,
                    fabs(got - want), tol);
        fail();
    }
}

/* A scenario with Table 1 values, built by hand (no loader involved). */
static void scenario_table1(ctf_scenario_t *s, double m1, double m2, int srp, double A1, double A2,
                            double debye)
{
    memset(s, 0, sizeof *s);
    s->nu = T_NU;
    s->l_m = T_L;
    s->omega = T_OMEGA;
    s->omega_B = T_OMEGA_B;
    s->m1 = m1;
    s->m2 = m2;
    s->kc = T_KC;
    s->Cr = T_CR;
    s->solar_flux = T_FLUX;
    s->c_light = T_CLIGHT;
    s->srp.enabled = srp;
    s->srp.A1 = A1;
    s->srp.A2 = A2;
    s->srp.cone_deg = T_CONE_DEG;
    s->srp.clock_deg = T_CLOCK_DEG;
    s->debye_m = debye;
    s->initial.dpos_km[0] = -190.0;
    s->initial.dpos_km[1] = 155.6;
    s->initial.dpos_km[2] = -155.6;
    s->initial.alpha = 0.1;
    s->initial.beta = 0.1;
    s->initial.Ld_m = 25.0;
    s->initial.rates[0] = 0.1;
    s->initial.rates[1] = -0.1;
    s->initial.rates[3] = 0.1;
    s->initial.rates[4] = -0.1;
    s->target.Ld_m = 35.0;
    s->sim.rk4_step_s = 1.0;
}

static void params_table1(ctf_plant_params_t *p, double m1, double m2, int srp, double A1,
                          double A2, double debye)
{
    ctf_scenario_t s;
    scenario_table1(&s, m1, m2, srp, A1, A2, debye);
    assert_int_equal(ctf_run_plant_params(&s, p), CTF_SIM_OK);
}

static void zero_input(ctf_plant_input_t *in)
{
    memset(in, 0, sizeof *in);
}

/* A generic state near L2: nothing aligned, every rate non-zero. */
static void state_generic(const ctf_plant_params_t *p, double Ld_m, double X[CTF_SIM_NX])
{
    const double eps = Ld_m / p->l;
    X[0] = p->x_l2 + 2.0e-4;
    X[1] = -3.0e-4;
    X[2] = 1.5e-4;
    X[3] = 0.4;
    X[4] = -0.3;
    X[5] = eps;
    X[6] = 0.01;
    X[7] = -0.02;
    X[8] = 0.005;
    X[9] = 0.2;
    X[10] = -0.1;
    X[11] = 0.3 * eps;
}

/* Weighted max-norm of a state difference: eps and eps' relative to eps_scale, the rest
 * absolute (positions and rates O(1e-3..1), angles O(0.1..1)). */
static double state_err(const double A[CTF_SIM_NX], const double B[CTF_SIM_NX], double eps_scale)
{
    double e = 0.0;
    int i;
    for (i = 0; i < CTF_SIM_NX; ++i) {
        const double s = (i == 5 || i == 11) ? eps_scale : 1.0;
        const double d = fabs(A[i] - B[i]) / s;
        if (d > e) {
            e = d;
        }
    }
    return e;
}

/* Integrates [0, T] with n equal RK4 steps. */
static void integrate(const ctf_plant_params_t *p, const ctf_plant_input_t *in, double T, long n,
                      double X[CTF_SIM_NX])
{
    const double h = T / (double)n;
    long k;
    for (k = 0; k < n; ++k) {
        assert_int_equal(ctf_plant_rk4(p, (double)k * h, h, in, X), CTF_SIM_OK);
    }
}

/* ---------------------------------------------------------------------------------------- */
/* x_L2 */

/* The x equation at rest on the X axis, written with the absolute values of docs/model.md. */
static double l2_residual(double nu, double x)
{
    const double a = fabs(1.0 + x);
    const double c = fabs(x);
    return (1.0 - nu + x) - (1.0 - nu) * (1.0 + x) / (a * a * a) - nu * x / (c * c * c);
}

static void test_x_l2(void **state)
{
    double x = 0.0;
    double lo = 0.05;
    double hi = 0.5;
    int it;
    (void)state;

    assert_int_equal(ctf_l2_x(T_NU, &x), CTF_SCN_OK);
    print_message("[ figure ] x_L2 = %.10f (%.1f km from the Moon)\n", x, x * T_L / 1e3);
    check_close("x_L2 vs 0.1678327", x, 0.1678327, 1e-6);
    check_close("x_L2 vs Table 1 65310/389000", x, 0.16789, 1e-3);
    check_close("x_L2 km", x * T_L / 1e3, 65286.9, 0.5);
    check_close("residual of the x equation", l2_residual(T_NU, x), 0.0, 1e-14);

    /* independent root: bisection of the residual on [0.05, 0.5] (sign change there) */
    assert_true(l2_residual(T_NU, lo) < 0.0 && l2_residual(T_NU, hi) > 0.0);
    for (it = 0; it < 200 && hi - lo > 1e-16; ++it) {
        const double mid = 0.5 * (lo + hi);
        if (l2_residual(T_NU, mid) < 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    check_close("x_L2 vs bisection", x, 0.5 * (lo + hi), 1e-15);

    /* the plant's own dynamics are at rest there (tether along X, tiny eps: the
     * gravity-gradient terms are O(b eps^2) ~ 1e-21) */
    {
        ctf_plant_params_t p;
        ctf_plant_input_t in;
        double X[CTF_SIM_NX] = { 0 };
        double dX[CTF_SIM_NX];
        params_table1(&p, 150.0, 150.0, 0, 1.0, 2.0, 20.0);
        zero_input(&in);
        check_close("params x_l2", p.x_l2, x, 0.0);
        X[0] = p.x_l2;
        X[5] = 1.0 / T_L; /* Ld = 1 m */
        assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_OK);
        check_close("x'' at L2", dX[6], 0.0, 1e-14);
        check_close("y'' at L2", dX[7], 0.0, 1e-14);
        check_close("z'' at L2", dX[8], 0.0, 1e-14);
    }

    /* other mass ratios: still a root of the residual */
    assert_int_equal(ctf_l2_x(0.3, &x), CTF_SCN_OK);
    check_close("residual nu = 0.3", l2_residual(0.3, x), 0.0, 1e-14);
    assert_int_equal(ctf_l2_x(3.0e-6, &x), CTF_SCN_OK); /* Sun-Earth */
    check_close("residual nu = 3e-6", l2_residual(3.0e-6, x), 0.0, 1e-12);

    assert_int_equal(ctf_l2_x(T_NU, NULL), CTF_SCN_EARG);
    assert_int_equal(ctf_l2_x(NAN, &x), CTF_SCN_ERANGE);
    assert_int_equal(ctf_l2_x(0.0, &x), CTF_SCN_ERANGE);
    assert_int_equal(ctf_l2_x(1.0, &x), CTF_SCN_ERANGE);
}

/* ---------------------------------------------------------------------------------------- */
/* SRP */

static void test_srp_magnitude(void **state)
{
    ctf_plant_params_t p;
    double X[CTF_SIM_NX];
    double F1[3] = { 0.0, 0.0, 0.0 };
    double F2[3] = { 0.0, 0.0, 0.0 };
    double d[6];
    const double gamma = T_CONE_DEG * T_PI / 180.0;
    const double closed = T_CR * T_FLUX / T_CLIGHT * cos(gamma) * cos(gamma);
    double tau;
    int k;
    (void)state;

    params_table1(&p, 150.0, 150.0, 1, 1.0, 2.0, 20.0);
    state_generic(&p, 30.0, X);
    for (k = 0; k < 10; ++k) {
        tau = 0.7 * (double)k;
        assert_int_equal(ctf_plant_srp(&p, tau, X, F1, F2, d), CTF_SIM_OK);
        check_close("|F1| (1 m^2)", sqrt(F1[0] * F1[0] + F1[1] * F1[1] + F1[2] * F1[2]), closed,
                    1e-12 * closed);
        check_close("|F2| (2 m^2)", sqrt(F2[0] * F2[0] + F2[1] * F2[1] + F2[2] * F2[2]),
                    2.0 * closed, 2e-12 * closed);
    }
    print_message("[ figure ] SRP on 1 m^2 at gamma = 15 deg: %.6e N (closed form %.6e N)\n",
                  sqrt(F1[0] * F1[0] + F1[1] * F1[1] + F1[2] * F1[2]), closed);
    check_close("SRP 1 m^2 vs 5.555e-6 N", closed, 5.555e-6, 1e-9);

    /* geometry: when ws t = gamma the force is along +X (Eq. 30), a quarter turn later it
     * lies in the Y-Z plane at the clock angle: (0, -sin delta, cos delta) */
    tau = gamma * p.omega / p.ws;
    assert_int_equal(ctf_plant_srp(&p, tau, X, F1, F2, d), CTF_SIM_OK);
    check_close("Fx at ws t = gamma", F1[0], closed, 1e-12 * closed);
    check_close("Fy at ws t = gamma", F1[1], 0.0, 1e-12 * closed);
    check_close("Fz at ws t = gamma", F1[2], 0.0, 1e-12 * closed);
    tau = (gamma + 0.5 * T_PI) * p.omega / p.ws;
    assert_int_equal(ctf_plant_srp(&p, tau, X, F1, F2, d), CTF_SIM_OK);
    check_close("Fx quarter turn", F1[0], 0.0, 1e-12 * closed);
    check_close("Fy quarter turn", F1[1], -closed * sin(T_CLOCK_DEG * T_PI / 180.0),
                1e-12 * closed);
    check_close("Fz quarter turn", F1[2], closed * cos(T_CLOCK_DEG * T_PI / 180.0), 1e-12 * closed);

    /* ws = omega - omega_B: the Sun line returns after a synodic month 2 pi / ws */
    {
        double G1[3];
        double G2[3];
        double e[6];
        const double period_tau = 2.0 * T_PI * T_OMEGA / (T_OMEGA - T_OMEGA_B);
        assert_int_equal(ctf_plant_srp(&p, 0.3, X, F1, F2, d), CTF_SIM_OK);
        assert_int_equal(ctf_plant_srp(&p, 0.3 + period_tau, X, G1, G2, e), CTF_SIM_OK);
        check_close("SRP periodic in 2 pi/ws", G1[0], F1[0], 1e-10 * closed);
        check_close("SRP periodic in 2 pi/ws", G1[1], F1[1], 1e-10 * closed);
        check_close("SRP periodic in 2 pi/ws", G1[2], F1[2], 1e-10 * closed);
        check_close("synodic month 29.53 d", 2.0 * T_PI / (T_OMEGA - T_OMEGA_B) / 86400.0, 29.5,
                    0.1);
    }

    /* SRP off: no force, and deriv equals the no-SRP deriv */
    {
        ctf_plant_params_t q = p;
        ctf_plant_input_t in;
        ctf_plant_aux_t aux;
        double dx_on[CTF_SIM_NX];
        double dx_off[CTF_SIM_NX];
        int i;
        q.srp_enabled = 0;
        assert_int_equal(ctf_plant_srp(&q, 0.3, X, F1, F2, d), CTF_SIM_OK);
        for (i = 0; i < 3; ++i) {
            check_close("F1 off", F1[i], 0.0, 0.0);
            check_close("F2 off", F2[i], 0.0, 0.0);
        }
        for (i = 0; i < 6; ++i) {
            check_close("d off", d[i], 0.0, 0.0);
        }
        /* SRP on: deriv - deriv(off) = d, in rows 6..11 only */
        zero_input(&in);
        assert_int_equal(ctf_plant_srp(&p, 0.3, X, F1, F2, d), CTF_SIM_OK);
        assert_int_equal(ctf_plant_deriv(&p, 0.3, X, &in, dx_on, &aux), CTF_SIM_OK);
        assert_int_equal(ctf_plant_deriv(&q, 0.3, X, &in, dx_off, NULL), CTF_SIM_OK);
        for (i = 0; i < 6; ++i) {
            check_close("deriv rows 0..5 independent of SRP", dx_on[i], dx_off[i], 0.0);
            check_close("deriv rows 6..11 carry d", dx_on[6 + i] - dx_off[6 + i], d[i],
                        1e-12 * fabs(d[i]) + 1e-15 * fabs(dx_off[6 + i]));
            check_close("aux.d", aux.d[i], d[i], 0.0);
        }
        for (i = 0; i < 3; ++i) {
            check_close("aux.srp1", aux.srp1_N[i], F1[i], 0.0);
            check_close("aux.srp2", aux.srp2_N[i], F2[i], 0.0);
        }
    }
}

/* Position of satellite i (0 or 1) in OXYZ [m] from q = (X, Y, Z, alpha, beta, Ld) [m, rad]:
 * r_1 = r_C + (m2/m) Ld u1, r_2 = r_C - (m1/m) Ld u1 (docs/model.md §5, Eq. 4), returned as
 * the two terms r_C and rho_i, so that a difference of r_i can be taken term by term (r_C
 * is ~6.5e7 m and would swamp a 1e-2 m change of rho_i in rounding). */
static void sat_position(double m1, double m2, const double q[6], int sat, double rc[3],
                         double rho[3])
{
    const double u1[3] = { cos(q[4]) * cos(q[3]), cos(q[4]) * sin(q[3]), sin(q[4]) };
    const double arm = (sat == 0) ? m2 / (m1 + m2) * q[5] : -m1 / (m1 + m2) * q[5];
    int k;
    for (k = 0; k < 3; ++k) {
        rc[k] = q[k];
        rho[k] = arm * u1[k];
    }
}

static void test_srp_virtual_work(void **state)
{
    /* unequal masses, so the mass weighting of Fd is exercised; unequal true areas */
    const double m1 = 100.0;
    const double m2 = 200.0;
    const double m = m1 + m2;
    const double b = m1 * m2 / (m * m);
    const double steps[6] = { 1.0, 1.0, 1.0, 1e-4, 1e-4, 1e-3 }; /* m, m, m, rad, rad, m */
    ctf_plant_params_t p;
    double X[CTF_SIM_NX];
    double F[2][3];
    double d[6];
    double q[6];
    double Q_fd[6];
    double Q_plant[6];
    const double tau = 0.37;
    int j;
    (void)state;

    params_table1(&p, m1, m2, 1, 1.5, 2.6, 20.0);
    state_generic(&p, 30.0, X);
    assert_int_equal(ctf_plant_srp(&p, tau, X, F[0], F[1], d), CTF_SIM_OK);

    /* the forces themselves against Eq. 30 */
    {
        const double gamma = T_CONE_DEG * T_PI / 180.0;
        const double delta = T_CLOCK_DEG * T_PI / 180.0;
        const double th = (T_OMEGA - T_OMEGA_B) / T_OMEGA * tau - gamma;
        const double fs = T_CR * T_FLUX / T_CLIGHT * cos(gamma) * cos(gamma);
        const double dir[3] = { cos(th), -sin(th) * sin(delta), sin(th) * cos(delta) };
        int k;
        for (k = 0; k < 3; ++k) {
            check_close("F1 Eq. 30", F[0][k], 1.5 * fs * dir[k], 1e-12 * fs);
            check_close("F2 Eq. 30", F[1][k], 2.6 * fs * dir[k], 1e-12 * fs);
        }
    }

    /* q in physical units */
    q[0] = X[0] * p.l;
    q[1] = X[1] * p.l;
    q[2] = X[2] * p.l;
    q[3] = X[3];
    q[4] = X[4];
    q[5] = X[5] * p.l;

    /* Q_j = sum_i F_i . dr_i/dq_j by central differences */
    for (j = 0; j < 6; ++j) {
        double qp[6];
        double qm[6];
        int sat;
        memcpy(qp, q, sizeof q);
        memcpy(qm, q, sizeof q);
        qp[j] += steps[j];
        qm[j] -= steps[j];
        Q_fd[j] = 0.0;
        for (sat = 0; sat < 2; ++sat) {
            double cp[3];
            double cm[3];
            double rp[3];
            double rm[3];
            int k;
            sat_position(m1, m2, qp, sat, cp, rp);
            sat_position(m1, m2, qm, sat, cm, rm);
            for (k = 0; k < 3; ++k) {
                Q_fd[j] += F[sat][k] * ((cp[k] - cm[k]) + (rp[k] - rm[k])) / (2.0 * steps[j]);
            }
        }
    }

    /* the plant's d converted back to generalised forces [N, N, N, N m, N m, N] */
    {
        const double mw2 = m * p.omega * p.omega;
        const double Ld = q[5];
        const double cb = cos(q[4]);
        Q_plant[0] = d[0] * mw2 * p.l;
        Q_plant[1] = d[1] * mw2 * p.l;
        Q_plant[2] = d[2] * mw2 * p.l;
        Q_plant[3] = d[3] * b * mw2 * Ld * Ld * cb * cb;
        Q_plant[4] = d[4] * b * mw2 * Ld * Ld;
        Q_plant[5] = d[5] * b * mw2 * p.l;
    }
    for (j = 0; j < 6; ++j) {
        /* the r_i are linear in X, Y, Z, Ld (exact differences) and the angle steps of
         * 1e-4 rad leave a relative truncation of ~2e-9 */
        const double scale = (j == 3 || j == 4) ? 30.0 * 1e-5 : 1e-5; /* Ld |F|, |F| */
        char what[64];
        (void)snprintf(what, sizeof what, "virtual work Q_%d", j);
        check_close(what, Q_plant[j], Q_fd[j], 1e-8 * scale);
    }
    print_message("[ figure ] SRP generalised forces (N, N m): %.4e %.4e %.4e %.4e %.4e %.4e\n",
                  Q_plant[0], Q_plant[1], Q_plant[2], Q_plant[3], Q_plant[4], Q_plant[5]);
}

/* ---------------------------------------------------------------------------------------- */
/* Coulomb force and the control scaling */

static double coulomb_potential_J(double q1, double q2, double Ld, double lambda)
{
    return T_KC * q1 * q2 * exp(-Ld / lambda) / Ld;
}

static void test_coulomb(void **state)
{
    ctf_plant_params_t p;
    double tl = 0.0;
    const double q = 1e-6;
    const double Ld = 30.0;
    const double lambda = 20.0;
    (void)state;

    params_table1(&p, 150.0, 150.0, 0, 1.0, 2.0, lambda);

    /* Eq. 25, closed form */
    assert_int_equal(ctf_plant_coulomb(&p, Ld, q, q, &tl), CTF_SIM_OK);
    check_close("T_L closed form", tl,
                T_KC * q * q * exp(-Ld / lambda) / (Ld * Ld) * (1.0 + Ld / lambda), 1e-15 * tl);
    print_message("[ figure ] T_L(q1 = q2 = 1 uC, Ld = 30 m, lambda = 20 m) = %.6e N\n", tl);
    assert_true(tl > 0.0); /* like charges repel */
    {
        double tl_unlike = 0.0;
        assert_int_equal(ctf_plant_coulomb(&p, Ld, q, -q, &tl_unlike), CTF_SIM_OK);
        assert_true(tl_unlike < 0.0);
        check_close("unlike = -like", tl_unlike, -tl, 0.0);
    }

    /* T_L = -dV_c/dLd (Eq. 14 -> Eq. 25), 4th-order central difference */
    {
        const double hstep = 1e-2;
        const double dv = (-coulomb_potential_J(q, q, Ld + 2.0 * hstep, lambda) +
                           8.0 * coulomb_potential_J(q, q, Ld + hstep, lambda) -
                           8.0 * coulomb_potential_J(q, q, Ld - hstep, lambda) +
                           coulomb_potential_J(q, q, Ld - 2.0 * hstep, lambda)) /
                          (12.0 * hstep);
        check_close("T_L = -dV_c/dLd", tl, -dv, 1e-9 * tl);
    }

    /* no plasma (lambda -> infinity): Coulomb's law */
    {
        ctf_plant_params_t pv = p;
        pv.debye = 1e30;
        assert_int_equal(ctf_plant_coulomb(&pv, Ld, 2e-6, 3e-6, &tl), CTF_SIM_OK);
        check_close("Coulomb law", tl, T_KC * 6e-12 / (Ld * Ld), 1e-14 * tl);
    }

    /* the plant uses its own Debye length */
    {
        ctf_plant_params_t p40 = p;
        double tl40 = 0.0;
        p40.debye = 40.0;
        assert_int_equal(ctf_plant_coulomb(&p40, Ld, q, q, &tl40), CTF_SIM_OK);
        check_close("Debye 40 m", tl40,
                    T_KC * q * q * exp(-Ld / 40.0) / (Ld * Ld) * (1.0 + Ld / 40.0), 1e-15 * tl40);
    }

    assert_int_equal(ctf_plant_coulomb(NULL, Ld, q, q, &tl), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_coulomb(&p, Ld, q, q, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_coulomb(&p, 0.0, q, q, &tl), CTF_SIM_EDOMAIN);
    assert_int_equal(ctf_plant_coulomb(&p, NAN, q, q, &tl), CTF_SIM_ENONFINITE);
}

/* Each command enters its row with the scaling of a force on the right generalised mass:
 * thrust on m (x''), torque on Is cos^2 beta (alpha'') and Is (beta''), Coulomb force on the
 * reduced mass b m (Ld''), each divided by omega^2 and by l for lengths; Is = m b Ld^2
 * (the B U term of Eq. 33, with the scaling of Eq. 17). */
static void test_control_scaling(void **state)
{
    ctf_plant_params_t p;
    ctf_plant_input_t in0;
    ctf_plant_input_t in;
    ctf_plant_aux_t aux;
    double X[CTF_SIM_NX];
    double d0[CTF_SIM_NX];
    double d1[CTF_SIM_NX];
    const double T[3] = { 1e-3, -2e-3, 5e-4 };
    const double Ta = 2e-6;
    const double Tb = -3e-6;
    double Is;
    double Ld;
    double w2;
    double tl;
    int i;
    (void)state;

    params_table1(&p, 120.0, 180.0, 1, 1.5, 2.6, 20.0);
    state_generic(&p, 30.0, X);
    Ld = X[5] * p.l;
    Is = p.m * p.b * Ld * Ld;
    w2 = p.omega * p.omega;
    zero_input(&in0);
    in = in0;
    memcpy(in.thrust_N, T, sizeof T);
    in.torque_Nm[0] = Ta;
    in.torque_Nm[1] = Tb;
    in.q_C[0] = 1e-6;
    in.q_C[1] = 2e-6;
    assert_int_equal(ctf_plant_deriv(&p, 0.2, X, &in0, d0, NULL), CTF_SIM_OK);
    assert_int_equal(ctf_plant_deriv(&p, 0.2, X, &in, d1, &aux), CTF_SIM_OK);
    assert_int_equal(ctf_plant_coulomb(&p, Ld, 1e-6, 2e-6, &tl), CTF_SIM_OK);

    for (i = 0; i < 6; ++i) {
        check_close("positions rows unchanged", d1[i], d0[i], 0.0);
    }
    for (i = 0; i < 3; ++i) {
        const double want = T[i] / (p.m * w2 * p.l);
        check_close("thrust -> x''", d1[6 + i] - d0[6 + i], want, 1e-12 * fabs(want) + 1e-17);
        check_close("aux.U thrust", aux.U[i], want, 1e-14 * fabs(want));
    }
    {
        const double cb = cos(X[4]);
        const double wa = Ta / (Is * cb * cb * w2);
        const double wb = Tb / (Is * w2);
        const double wl = tl / (p.m * p.b * w2 * p.l);
        check_close("torque -> alpha''", d1[9] - d0[9], wa, 1e-10 * fabs(wa));
        check_close("torque -> beta''", d1[10] - d0[10], wb, 1e-10 * fabs(wb));
        check_close("Coulomb -> eps''", d1[11] - d0[11], wl, 1e-10 * fabs(wl));
        check_close("aux.coulomb", aux.coulomb_N, tl, 1e-15 * tl);
        check_close("aux.U6", aux.U[5], wl, 1e-14 * fabs(wl));
        check_close("aux.U4", aux.U[3], Ta / (p.b * p.m * w2), 1e-14 * fabs(aux.U[3]));
        check_close("aux.U5", aux.U[4], Tb / (p.b * p.m * w2), 1e-14 * fabs(aux.U[4]));
    }
}

/* Truth-side input errors (docs/model.md §11) through ctf_run_plant_params: the inputs that
 * act are R (k o T) for the thrust (R about z by 0.1 rad: closed form), k_t o T for the
 * torques and k_c T_L for the Coulomb force; a matrix that is not a rotation is refused. */
static void test_input_errors(void **state)
{
    ctf_scenario_t s;
    ctf_plant_params_t p0;
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    ctf_plant_aux_t a0;
    ctf_plant_aux_t a;
    double X[CTF_SIM_NX];
    double d[CTF_SIM_NX];
    const double th = 0.1;
    const double k[3] = { 0.5, 2.0, 1.0 };
    const double T[3] = { 1e-3, -2e-3, 5e-4 };
    double want[3];
    int i;
    (void)state;

    scenario_table1(&s, 120.0, 180.0, 1, 1.5, 2.6, 20.0);
    assert_int_equal(ctf_run_plant_params(&s, &p0), CTF_SIM_OK);
    assert_int_equal(p0.input_errors, 0); /* no section: nominal, whatever the fields hold */
    s.plant_errors.present = 1;
    s.plant_errors.mass_scale[0] = s.plant_errors.mass_scale[1] = 1.0;
    memcpy(s.plant_errors.thrust_scale, k, sizeof k);
    s.plant_errors.thrust_rot_rad[2] = th;
    s.plant_errors.torque_scale[0] = 0.8;
    s.plant_errors.torque_scale[1] = 1.25;
    s.plant_errors.coulomb_scale = 0.7;
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    assert_int_equal(p.input_errors, 1);

    state_generic(&p, 30.0, X);
    zero_input(&in);
    memcpy(in.thrust_N, T, sizeof T);
    in.torque_Nm[0] = 2e-6;
    in.torque_Nm[1] = -3e-6;
    in.q_C[0] = 1e-6;
    in.q_C[1] = 2e-6;
    assert_int_equal(ctf_plant_deriv(&p0, 0.2, X, &in, d, &a0), CTF_SIM_OK);
    assert_int_equal(ctf_plant_deriv(&p, 0.2, X, &in, d, &a), CTF_SIM_OK);
    want[0] = cos(th) * k[0] * T[0] - sin(th) * k[1] * T[1];
    want[1] = sin(th) * k[0] * T[0] + cos(th) * k[1] * T[1];
    want[2] = k[2] * T[2];
    for (i = 0; i < 3; ++i) {
        const double u = want[i] / (p.m * p.omega * p.omega * p.l);
        check_close("aux.U thrust with errors", a.U[i], u, 1e-14 * fabs(u));
    }
    check_close("aux.U4 torque scale", a.U[3], 0.8 * a0.U[3], 1e-15 * fabs(a0.U[3]));
    check_close("aux.U5 torque scale", a.U[4], 1.25 * a0.U[4], 1e-15 * fabs(a0.U[4]));
    check_close("Coulomb scale", a.coulomb_N, 0.7 * a0.coulomb_N, 1e-15 * a0.coulomb_N);

    p.thrust_rot[0][1] += 1e-6; /* no longer a rotation */
    assert_int_equal(ctf_plant_deriv(&p, 0.2, X, &in, d, NULL), CTF_SIM_EARG);
    p.thrust_rot[0][1] -= 1e-6;
    p.torque_scale[1] = -1.0;
    assert_int_equal(ctf_plant_params_check(&p), CTF_SIM_EARG);
}

/* ---------------------------------------------------------------------------------------- */
/* Euler-Lagrange check of f(X) (Eqs. 18-23) */

enum { PART_ORBIT = 0, PART_TETHER = 1 };

/* The Lagrangian of docs/model.md §2 (Eqs. 3, 5, 7, 13, with P2 of Eq. 24), per m omega^2 l^2,
 * split into the part that depends on C only (orbit) and the rest (tether):
 * L = L_orbit + L_tether. The two are
 * differentiated separately because L_tether is O(b eps^2) ~ 1e-15 at Ld = 30 m and would
 * drown in the rounding of the O(1) orbital part. q = (x, y, z, alpha, beta, eps). */
static double lagrangian(int part, double nu, double b, const double q[6], const double qd[6])
{
    const double x = q[0];
    const double y = q[1];
    const double z = q[2];
    const double r1 = sqrt((1.0 + x) * (1.0 + x) + y * y + z * z);
    const double r2 = sqrt(x * x + y * y + z * z);
    if (part == PART_ORBIT) {
        const double T = 0.5 * (qd[0] * qd[0] + qd[1] * qd[1] + qd[2] * qd[2]) +
                         (x * qd[1] - y * qd[0]) + 0.5 * ((x + 1.0 - nu) * (x + 1.0 - nu) + y * y);
        const double V = -(1.0 - nu) / r1 - nu / r2;
        return T - V;
    } else {
        const double eps = q[5];
        const double cb = cos(q[4]);
        const double u1[3] = { cb * cos(q[3]), cb * sin(q[3]), sin(q[4]) };
        const double c1 = ((1.0 + x) * u1[0] + y * u1[1] + z * u1[2]) / r1;
        const double c2 = (x * u1[0] + y * u1[1] + z * u1[2]) / r2;
        const double P2_1 = 0.5 * (3.0 * c1 * c1 - 1.0);
        const double P2_2 = 0.5 * (3.0 * c2 * c2 - 1.0);
        const double spin = 1.0 + qd[3];
        const double T =
            0.5 * b * eps * eps * (qd[4] * qd[4] + spin * spin * cb * cb) + 0.5 * b * qd[5] * qd[5];
        const double V =
            -b * eps * eps * ((1.0 - nu) * P2_1 / (r1 * r1 * r1) + nu * P2_2 / (r2 * r2 * r2));
        return T - V;
    }
}

/* dL/dqd_i: L is quadratic in the rates, so a central difference with step 1 is exact. */
static double dl_dqd(int part, double nu, double b, const double q[6], const double qd[6], int i)
{
    double a[6];
    double c[6];
    memcpy(a, qd, sizeof a);
    memcpy(c, qd, sizeof c);
    a[i] += 1.0;
    c[i] -= 1.0;
    return 0.5 * (lagrangian(part, nu, b, q, a) - lagrangian(part, nu, b, q, c));
}

/* d^2 L / dqd_i dqd_j (exact for a quadratic, steps 1). */
static double d2l_dqd2(int part, double nu, double b, const double q[6], const double qd[6], int i,
                       int j)
{
    double a[6];
    double c[6];
    memcpy(a, qd, sizeof a);
    memcpy(c, qd, sizeof c);
    a[j] += 1.0;
    c[j] -= 1.0;
    return 0.5 * (dl_dqd(part, nu, b, q, a, i) - dl_dqd(part, nu, b, q, c, i));
}

/* 4th-order central difference in q_j of L (which = -1) or of dL/dqd_which. */
static double d_dq(int part, double nu, double b, const double q[6], const double qd[6], int j,
                   int which, double step)
{
    const double k[4] = { -2.0, -1.0, 1.0, 2.0 };
    const double w[4] = { 1.0, -8.0, 8.0, -1.0 };
    double sum = 0.0;
    int s;
    for (s = 0; s < 4; ++s) {
        double qq[6];
        double v;
        memcpy(qq, q, sizeof qq);
        qq[j] += k[s] * step;
        v = (which < 0) ? lagrangian(part, nu, b, qq, qd) : dl_dqd(part, nu, b, qq, qd, which);
        sum += w[s] * v;
    }
    return sum / (12.0 * step);
}

/* Accelerations from Euler-Lagrange, d/dtau(dL/dqd) - dL/dq = 0, expanded as
 *   M qdd = dL/dq - (d^2L/dqd dq) qd    (L has no explicit tau),
 * with M = d^2L/dqd^2; the rows are solved with LAPACKE. rhs_part keeps the orbit and
 * tether parts of the right-hand side apart. */
static void el_accel(double nu, double b, const double q[6], const double qd[6], double M[6][6],
                     double rhs_part[2][6])
{
    double steps[6];
    int part;
    int i;
    int j;
    steps[0] = steps[1] = steps[2] = 5e-5;
    steps[3] = steps[4] = 1e-3;
    steps[5] = 1e-3 * q[5];
    for (i = 0; i < 6; ++i) {
        for (j = 0; j < 6; ++j) {
            M[i][j] = d2l_dqd2(PART_ORBIT, nu, b, q, qd, i, j) +
                      d2l_dqd2(PART_TETHER, nu, b, q, qd, i, j);
        }
    }
    for (part = 0; part < 2; ++part) {
        for (i = 0; i < 6; ++i) {
            double r = d_dq(part, nu, b, q, qd, i, -1, steps[i]);
            for (j = 0; j < 6; ++j) {
                r -= d_dq(part, nu, b, q, qd, j, i, steps[j]) * qd[j];
            }
            rhs_part[part][i] = r;
        }
    }
}

static void el_check_state(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                           const char *label)
{
    ctf_plant_input_t in;
    double dX[CTF_SIM_NX];
    double dX_orbit[CTF_SIM_NX];
    double Xo[CTF_SIM_NX];
    double M[6][6];
    double rhs[2][6];
    double A[36];
    double B[6];
    double Ao[9];
    double Bo[3];
    double Bt[3];
    lapack_int ipiv[6];
    double eps = X[5];
    int i;
    int j;

    zero_input(&in);
    assert_int_equal(ctf_plant_deriv(p, 0.0, X, &in, dX, NULL), CTF_SIM_OK);
    /* the same state with a vanishing tether: only the CRTBP terms remain in rows 6..8 */
    memcpy(Xo, X, sizeof Xo);
    Xo[5] = 1e-100;
    Xo[11] = 0.0;
    assert_int_equal(ctf_plant_deriv(p, 0.0, Xo, &in, dX_orbit, NULL), CTF_SIM_OK);

    el_accel(p->nu, p->b, X, X + 6, M, rhs);

    /* M is block diagonal (no coupling between C's and the tether's rates) */
    for (i = 0; i < 3; ++i) {
        for (j = 3; j < 6; ++j) {
            check_close("M off-diagonal block", M[i][j], 0.0, 1e-15);
            check_close("M off-diagonal block", M[j][i], 0.0, 1e-15);
        }
    }

    /* full solve; tether rows compared with the plant */
    for (i = 0; i < 6; ++i) {
        for (j = 0; j < 6; ++j) {
            A[i * 6 + j] = M[i][j];
        }
        B[i] = rhs[PART_ORBIT][i] + rhs[PART_TETHER][i];
    }
    assert_int_equal(LAPACKE_dgesv(LAPACK_ROW_MAJOR, 6, 1, A, 6, ipiv, B, 1), 0);
    print_message("[ figure ] EL %s: alpha'' %.12e vs %.12e, beta'' %.12e vs %.12e, "
                  "eps''/eps %.12e vs %.12e\n",
                  label, dX[9], B[3], dX[10], B[4], dX[11] / eps, B[5] / eps);
    /* finite-difference error: ~1e-12 relative on terms of O(1..10) */
    check_close("EL alpha''", dX[9], B[3], 1e-9);
    check_close("EL beta''", dX[10], B[4], 1e-9);
    check_close("EL eps''", dX[11] / eps, B[5] / eps, 1e-9);

    /* rows x, y, z: the CRTBP part and the gravity-gradient part separately */
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            Ao[i * 3 + j] = M[i][j];
        }
        Bo[i] = rhs[PART_ORBIT][i];
        Bt[i] = rhs[PART_TETHER][i];
    }
    {
        double Ao2[9];
        memcpy(Ao2, Ao, sizeof Ao2);
        assert_int_equal(LAPACKE_dgesv(LAPACK_ROW_MAJOR, 3, 1, Ao, 3, ipiv, Bo, 1), 0);
        assert_int_equal(LAPACKE_dgesv(LAPACK_ROW_MAJOR, 3, 1, Ao2, 3, ipiv, Bt, 1), 0);
    }
    for (i = 0; i < 3; ++i) {
        const double gg_plant = dX[6 + i] - dX_orbit[6 + i];
        const double gg_scale = p->b * eps * eps * 30.0; /* b eps^2 |G|, |G| ~ 3 nu/r2^4 */
        char what[80];
        (void)snprintf(what, sizeof what, "EL CRTBP row %d", i);
        check_close(what, dX_orbit[6 + i], Bo[i], 1e-10);
        (void)snprintf(what, sizeof what, "EL gravity-gradient row %d (%s)", i, label);
        /* the plant's difference carries the rounding of the O(1e-3..1e-2) row */
        check_close(what, gg_plant, Bt[i], 1e-6 * gg_scale + 4.0 * DBL_EPSILON * fabs(dX[6 + i]));
    }
    print_message("[ figure ] EL %s: eps^2 b G = %.6e %.6e %.6e (plant) vs %.6e %.6e %.6e (dL)\n",
                  label, dX[6] - dX_orbit[6], dX[7] - dX_orbit[7], dX[8] - dX_orbit[8], Bt[0],
                  Bt[1], Bt[2]);
}

static void test_euler_lagrange(void **state)
{
    ctf_plant_params_t p;
    double X[CTF_SIM_NX];
    (void)state;

    params_table1(&p, 100.0, 200.0, 0, 1.0, 2.0, 20.0);
    state_generic(&p, 30.0, X);
    el_check_state(&p, X, "Ld = 30 m");
    /* an exaggerated separation (eps = 0.01, Ld = 3890 km): the tether terms of the x, y, z
     * rows (eps^2 b G, printed as eps b in the paper) are then far above rounding */
    X[5] = 0.01;
    X[11] = 0.002;
    el_check_state(&p, X, "eps = 0.01");
}

/* ---------------------------------------------------------------------------------------- */
/* energy */

/* h = sum qd dL/dqd - L + V_c from the Lagrangian above (Eqs. 3, 5, 7, 13), against
 * ctf_plant_energy_parts. */
static void test_energy_function(void **state)
{
    ctf_plant_params_t p;
    double X[CTF_SIM_NX];
    double h_orbit;
    double h_tether;
    double h;
    double want[2];
    const double q1 = 1e-6;
    const double q2 = -2e-6;
    int part;
    int i;
    (void)state;

    params_table1(&p, 100.0, 200.0, 0, 1.0, 2.0, 20.0);
    state_generic(&p, 30.0, X);
    assert_int_equal(ctf_plant_energy_parts(&p, X, q1, q2, &h_orbit, &h_tether), CTF_SIM_OK);
    assert_int_equal(ctf_plant_energy(&p, X, q1, q2, &h), CTF_SIM_OK);
    for (part = 0; part < 2; ++part) {
        want[part] = -lagrangian(part, p.nu, p.b, X, X + 6);
        for (i = 0; i < 6; ++i) {
            want[part] += X[6 + i] * dl_dqd(part, p.nu, p.b, X, X + 6, i);
        }
    }
    want[PART_TETHER] +=
        coulomb_potential_J(q1, q2, X[5] * p.l, p.debye) / (p.m * p.omega * p.omega * p.l * p.l);
    check_close("h_orbit", h_orbit, want[PART_ORBIT], 1e-14);
    check_close("h_tether", h_tether, want[PART_TETHER], 1e-9 * fabs(want[PART_TETHER]));
    check_close("h = h_orbit + h_tether", h, h_orbit + h_tether, 0.0);
}

/* Conservation with constant charges, no thrust, no SRP, at the default step of paper.json
 * (1 s, h = omega * 1 s in tau), over tau in [0, 1] (4.35 days, 375 658 steps).
 *
 * Normalisation: h ~ -1.6 is dominated by the orbital term (CRTBP Jacobi energy of C);
 * the tether part is O(b eps^2) + V_c ~ 1e-13 at Ld = 30 m, below the 1e-10 relative
 * tolerance. The specified relative check |dh|/|h| <= 1e-10 is done, but it cannot see the
 * tether, so the budget is also closed in absolute terms: the Coulomb repulsion converts
 * V_c (~2e-13) into tether kinetic energy over the run, and the total h must stay
 * constant to a small fraction of that exchanged energy (a wrong factor or sign of T_L,
 * or a tether EOM that does not follow from L, would show up at 100 % of it). The floor of
 * that check is the rounding of the O(1) orbital part (a few ulp of 1.6, ~1e-15). */
static void test_energy_conservation_default_step(void **state)
{
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    double X[CTF_SIM_NX];
    double ho0;
    double ht0;
    double ho1;
    double ht1;
    const double q = 1e-6;
    const double T = 1.0;
    double h;
    double tau = 0.0;
    long n;
    long k;
    double vc0;
    double vc1;
    (void)state;

    params_table1(&p, 150.0, 150.0, 0, 1.5, 2.6, 20.0);
    zero_input(&in);
    in.q_C[0] = q;
    in.q_C[1] = q;
    X[0] = p.x_l2 + 1e-4;
    X[1] = -5e-5;
    X[2] = 2e-5;
    X[3] = 0.2;
    X[4] = 0.1;
    X[5] = 30.0 / p.l;
    X[6] = 1e-4;
    X[7] = -1e-4;
    X[8] = 5e-5;
    X[9] = 0.05;
    X[10] = -0.03;
    X[11] = 0.0;
    h = p.omega * 1.0; /* sim.rk4_step_s of paper.json */
    n = (long)ceil(T / h);
    assert_int_equal(ctf_plant_energy_parts(&p, X, q, q, &ho0, &ht0), CTF_SIM_OK);
    vc0 = coulomb_potential_J(q, q, X[5] * p.l, p.debye) / (p.m * p.omega * p.omega * p.l * p.l);
    for (k = 0; k < n; ++k) {
        const double step = (k == n - 1) ? T - tau : h;
        assert_int_equal(ctf_plant_rk4(&p, tau, step, &in, X), CTF_SIM_OK);
        tau = (double)(k + 1) * h;
    }
    assert_int_equal(ctf_plant_energy_parts(&p, X, q, q, &ho1, &ht1), CTF_SIM_OK);
    vc1 = coulomb_potential_J(q, q, X[5] * p.l, p.debye) / (p.m * p.omega * p.omega * p.l * p.l);
    {
        const double h0 = ho0 + ht0;
        const double dh = (ho1 - ho0) + (ht1 - ht0); /* differences taken part by part */
        const double dvc = vc1 - vc0;
        print_message("[ figure ] energy, %ld steps of %.4g (tau): h0 = %.15f, dh = %.3e, "
                      "|dh/h0| = %.3e; tether: h_t0 = %.4e, dh_t = %.4e, dV_c = %.4e, "
                      "|dh/dV_c| = %.3e; Ld %.2f -> %.2f m\n",
                      n, h, h0, dh, fabs(dh / h0), ht0, ht1 - ht0, dvc, fabs(dh / dvc), 30.0,
                      X[5] * p.l);
        assert_true(fabs(dh) <= 1e-10 * fabs(h0));
        assert_true(fabs(dvc) > 0.5 * vc0); /* most of V_c was exchanged: the check bites */
        assert_true(fabs(dh) <= 1e-2 * fabs(dvc));
    }
}

/* The same conservation law at an exaggerated separation (eps = 0.01) and a long Debye
 * length, where the tether energy is ~1e-5 of h and the coupling terms (eps^2 b G in the
 * x, y, z rows, the gravity torques) move energy between C and the tether at a rate far
 * above rounding; the printed eps*b would break it by a factor 1/eps = 100. */
static void test_energy_conservation_large_tether(void **state)
{
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    double X[CTF_SIM_NX];
    double ho0;
    double ht0;
    double ho1;
    double ht1;
    const double q = 4.0; /* C: V_c ~ 1e-4 m omega^2 l^2 at Ld = 3890 km, lambda = 1e7 m */
    const long n = 2000;
    (void)state;

    params_table1(&p, 100.0, 200.0, 0, 1.5, 2.6, 1e7);
    zero_input(&in);
    in.q_C[0] = q;
    in.q_C[1] = q;
    state_generic(&p, 0.01 * T_L, X);
    X[11] = 0.001;
    assert_int_equal(ctf_plant_energy_parts(&p, X, q, q, &ho0, &ht0), CTF_SIM_OK);
    integrate(&p, &in, 1.0, n, X);
    assert_int_equal(ctf_plant_energy_parts(&p, X, q, q, &ho1, &ht1), CTF_SIM_OK);
    {
        const double dh = (ho1 - ho0) + (ht1 - ht0);
        print_message("[ figure ] energy, eps = 0.01: h0 = %.12f, h_tether %.4e -> %.4e, "
                      "h_orbit change %.4e, |dh/h0| = %.3e\n",
                      ho0 + ht0, ht0, ht1, ho1 - ho0, fabs(dh / (ho0 + ht0)));
        assert_true(fabs(ho1 - ho0) > 1e-7); /* energy really moved between C and tether */
        assert_true(fabs(dh) <= 1e-10 * fabs(ho0 + ht0));
    }
}

/* ---------------------------------------------------------------------------------------- */
/* RK4 order */

/* Global error of RK4 is O(h^4): halving the step divides it by 16. Everything on: thrust,
 * torques, charges, SRP (time-dependent). Ld = 1 km and a 1 km Debye length so that the
 * Coulomb and differential-SRP accelerations of eps act on time scales ~1 in tau (at
 * Ld = 30 m they act in ~0.05, which would need far smaller steps to be asymptotic). */
static void test_rk4_order(void **state)
{
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    double X0[CTF_SIM_NX];
    double Xh[CTF_SIM_NX];
    double Xh2[CTF_SIM_NX];
    double Xref[CTF_SIM_NX];
    const double T = 0.5;
    const long n = 10; /* h = 0.05 */
    double e1;
    double e2;
    double ratio;
    (void)state;

    params_table1(&p, 150.0, 150.0, 1, 1.5, 2.6, 1000.0);
    zero_input(&in);
    in.thrust_N[0] = 2e-4;
    in.thrust_N[1] = -1e-4;
    in.thrust_N[2] = 1e-4;
    in.torque_Nm[0] = 1e-4;
    in.torque_Nm[1] = -5e-5;
    in.q_C[0] = 1e-5;
    in.q_C[1] = 1e-5;
    state_generic(&p, 1000.0, X0);

    memcpy(Xh, X0, sizeof Xh);
    memcpy(Xh2, X0, sizeof Xh2);
    memcpy(Xref, X0, sizeof Xref);
    integrate(&p, &in, T, n, Xh);
    integrate(&p, &in, T, 2 * n, Xh2);
    integrate(&p, &in, T, 2 * n * 64, Xref);
    e1 = state_err(Xh, Xref, X0[5]);
    e2 = state_err(Xh2, Xref, X0[5]);
    ratio = e1 / e2;
    print_message("[ figure ] RK4: err(h = %.3g) = %.3e, err(h/2) = %.3e, ratio = %.3f\n",
                  T / (double)n, e1, e2, ratio);
    assert_true(e2 > 1e3 * DBL_EPSILON); /* truncation, not rounding, is measured */
    assert_true(fabs(ratio - 16.0) <= 2.0);
}

/* ---------------------------------------------------------------------------------------- */
/* scenario, initial state, validation */

static void test_initial_state(void **state)
{
    ctf_scenario_t s;
    ctf_plant_params_t p;
    double X0[CTF_SIM_NX];
    (void)state;

    scenario_table1(&s, 150.0, 150.0, 1, 1.5, 2.6, 20.0);
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    check_close("m", p.m, 300.0, 0.0);
    check_close("b", p.b, 0.25, 1e-16);
    check_close("ws", p.ws, T_OMEGA - T_OMEGA_B, 0.0);
    check_close("gamma", p.gamma, 15.0 * T_PI / 180.0, 1e-16);
    check_close("delta", p.delta, 30.0 * T_PI / 180.0, 1e-16);
    assert_int_equal(p.srp_enabled, 1);
    assert_int_equal(ctf_run_initial_state(&p, &s, X0), CTF_SIM_OK);
    check_close("x0", X0[0], p.x_l2 - 190e3 / T_L, 1e-16);
    check_close("y0", X0[1], 155.6e3 / T_L, 1e-19);
    check_close("z0", X0[2], -155.6e3 / T_L, 1e-19);
    check_close("alpha0", X0[3], 0.1, 0.0);
    check_close("beta0", X0[4], 0.1, 0.0);
    check_close("eps0 = 25 m / l", X0[5], 25.0 / T_L, 1e-24);
    check_close("x'0", X0[6], 0.1, 0.0);
    check_close("y'0", X0[7], -0.1, 0.0);
    check_close("z'0", X0[8], 0.0, 0.0);
    check_close("alpha'0", X0[9], 0.1, 0.0);
    check_close("beta'0", X0[10], -0.1, 0.0);
    check_close("eps'0", X0[11], 0.0, 0.0);

    /* bad scenarios */
    s.m1 = 0.0;
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_EARG);
    s.m1 = 150.0;
    s.nu = NAN;
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_ENONFINITE);
    s.nu = T_NU;
    s.initial.Ld_m = 0.0;
    assert_int_equal(ctf_run_initial_state(&p, &s, X0), CTF_SIM_EDOMAIN);
    assert_int_equal(ctf_run_plant_params(NULL, &p), CTF_SIM_EARG);
    assert_int_equal(ctf_run_plant_params(&s, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_run_initial_state(&p, NULL, X0), CTF_SIM_EARG);
}

/* paper.json through the real loader gives the same parameters as Table 1 typed above. */
static void test_paper_scenario(void **state)
{
    ctf_scenario_t s;
    ctf_plant_params_t p;
    ctf_plant_params_t ref;
    double X0[CTF_SIM_NX];
    char err[CTF_SCN_ERRLEN];
    (void)state;

    if (ctf_scenario_load(PAPER, &s, err, sizeof err) != CTF_SCN_OK) {
        print_error("%s\n", err);
        fail();
    }
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    params_table1(&ref, 150.0, 150.0, 1, 1.5, 2.6, 20.0);
    check_close("paper x_l2", p.x_l2, ref.x_l2, 0.0);
    check_close("paper b", p.b, ref.b, 0.0);
    check_close("paper A1", p.A1, 1.5, 0.0);
    check_close("paper A2", p.A2, 2.6, 0.0);
    check_close("paper debye", p.debye, 20.0, 0.0);
    check_close("paper step", s.sim.rk4_step_s, 1.0, 0.0);
    assert_int_equal(ctf_run_initial_state(&p, &s, X0), CTF_SIM_OK);
    check_close("paper eps0", X0[5], 25.0 / T_L, 1e-24);
}

static void test_validation(void **state)
{
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    double X[CTF_SIM_NX];
    double Xb[CTF_SIM_NX];
    double dX[CTF_SIM_NX];
    double F1[3];
    double F2[3];
    double d[6];
    double h;
    (void)state;

    params_table1(&p, 150.0, 150.0, 1, 1.5, 2.6, 20.0);
    zero_input(&in);
    state_generic(&p, 30.0, X);
    assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_OK);

    /* NULL */
    assert_int_equal(ctf_plant_deriv(NULL, 0.0, X, &in, dX, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_deriv(&p, 0.0, NULL, &in, dX, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_deriv(&p, 0.0, X, NULL, dX, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, NULL, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_rk4(NULL, 0.0, 1e-3, &in, X), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_rk4(&p, 0.0, 1e-3, NULL, X), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_rk4(&p, 0.0, 1e-3, &in, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_energy(&p, X, 0.0, 0.0, NULL), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_energy(NULL, X, 0.0, 0.0, &h), CTF_SIM_EARG);
    assert_int_equal(ctf_plant_srp(&p, 0.0, X, NULL, F2, d), CTF_SIM_EARG);
    assert_int_equal(ctf_run_initial_state(NULL, NULL, NULL), CTF_SIM_EARG);

    /* non-finite */
    memcpy(Xb, X, sizeof Xb);
    Xb[7] = NAN;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_ENONFINITE);
    assert_int_equal(ctf_plant_energy(&p, Xb, 0.0, 0.0, &h), CTF_SIM_ENONFINITE);
    assert_int_equal(ctf_plant_srp(&p, 0.0, Xb, F1, F2, d), CTF_SIM_ENONFINITE);
    Xb[7] = INFINITY;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_ENONFINITE);
    assert_int_equal(ctf_plant_deriv(&p, NAN, X, &in, dX, NULL), CTF_SIM_ENONFINITE);
    in.thrust_N[1] = NAN;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_ENONFINITE);
    zero_input(&in);
    in.q_C[0] = INFINITY;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_ENONFINITE);
    zero_input(&in);
    assert_int_equal(ctf_plant_rk4(&p, 0.0, NAN, &in, X), CTF_SIM_ENONFINITE);

    /* domain */
    memcpy(Xb, X, sizeof Xb);
    Xb[5] = 0.0;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_EDOMAIN);
    Xb[5] = -1e-8;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_EDOMAIN);
    assert_int_equal(ctf_plant_energy(&p, Xb, 0.0, 0.0, &h), CTF_SIM_EDOMAIN);
    memcpy(Xb, X, sizeof Xb);
    Xb[4] = 0.5 * T_PI; /* cos beta = 6e-17 */
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_EDOMAIN);
    memcpy(Xb, X, sizeof Xb);
    Xb[0] = 0.0;
    Xb[1] = 0.0;
    Xb[2] = 0.0; /* at the Moon's centre */
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_EDOMAIN);
    Xb[0] = -1.0; /* at the Earth's centre */
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xb, &in, dX, NULL), CTF_SIM_EDOMAIN);

    /* a failed step leaves X unchanged; h <= 0 is refused */
    memcpy(Xb, X, sizeof Xb);
    Xb[5] = 0.0;
    {
        double Xc[CTF_SIM_NX];
        memcpy(Xc, Xb, sizeof Xc);
        assert_int_equal(ctf_plant_rk4(&p, 0.0, 1e-3, &in, Xb), CTF_SIM_EDOMAIN);
        assert_memory_equal(Xb, Xc, sizeof Xc);
        memcpy(Xc, X, sizeof Xc);
        assert_int_equal(ctf_plant_rk4(&p, 0.0, 0.0, &in, X), CTF_SIM_EARG);
        assert_int_equal(ctf_plant_rk4(&p, 0.0, -1e-3, &in, X), CTF_SIM_EARG);
        assert_memory_equal(X, Xc, sizeof Xc);
    }

    /* an inconsistent parameter set (b not m1 m2/m^2) is refused, not used */
    {
        ctf_plant_params_t q = p;
        q.b = 0.3;
        assert_int_equal(ctf_plant_deriv(&q, 0.0, X, &in, dX, NULL), CTF_SIM_EARG);
        q = p;
        q.debye = 0.0;
        assert_int_equal(ctf_plant_deriv(&q, 0.0, X, &in, dX, NULL), CTF_SIM_EARG);
        q = p;
        q.omega = NAN;
        assert_int_equal(ctf_plant_deriv(&q, 0.0, X, &in, dX, NULL), CTF_SIM_ENONFINITE);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_x_l2),
        cmocka_unit_test(test_srp_magnitude),
        cmocka_unit_test(test_srp_virtual_work),
        cmocka_unit_test(test_coulomb),
        cmocka_unit_test(test_control_scaling),
        cmocka_unit_test(test_input_errors),
        cmocka_unit_test(test_euler_lagrange),
        cmocka_unit_test(test_energy_function),
        cmocka_unit_test(test_energy_conservation_default_step),
        cmocka_unit_test(test_energy_conservation_large_tether),
        cmocka_unit_test(test_rk4_order),
        cmocka_unit_test(test_initial_state),
        cmocka_unit_test(test_paper_scenario),
        cmocka_unit_test(test_validation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
