/*
 * ctf_sim_main.c - the plant program `ctf-sim` (docs/model.md truth model, docs/sil.md §1 "plant").
 *
 * Sub-commands (the command-line contract is used by tests; keep it stable):
 *
 *   ctf-sim deriv --scenario FILE [--no-srp]
 *       Reads lines of 20 whitespace-separated numbers from stdin,
 *         tau x y z alpha beta eps x' y' z' alpha' beta' eps' TX TY TZ Talpha Tbeta q1 q2
 *       (non-dimensional time and state; thrust [N], torques [N m], charges [C]) and writes
 *       for each the 12 components of dX/dtau, "%.17g" separated by single spaces. Blank
 *       lines are skipped. A malformed line, or a state outside the model's domain, stops
 *       the program with a message naming the line and exit status 2.
 *
 *   ctf-sim propagate --scenario FILE --duration-s T [--no-srp] [--step-s H]
 *       Integrates from the scenario's initial state with no thrust, no torque and no
 *       charge, by fixed RK4 steps of sim.rk4_step_s (or H) seconds, the last one shortened
 *       to end exactly at T seconds, and prints one line
 *         tau x y z alpha beta eps x' y' z' alpha' beta' eps'     ("%.17g").
 *
 * Exit status: 0 success; 1 a failure while running (the integration left the model's
 * domain, a read or write error); 2 usage errors, unreadable or invalid scenarios, bad
 * stdin lines. Messages go to stderr, one line each, prefixed "ctf-sim: ".
 *
 *   ctf-sim sensors / ctf-sim measure: the sensor models (sim/app/ctf_sim_meas.c).
 *
 * Sub-commands are looked up in kSubcommands; the LCM node (`run`) is added there.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_l2.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_sil_rules.h"
#include "ctf_scenario.h"
#include "ctf_sim_meas.h"
#include "ctf_sim_node.h"

#define EXIT_RUNTIME 1
#define EXIT_USAGE 2

#define DERIV_FIELDS 20             /* numbers per stdin line of `deriv` */
#define DERIV_LINE_MAX 4096         /* characters per stdin line, newline included */
#define DERIV_MAX_LINES 1000000000L /* bound of the read loop */
#define TOKEN_SHOW_MAX 40           /* characters of a bad token quoted in a message */
#define PROPAGATE_MAX_STEPS 1000000000L
/* T/H within this of an integer counts as that integer: no sliver of a last step. */
#define PROPAGATE_STEP_SLACK 1e-9

typedef int (*subcmd_fn_t)(int argc, char **argv);

typedef struct {
    const char *name;
    subcmd_fn_t run; /* argv[0] is the sub-command's name; returns the exit status */
    const char *synopsis;
} subcmd_t;

/* Options common to the sub-commands of this file. */
typedef struct {
    const char *scenario;
    int no_srp;
    int have_duration;
    double duration_s;
    int have_step;
    double step_s;
} sim_opts_t;

static int cmd_deriv(int argc, char **argv);
static int cmd_propagate(int argc, char **argv);

static int cmd_constants(int argc, char **argv);

static const subcmd_t kSubcommands[] = {
    { "deriv", cmd_deriv, "deriv --scenario FILE [--no-srp]   (stdin -> dX/dtau)" },
    { "propagate", cmd_propagate,
      "propagate --scenario FILE --duration-s T [--no-srp] [--step-s H]" },
    { "constants", cmd_constants,
      "constants [--nu NU]   the SIL rules and x_L2 of NU (config/ctf_l2.h) as JSON" },
    { "sensors", ctf_sim_sensors_main,
      "sensors --scenario FILE [--set K=V ...]   the sensors and nav sections as JSON" },
    { "measure", ctf_sim_measure_main,
      "measure --scenario FILE [--set K=V ...]   (stdin 'k X[12]' -> measurements)" },
    { "run", ctf_sim_node_main,
      "run --scenario FILE [--lcm-url URL] [--speed N] ...   (the LCM node, docs/sil.md)" },
};

#define N_SUBCOMMANDS (sizeof kSubcommands / sizeof kSubcommands[0])

/* ---------------------------------------------------------------------------------------- */

static void usage(FILE *out)
{
    size_t i;
    (void)fprintf(out, "usage: ctf-sim SUBCOMMAND [OPTIONS]\n");
    for (i = 0; i < N_SUBCOMMANDS; ++i) {
        (void)fprintf(out, "  ctf-sim %s\n", kSubcommands[i].synopsis);
    }
    (void)fprintf(out,
                  "deriv reads lines 'tau x y z alpha beta eps x' y' z' alpha' beta' eps' "
                  "TX TY TZ Talpha Tbeta q1 q2'\n"
                  "(non-dimensional state, N, N m, C) and writes the 12 components of dX/dtau.\n"
                  "propagate prints 'tau x y z alpha beta eps x' y' z' alpha' beta' eps'' at T s.\n"
                  "exit status: 0 ok, 1 runtime failure, 2 usage, scenario or input error\n");
}

static const char *status_text(ctf_sim_status_t st)
{
    switch (st) {
        case CTF_SIM_OK:
            return "ok";
        case CTF_SIM_EARG:
            return "invalid argument or parameter";
        case CTF_SIM_EDOMAIN:
            return "state outside the model's domain (eps <= 0, cos beta = 0, or at a primary)";
        case CTF_SIM_ENONFINITE:
            return "non-finite value";
        case CTF_SIM_ENOCONV:
            return "iteration did not converge";
        default:
            return "unknown status";
    }
}

/* argv[0] is the sub-command. allow_time: --duration-s and --step-s are accepted. */
static int parse_opts(int argc, char **argv, int allow_time, sim_opts_t *o)
{
    int i;
    memset(o, 0, sizeof *o);
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const int has_value = (i + 1 < argc);
        if (strcmp(a, "--scenario") == 0 && has_value) {
            o->scenario = argv[++i];
        } else if (strcmp(a, "--no-srp") == 0) {
            o->no_srp = 1;
        } else if (allow_time && strcmp(a, "--duration-s") == 0 && has_value) {
            if (ctf_run_parse_number(argv[++i], &o->duration_s) != 0 || o->duration_s < 0.0) {
                (void)fprintf(stderr, "ctf-sim: --duration-s %s: expected a finite number >= 0\n",
                              argv[i]);
                return 0;
            }
            o->have_duration = 1;
        } else if (allow_time && strcmp(a, "--step-s") == 0 && has_value) {
            if (ctf_run_parse_number(argv[++i], &o->step_s) != 0 || !(o->step_s > 0.0)) {
                (void)fprintf(stderr, "ctf-sim: --step-s %s: expected a finite number > 0\n",
                              argv[i]);
                return 0;
            }
            o->have_step = 1;
        } else {
            (void)fprintf(stderr, "ctf-sim: %s: unknown option or missing value: %s\n", argv[0], a);
            return 0;
        }
    }
    if (o->scenario == NULL) {
        (void)fprintf(stderr, "ctf-sim: %s: --scenario FILE is required\n", argv[0]);
        return 0;
    }
    return 1;
}

/* Loads the scenario and makes the plant parameters; prints the reason on failure. */
static int load_plant(const sim_opts_t *o, ctf_scenario_t *s, ctf_plant_params_t *p)
{
    char err[CTF_SCN_ERRLEN];
    ctf_sim_status_t st;

    err[0] = '\0';
    if (ctf_scenario_load(o->scenario, s, err, sizeof err) != CTF_SCN_OK) {
        (void)fprintf(stderr, "ctf-sim: %s\n", err[0] != '\0' ? err : "scenario not loaded");
        return 0;
    }
    st = ctf_run_plant_params(s, p);
    if (st != CTF_SIM_OK) {
        (void)fprintf(stderr, "ctf-sim: scenario %s: plant parameters: %s\n", o->scenario,
                      status_text(st));
        return 0;
    }
    if (o->no_srp) {
        p->srp_enabled = 0;
    }
    return 1;
}

static int print_row(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (printf(i == 0 ? "%.17g" : " %.17g", v[i]) < 0) {
            return 0;
        }
    }
    return putchar('\n') != EOF;
}

/* ---------------------------------------------------------------------------------------- */
/* deriv */

typedef enum { LINE_OK, LINE_BLANK, LINE_COUNT, LINE_NOT_NUMBER } line_kind_t;

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/* Splits line into at most DERIV_FIELDS numbers. On LINE_COUNT *count is the number of
 * tokens found; on LINE_NOT_NUMBER bad holds the first bad token (shortened). */
static line_kind_t parse_line(char *line, double v[DERIV_FIELDS], int *count, char *bad,
                              size_t bad_len)
{
    char *p = line;
    int n = 0;
    int guard;

    /* a line of DERIV_LINE_MAX characters has fewer than DERIV_LINE_MAX tokens */
    for (guard = 0; guard < DERIV_LINE_MAX; ++guard) {
        char *start;
        char save;
        double x = 0.0;
        while (is_space(*p)) {
            ++p;
        }
        if (*p == '\0') {
            break;
        }
        start = p;
        while (*p != '\0' && !is_space(*p)) {
            ++p;
        }
        save = *p;
        *p = '\0';
        if (ctf_run_parse_number(start, &x) != 0) {
            /* inf/nan spelled out are numbers for the count but not finite: report them
             * the same way as any other token that is not a finite number */
            (void)snprintf(bad, bad_len, "%.*s", TOKEN_SHOW_MAX, start);
            *p = save;
            return LINE_NOT_NUMBER;
        }
        *p = save;
        if (n < DERIV_FIELDS) {
            v[n] = x;
        }
        ++n;
    }
    *count = n;
    if (n == 0) {
        return LINE_BLANK;
    }
    return (n == DERIV_FIELDS) ? LINE_OK : LINE_COUNT;
}

static int cmd_deriv(int argc, char **argv)
{
    sim_opts_t o;
    ctf_scenario_t s;
    ctf_plant_params_t p;
    char line[DERIV_LINE_MAX];
    long lineno;

    if (!parse_opts(argc, argv, 0, &o)) {
        usage(stderr);
        return EXIT_USAGE;
    }
    if (!load_plant(&o, &s, &p)) {
        return EXIT_USAGE;
    }
    for (lineno = 1; lineno <= DERIV_MAX_LINES; ++lineno) {
        double v[DERIV_FIELDS];
        double dX[CTF_SIM_NX];
        ctf_plant_input_t in;
        char bad[TOKEN_SHOW_MAX + 1];
        int count = 0;
        size_t len;
        line_kind_t kind;
        ctf_sim_status_t st;

        if (fgets(line, (int)sizeof line, stdin) == NULL) {
            break;
        }
        len = strlen(line);
        if (len == sizeof line - 1 && line[len - 1] != '\n' && !feof(stdin)) {
            (void)fprintf(stderr, "ctf-sim: stdin line %ld: longer than %d characters\n", lineno,
                          DERIV_LINE_MAX - 2);
            return EXIT_USAGE;
        }
        kind = parse_line(line, v, &count, bad, sizeof bad);
        if (kind == LINE_BLANK) {
            continue;
        }
        if (kind == LINE_NOT_NUMBER) {
            (void)fprintf(stderr,
                          "ctf-sim: stdin line %ld: expected %d numbers, got a token that is "
                          "not a finite number: \"%s\"\n",
                          lineno, DERIV_FIELDS, bad);
            return EXIT_USAGE;
        }
        if (kind == LINE_COUNT) {
            (void)fprintf(stderr, "ctf-sim: stdin line %ld: expected %d numbers, got %d\n", lineno,
                          DERIV_FIELDS, count);
            return EXIT_USAGE;
        }
        /* v = tau, X[12], TX TY TZ, Talpha Tbeta, q1 q2 */
        memcpy(in.thrust_N, &v[13], sizeof in.thrust_N);
        memcpy(in.torque_Nm, &v[16], sizeof in.torque_Nm);
        memcpy(in.q_C, &v[18], sizeof in.q_C);
        st = ctf_plant_deriv(&p, v[0], &v[1], &in, dX, NULL);
        if (st != CTF_SIM_OK) {
            (void)fprintf(stderr, "ctf-sim: stdin line %ld: %s\n", lineno, status_text(st));
            return EXIT_USAGE;
        }
        if (!print_row(dX, CTF_SIM_NX) || fflush(stdout) == EOF) {
            (void)fprintf(stderr, "ctf-sim: write error on stdout\n");
            return EXIT_RUNTIME;
        }
    }
    if (ferror(stdin)) {
        (void)fprintf(stderr, "ctf-sim: read error on stdin\n");
        return EXIT_RUNTIME;
    }
    return EXIT_SUCCESS;
}

/* ---------------------------------------------------------------------------------------- */
/* propagate */

static int cmd_propagate(int argc, char **argv)
{
    sim_opts_t o;
    ctf_scenario_t s;
    ctf_plant_params_t p;
    ctf_plant_input_t in;
    double X[CTF_SIM_NX];
    double row[1 + CTF_SIM_NX];
    double step_s;
    double ratio;
    double h;
    double tau_end;
    long n;
    long k;
    ctf_sim_status_t st;

    if (!parse_opts(argc, argv, 1, &o)) {
        usage(stderr);
        return EXIT_USAGE;
    }
    if (!o.have_duration) {
        (void)fprintf(stderr, "ctf-sim: propagate: --duration-s T is required\n");
        usage(stderr);
        return EXIT_USAGE;
    }
    if (!load_plant(&o, &s, &p)) {
        return EXIT_USAGE;
    }
    step_s = o.have_step ? o.step_s : s.sim.rk4_step_s;
    if (!isfinite(step_s) || !(step_s > 0.0)) {
        (void)fprintf(stderr, "ctf-sim: scenario %s: sim.rk4_step_s %g: expected > 0\n", o.scenario,
                      step_s);
        return EXIT_USAGE;
    }
    ratio = o.duration_s / step_s;
    if (!(ratio <= (double)PROPAGATE_MAX_STEPS)) {
        (void)fprintf(stderr, "ctf-sim: propagate: %g s / %g s is more than %ld steps\n",
                      o.duration_s, step_s, PROPAGATE_MAX_STEPS);
        return EXIT_USAGE;
    }
    st = ctf_run_initial_state(&p, &s, X);
    if (st != CTF_SIM_OK) {
        (void)fprintf(stderr, "ctf-sim: scenario %s: initial state: %s\n", o.scenario,
                      status_text(st));
        return EXIT_USAGE;
    }

    /* Zero-order hold of a zero command: no thrust, no torque, charges off. */
    memset(&in, 0, sizeof in);
    h = p.omega * step_s; /* tau = omega t (Eq. 17) */
    tau_end = p.omega * o.duration_s;
    n = (long)ceil(ratio - PROPAGATE_STEP_SLACK);
    if (n < 1 && o.duration_s > 0.0) {
        n = 1;
    }
    /* step k starts at tau_k = k h (not accumulated); the last one ends at tau_end */
    for (k = 0; k < n; ++k) {
        const double tau_k = (double)k * h;
        const double len = (k == n - 1) ? tau_end - tau_k : h;
        st = ctf_plant_rk4(&p, tau_k, len, &in, X);
        if (st != CTF_SIM_OK) {
            (void)fprintf(stderr, "ctf-sim: propagate: step %ld at tau %.17g: %s\n", k, tau_k,
                          status_text(st));
            return EXIT_RUNTIME;
        }
    }
    row[0] = tau_end;
    memcpy(&row[1], X, sizeof X);
    if (!print_row(row, 1 + CTF_SIM_NX) || fflush(stdout) == EOF) {
        (void)fprintf(stderr, "ctf-sim: write error on stdout\n");
        return EXIT_RUNTIME;
    }
    return EXIT_SUCCESS;
}

/* ---------------------------------------------------------------------------------------- */

int main(int argc, char **argv)
{
    size_t i;

    if (argc < 2) {
        usage(stderr);
        return EXIT_USAGE;
    }
    if (strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0) {
        usage(stdout);
        return EXIT_SUCCESS;
    }
    for (i = 0; i < N_SUBCOMMANDS; ++i) {
        if (strcmp(argv[1], kSubcommands[i].name) == 0) {
            return kSubcommands[i].run(argc - 1, argv + 1);
        }
    }
    (void)fprintf(stderr, "ctf-sim: unknown sub-command: %s\n", argv[1]);
    usage(stderr);
    return EXIT_USAGE;
}

/* `ctf-sim constants`: what the harness must agree with (tests/py/test_constants.py). */
static int cmd_constants(int argc, char **argv)
{
    double nu = NAN, x = NAN;
    argc--; /* argv[0] is the sub-command */
    argv++;
    if (argc == 2 && strcmp(argv[0], "--nu") == 0) {
        char *end = NULL;
        nu = strtod(argv[1], &end);
        if (end == argv[1] || *end != '\0' || ctf_l2_x(nu, &x) != CTF_SCN_OK) {
            (void)fprintf(stderr,
                          "ctf-sim constants: --nu: value '%s': expected a number in "
                          "(0, 1)\n",
                          argv[1]);
            return EXIT_USAGE;
        }
    } else if (argc != 0) {
        (void)fprintf(stderr, "ctf-sim constants: usage: ctf-sim constants [--nu NU]\n");
        return EXIT_USAGE;
    }
    (void)printf("{\"sil_rules\": {\"GUARD_LD_MIN_M\": %.17g, \"GUARD_LD_MAX_M\": %.17g, "
                 "\"GUARD_BETA_RAD\": %.17g, \"GUARD_POS_KM\": %.17g, "
                 "\"GUARD_LIMIT_FACTOR\": %.17g, \"PLANT_TIMEOUT_MS\": %d, "
                 "\"PLANT_RETRIES\": %d, \"FSW_IDLE_TIMEOUT_S\": %.17g, "
                 "\"FSW_HEALTH_EVERY\": %d}",
                 CTF_SIL_GUARD_LD_MIN_M, CTF_SIL_GUARD_LD_MAX_M, CTF_SIL_GUARD_BETA_RAD,
                 CTF_SIL_GUARD_POS_KM, CTF_SIL_GUARD_LIMIT_FACTOR, CTF_SIL_PLANT_TIMEOUT_MS,
                 CTF_SIL_PLANT_RETRIES, CTF_SIL_FSW_IDLE_TIMEOUT_S, CTF_SIL_FSW_HEALTH_EVERY);
    if (isfinite(x)) {
        (void)printf(", \"nu\": %.17g, \"x_l2\": %.17g", nu, x);
    }
    (void)printf("}\n");
    return fflush(stdout) == 0 ? 0 : EXIT_RUNTIME;
}
