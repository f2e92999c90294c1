/*
 * ctf_fsw_main.c - ctf-fsw, the flight software program. Only this file does I/O; the
 * flight application (fsw/core/ctf_app.h) is called through its one entry point with the
 * one statically allocated application struct.
 *
 *   ctf-fsw eval --table TABLE [--independent] [--hold-steps N] [--recover-steps N]
 *       Stable contract (tests depend on it). Loads and validates TABLE (failure: a
 *       message naming the file and what failed, exit 2), then reads lines of 13 numbers
 *           tau x y z alpha beta eps x' y' z' alpha' beta' eps'
 *       (tau: non-dimensional time since the maneuver start) from stdin and writes one line
 *           u1 u2 u3 u4 u5 u6 TX TY TZ Talpha Tbeta TL q1 q2 flags mode reason
 *       per input line: u = the controller's U (feedback + feed-forward if on) before
 *       limits, non-dimensional; TX..TZ [N], Talpha, Tbeta [N m] after limits; TL [N] the
 *       Coulomb force the limited charges give with the assumed Debye length; q1, q2 [C]
 *       after limits; reals as %.17g; flags (command_t FLAG_* bits), mode (command_t
 *       MODE_*) and reason (a ctf_status_t, 0 in NOMINAL) as integers.
 *       Each line is one state message with sequence number = its line index: the lines
 *       form a stream, and the mode logic acts on it exactly as in the LCM node (a tau that
 *       does not increase is rejected and the last command held; a bad state gives SAFE
 *       for recover_steps lines). --independent evaluates each line on its own: the
 *       application is reset (ctf_app_reset) before every line.
 *       Blank lines are skipped. A malformed line: "ctf-fsw: stdin line N: ..." on stderr,
 *       exit 2.
 *
 *   ctf-fsw constants
 *       The codes of the flight software (ctf_status.h) and its mode defaults as one JSON
 *       object (modes, flags, statuses with names and descriptions): what the harness
 *       reads instead of a copy.
 *
 * Sub-commands are dispatched from a table (k_commands); add new ones there (e.g. "run",
 * the LCM node).
 */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_fsw_app.h"
#include "ctf_fsw_node.h"

#define EVAL_NFIELDS 13
#define LINE_MAX_CHARS 8192

typedef int (*cmd_fn_t)(int argc, char **argv);

typedef struct {
    const char *name;
    cmd_fn_t fn;
    const char *help;
} cmd_t;

static int cmd_eval(int argc, char **argv);
static int cmd_constants(int argc, char **argv);
static int cmd_help(int argc, char **argv);

static const cmd_t k_commands[] = {
    { "eval", cmd_eval,
      "eval --table TABLE [--independent] [--hold-steps N] [--recover-steps N]\n"
      "                       commands, modes and reasons for states read from stdin" },
    { "constants", cmd_constants, "constants            modes, flags and status codes as JSON" },
    { "run", ctf_fsw_node_main,
      "run --table TABLE [--lcm-url URL] [--speed N] ...   the LCM node (docs/sil.md)" },
    { "help", cmd_help, "help                 this list" },
};

#define NCOMMANDS (sizeof k_commands / sizeof k_commands[0])

static void usage(FILE *f)
{
    size_t i;
    fprintf(f, "usage: ctf-fsw COMMAND [ARGS]\ncommands:\n");
    for (i = 0; i < NCOMMANDS; ++i) {
        fprintf(f, "  %s\n", k_commands[i].help);
    }
}

static int cmd_help(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    usage(stdout);
    return 0;
}

static int is_blank(const char *s)
{
    for (; *s != '\0'; ++s) {
        if (*s != ' ' && *s != '\t' && *s != '\r' && *s != '\n' && *s != '\v' && *s != '\f') {
            return 0;
        }
    }
    return 1;
}

/* Parses exactly EVAL_NFIELDS numbers separated by white space. Returns 0, or -1 with a
 * message in msg. NaN and Inf spellings are numbers (the controller rejects them). */
static int parse_line(const char *line, double v[EVAL_NFIELDS], char *msg, size_t msglen)
{
    const char *p = line;
    int k;
    for (k = 0; k < EVAL_NFIELDS; ++k) {
        char *end = NULL;
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\v' || *p == '\f') {
            ++p;
        }
        if (*p == '\0' || *p == '\n') {
            snprintf(msg, msglen, "expected %d numbers, got %d", EVAL_NFIELDS, k);
            return -1;
        }
        errno = 0;
        v[k] = strtod(p, &end);
        if (end == p || (*end != '\0' && *end != ' ' && *end != '\t' && *end != '\r' &&
                         *end != '\n' && *end != '\v' && *end != '\f')) {
            const char *q = p;
            int n = 0;
            while (q[n] != '\0' && q[n] != ' ' && q[n] != '\t' && q[n] != '\n' && n < 40) {
                ++n;
            }
            snprintf(msg, msglen, "field %d: not a number: '%.*s'", k + 1, n, p);
            return -1;
        }
        p = end;
    }
    if (!is_blank(p)) {
        snprintf(msg, msglen, "expected %d numbers, got more", EVAL_NFIELDS);
        return -1;
    }
    return 0;
}

/* A count option's value: an integer in [lo, hi]; -1 with a message otherwise. */
static int parse_count(const char *opt, const char *val, unsigned long lo, unsigned long hi,
                       uint32_t *out)
{
    char *end = NULL;
    unsigned long v;
    errno = 0;
    v = strtoul(val, &end, 10);
    if (end == val || *end != '\0' || errno != 0 || val[0] == '-' || v < lo || v > hi) {
        fprintf(stderr, "ctf-fsw eval: %s: value '%s': expected an integer in [%lu, %lu]\n", opt,
                val, lo, hi);
        return -1;
    }
    *out = (uint32_t)v;
    return 0;
}

static int cmd_eval(int argc, char **argv)
{
    static char line[LINE_MAX_CHARS];
    const char *table = NULL;
    ctf_app_config_t cfg;
    int independent = 0;
    long lineno = 0;
    int64_t seq = 0;
    int i;

    (void)ctf_app_config_default(&cfg);
    for (i = 0; i < argc; ++i) {
        if (strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
            table = argv[++i];
        } else if (strcmp(argv[i], "--independent") == 0) {
            independent = 1;
        } else if (strcmp(argv[i], "--hold-steps") == 0 && i + 1 < argc) {
            if (parse_count(argv[i], argv[i + 1], 0ul, CTF_APP_STEPS_MAX, &cfg.hold_steps) != 0) {
                return 2;
            }
            ++i;
        } else if (strcmp(argv[i], "--recover-steps") == 0 && i + 1 < argc) {
            if (parse_count(argv[i], argv[i + 1], 1ul, CTF_APP_STEPS_MAX, &cfg.recover_steps) !=
                0) {
                return 2;
            }
            ++i;
        } else {
            fprintf(stderr, "ctf-fsw eval: unknown or incomplete argument '%s'\n", argv[i]);
            return 2;
        }
    }
    if (table == NULL) {
        fprintf(stderr, "ctf-fsw eval: --table TABLE is required\n");
        return 2;
    }
    if (ctf_fsw_app_load(table, &cfg) != 0) {
        return 2;
    }
    while (fgets(line, sizeof line, stdin) != NULL) {
        double v[EVAL_NFIELDS];
        char msg[160];
        ctf_app_input_t in;
        ctf_app_output_t res;
        const ctf_fsw_output_t *out = &res.cmd;
        size_t n = strlen(line);
        int k;

        ++lineno;
        if (n + 1 == sizeof line && line[n - 1] != '\n' && !feof(stdin)) {
            fprintf(stderr, "ctf-fsw: stdin line %ld: longer than %d characters\n", lineno,
                    LINE_MAX_CHARS - 2);
            return 2;
        }
        if (is_blank(line)) {
            continue;
        }
        if (parse_line(line, v, msg, sizeof msg) != 0) {
            fprintf(stderr, "ctf-fsw: stdin line %ld: %s\n", lineno, msg);
            return 2;
        }
        memset(&in, 0, sizeof in); /* a perfect state: not measured (docs/navigation.md) */
        in.has_state = 1;
        in.resync = 0;
        in.seq = seq++;
        in.tau = v[0];
        for (k = 0; k < CTF_NX; ++k) {
            in.X[k] = v[1 + k];
        }
        if (independent && ctf_app_reset(&g_ctf_fsw_app) != CTF_OK) {
            fprintf(stderr, "ctf-fsw: internal error: reset failed\n");
            return 2;
        }
        (void)ctf_app_update(&g_ctf_fsw_app, &in, &res); /* the outcome is in flags, mode, reason */
        printf("%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g "
               "%.17g %.17g %ld %d %d\n",
               out->u[0], out->u[1], out->u[2], out->u[3], out->u[4], out->u[5], out->thrust_N[0],
               out->thrust_N[1], out->thrust_N[2], out->torque_Nm[0], out->torque_Nm[1],
               out->coulomb_N, out->q_C[0], out->q_C[1], (long)out->flags, (int)res.mode,
               (int)res.reason);
    }
    if (ferror(stdin)) {
        fprintf(stderr, "ctf-fsw: stdin line %ld: read error\n", lineno + 1);
        return 2;
    }
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "ctf-fsw: write error on stdout\n");
        return 2;
    }
    return 0;
}

static int cmd_constants(int argc, char **argv)
{
    int i;
    static const struct {
        const char *name;
        int value;
    } k_flags[] = {
        { "LIMIT_THRUST", CTF_FLAG_LIMIT_THRUST },
        { "LIMIT_TORQUE", CTF_FLAG_LIMIT_TORQUE },
        { "LIMIT_CHARGE", CTF_FLAG_LIMIT_CHARGE },
        { "STALE_INPUT", CTF_FLAG_STALE_INPUT },
        { "SAFE", CTF_FLAG_SAFE },
        { "INPUT_ERROR", CTF_FLAG_INPUT_ERROR },
    };
    static const struct {
        const char *name;
        int value;
    } k_modes[] = { { "NOMINAL", CTF_MODE_NOMINAL },
                    { "HOLD", CTF_MODE_HOLD },
                    { "SAFE", CTF_MODE_SAFE } };
    (void)argv;
    if (argc != 0) {
        fprintf(stderr, "ctf-fsw constants: takes no arguments\n");
        return 2;
    }
    printf("{\"modes\": {");
    for (i = 0; i < (int)(sizeof k_modes / sizeof k_modes[0]); ++i) {
        printf("%s\"%s\": %d", i ? ", " : "", k_modes[i].name, k_modes[i].value);
    }
    printf("}, \"flags\": {");
    for (i = 0; i < (int)(sizeof k_flags / sizeof k_flags[0]); ++i) {
        printf("%s\"%s\": %d", i ? ", " : "", k_flags[i].name, k_flags[i].value);
    }
    printf("}, \"statuses\": [");
    for (i = 0; i < CTF_STATUS_COUNT; ++i) {
        printf("%s{\"value\": %d, \"name\": \"%s\", \"text\": \"%s\"}", i ? ", " : "", i,
               ctf_status_name((ctf_status_t)i), ctf_status_str((ctf_status_t)i));
    }
    printf("], \"nx\": %d, \"nu\": %d", CTF_NX, CTF_NU);
    printf(", \"app\": {\"hold_steps\": %u, \"recover_steps\": %u, \"beta_max\": %.17g, "
           "\"tol_residual\": %.17g}}\n",
           CTF_APP_HOLD_STEPS_DEFAULT, CTF_APP_RECOVER_STEPS_DEFAULT, CTF_APP_BETA_MAX_DEFAULT,
           CTF_APP_TOL_RESIDUAL);
    return fflush(stdout) == 0 ? 0 : 2;
}

int main(int argc, char **argv)
{
    size_t i;
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    for (i = 0; i < NCOMMANDS; ++i) {
        if (strcmp(argv[1], k_commands[i].name) == 0) {
            return k_commands[i].fn(argc - 2, argv + 2);
        }
    }
    fprintf(stderr, "ctf-fsw: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
