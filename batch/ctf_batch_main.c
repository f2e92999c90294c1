/*
 * ctf_batch_main.c - `ctf-batch`, the batch closed loop (batch/ctf_batch.h).
 *
 * The command line is an interface for campaign runners: keep it stable; `ctf-batch
 * --help` is its reference.
 */
#include <stdio.h>
#include <string.h>

#include "ctf_batch.h"

static void usage(FILE *f)
{
    fputs(
        "usage: ctf-batch run --scenario FILE [--table FILE] [--set key.path=value ...]\n"
        "                     [--history OUT] [--nav-history OUT] [--every N]\n"
        "                     [--metrics-json OUT] [--steps K]\n"
        "                     [--guard-thrust-n F] [--guard-charge-c Q] [--guard-ld-m MIN MAX]\n"
        "                     [--guard-beta-rad B] [--guard-pos-km D]\n"
        "                     [--inject-state K:NAME=VALUE ...]\n"
        "\n"
        "Plant (sim/) and flight software (fsw/core, through its one entry point ctf_app_update:\n"
        "checks, modes, controller) in one process, no LCM: the lockstep SIL loop without\n"
        "messages (bit-identical states and modes). Step k: the flight software's command for\n"
        "(seq k, tau_k, X_k), held over the control period while RK4 integrates the plant.\n"
        "\n"
        "  --scenario FILE       scenario JSON (docs/model.md)\n"
        "  --table FILE          flight parameter table (ctf-gen); default: built in process\n"
        "                        from the scenario (after the overrides) by the ground tool\n"
        "  --set key.path=value  override a scenario key before validation, e.g.\n"
        "                        --set sim.duration_days=2 --set control.Q[5]=1e8\n"
        "                        --set control.design=lqr (value: JSON, else a string);\n"
        "                        repeatable (at most 64); errors name the file, key, value\n"
        "  --history OUT         binary time history: 64-byte little-endian header (magic\n"
        "                        \"CTFHIST1\", u32 version 2, u32 header size 64, u32 fields 25,\n"
        "                        u32 every, u64 records, f64 period_s, f64 omega, f64 l_m,\n"
        "                        8 reserved) then per recorded step 25 float64: tau, t_s,\n"
        "                        X[12] (truth), thrust_N[3], torque_Nm[2], coulomb_N, q1, q2,\n"
        "                        mode (0 nominal, 1 hold, 2 safe), flags (CTF_FLAG_*), reason\n"
        "                        (ctf_status_t, 0 in nominal)\n"
        "  --nav-history OUT     the navigation filter's output (a scenario with sensors):\n"
        "                        the same header with magic \"CTFNAVH1\", u32 version 1, 214\n"
        "                        fields: tau, xhat[18], scaled P upper triangle (171),\n"
        "                        status[3], nis[3], innov[9], innov_sigma[9] (batch/ctf_batch.h)\n"
        "  --every N             record every N-th control step (default 1)\n"
        "  --metrics-json OUT    one JSON object: final errors, maxima, impulse, counts\n"
        "  --steps K             run K control steps (default: sim.duration_days)\n"
        "  --inject-state K:NAME=VALUE  the flight software is given VALUE (a number, nan or\n"
        "                        inf) for state entry NAME (x y z alpha beta eps xd yd zd alphad\n"
        "                        betad epsd) at step K; the plant's truth is unchanged\n"
        "  --guard-*             divergence guards as `ctf-sim run` (defaults: 10 x the\n"
        "                        thrust/charge limits, Ld in [1, 1000] m, |beta| 1.5 rad,\n"
        "                        100000 km from L2)\n"
        "\n"
        "stdout: one JSON line {steps, steps_requested, wall_s, setup_s, steps_per_s, t_s, tau,\n"
        "X[12] (final state), exit (\"ok\", \"guard\", \"usage\", \"internal\"), exit_status,\n"
        "reason}.\n"
        "Exit status: 0 end reached, 2 bad arguments/scenario/table, 4 divergence guard,\n"
        "5 ground-tool, model or I/O failure.\n",
        f);
}

int main(int argc, char **argv)
{
    static ctf_batch_t b; /* the run's one work struct */
    static ctf_batch_opts_t o;
    static ctf_batch_result_t r;
    char err[CTF_BATCH_ERRLEN];
    if (argc >= 2 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
        usage(stdout);
        return 0;
    }
    if (argc < 2 || strcmp(argv[1], "run") != 0) {
        usage(stderr);
        return CTF_BATCH_EXIT_USAGE;
    }
    for (int i = 2; i < argc; ++i) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        }
    }
    if (ctf_batch_parse(argc - 2, argv + 2, &o, err, sizeof err) != 0) {
        fprintf(stderr, "ctf-batch run: %s\n", err);
        usage(stderr);
        return CTF_BATCH_EXIT_USAGE;
    }
    int rc = ctf_batch_run(&b, &o, &r);
    if (r.exit_status == CTF_BATCH_EXIT_USAGE || r.exit_status == CTF_BATCH_EXIT_INTERNAL) {
        fprintf(stderr, "ctf-batch: %s\n", r.reason);
    }
    if (o.metrics_json != NULL && r.exit_status != CTF_BATCH_EXIT_USAGE) {
        FILE *f = fopen(o.metrics_json, "w");
        if (f == NULL) {
            fprintf(stderr, "ctf-batch: metrics %s: cannot open for writing\n", o.metrics_json);
            rc = CTF_BATCH_EXIT_INTERNAL;
        } else {
            ctf_batch_print_metrics(f, &o, &r);
            if (fclose(f) != 0)
                rc = CTF_BATCH_EXIT_INTERNAL;
        }
    }
    ctf_batch_print_summary(stdout, &r);
    return rc;
}
