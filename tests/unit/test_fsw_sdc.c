/*
 * test_fsw_sdc.c - the flight core's design model (fsw/core/ctf_sdc.c) against the plant
 * library's truth model (sim/ctf_plant.c, implemented independently from docs/model.md):
 * F(X) X = f(X) (Eq. 33 against Eqs. 18-23: ctf_plant_deriv with zero inputs, SRP off) at
 * 1000 random states, to
 * 1e-12 relative to the size of the largest additive term of each row's equation of motion
 * (computed here from docs/model.md §3); F[10][4] near beta = 0 without 0/0; the structure
 * of B, Bm (Eq. 53) and B^+; the feed-forward against the plant; the domain checks.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_sdc.h"
#include "ctf_test_fsw.h"

#define NU_EM 0.012150585
#define L_EM 3.89e8
#define PI_D 3.14159265358979323846

static ctf_plant_params_t plant_params(void)
{
    static ctf_scenario_t s;
    ctf_plant_params_t p;
    assert_int_equal(ctf_tf_paper_scenario(&s), 0);
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    p.srp_enabled = 0;
    return p;
}

/* Sum of |additive terms| of each row of docs/model.md §3 (the scale of rounding). */
static void term_scales(const ctf_plant_params_t *p, const double *X, double sc[CTF_NX])
{
    double x = X[0], y = X[1], z = X[2], al = X[3], be = X[4], eps = X[5];
    double xd = X[6], yd = X[7], ald = X[9], bed = X[10], epsd = X[11];
    double nu = p->nu, X1 = 1.0 + x;
    double r1 = sqrt(X1 * X1 + y * y + z * z), r2 = sqrt(x * x + y * y + z * z);
    double sa = sin(al), ca = cos(al), sb = sin(be), cb = cos(be);
    double u1[3] = { cb * ca, cb * sa, sb }, u2[3] = { -sa, ca, 0.0 },
           u3[3] = { -sb * ca, -sb * sa, cb };
    double p1[3] = { X1, y, z }, p2[3] = { x, y, z };
    double a11 = fabs(p1[0] * u1[0]) + fabs(p1[1] * u1[1]) + fabs(p1[2] * u1[2]);
    double a21 = fabs(p2[0] * u1[0]) + fabs(p2[1] * u1[1]) + fabs(p2[2] * u1[2]);
    double a12 = fabs(p1[0] * u2[0]) + fabs(p1[1] * u2[1]);
    double a22 = fabs(p2[0] * u2[0]) + fabs(p2[1] * u2[1]);
    double a13 = fabs(p1[0] * u3[0]) + fabs(p1[1] * u3[1]) + fabs(p1[2] * u3[2]);
    double a23 = fabs(p2[0] * u3[0]) + fabs(p2[1] * u3[1]) + fabs(p2[2] * u3[2]);
    double k1 = (1.0 - nu) / pow(r1, 5), k2 = nu / pow(r2, 5);
    double gg = p->b * eps * eps * (k1 * 10.0 * r1 + k2 * 10.0 * r2); /* |eps^2 b G| bound */
    int i;
    for (i = 0; i < 6; ++i) {
        sc[i] = fabs(X[6 + i]);
    }
    sc[6] = fabs(2 * yd) + fabs(1 - nu) + fabs(x) + (1 - nu) * fabs(X1) / pow(r1, 3) +
            nu * fabs(x) / pow(r2, 3) + gg;
    sc[7] =
        fabs(2 * xd) + fabs(y) + (1 - nu) * fabs(y) / pow(r1, 3) + nu * fabs(y) / pow(r2, 3) + gg;
    sc[8] = (1 - nu) * fabs(z) / pow(r1, 3) + nu * fabs(z) / pow(r2, 3) + gg;
    sc[9] = fabs(2 * (1 + ald) * bed * tan(be)) + fabs(2 * epsd / eps * (1 + ald)) +
            3.0 / fabs(cb) * (k1 * a11 * a12 + k2 * a21 * a22);
    sc[10] = fabs(2 * epsd / eps * bed) + (1 + ald) * (1 + ald) * fabs(sb * cb) +
             3.0 * (k1 * a11 * a13 + k2 * a21 * a23);
    sc[11] = eps * (bed * bed + (1 + ald) * (1 + ald) * cb * cb) +
             2 * eps * ((1 - nu) * 1.5 / pow(r1, 3) + nu * 1.5 / pow(r2, 3));
    for (i = 0; i < CTF_NX; ++i) {
        if (!(sc[i] > 0.0)) {
            sc[i] = DBL_MIN;
        }
    }
}

static void random_state(ctf_tf_rng_t *r, double xl2, double X[CTF_NX])
{
    int i;
    X[0] = xl2 + ctf_tf_uniform(r, -0.01, 0.01);
    X[1] = ctf_tf_uniform(r, -0.01, 0.01);
    X[2] = ctf_tf_uniform(r, -0.01, 0.01);
    X[3] = ctf_tf_uniform(r, -1.2, 1.2);
    X[4] = ctf_tf_uniform(r, -1.2, 1.2);
    X[5] = ctf_tf_uniform(r, 5.0, 50.0) / L_EM;
    for (i = 6; i < 12; ++i) {
        X[i] = ctf_tf_uniform(r, -1e-2, 1e-2);
    }
}

static void test_F_times_X_equals_plant_f(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    ctf_plant_input_t in;
    ctf_tf_rng_t rng;
    double worst = 0.0;
    int worst_row = -1, n, i, j;
    (void)state;
    memset(&in, 0, sizeof in);
    ctf_tf_rng_seed(&rng, 12345u);
    for (n = 0; n < 1000; ++n) {
        double X[CTF_NX], dX[CTF_NX], FX[CTF_NX], sc[CTF_NX];
        ctf_mat_t F;
        random_state(&rng, p.x_l2, X);
        if (n == 0) {
            X[4] = 0.0; /* beta = 0 exactly: F[10][4] by the series */
        }
        assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_OK);
        assert_int_equal(ctf_sdc_F(&m, X, &F), CTF_OK);
        for (i = 0; i < CTF_NX; ++i) {
            long double s = 0.0L;
            for (j = 0; j < CTF_NX; ++j) {
                s += (long double)F.m[i][j] * X[j];
            }
            FX[i] = (double)s;
        }
        term_scales(&p, X, sc);
        for (i = 0; i < CTF_NX; ++i) {
            double e = fabs(FX[i] - dX[i]) / sc[i];
            if (e > worst) {
                worst = e;
                worst_row = i;
            }
            if (!(e <= 1e-12)) {
                print_error("state %d row %d: F X = %.17g, plant f = %.17g, scale %.3g, "
                            "rel %.3g\n",
                            n, i, FX[i], dX[i], sc[i], e);
                fail();
            }
        }
    }
    print_message("[ figure ] F(X) X vs plant f(X), 1000 states: worst %.3e (row %d) of the "
                  "row's term scale\n",
                  worst, worst_row);
}

/* Independent check of the identity at a single hand state against the formulas of
 * docs/model.md §3 written here (not the plant), so the test does not rely only on the
 * plant being right. */
static void test_F_times_X_equals_model_at_hand_state(void **state)
{
    ctf_sdc_params_t m = { NU_EM, L_EM, 0.25 };
    double X[CTF_NX] = { 0.1678, 0.002, -0.003, 0.3,  -0.2,  30.0 / L_EM,
                         1e-3,   -2e-3, 5e-4,   2e-3, -1e-3, 1e-9 };
    double x = X[0], y = X[1], z = X[2], al = X[3], be = X[4], eps = X[5];
    double xd = X[6], yd = X[7], ald = X[9], bed = X[10], epsd = X[11];
    double nu = NU_EM, b = 0.25, X1 = 1 + x;
    double r1 = sqrt(X1 * X1 + y * y + z * z), r2 = sqrt(x * x + y * y + z * z);
    double sa = sin(al), ca = cos(al), sb = sin(be), cb = cos(be);
    double u1[3] = { cb * ca, cb * sa, sb }, u2[3] = { -sa, ca, 0 },
           u3[3] = { -sb * ca, -sb * sa, cb };
    double p1[3] = { X1, y, z }, p2[3] = { x, y, z };
    double d11 = p1[0] * u1[0] + p1[1] * u1[1] + p1[2] * u1[2];
    double d21 = p2[0] * u1[0] + p2[1] * u1[1] + p2[2] * u1[2];
    double d12 = p1[0] * u2[0] + p1[1] * u2[1], d22 = p2[0] * u2[0] + p2[1] * u2[1];
    double d13 = p1[0] * u3[0] + p1[1] * u3[1] + p1[2] * u3[2];
    double d23 = p2[0] * u3[0] + p2[1] * u3[1] + p2[2] * u3[2];
    double c1 = d11 / r1, c2 = d21 / r2;
    double S21 = 1.5 * (5 * c1 * c1 - 1), S22 = 1.5 * (5 * c2 * c2 - 1);
    double P21 = 0.5 * (3 * c1 * c1 - 1), P22 = 0.5 * (3 * c2 * c2 - 1);
    double k1 = (1 - nu) / pow(r1, 5), k2 = nu / pow(r2, 5), g = eps * eps * b;
    double f[CTF_NX], G[3];
    ctf_mat_t F;
    int i, j, k;
    (void)state;
    for (k = 0; k < 3; ++k) {
        G[k] = k1 * (3 * d11 * u1[k] - p1[k] * S21) + k2 * (3 * d21 * u1[k] - p2[k] * S22);
    }
    for (i = 0; i < 6; ++i) {
        f[i] = X[6 + i];
    }
    f[6] = 2 * yd + (1 - nu + x) - (1 - nu) * X1 / pow(r1, 3) - nu * x / pow(r2, 3) + g * G[0];
    f[7] = -2 * xd + y - (1 - nu) * y / pow(r1, 3) - nu * y / pow(r2, 3) + g * G[1];
    f[8] = -(1 - nu) * z / pow(r1, 3) - nu * z / pow(r2, 3) + g * G[2];
    f[9] = 2 * (1 + ald) * bed * tan(be) - 2 * epsd / eps * (1 + ald) +
           3 / cb * (k1 * d11 * d12 + k2 * d21 * d22);
    f[10] = -2 * epsd / eps * bed - (1 + ald) * (1 + ald) * sb * cb +
            3 * (k1 * d11 * d13 + k2 * d21 * d23);
    f[11] = eps * (bed * bed + (1 + ald) * (1 + ald) * cb * cb) +
            2 * eps * ((1 - nu) * P21 / pow(r1, 3) + nu * P22 / pow(r2, 3));
    assert_int_equal(ctf_sdc_F(&m, X, &F), CTF_OK);
    for (i = 0; i < CTF_NX; ++i) {
        double s = 0.0, scale = fabs(f[i]) + 1e-300;
        for (j = 0; j < CTF_NX; ++j) {
            s += F.m[i][j] * X[j];
        }
        if (i >= 6 && i <= 8) {
            scale = 1.0; /* terms of order 1 cancel in x'', y'', z'' */
        }
        if (!(fabs(s - f[i]) <= 1e-12 * scale)) {
            print_error("row %d: F X = %.17g, model %.17g\n", i, s, f[i]);
            fail();
        }
    }
}

static void test_F104_near_beta_zero(void **state)
{
    ctf_sdc_params_t m = { NU_EM, L_EM, 0.25 };
    double X[CTF_NX] = { 0.1678, 0.0, 0.0, 0.0, 0.0, 35.0 / L_EM, 0, 0, 0, 0, 0, 0 };
    const double betas[] = { 0.0, 1e-300, -1e-12, 3e-8, 9.999999e-5, 1e-4, 1.0000001e-4, -0.3 };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof betas / sizeof betas[0]; ++i) {
        ctf_mat_t F;
        double be = betas[i], want;
        X[4] = be;
        assert_int_equal(ctf_sdc_F(&m, X, &F), CTF_OK);
        want = (fabs(be) > 0.0) ? -sin(be) * cos(be) / be : -1.0;
        if (!(fabs(F.m[10][4] - want) <= 2e-16)) {
            print_error("beta %.17g: F[10][4] = %.17g, want %.17g\n", be, F.m[10][4], want);
            fail();
        }
        /* the identity F[10][4] * beta = -sb cb holds */
        assert_true(fabs(F.m[10][4] * be + sin(be) * cos(be)) <= 4.0 * DBL_EPSILON * fabs(be));
    }
}

static void test_B_Bm_structure(void **state)
{
    ctf_sdc_params_t m = { NU_EM, L_EM, 0.25 };
    double X[CTF_NX] = { 0.17, 0.001, 0.002, 0.4, 0.3, 25.0 / L_EM, 0, 0, 0, 0, 0, 0 };
    double d[CTF_NU], Ld = 25.0, cb = cos(0.3);
    ctf_matw_t Bm;
    int i, j;
    (void)state;
    assert_int_equal(ctf_sdc_Bdiag(&m, X, d), CTF_OK);
    assert_true(fabs(d[3] - 1.0 / (Ld * Ld * cb * cb)) <= 1e-15 * d[3]);
    assert_true(fabs(d[4] - 1.0 / (Ld * Ld)) <= 1e-15 * d[4]);
    assert_int_equal(ctf_sdc_Bm(&m, X, &Bm), CTF_OK);
    /* Bm = [B, I - B B^+]: B B^+ = diag(0_6, I_6) */
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NM; ++j) {
            double want = 0.0;
            if (j < CTF_NU && i == CTF_NU + j) {
                want = d[j];
            }
            if (j >= CTF_NU && i == j - CTF_NU && i < CTF_NU) {
                want = 1.0;
            }
            assert_true(fabs(Bm.m[i][j] - want) <= 1e-15 * fabs(want));
        }
    }
}

/* U_ff = -B^+(Xr) f(Xr) makes the target an equilibrium of the plant (rows 6..11). */
static void test_feedforward_against_plant(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    double Xr[CTF_NX] = { 0 }, Uff[CTF_NU], dX[CTF_NX];
    ctf_plant_input_t in;
    ctf_plant_aux_t aux;
    double mw2 = p.m * p.omega * p.omega;
    int i;
    (void)state;
    Xr[0] = p.x_l2;
    Xr[5] = 35.0 / p.l;
    assert_int_equal(ctf_sdc_feedforward(&m, Xr, Uff), CTF_OK);
    /* the plant takes physical commands: thrust and torques; T_L needs charges, so
     * check the eps row separately through the plant's own U6 mapping */
    memset(&in, 0, sizeof in);
    for (i = 0; i < 3; ++i) {
        in.thrust_N[i] = mw2 * p.l * Uff[i];
    }
    in.torque_Nm[0] = p.b * mw2 * Uff[3];
    in.torque_Nm[1] = p.b * mw2 * Uff[4];
    {
        /* charges for T_L = b m omega^2 l U6 at Ld = 35 m, plant's Debye length */
        double TL = p.b * mw2 * p.l * Uff[5], Ld = 35.0, lam = p.debye;
        double qq = fabs(TL) * Ld * Ld * exp(Ld / lam) / (p.kc * (1 + Ld / lam));
        in.q_C[0] = sqrt(qq);
        in.q_C[1] = (TL >= 0) ? in.q_C[0] : -in.q_C[0];
    }
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xr, &in, dX, &aux), CTF_SIM_OK);
    for (i = 0; i < CTF_NX; ++i) {
        if (!(fabs(dX[i]) <= 1e-15)) {
            print_error("row %d: plant X' = %.3e at the target with U_ff\n", i, dX[i]);
            fail();
        }
    }
    assert_true(Uff[5] < 0.0); /* the tether needs an attractive force at the target */
    print_message("[ figure ] U_ff at the target = (%.3e %.3e %.3e %.3e %.3e %.6e); "
                  "T_L = %.6e N\n",
                  Uff[0], Uff[1], Uff[2], Uff[3], Uff[4], Uff[5], p.b * mw2 * p.l * Uff[5]);
}

static void test_domain_checks(void **state)
{
    ctf_sdc_params_t m = { NU_EM, L_EM, 0.25 };
    double X[CTF_NX] = { 0.17, 0.001, 0.002, 0.1, 0.1, 25.0 / L_EM, 0, 0, 0, 0, 0, 0 };
    ctf_mat_t F;
    double Y[CTF_NX];
    int i;
    (void)state;
    assert_int_equal(ctf_sdc_check_state(X), CTF_OK);
    for (i = 0; i < CTF_NX; ++i) {
        memcpy(Y, X, sizeof Y);
        Y[i] = NAN;
        assert_int_equal(ctf_sdc_F(&m, Y, &F), CTF_E_INPUT_NONFINITE);
        Y[i] = -INFINITY;
        assert_int_equal(ctf_sdc_check_state(Y), CTF_E_INPUT_NONFINITE);
    }
    memcpy(Y, X, sizeof Y);
    Y[5] = 0.0;
    assert_int_equal(ctf_sdc_F(&m, Y, &F), CTF_E_INPUT_DOMAIN);
    Y[5] = -1e-7;
    assert_int_equal(ctf_sdc_check_state(Y), CTF_E_INPUT_DOMAIN);
    memcpy(Y, X, sizeof Y);
    Y[4] = PI_D / 2.0;
    assert_int_equal(ctf_sdc_check_state(Y), CTF_E_INPUT_DOMAIN);
    memcpy(Y, X, sizeof Y);
    Y[0] = 0.0;
    assert_int_equal(ctf_sdc_check_state(Y), CTF_E_INPUT_DOMAIN);
    memcpy(Y, X, sizeof Y);
    Y[0] = -1.0;
    Y[1] = 0.0;
    Y[2] = 0.0;
    assert_int_equal(ctf_sdc_check_state(Y), CTF_E_INPUT_DOMAIN);
}

/* ctf_sdc_accel (written without F) against the plant's right-hand side, 1000 states. */
static void test_accel_equals_plant_f(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    ctf_plant_input_t in;
    ctf_tf_rng_t rng;
    double worst = 0.0;
    int n, i;
    (void)state;
    memset(&in, 0, sizeof in);
    ctf_tf_rng_seed(&rng, 777u);
    for (n = 0; n < 1000; ++n) {
        double X[CTF_NX], dX[CTF_NX], a[CTF_NU], sc[CTF_NX];
        random_state(&rng, p.x_l2, X);
        assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, dX, NULL), CTF_SIM_OK);
        assert_int_equal(ctf_sdc_accel(&m, X, a), CTF_OK);
        term_scales(&p, X, sc);
        for (i = 0; i < CTF_NU; ++i) {
            double e = fabs(a[i] - dX[CTF_NU + i]) / sc[CTF_NU + i];
            worst = fmax(worst, e);
            if (!(e <= 1e-13)) {
                print_error("state %d row %d: accel %.17g plant %.17g\n", n, CTF_NU + i, a[i],
                            dX[CTF_NU + i]);
                fail();
            }
        }
    }
    print_message("[ figure ] accel(X) vs plant f(X), 1000 states: worst %.3e\n", worst);
}

/* The defining identity f(X) - f(Xr) = F_e(X)(X - Xr), with f from the plant (another code
 * path than ctf_sdc_accel), at random states around the target, some components equal to
 * the target's (the central-difference branch). */
static void test_Fe_identity(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    ctf_plant_input_t in;
    ctf_tf_rng_t rng;
    double Xr[CTF_NX] = { 0 }, fr[CTF_NX], worst = 0.0;
    int n, i, j;
    (void)state;
    memset(&in, 0, sizeof in);
    Xr[CTF_IX_X] = p.x_l2;
    Xr[CTF_IX_EPS] = 35.0 / L_EM;
    assert_int_equal(ctf_plant_deriv(&p, 0.0, Xr, &in, fr, NULL), CTF_SIM_OK);
    ctf_tf_rng_seed(&rng, 4242u);
    for (n = 0; n < 500; ++n) {
        double X[CTF_NX], fx[CTF_NX], sc[CTF_NX], scr[CTF_NX];
        ctf_mat_t Fe;
        random_state(&rng, p.x_l2, X);
        for (j = 0; j < CTF_NX; ++j) {
            if ((n + j) % 5 == 0) {
                X[j] = Xr[j]; /* an exact zero offset */
            } else if ((n + j) % 7 == 0) {
                X[j] = Xr[j] + 1e-12 * (j == CTF_IX_EPS || j == CTF_IX_EPSD ? Xr[5] : 1e-4);
            }
        }
        assert_int_equal(ctf_plant_deriv(&p, 0.0, X, &in, fx, NULL), CTF_SIM_OK);
        assert_int_equal(ctf_sdc_Fe(&m, X, Xr, &Fe), CTF_OK);
        term_scales(&p, X, sc);
        term_scales(&p, Xr, scr);
        for (i = 0; i < CTF_NX; ++i) {
            long double s = 0.0L;
            double e, mag = 0.0;
            for (j = 0; j < CTF_NX; ++j) {
                s += (long double)Fe.m[i][j] * (X[j] - Xr[j]);
                mag += fabs(Fe.m[i][j] * (X[j] - Xr[j]));
            }
            /* rounding of the terms, plus the central-difference columns' truncation
             * (h^2 ~ 1e-8 relative for the angles, of their product with a tiny offset) */
            e = fabs((double)s - (fx[i] - fr[i])) / (sc[i] + scr[i] + 1e4 * mag);
            worst = fmax(worst, e);
            if (!(e <= 1e-12)) {
                print_error("state %d row %d: F_e e = %.17g, f(X) - f(Xr) = %.17g\n", n, i,
                            (double)s, fx[i] - fr[i]);
                fail();
            }
        }
    }
    print_message("[ figure ] F_e(X)(X - Xr) vs f(X) - f(Xr), 500 states: worst %.3e of the "
                  "rows' term scale\n",
                  worst);
}

/* At the target F_e is the Jacobian there. Closed forms at L2 (y = z = 0, tether along X,
 * at rest; CRTBP linearization, e.g. Szebehely): d x''/dx = 1 + 2 s, d y''/dy = 1 - s,
 * d z''/dz = -s with s = (1 - nu)/r1^3 + nu/r2^3 (plus the b eps^2 gravity-gradient part,
 * ~1e-15), the Coriolis terms +-2, the libration stiffnesses -3 s - ... are checked
 * against a central difference of the plant instead. */
static void test_Fe_at_target_is_jacobian(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    ctf_plant_input_t in;
    double Xr[CTF_NX] = { 0 }, s, r1, r2;
    ctf_mat_t Fe;
    int i, j;
    (void)state;
    memset(&in, 0, sizeof in);
    Xr[CTF_IX_X] = p.x_l2;
    Xr[CTF_IX_EPS] = 35.0 / L_EM;
    assert_int_equal(ctf_sdc_Fe(&m, Xr, Xr, &Fe), CTF_OK);
    r1 = 1.0 + p.x_l2;
    r2 = p.x_l2;
    s = (1.0 - p.nu) / (r1 * r1 * r1) + p.nu / (r2 * r2 * r2);
    assert_true(fabs(Fe.m[6][0] - (1.0 + 2.0 * s)) <= 1e-7 * (1.0 + 2.0 * s));
    assert_true(fabs(Fe.m[7][1] - (1.0 - s)) <= 1e-7 * s);
    assert_true(fabs(Fe.m[8][2] + s) <= 1e-7 * s);
    assert_true(fabs(Fe.m[6][7] - 2.0) <= 1e-7);
    assert_true(fabs(Fe.m[7][6] + 2.0) <= 1e-7);
    print_message("[ figure ] F_e(Xr)[6][0] = %.10f (closed form 1 + 2 s = %.10f)\n", Fe.m[6][0],
                  1.0 + 2.0 * s);
    /* every column against a central difference of the plant with a larger step (1e3 x) */
    for (j = 0; j < CTF_NX; ++j) {
        double Xp[CTF_NX], Xm[CTF_NX], fp[CTF_NX], fm[CTF_NX], h;
        int q = j % 6;
        h = 1e-4 * ((q == 3 || q == 4) ? 1e-2 : (q == 5 ? Xr[5] : 1e-4));
        memcpy(Xp, Xr, sizeof Xp);
        memcpy(Xm, Xr, sizeof Xm);
        Xp[j] += h;
        Xm[j] -= h;
        assert_int_equal(ctf_plant_deriv(&p, 0.0, Xp, &in, fp, NULL), CTF_SIM_OK);
        assert_int_equal(ctf_plant_deriv(&p, 0.0, Xm, &in, fm, NULL), CTF_SIM_OK);
        for (i = 0; i < CTF_NX; ++i) {
            double J = (fp[i] - fm[i]) / (2.0 * h);
            double tol = 1e-6 * (fabs(J) + 1.0) + 1e-9 / (j == 5 || j == 11 ? Xr[5] : 1.0);
            if (!(fabs(Fe.m[i][j] - J) <= tol)) {
                print_error("F_e(Xr)[%d][%d] = %.17g, central difference %.17g\n", i, j, Fe.m[i][j],
                            J);
                fail();
            }
        }
    }
}

/* ctf_sdc_design dispatches, and rejects unknown variants and states outside the domain. */
static void test_design_dispatch(void **state)
{
    ctf_plant_params_t p = plant_params();
    ctf_sdc_params_t m = { p.nu, p.l, p.b };
    double X[CTF_NX] = { 0 }, Xr[CTF_NX] = { 0 };
    ctf_mat_t A, B;
    (void)state;
    Xr[0] = X[0] = p.x_l2;
    Xr[5] = 35.0 / L_EM;
    X[5] = 25.0 / L_EM;
    X[3] = 0.1;
    assert_int_equal(ctf_sdc_design(&m, CTF_FSW_SDC_MOON, X, Xr, &A), CTF_OK);
    assert_int_equal(ctf_sdc_F(&m, X, &B), CTF_OK);
    assert_memory_equal(&A, &B, sizeof A);
    assert_int_equal(ctf_sdc_design(&m, CTF_FSW_SDC_TARGET, X, Xr, &A), CTF_OK);
    assert_int_equal(ctf_sdc_Fe(&m, X, Xr, &B), CTF_OK);
    assert_memory_equal(&A, &B, sizeof A);
    assert_int_equal(ctf_sdc_design(&m, 7u, X, Xr, &A), CTF_E_UNSUPPORTED);
    Xr[5] = 0.0;
    assert_int_equal(ctf_sdc_Fe(&m, X, Xr, &A), CTF_E_INPUT_DOMAIN);
    Xr[5] = 35.0 / L_EM;
    X[5] = NAN;
    assert_int_equal(ctf_sdc_Fe(&m, X, Xr, &A), CTF_E_INPUT_NONFINITE);
    assert_int_equal(ctf_sdc_Fe(&m, X, Xr, NULL), CTF_E_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_F_times_X_equals_plant_f),
        cmocka_unit_test(test_F_times_X_equals_model_at_hand_state),
        cmocka_unit_test(test_F104_near_beta_zero),
        cmocka_unit_test(test_B_Bm_structure),
        cmocka_unit_test(test_feedforward_against_plant),
        cmocka_unit_test(test_domain_checks),
        cmocka_unit_test(test_accel_equals_plant_f),
        cmocka_unit_test(test_Fe_identity),
        cmocka_unit_test(test_Fe_at_target_is_jacobian),
        cmocka_unit_test(test_design_dispatch),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
