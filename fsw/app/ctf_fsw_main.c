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
 *   ctf-fsw eval --table TABLE --full-input [--independent] [--hold-steps N] [--recover-steps N]
 *       The same with every field of the flight input ctf_app_input_t on a line (what
 *       `python -m ctfsil replay` feeds back from a recorded state stream, docs/tools.md §4):
 *       30 fields
 *           seq has_state resync measured tau X(12) valid od_tau od(6) range_tau eps
 *           angles_tau alpha_m beta_m
 *       seq: int64; has_state, resync, measured: 0 or 1; valid: CTF_MEAS_VALID_* bits
 *       (0..7); the others reals (state_t's fields of the same names, docs/navigation.md §2).
 *       has_state = 0 is a step without a new state (the node's paced stale step): the
 *       other fields are passed as given. The output line has one more field, the status
 *       ctf_app_update returned (command_t.status):
 *           u1 .. u6 TX TY TZ Talpha Tbeta TL q1 q2 flags mode reason status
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
/* --full-input: seq has_state resync measured tau X(12) valid od_tau od(6) range_tau eps
 * angles_tau angles(2) */
#define FULL_NFIELDS (5 + CTF_NX + 2 + CTF_MEAS_OD_M + 2 + 1 + CTF_MEAS_ANGLES_M)
#define FULL_I_SEQ 0
#define FULL_I_HAS_STATE 1
#define FULL_I_RESYNC 2
#define FULL_I_MEASURED 3
#define FULL_I_TAU 4
#define FULL_I_X 5
#define FULL_I_VALID (FULL_I_X + CTF_NX)
#define FULL_I_OD_TAU (FULL_I_VALID + 1)
#define FULL_I_OD (FULL_I_OD_TAU + 1)
#define FULL_I_RANGE_TAU (FULL_I_OD + CTF_MEAS_OD_M)
#define FULL_I_EPS (FULL_I_RANGE_TAU + 1)
#define FULL_I_ANGLES_TAU (FULL_I_EPS + 1)
#define FULL_I_ANGLES (FULL_I_ANGLES_TAU + 1)
#define EVAL_NFIELDS_MAX FULL_NFIELDS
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
      "eval --table TABLE [--full-input] [--independent] [--hold-steps N] [--recover-steps N]\n"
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

static int is_space_char(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

/* Parses exactly nfields numbers separated by white space into v. Returns 0, or -1 with a
 * message in msg. NaN and Inf spellings are numbers (the controller rejects them). The
 * fields whose index has is_int[k] != 0 are integers in [int_lo[k], int_hi[k]] (decimal,
 * read with strtoll so that a 64-bit sequence number is exact); they are stored in iv[k]. */
static int parse_fields(const char *line, int nfields, const unsigned char *is_int,
                        const long long *int_lo, const long long *int_hi, double *v, long long *iv,
                        char *msg, size_t msglen)
{
    const char *p = line;
    int k;
    for (k = 0; k < nfields; ++k) {
        char *end = NULL;
        while (*p != '\0' && *p != '\n' && is_space_char(*p)) {
            ++p;
        }
        if (*p == '\0' || *p == '\n') {
            snprintf(msg, msglen, "expected %d numbers, got %d", nfields, k);
            return -1;
        }
        errno = 0;
        if (is_int != NULL && is_int[k]) {
            iv[k] = strtoll(p, &end, 10);
            v[k] = 0.0;
        } else {
            v[k] = strtod(p, &end);
        }
        if (end == p || (*end != '\0' && !is_space_char(*end))) {
            const char *q = p;
            int n = 0;
            while (q[n] != '\0' && !is_space_char(q[n]) && n < 40) {
                ++n;
            }
            snprintf(msg, msglen, "field %d: not %s: '%.*s'", k + 1,
                     (is_int != NULL && is_int[k]) ? "an integer" : "a number", n, p);
            return -1;
        }
        if (is_int != NULL && is_int[k] && (errno != 0 || iv[k] < int_lo[k] || iv[k] > int_hi[k])) {
            snprintf(msg, msglen, "field %d: %lld: expected an integer in [%lld, %lld]", k + 1,
                     iv[k], int_lo[k], int_hi[k]);
            return -1;
        }
        p = end;
    }
    if (!is_blank(p)) {
        snprintf(msg, msglen, "expected %d numbers, got more", nfields);
        return -1;
    }
    return 0;
}

/* The integer fields of a --full-input line and their ranges. */
static void full_int_fields(unsigned char is_int[FULL_NFIELDS], long long lo[FULL_NFIELDS],
                            long long hi[FULL_NFIELDS])
{
    int k;
    for (k = 0; k < FULL_NFIELDS; ++k) {
        is_int[k] = 0;
        lo[k] = 0;
        hi[k] = 0;
    }
    is_int[FULL_I_SEQ] = 1;
    lo[FULL_I_SEQ] = INT64_MIN;
    hi[FULL_I_SEQ] = INT64_MAX;
    is_int[FULL_I_HAS_STATE] = 1;
    hi[FULL_I_HAS_STATE] = 1;
    is_int[FULL_I_RESYNC] = 1;
    hi[FULL_I_RESYNC] = 1;
    is_int[FULL_I_MEASURED] = 1;
    hi[FULL_I_MEASURED] = 1;
    is_int[FULL_I_VALID] = 1;
    hi[FULL_I_VALID] = (long long)CTF_MEAS_VALID_ALL;
}

/* The flight input of one --full-input line (fields parsed by parse_fields). */
static void full_input(const double *v, const long long *iv, ctf_app_input_t *in)
{
    int k;
    in->seq = (int64_t)iv[FULL_I_SEQ];
    in->has_state = iv[FULL_I_HAS_STATE] != 0;
    in->resync = iv[FULL_I_RESYNC] != 0;
    in->measured = iv[FULL_I_MEASURED] != 0;
    in->tau = v[FULL_I_TAU];
    for (k = 0; k < CTF_NX; ++k) {
        in->X[k] = v[FULL_I_X + k];
    }
    in->meas.valid = (uint32_t)iv[FULL_I_VALID];
    in->meas.od_tau = v[FULL_I_OD_TAU];
    for (k = 0; k < CTF_MEAS_OD_M; ++k) {
        in->meas.od[k] = v[FULL_I_OD + k];
    }
    in->meas.range_tau = v[FULL_I_RANGE_TAU];
    in->meas.eps = v[FULL_I_EPS];
    in->meas.angles_tau = v[FULL_I_ANGLES_TAU];
    for (k = 0; k < CTF_MEAS_ANGLES_M; ++k) {
        in->meas.angles[k] = v[FULL_I_ANGLES + k];
    }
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
    int full = 0;
    unsigned char is_int[FULL_NFIELDS];
    long long int_lo[FULL_NFIELDS];
    long long int_hi[FULL_NFIELDS];
    long lineno = 0;
    int64_t seq = 0;
    int i;

    (void)ctf_app_config_default(&cfg);
    for (i = 0; i < argc; ++i) {
        if (strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
            table = argv[++i];
        } else if (strcmp(argv[i], "--independent") == 0) {
            independent = 1;
        } else if (strcmp(argv[i], "--full-input") == 0) {
            full = 1;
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
    full_int_fields(is_int, int_lo, int_hi);
    while (fgets(line, sizeof line, stdin) != NULL) {
        double v[EVAL_NFIELDS_MAX];
        long long iv[EVAL_NFIELDS_MAX];
        char msg[160];
        ctf_app_input_t in;
        ctf_app_output_t res;
        const ctf_fsw_output_t *out = &res.cmd;
        ctf_status_t st;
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
        if (parse_fields(line, full ? FULL_NFIELDS : EVAL_NFIELDS, full ? is_int : NULL, int_lo,
                         int_hi, v, iv, msg, sizeof msg) != 0) {
            fprintf(stderr, "ctf-fsw: stdin line %ld: %s\n", lineno, msg);
            return 2;
        }
        memset(&in, 0, sizeof in); /* --full-input: every field given; else a perfect state */
        if (full) {
            full_input(v, iv, &in);
        } else {
            in.has_state = 1;
            in.resync = 0;
            in.measured = 0;
            in.seq = seq++;
            in.tau = v[0];
            for (k = 0; k < CTF_NX; ++k) {
                in.X[k] = v[1 + k];
            }
        }
        if (independent && ctf_app_reset(&g_ctf_fsw_app) != CTF_OK) {
            fprintf(stderr, "ctf-fsw: internal error: reset failed\n");
            return 2;
        }
        /* the outcome is in flags, mode, reason (and the status, printed with --full-input) */
        st = ctf_app_update(&g_ctf_fsw_app, &in, &res);
        printf("%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g "
               "%.17g %.17g %ld %d %d",
               out->u[0], out->u[1], out->u[2], out->u[3], out->u[4], out->u[5], out->thrust_N[0],
               out->thrust_N[1], out->thrust_N[2], out->torque_Nm[0], out->torque_Nm[1],
               out->coulomb_N, out->q_C[0], out->q_C[1], (long)out->flags, (int)res.mode,
               (int)res.reason);
        if (full) {
            printf(" %d", (int)st);
        }
        putchar('\n');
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
