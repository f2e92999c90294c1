/*
 * test_scenario.c - the scenario parser: paper.json loads with its printed values, and each
 * kind of broken file is rejected with the right status and a message naming the key.
 * Run from the repository root (make unit does).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_nav_defaults.h"
#include "ctf_scenario.h"

#define PAPER "harness/scenarios/paper.json"

static char *read_text(const char *path)
{
    FILE *fp = fopen(path, "rb");
    assert_non_null(fp);
    char *buf = malloc(1 << 16);
    assert_non_null(buf);
    size_t n = fread(buf, 1, (1 << 16) - 1, fp);
    buf[n] = '\0';
    (void)fclose(fp);
    return buf;
}

/* The paper text with the first occurrence of `from` replaced by `to`. */
static char *variant(const char *from, const char *to)
{
    char *src = read_text(PAPER);
    char *at = strstr(src, from);
    assert_non_null(at);
    size_t head = (size_t)(at - src), nf = strlen(from), nt = strlen(to);
    char *out = malloc(strlen(src) - nf + nt + 1);
    assert_non_null(out);
    memcpy(out, src, head);
    memcpy(out + head, to, nt);
    strcpy(out + head + nt, at + nf);
    free(src);
    return out;
}

static void test_paper_loads(void **state)
{
    (void)state;
    ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    assert_int_equal(ctf_scenario_load(PAPER, &s, err, sizeof err), CTF_SCN_OK);
    /* Table 1 and Section 4 as printed (docs/model.md §6-§7, docs/control.md §2) */
    assert_true(s.nu > 0.0121505849 && s.nu < 0.0121505851);
    assert_true(s.l_m > 3.88999e8 && s.l_m < 3.89001e8);
    assert_true(s.m1 > 149.999 && s.m1 < 150.001);
    assert_true(s.srp.A1 > 1.4999 && s.srp.A1 < 1.5001); /* true area, 50 % above 1 m^2 */
    assert_true(s.srp.A2 > 2.5999 && s.srp.A2 < 2.6001); /* 30 % above 2 m^2 */
    assert_true(s.control.Q[5] > 0.999e9 && s.control.Q[5] < 1.001e9);
    assert_true(s.control.R_u[3] > 199.999 && s.control.R_u[3] < 200.001);
    assert_true(s.initial.dpos_km[0] < -189.999 && s.initial.dpos_km[0] > -190.001);
    assert_int_equal(s.srp.enabled, 1);
    assert_int_equal(s.control.feedforward, 0);
    assert_int_equal(s.control.design, CTF_DESIGN_THETA_D);
    assert_int_equal(ctf_scenario_substeps(&s), 10);
    /* 54.6372 days at 10 s: 472 065.4 -> 472 065 steps */
    assert_int_equal(ctf_scenario_steps(&s), 472065);
    assert_string_equal(err, "");
    /* no plant_errors section: the nominal plant (docs/model.md §11) */
    assert_int_equal(s.plant_errors.present, 0);
    for (int i = 0; i < 2; ++i) {
        assert_true(fabs(s.plant_errors.mass_scale[i] - 1.0) <= 0.0);
        assert_true(fabs(s.plant_errors.torque_scale[i] - 1.0) <= 0.0);
    }
    for (int i = 0; i < 3; ++i) {
        assert_true(fabs(s.plant_errors.thrust_scale[i] - 1.0) <= 0.0);
        assert_true(fabs(s.plant_errors.thrust_rot_rad[i]) <= 0.0);
    }
    assert_true(fabs(s.plant_errors.coulomb_scale - 1.0) <= 0.0);
}

/* A partial plant_errors section: the given keys are read, the others keep their nominal
 * defaults. */
static void test_plant_errors_partial(void **state)
{
    (void)state;
    static const char from[] = "\"sim\": {";
    static const char to[] = "\"plant_errors\": {\"thrust_rot_rad\": [0.01, -0.02, 0.03], "
                             "\"coulomb_scale\": 0.8}, \"sim\": {";
    char *txt = variant(from, to);
    ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    assert_int_equal(ctf_scenario_parse(txt, "pe.json", &s, err, sizeof err), CTF_SCN_OK);
    assert_int_equal(s.plant_errors.present, 1);
    assert_true(fabs(s.plant_errors.thrust_rot_rad[1] + 0.02) <= 1e-17);
    assert_true(fabs(s.plant_errors.coulomb_scale - 0.8) <= 1e-17);
    assert_true(fabs(s.plant_errors.mass_scale[1] - 1.0) <= 0.0);
    assert_true(fabs(s.plant_errors.thrust_scale[2] - 1.0) <= 0.0);
    assert_true(fabs(s.plant_errors.torque_scale[0] - 1.0) <= 0.0);
    free(txt);
}

/* docs/navigation.md §1-§2 and §3.5: without the sections nothing is flown and the defaults
 * are those of the tables (numbers written here from the document); given keys replace
 * them one by one, and a --set override reaches a key of the section. */
static void test_sensors_section(void **state)
{
    (void)state;
    ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    assert_int_equal(ctf_scenario_load(PAPER, &s, err, sizeof err), CTF_SCN_OK);
    assert_int_equal(s.has_sensors, 0);

    char *txt = variant("\"sim\": {", "\"sensors\": {}, \"sim\": {");
    assert_int_equal(ctf_scenario_parse(txt, "s.json", &s, err, sizeof err), CTF_SCN_OK);
    free(txt);
    assert_int_equal(s.has_sensors, 1);
    assert_true(s.sensors.seed == 1);
    static const double od_sigma[6] = { 100.0, 100.0, 100.0, 1e-3, 1e-3, 1e-3 };
    for (int j = 0; j < 6; ++j) {
        assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_OD].sigma[j] - od_sigma[j]) <= 0.0);
        assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_OD].bias[j]) <= 0.0);
    }
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_OD].interval_s - 86400.0) <= 0.0);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_OD].latency_s - 14400.0) <= 0.0);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_RANGE].sigma[0] - 0.01) <= 0.0);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_ANGLES].sigma[1] - 3e-5) <= 0.0);
    for (int g = 0; g < CTF_SCN_SENSOR_GROUPS; ++g) {
        assert_int_equal(s.sensors.group[g].enabled, 1);
        assert_true(fabs(s.sensors.group[g].dropout) <= 0.0);
    }
    /* range and angles every control period (paper.json: 10 s) */
    assert_int_equal(ctf_scenario_sensor_interval_steps(&s, CTF_SCN_SENSOR_RANGE), 1);
    assert_int_equal(ctf_scenario_sensor_interval_steps(&s, CTF_SCN_SENSOR_ANGLES), 1);
    assert_int_equal(ctf_scenario_sensor_interval_steps(&s, CTF_SCN_SENSOR_OD), 8640);
    assert_int_equal(ctf_scenario_sensor_latency_steps(&s, CTF_SCN_SENSOR_OD), 1440);
    assert_int_equal(ctf_scenario_sensor_latency_steps(&s, CTF_SCN_SENSOR_RANGE), 0);
    assert_int_equal(ctf_scenario_sensor_interval_steps(&s, 3), 0);
    static const double p0[18] = { 1e3,  1e3,  1e3,  1e-3,   1e-3,   1e-2,   1e-3,   1e-3,   1e-3,
                                   1e-6, 1e-6, 1e-3, 7.6e-8, 7.6e-8, 7.6e-8, 1.2e-9, 1.2e-9, 4e-8 };
    for (int i = 0; i < 18; ++i)
        assert_true(fabs(s.nav.p0_sigma[i] - p0[i]) <= 1e-15 * p0[i]);
    static const double q[6] = { 1e-14, 1e-14, 1e-14, 1e-22, 1e-22, 1e-15 };
    for (int i = 0; i < 6; ++i) {
        assert_true(fabs(s.nav.q[i] - q[i]) <= 0.0);
        assert_true(fabs(s.nav.sigma_a[i] - p0[12 + i]) <= 0.0);
    }
    assert_true(fabs(s.nav.tau_a_s - CTF_NAVDEF_TAU_A_S) <= 0.0); /* docs/navigation.md §3.5 */
    assert_true(fabs(s.nav.gate[0] - 22.458) <= 0.0 && fabs(s.nav.gate[1] - 10.828) <= 0.0 &&
                fabs(s.nav.gate[2] - 13.816) <= 0.0);
    for (int i = 0; i < 9; ++i)
        assert_true(fabs(s.nav.bias_sigma[i]) <= 0.0);
    assert_true(s.nav.reject_hold == 30 && s.nav.reject_safe == 360);

    txt = variant("\"sim\": {",
                  "\"sensors\": {\"seed\": 42, \"range\": {\"sigma\": [0.02], \"interval_s\": 30, "
                  "\"latency_s\": 20, \"dropout\": 0.25}, \"od\": {\"enabled\": false}}, "
                  "\"nav\": {\"reject_hold\": 5, \"gate\": [1, 2, 3]}, \"sim\": {");
    assert_int_equal(ctf_scenario_parse(txt, "s.json", &s, err, sizeof err), CTF_SCN_OK);
    free(txt);
    assert_true(s.sensors.seed == 42);
    assert_int_equal(s.sensors.group[CTF_SCN_SENSOR_OD].enabled, 0);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_RANGE].sigma[0] - 0.02) <= 0.0);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_RANGE].dropout - 0.25) <= 0.0);
    assert_int_equal(ctf_scenario_sensor_interval_steps(&s, CTF_SCN_SENSOR_RANGE), 3);
    assert_int_equal(ctf_scenario_sensor_latency_steps(&s, CTF_SCN_SENSOR_RANGE), 2);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_ANGLES].sigma[0] - 3e-5) <= 0.0);
    assert_true(s.nav.reject_hold == 5 && s.nav.reject_safe == 360);
    assert_true(fabs(s.nav.gate[1] - 2.0) <= 0.0);

    /* an override into the section, checked like a value of the file */
    FILE *fp = fopen("build/tests/sensors_override.json", "wb");
    assert_non_null(fp);
    txt = variant("\"sim\": {", "\"sensors\": {\"range\": {\"sigma\": [0.01]}}, \"sim\": {");
    assert_true(fputs(txt, fp) >= 0);
    assert_int_equal(fclose(fp), 0);
    free(txt);
    const char *sets[] = { "sensors.range.sigma=[0.05]", "sensors.seed=9" };
    assert_int_equal(ctf_scenario_load_overrides("build/tests/sensors_override.json", sets, 2, &s,
                                                 err, sizeof err),
                     CTF_SCN_OK);
    assert_true(fabs(s.sensors.group[CTF_SCN_SENSOR_RANGE].sigma[0] - 0.05) <= 0.0);
    assert_true(s.sensors.seed == 9);
    const char *bad[] = { "sensors.range.sigma[0]=-1" };
    assert_int_equal(ctf_scenario_load_overrides("build/tests/sensors_override.json", bad, 1, &s,
                                                 err, sizeof err),
                     CTF_SCN_ERANGE);
    assert_non_null(strstr(err, "key sensors.range.sigma[0]:"));
    (void)remove("build/tests/sensors_override.json");
}

typedef struct {
    const char *from, *to;
    ctf_scn_status_t status;
    const char *key; /* must appear in the message as "key <key>:" */
} bad_case_t;

static const bad_case_t kBad[] = {
    { "\"nu\": 0.012150585", "\"nu\": \"x\"", CTF_SCN_ETYPE, "nu" },
    { "\"m1\": 150.0,", "", CTF_SCN_EKEY, "m1" },
    { "\"rho\": 200.0", "\"rho\": 200.0, \"rhoo\": 1", CTF_SCN_EKEY, "control.rhoo" },
    { "\"nu\": 0.012150585", "\"nu\": 0.012150585, \"extra\": 1", CTF_SCN_EKEY, "extra" },
    { "\"Ld_m\": 25.0", "\"Ld_m\": 1e999", CTF_SCN_ERANGE, "initial.Ld_m" },
    { "\"Ld_m\": 25.0", "\"Ld_m\": -25.0", CTF_SCN_ERANGE, "initial.Ld_m" },
    { "\"rk4_step_s\": 1.0", "\"rk4_step_s\": 3.0", CTF_SCN_ERANGE, "sim.rk4_step_s" },
    { "\"enabled\": true", "\"enabled\": 1", CTF_SCN_ETYPE, "srp.enabled" },
    { "\"feedforward\": false", "\"feedforward\": \"no\"", CTF_SCN_ETYPE, "control.feedforward" },
    { "\"design\": \"theta_d\"", "\"design\": \"pid\"", CTF_SCN_ERANGE, "control.design" },
    { "\"beta\": 0.1", "\"beta\": 1.5707963267948966", CTF_SCN_ERANGE, "initial.beta" },
    { "[-190.0, 155.6, -155.6]", "[-190.0, 155.6]", CTF_SCN_ETYPE, "initial.dpos_km" },
    { "\"m2\": 150.0", "\"m2\": 0", CTF_SCN_ERANGE, "m2" },
    { "2e6, 1e6", "2e6, -1e6", CTF_SCN_ERANGE, "control.Q[1]" },
    { "\"srp\": {", "\"srp\": 3, \"srpx\": {", CTF_SCN_EKEY, "srpx" },
    { "\"srp\": {\"enabled\": true, \"A1\": 1.5, \"A2\": 2.6, \"cone_deg\": 15.0, \"clock_deg\": "
      "30.0}",
      "\"srp\": true", CTF_SCN_ETYPE, "srp" },
    { "\"m1\": 150.0", "\"m1\": 150.0, \"m1\": 151.0", CTF_SCN_EKEY, "m1" },
    { "\"duration_days\": 54.6372", "\"duration_days\": 0", CTF_SCN_ERANGE, "sim.duration_days" },
    { "\"Ld_m\": 25.0", "\"Ld_m\": NaN", CTF_SCN_ESYNTAX, "(document)" },
    { "\"sim\": {", "\"plant_errors\": 1, \"sim\": {", CTF_SCN_ETYPE, "plant_errors" },
    { "\"sim\": {", "\"plant_errors\": {\"mass\": 1}, \"sim\": {", CTF_SCN_EKEY,
      "plant_errors.mass" },
    { "\"sim\": {", "\"plant_errors\": {\"mass_scale\": [0, 1]}, \"sim\": {", CTF_SCN_ERANGE,
      "plant_errors.mass_scale[0]" },
    { "\"sim\": {", "\"plant_errors\": {\"thrust_scale\": [1, 1]}, \"sim\": {", CTF_SCN_ETYPE,
      "plant_errors.thrust_scale" },
    { "\"sim\": {", "\"plant_errors\": {\"thrust_rot_rad\": [0, 0, 1.5]}, \"sim\": {",
      CTF_SCN_ERANGE, "plant_errors.thrust_rot_rad[2]" },
    { "\"sim\": {", "\"plant_errors\": {\"torque_scale\": [1, -0.1]}, \"sim\": {", CTF_SCN_ERANGE,
      "plant_errors.torque_scale[1]" },
    { "\"sim\": {", "\"plant_errors\": {\"coulomb_scale\": \"1\"}, \"sim\": {", CTF_SCN_ETYPE,
      "plant_errors.coulomb_scale" },
    { "\"sim\": {", "\"sensors\": {\"seed\": 0.5}, \"sim\": {", CTF_SCN_ERANGE, "sensors.seed" },
    { "\"sim\": {", "\"sensors\": {\"seed\": 9007199254740992}, \"sim\": {", CTF_SCN_ERANGE,
      "sensors.seed" },
    { "\"sim\": {", "\"sensors\": {\"od\": {\"sigma\": [1, 1, 1, 1, 1, 0]}}, \"sim\": {",
      CTF_SCN_ERANGE, "sensors.od.sigma[5]" },
    { "\"sim\": {", "\"sensors\": {\"range\": {\"latency_s\": 10}}, \"sim\": {", CTF_SCN_ERANGE,
      "sensors.range.latency_s" },
    { "\"sim\": {", "\"sensors\": {\"od\": {\"interval_s\": 86401}}, \"sim\": {", CTF_SCN_ERANGE,
      "sensors.od.interval_s" },
    { "\"sim\": {", "\"sensors\": {\"angles\": {\"dropout\": 1}}, \"sim\": {", CTF_SCN_ERANGE,
      "sensors.angles.dropout" },
    { "\"sim\": {", "\"nav\": {\"reject_hold\": 360}, \"sim\": {", CTF_SCN_ERANGE,
      "nav.reject_hold" },
    { "\"sim\": {", "\"nav\": {\"reject_safe\": 1.5}, \"sim\": {", CTF_SCN_ERANGE,
      "nav.reject_safe" },
};

static void test_bad_files(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof kBad / sizeof kBad[0]; ++i) {
        char *txt = variant(kBad[i].from, kBad[i].to);
        ctf_scenario_t s;
        char err[CTF_SCN_ERRLEN];
        ctf_scn_status_t st = ctf_scenario_parse(txt, "bad.json", &s, err, sizeof err);
        char want[160];
        (void)snprintf(want, sizeof want, "key %s:", kBad[i].key);
        if (st != kBad[i].status || strstr(err, want) == NULL || strstr(err, "bad.json") == NULL ||
            strchr(err, '\n') != NULL) {
            print_error("case %zu: status %d (want %d), message '%s' (want '%s')\n", i, (int)st,
                        (int)kBad[i].status, err, want);
            fail();
        }
        free(txt);
    }
}

static void test_not_a_file(void **state)
{
    (void)state;
    ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    assert_int_equal(ctf_scenario_load("no/such/file.json", &s, err, sizeof err), CTF_SCN_EIO);
    assert_non_null(strstr(err, "no/such/file.json"));
    assert_int_equal(ctf_scenario_parse("", "e.json", &s, err, sizeof err), CTF_SCN_ESYNTAX);
    assert_int_equal(ctf_scenario_parse("[1,2]", "a.json", &s, err, sizeof err), CTF_SCN_ETYPE);
    assert_int_equal(ctf_scenario_parse(NULL, "n.json", &s, err, sizeof err), CTF_SCN_EARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_paper_loads),          cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_plant_errors_partial), cmocka_unit_test(test_not_a_file),
        cmocka_unit_test(test_sensors_section),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
