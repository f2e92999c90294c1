/*
 * test_sensors.c - the plant's sensor models (sim/ctf_sensors.h, sim/run/ctf_run_sensors.h;
 * docs/navigation.md §2): the generator's published first output, the configuration checks,
 * the epochs, and the delivery schedule of a run (latency, dropout, one in flight per group).
 * The values of the measurements are compared with the independent Python model in
 * tests/py/test_sensors.py.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "ctf_run_sensors.h"
#include "ctf_sensors.h"

static void config(ctf_sensors_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->seed = 7u;
    c->l_m = 3.89e8;
    c->omega = 2.662e-6;
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        c->group[g].enabled = 1;
        for (int j = 0; j < CTF_SENSORS_M_MAX; ++j)
            c->group[g].sigma[j] = 1.0;
        c->group[g].interval_steps = 1;
    }
}

static void test_generator(void **state)
{
    (void)state;
    /* SplitMix64 seeded with 0: its first output */
    assert_true(ctf_sensors_mix(0u) == 0xE220A8397B1DCDAFu);
    for (uint64_t k = 0; k < 1000u; ++k) {
        double u = ctf_sensors_uniform(1u, 2u, k, 3u);
        assert_true(u > 0.0 && u < 1.0);
        assert_true(isfinite(ctf_sensors_normal(1u, 2u, k, 3u)));
    }
    /* the key depends on every argument */
    uint64_t a = ctf_sensors_key(1u, 2u, 3u, 4u);
    assert_true(a != ctf_sensors_key(0u, 2u, 3u, 4u) && a != ctf_sensors_key(1u, 1u, 3u, 4u) &&
                a != ctf_sensors_key(1u, 2u, 2u, 4u) && a != ctf_sensors_key(1u, 2u, 3u, 5u));
    assert_true(ctf_sensors_rng_group(CTF_SENSORS_OD) == 1u &&
                ctf_sensors_rng_group(CTF_SENSORS_ANGLES) == 3u);
}

static void test_config_checks(void **state)
{
    (void)state;
    ctf_sensors_config_t c;
    config(&c);
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_OK);
    assert_int_equal(ctf_sensors_check(NULL), CTF_SIM_EARG);
    config(&c);
    c.group[CTF_SENSORS_OD].sigma[5] = 0.0;
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_EARG);
    config(&c);
    c.group[CTF_SENSORS_RANGE].sigma[3] = 0.0; /* beyond the group's one component: unused */
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_OK);
    c.group[CTF_SENSORS_RANGE].bias[0] = NAN;
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_EARG);
    config(&c);
    c.group[CTF_SENSORS_ANGLES].interval_steps = 3;
    c.group[CTF_SENSORS_ANGLES].latency_steps = 3; /* latency must be below the interval */
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_EARG);
    config(&c);
    c.group[CTF_SENSORS_OD].dropout = 1.0;
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_EARG);
    config(&c);
    c.omega = 0.0;
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_EARG);
}

static void test_measure_and_epochs(void **state)
{
    (void)state;
    ctf_sensors_config_t c;
    ctf_sensor_meas_t m;
    double X[CTF_SIM_NX] = { 1.1556, 1e-3, -1e-3, 0.1, -0.1, 9e-8, 1e-4, 0, 0, 0.01, 0, 0 };
    config(&c);
    c.group[CTF_SENSORS_OD].interval_steps = 4;
    c.group[CTF_SENSORS_OD].latency_steps = 3;
    assert_int_equal(ctf_sensors_is_epoch(&c, CTF_SENSORS_OD, 8), 1);
    assert_int_equal(ctf_sensors_is_epoch(&c, CTF_SENSORS_OD, 9), 0);
    assert_int_equal(ctf_sensors_is_epoch(&c, CTF_SENSORS_OD, -4), 0);
    assert_int_equal(ctf_sensors_is_epoch(&c, 3, 0), 0);
    assert_int_equal(ctf_sensors_measure(&c, CTF_SENSORS_OD, 9, 0.5, X, &m), CTF_SIM_OK);
    assert_int_equal(m.have, 0); /* not an epoch */
    assert_int_equal(ctf_sensors_measure(&c, CTF_SENSORS_OD, 8, 0.5, X, &m), CTF_SIM_OK);
    assert_int_equal(m.have, 1);
    assert_int_equal(m.m, 6);
    assert_true(m.k == 8 && m.deliver_k == 11);
    /* a length component: X + n sigma / l, with |n| well below 10 */
    assert_true(fabs(m.z[0] - X[0]) < 10.0 / c.l_m && fabs(m.z[0] - X[0]) > 0.0);
    /* a rate component: divided by l omega */
    assert_true(fabs(m.z[3] - X[6]) < 10.0 / (c.l_m * c.omega));
    X[5] = NAN;
    assert_int_equal(ctf_sensors_measure(&c, CTF_SENSORS_RANGE, 8, 0.5, X, &m), CTF_SIM_ENONFINITE);
    c.group[CTF_SENSORS_RANGE].enabled = 0; /* a disabled group never measures */
    assert_int_equal(ctf_sensors_is_epoch(&c, CTF_SENSORS_RANGE, 8), 0);
    assert_int_equal(ctf_sensors_measure(&c, CTF_SENSORS_RANGE, 8, 0.5, X, &m), CTF_SIM_OK);
    assert_int_equal(m.have, 0);
}

/* A run's schedule: OD every 5 steps delivered 3 later, range every step with dropout 0.5,
 * angles disabled. Each OD epoch's measurement arrives exactly once at k + 3 with its
 * epoch's tau; a lost range measurement never arrives; nothing of angles. */
static void test_run_schedule(void **state)
{
    (void)state;
    ctf_sensors_config_t c;
    ctf_run_sensors_t r;
    const double X[CTF_SIM_NX] = { 1.1556, 0, 0, 0.1, 0.1, 9e-8, 0, 0, 0, 0, 0, 0 };
    config(&c);
    c.group[CTF_SENSORS_OD].interval_steps = 5;
    c.group[CTF_SENSORS_OD].latency_steps = 3;
    c.group[CTF_SENSORS_RANGE].dropout = 0.5;
    c.group[CTF_SENSORS_ANGLES].enabled = 0;
    assert_int_equal(ctf_sensors_check(&c), CTF_SIM_OK);
    ctf_run_sensors_reset(&r);
    int od = 0, range = 0, lost = 0;
    for (int64_t k = 0; k < 200; ++k) {
        ctf_run_meas_t out;
        double tau = 0.01 * (double)k;
        assert_int_equal(ctf_run_sensors_step(&c, &r, k, tau, X, &out), CTF_SIM_OK);
        int want_od = k >= 3 && (k - 3) % 5 == 0;
        assert_int_equal((out.valid & CTF_RUN_VALID_OD) != 0, want_od);
        if (want_od) {
            assert_true(fabs(out.od_tau - 0.01 * (double)(k - 3)) <= 0.0);
            ++od;
        }
        int drop = !(ctf_sensors_uniform(c.seed, 2u, (uint64_t)k, CTF_SENSORS_DROPOUT_J) >= 0.5);
        assert_int_equal((out.valid & CTF_RUN_VALID_RANGE) != 0, !drop);
        if (!drop) {
            assert_true(fabs(out.range_tau - tau) <= 0.0);
            ++range;
        } else {
            assert_true(fabs(out.range_eps) <= 0.0 && fabs(out.range_tau) <= 0.0);
            ++lost;
        }
        assert_int_equal(out.valid & CTF_RUN_VALID_ANGLES, 0u);
    }
    assert_int_equal(od, 40); /* epochs 0, 5, ..., 195, delivered at 3, ..., 198 */
    assert_int_equal(range + lost, 200);
    assert_true(lost > 60 && lost < 140); /* about half (binomial, 200 draws) */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_generator),
        cmocka_unit_test(test_config_checks),
        cmocka_unit_test(test_measure_and_epochs),
        cmocka_unit_test(test_run_schedule),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
