/*
 * fuzz_scenario.c - libFuzzer target of the scenario parser and validator
 * (config/ctf_scenario.c: ctf_scenario_parse). Properties: never a crash or sanitizer
 * report; the status is one of the documented ones; a failure writes a NUL-terminated
 * one-line message; an accepted scenario has the validated ranges (finite positive
 * period and step, a whole number of sub-steps, Ld > 0).
 */
#include <math.h>
#include <string.h>

#include "ctf_scenario.h"
#include "fuzz_common.h"

fuzz_counts_t fuzz_counts;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char text[1 << 16];
    static ctf_scenario_t s;
    char err[CTF_SCN_ERRLEN];
    if (size >= sizeof text)
        return 0;
    memcpy(text, data, size);
    text[size] = '\0';
    memset(err, 'x', sizeof err);
    ctf_scn_status_t st = ctf_scenario_parse(text, "fuzz", &s, err, sizeof err);
    FUZZ_REQUIRE(st >= CTF_SCN_OK && st <= CTF_SCN_EARG);
    FUZZ_REQUIRE(memchr(err, '\0', sizeof err) != NULL || st == CTF_SCN_OK);
    if (st != CTF_SCN_OK)
        return 0;
    FUZZ_REQUIRE(isfinite(s.control.period_s) && s.control.period_s > 0.0);
    FUZZ_REQUIRE(isfinite(s.sim.rk4_step_s) && s.sim.rk4_step_s > 0.0);
    FUZZ_REQUIRE(ctf_scenario_substeps(&s) >= 1);
    FUZZ_REQUIRE(ctf_scenario_steps(&s) >= 0);
    FUZZ_REQUIRE(s.initial.Ld_m > 0.0 && s.target.Ld_m > 0.0);
    /* docs/navigation.md §2 and §3.5: the schedule and the tuning are usable */
    for (int g = 0; g < CTF_SCN_SENSOR_GROUPS; ++g) {
        long n = ctf_scenario_sensor_interval_steps(&s, g);
        long l = ctf_scenario_sensor_latency_steps(&s, g);
        FUZZ_REQUIRE(n >= 1 && l >= 0 && l < n);
        FUZZ_REQUIRE(s.sensors.group[g].dropout >= 0.0 && s.sensors.group[g].dropout < 1.0);
        for (int j = 0; j < CTF_SCN_SENSOR_M_MAX; ++j)
            FUZZ_REQUIRE(isfinite(s.sensors.group[g].bias[j]) &&
                         s.sensors.group[g].sigma[j] >= 0.0);
    }
    FUZZ_REQUIRE(s.sensors.seed >= 0);
    FUZZ_REQUIRE(s.nav.reject_hold >= 1 && s.nav.reject_hold < s.nav.reject_safe);
    for (int i = 0; i < CTF_SCN_NAV_NXI; ++i)
        FUZZ_REQUIRE(isfinite(s.nav.p0_sigma[i]) && s.nav.p0_sigma[i] > 0.0);
    fuzz_counts.accepted++;
    fuzz_counts.nominal++;
    return 0;
}
