/*
 * ctf_pil_main.c - ctf-pil, the processor-in-the-loop flight node (docs/pil.md):
 *
 *   ctf-pil run --image ELF [--qemu PATH] [--link-timeout-s S] [--boot-timeout-s S]
 *               [--icount-shift N] --table TABLE [the options of `ctf-fsw run`]
 *
 * The LCM node of `ctf-fsw run` (fsw/app/ctf_fsw_node.c: the same channels, messages,
 * lockstep and paced modes, re-sends, HOLD and SAFE), with every update run by the flight
 * target image in QEMU (fsw/pil/ctf_pil_target.h). A target that hangs (no answer within
 * --link-timeout-s) or dies ends the node with exit status 6 and a message; the emulator is
 * stopped by its pid on every exit.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_fsw_node.h"
#include "ctf_pil_target.h"

#define MAX_ARGS 64

static ctf_pil_target_t g_target;

static void usage(void)
{
    fprintf(stderr, "usage: ctf-pil run --image ELF [--qemu PATH] [--link-timeout-s S]\n"
                    "                   [--boot-timeout-s S] [--icount-shift N] --table TABLE\n"
                    "                   [the options of ctf-fsw run]\n");
}

static int number(const char *opt, const char *val, double lo, double hi, double *out)
{
    char *end = NULL;
    double v = strtod(val, &end);
    if (end == val || *end != '\0' || !isfinite(v) || v < lo || v > hi) {
        fprintf(stderr, "ctf-pil: %s: value '%s': expected a number in [%g, %g]\n", opt, val, lo,
                hi);
        return -1;
    }
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    char *rest[MAX_ARGS];
    int nrest = 0;
    double v = 0.0;
    if (argc < 2 || strcmp(argv[1], "run") != 0 || argc - 2 > MAX_ARGS) {
        usage();
        return CTF_FSW_EXIT_USAGE;
    }
    g_target.qemu = "qemu-system-arm";
    g_target.icount_shift = CTF_PIL_ICOUNT_SHIFT_DEFAULT;
    g_target.link_timeout_s = CTF_PIL_LINK_TIMEOUT_S_DEFAULT;
    g_target.boot_timeout_s = CTF_PIL_BOOT_TIMEOUT_S_DEFAULT;
    for (int i = 2; i < argc; ++i) {
        const char *a = argv[i];
        if (a == NULL)
            break;
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        int ours = strcmp(a, "--image") == 0 || strcmp(a, "--qemu") == 0 ||
                   strcmp(a, "--link-timeout-s") == 0 || strcmp(a, "--boot-timeout-s") == 0 ||
                   strcmp(a, "--icount-shift") == 0;
        if (!ours) {
            if (strcmp(a, "--table") == 0 && val != NULL)
                g_target.table = val; /* also the node's: it checks the file on the host */
            rest[nrest++] = argv[i];
            continue;
        }
        if (val == NULL) {
            fprintf(stderr, "ctf-pil: option '%s' needs a value\n", a);
            return CTF_FSW_EXIT_USAGE;
        }
        ++i;
        if (strcmp(a, "--image") == 0) {
            g_target.image = val;
        } else if (strcmp(a, "--qemu") == 0) {
            g_target.qemu = val;
        } else if (strcmp(a, "--link-timeout-s") == 0) {
            if (number(a, val, 1e-3, 3600.0, &g_target.link_timeout_s) != 0)
                return CTF_FSW_EXIT_USAGE;
        } else if (strcmp(a, "--boot-timeout-s") == 0) {
            if (number(a, val, 1e-3, 3600.0, &g_target.boot_timeout_s) != 0)
                return CTF_FSW_EXIT_USAGE;
        } else {
            /* the SysTick span (2^24 ticks) must hold a step: shift <= 8 keeps it above
             * 2.6 million instructions (docs/pil.md §4) */
            if (number(a, val, 0.0, 8.0, &v) != 0 || floor(v) < v)
                return CTF_FSW_EXIT_USAGE;
            g_target.icount_shift = (int)v;
        }
    }
    if (g_target.image == NULL || g_target.table == NULL) {
        fprintf(stderr, "ctf-pil: --image ELF and --table TABLE are required\n");
        usage();
        return CTF_FSW_EXIT_USAGE;
    }
    const ctf_fsw_stepper_t stepper = { ctf_pil_start, ctf_pil_step, ctf_pil_stop, &g_target };
    return ctf_fsw_node_run(nrest, rest, &stepper);
}
