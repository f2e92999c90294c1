/*
 * test_fsw_charge.c - the charge command law (fsw/core/ctf_charge.c, Eqs. 26-28) inverts the
 * plant's Coulomb force (sim/ctf_plant.c, ctf_plant_coulomb, docs/model.md §4, Eq. 25): charges from T_L fed
 * to the plant with the same Debye length give T_L back to 1e-12 relative; like charges
 * for repulsion (T_L > 0), opposite for attraction; equal magnitudes; zero force, zero
 * charge; a different true Debye length gives a different force (as docs/model.md §4 says).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_charge.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_test_fsw.h"

static void test_charge_inverts_plant_coulomb(void **state)
{
    static ctf_scenario_t s;
    ctf_plant_params_t p;
    ctf_tf_rng_t r;
    double worst = 0.0;
    int n;
    (void)state;
    assert_int_equal(ctf_tf_paper_scenario(&s), 0);
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    ctf_tf_rng_seed(&r, 4242u);
    for (n = 0; n < 2000; ++n) {
        double lam = ctf_tf_uniform(&r, 10.0, 40.0), Ld = ctf_tf_uniform(&r, 5.0, 50.0);
        double mag = pow(10.0, ctf_tf_uniform(&r, -12.0, 0.0));
        double TL = (n % 2) ? mag : -mag, q1, q2, back, rel;
        ctf_charge_config_t cfg = { p.kc, lam };
        p.debye = lam;
        assert_int_equal(ctf_charge_from_force(&cfg, TL, Ld, &q1, &q2), CTF_OK);
        assert_true(fabs(fabs(q1) - fabs(q2)) <= 0.0);
        assert_true(q1 > 0.0);
        if (TL > 0.0) {
            assert_true(q2 > 0.0); /* like charges repel */
        } else {
            assert_true(q2 < 0.0); /* opposite charges attract */
        }
        assert_int_equal(ctf_plant_coulomb(&p, Ld, q1, q2, &back), CTF_SIM_OK);
        rel = fabs(back - TL) / fabs(TL);
        if (rel > worst) {
            worst = rel;
        }
        if (!(rel <= 1e-12)) {
            print_error("T_L %.17g, Ld %g, lambda %g: plant gives %.17g (rel %.3e)\n", TL, Ld, lam,
                        back, rel);
            fail();
        }
    }
    print_message("[ figure ] charge law vs plant Coulomb force, 2000 cases: worst rel %.3e\n",
                  worst);
}

static void test_charge_closed_form_and_edges(void **state)
{
    ctf_charge_config_t cfg = { 8.99e9, 20.0 };
    double q1, q2, f;
    (void)state;
    /* paper figure: T_L = 1 uN at Ld = 35 m, lambda = 20 m:
     * q^2 = 1e-6 * 35^2 e^1.75 / (8.99e9 * 2.75) */
    assert_int_equal(ctf_charge_from_force(&cfg, 1e-6, 35.0, &q1, &q2), CTF_OK);
    assert_true(fabs(q1 - sqrt(1e-6 * 1225.0 * exp(1.75) / (8.99e9 * 2.75))) <= 1e-15 * q1);
    assert_int_equal(ctf_charge_force(&cfg, q1, q2, 35.0, &f), CTF_OK);
    assert_true(fabs(f - 1e-6) <= 1e-18);
    assert_int_equal(ctf_charge_from_force(&cfg, 0.0, 35.0, &q1, &q2), CTF_OK);
    assert_true(fabs(q1) <= 0.0 && fabs(q2) <= 0.0);
    assert_int_equal(ctf_charge_from_force(&cfg, NAN, 35.0, &q1, &q2), CTF_E_INPUT_NONFINITE);
    assert_int_equal(ctf_charge_from_force(&cfg, 1e-6, INFINITY, &q1, &q2), CTF_E_INPUT_NONFINITE);
    assert_int_equal(ctf_charge_from_force(&cfg, 1e-6, 0.0, &q1, &q2), CTF_E_INPUT_DOMAIN);
    assert_int_equal(ctf_charge_from_force(&cfg, 1e-6, 1e6, &q1, &q2), CTF_E_NUMERIC);
    cfg.debye_m = 0.0;
    assert_int_equal(ctf_charge_from_force(&cfg, 1e-6, 35.0, &q1, &q2), CTF_E_ARG);
}

/* The plant feels its own Debye length: a mis-assumed lambda changes the force applied. */
static void test_debye_mismatch(void **state)
{
    static ctf_scenario_t s;
    ctf_plant_params_t p;
    ctf_charge_config_t cfg;
    double q1, q2, back, Ld = 30.0, TL = -2e-6;
    (void)state;
    assert_int_equal(ctf_tf_paper_scenario(&s), 0);
    assert_int_equal(ctf_run_plant_params(&s, &p), CTF_SIM_OK);
    cfg.kc = p.kc;
    cfg.debye_m = 20.0;
    p.debye = 10.0;
    assert_int_equal(ctf_charge_from_force(&cfg, TL, Ld, &q1, &q2), CTF_OK);
    assert_int_equal(ctf_plant_coulomb(&p, Ld, q1, q2, &back), CTF_SIM_OK);
    /* ratio = e^(-Ld/10)(1 + Ld/10) / (e^(-Ld/20)(1 + Ld/20)) */
    assert_true(fabs(back / TL - exp(-3.0) * 4.0 / (exp(-1.5) * 2.5)) <= 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_charge_inverts_plant_coulomb),
        cmocka_unit_test(test_charge_closed_form_and_edges),
        cmocka_unit_test(test_debye_mismatch),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
