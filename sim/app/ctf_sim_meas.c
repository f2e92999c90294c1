/*
 * ctf_sim_meas.c - `ctf-sim sensors` and `ctf-sim measure` (see ctf_sim_meas.h).
 *
 *   ctf-sim sensors --scenario FILE [--set key.path=value ...]
 *       Prints the scenario's sensors and nav sections as the C loader read them, one JSON
 *       object: has_sensors, seed, per group (od, range, angles) enabled, sigma and bias
 *       (the group's components), interval_s, latency_s, dropout, interval_steps,
 *       latency_steps, rng_group; and nav (p0_sigma, tau_a_s, sigma_a, q, bias_sigma, gate,
 *       reject_hold, reject_safe). Physical units, "%.17g".
 *
 *   ctf-sim measure --scenario FILE [--set key.path=value ...]
 *       Reads lines "k x y z alpha beta eps x' y' z' alpha' beta' eps'" (a control step
 *       k >= 0, an integer, and the true state at its start) and writes, for every sensor
 *       group with an epoch at k, one line
 *         g k deliver_k valid tau z_0 .. z_(m-1)
 *       (g the group, 0 OD, 1 range, 2 angles; tau = k period_s omega, the epoch the state
 *       message carries; valid 0 when the measurement is lost). The scenario must have a
 *       sensors section. Blank lines are skipped; a malformed line stops with exit 2.
 */
#include "ctf_sim_meas.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_run.h"
#include "ctf_run_sensors.h"
#include "ctf_scenario.h"
#include "ctf_sensors.h"

#define MEAS_EXIT_RUNTIME 1
#define MEAS_EXIT_USAGE 2
#define MEAS_MAX_SETS 64
#define MEAS_LINE_MAX 4096
#define MEAS_MAX_LINES 1000000000L
#define MEAS_FIELDS (1 + CTF_SIM_NX)

static const char *const kGroupName[CTF_SENSORS_NGROUPS] = { "od", "range", "angles" };

/* --scenario FILE and --set K=V; loads the scenario. 0 on success. */
static int load(int argc, char **argv, ctf_scenario_t *s)
{
    const char *path = NULL;
    const char *sets[MEAS_MAX_SETS];
    int nsets = 0;
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--scenario") == 0 && i + 1 < argc) {
            path = argv[++i];
        } else if (strcmp(argv[i], "--set") == 0 && i + 1 < argc && nsets < MEAS_MAX_SETS) {
            sets[nsets++] = argv[++i];
        } else {
            (void)fprintf(stderr,
                          "ctf-sim %s: unknown option or missing value: %s (usage: ctf-sim %s "
                          "--scenario FILE [--set key.path=value ...])\n",
                          argv[0], argv[i], argv[0]);
            return -1;
        }
    }
    if (path == NULL) {
        (void)fprintf(stderr, "ctf-sim %s: --scenario FILE is required\n", argv[0]);
        return -1;
    }
    char err[CTF_SCN_ERRLEN];
    err[0] = '\0';
    if (ctf_scenario_load_overrides(path, sets, nsets, s, err, sizeof err) != CTF_SCN_OK) {
        (void)fprintf(stderr, "ctf-sim: %s\n", err[0] != '\0' ? err : "scenario not loaded");
        return -1;
    }
    return 0;
}

static void print_array(const char *name, const double *v, int n, const char *sep)
{
    (void)printf("\"%s\": [", name);
    for (int i = 0; i < n; ++i)
        (void)printf(i ? ", %.17g" : "%.17g", v[i]);
    (void)printf("]%s", sep);
}

int ctf_sim_sensors_main(int argc, char **argv)
{
    static ctf_scenario_t s;
    if (load(argc, argv, &s) != 0)
        return MEAS_EXIT_USAGE;
    (void)printf("{\"has_sensors\": %s, \"seed\": %lld, \"groups\": {",
                 s.has_sensors ? "true" : "false", (long long)s.sensors.seed);
    for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
        const int m = ctf_sensors_group_size(g);
        (void)printf("%s\"%s\": {\"enabled\": %s, ", g ? ", " : "", kGroupName[g],
                     s.sensors.group[g].enabled ? "true" : "false");
        print_array("sigma", s.sensors.group[g].sigma, m, ", ");
        print_array("bias", s.sensors.group[g].bias, m, ", ");
        (void)printf("\"interval_s\": %.17g, \"latency_s\": %.17g, \"dropout\": %.17g, "
                     "\"interval_steps\": %ld, \"latency_steps\": %ld, \"rng_group\": %llu}",
                     s.sensors.group[g].interval_s, s.sensors.group[g].latency_s,
                     s.sensors.group[g].dropout, ctf_scenario_sensor_interval_steps(&s, g),
                     ctf_scenario_sensor_latency_steps(&s, g),
                     (unsigned long long)ctf_sensors_rng_group(g));
    }
    (void)printf("}, \"nav\": {");
    print_array("p0_sigma", s.nav.p0_sigma, CTF_SCN_NAV_NXI, ", ");
    (void)printf("\"tau_a_s\": %.17g, ", s.nav.tau_a_s);
    print_array("sigma_a", s.nav.sigma_a, CTF_SCN_NAV_NA, ", ");
    print_array("q", s.nav.q, CTF_SCN_NAV_NA, ", ");
    print_array("bias_sigma", s.nav.bias_sigma, CTF_SCN_NAV_NZ, ", ");
    print_array("gate", s.nav.gate, CTF_SCN_SENSOR_GROUPS, ", ");
    (void)printf("\"reject_hold\": %lld, \"reject_safe\": %lld}}\n", (long long)s.nav.reject_hold,
                 (long long)s.nav.reject_safe);
    return fflush(stdout) == 0 ? 0 : MEAS_EXIT_RUNTIME;
}

/* Splits a line into numbers; returns the count (at most MEAS_FIELDS + 1 are kept), or -1
 * for a token that is not a finite number. */
static int split(char *line, double v[MEAS_FIELDS + 1])
{
    int n = 0;
    char *save = NULL;
    for (char *tok = strtok_r(line, " \t\r\n", &save); tok != NULL && n <= MEAS_FIELDS;
         tok = strtok_r(NULL, " \t\r\n", &save)) {
        double x = 0.0;
        if (ctf_run_parse_number(tok, &x) != 0)
            return -1;
        v[n++] = x;
    }
    return n;
}

int ctf_sim_measure_main(int argc, char **argv)
{
    static ctf_scenario_t s;
    ctf_sensors_config_t sc;
    if (load(argc, argv, &s) != 0)
        return MEAS_EXIT_USAGE;
    if (!s.has_sensors) {
        (void)fprintf(stderr, "ctf-sim measure: scenario %s: no sensors section\n", s.path);
        return MEAS_EXIT_USAGE;
    }
    if (ctf_run_sensors_config(&s, &sc) != CTF_SIM_OK) {
        (void)fprintf(stderr, "ctf-sim measure: scenario %s: the sensors cannot be set up\n",
                      s.path);
        return MEAS_EXIT_USAGE;
    }
    const double period_s = s.control.period_s;
    char line[MEAS_LINE_MAX];
    for (long lineno = 1; lineno <= MEAS_MAX_LINES && fgets(line, (int)sizeof line, stdin);
         ++lineno) {
        double v[MEAS_FIELDS + 1];
        int n = split(line, v);
        if (n == 0)
            continue;
        if (n != MEAS_FIELDS || !(v[0] >= 0.0) || v[0] > 9e15 || floor(v[0]) < v[0]) {
            (void)fprintf(stderr,
                          "ctf-sim measure: stdin line %ld: expected an integer step k >= 0 "
                          "and %d finite numbers\n",
                          lineno, CTF_SIM_NX);
            return MEAS_EXIT_USAGE;
        }
        const int64_t k = (int64_t)v[0];
        /* the epoch as the plant node's state message computes it (t_s = k period, tau =
         * t_s omega) */
        const double tau = (double)k * period_s * s.omega;
        for (int g = 0; g < CTF_SENSORS_NGROUPS; ++g) {
            ctf_sensor_meas_t m;
            if (!ctf_sensors_is_epoch(&sc, g, k))
                continue;
            if (ctf_sensors_measure(&sc, g, k, tau, &v[1], &m) != CTF_SIM_OK) {
                (void)fprintf(stderr, "ctf-sim measure: stdin line %ld: measurement failed\n",
                              lineno);
                return MEAS_EXIT_USAGE;
            }
            (void)printf("%d %lld %lld %d %.17g", g, (long long)m.k, (long long)m.deliver_k,
                         m.valid, m.tau);
            for (int j = 0; j < m.m; ++j)
                (void)printf(" %.17g", m.z[j]);
            (void)printf("\n");
        }
    }
    if (ferror(stdin)) {
        (void)fprintf(stderr, "ctf-sim measure: read error on stdin\n");
        return MEAS_EXIT_RUNTIME;
    }
    return fflush(stdout) == 0 ? 0 : MEAS_EXIT_RUNTIME;
}
