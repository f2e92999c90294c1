/*
 * ctf_gen_main.c - ctf-gen, the ground tool: scenario -> flight parameter table.
 *
 *   ctf-gen --scenario FILE --out TABLE [--quiet]
 *   ctf-gen --dump TABLE [--full]
 *   ctf-gen --scenario FILE --nav-json     the table's navigation block as JSON (stdout)
 *
 * Exit status: 0 ok; 2 usage, scenario, table file or I/O error; 3 a numerical check of
 * the result failed (the message says which and by how much).
 */
#include <stdio.h>
#include <string.h>

#include "ctf_ground.h"
#include "ctf_scenario.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: ctf-gen --scenario FILE --out TABLE [--quiet]\n"
               "       ctf-gen --dump TABLE [--full]\n"
               "       ctf-gen --scenario FILE --nav-json\n");
}

static int cmd_build(const char *scn_path, const char *out_path, int quiet, int nav_json)
{
    static ctf_scenario_t scn;
    static ctf_table_t table;
    static ctf_gen_report_t rep;
    char err[CTF_SCN_ERRLEN + 256];
    ctf_scn_status_t ss;
    ctf_gen_status_t gs;

    ss = ctf_scenario_load(scn_path, &scn, err, sizeof err);
    if (ss != CTF_SCN_OK) {
        fprintf(stderr, "ctf-gen: %s\n", err);
        return CTF_GEN_EINPUT;
    }
    gs = ctf_gen_build(&scn, &table, &rep, err, sizeof err);
    if (gs != CTF_GEN_OK) {
        if (gs == CTF_GEN_EINPUT) { /* the message names the scenario and the key */
            fprintf(stderr, "ctf-gen: %s\n", err);
        } else {
            fprintf(stderr, "ctf-gen: %s: %s\n", scn_path, err);
        }
        return (int)gs;
    }
    if (nav_json) {
        ctf_gen_nav_json(stdout, &table);
        return 0;
    }
    gs = ctf_gen_write(out_path, &table, err, sizeof err);
    if (gs != CTF_GEN_OK) {
        fprintf(stderr, "ctf-gen: %s\n", err);
        return (int)gs;
    }
    if (!quiet) {
        printf("ctf-gen: %s -> %s (%zu bytes, design %s)\n", scn_path, out_path, rep.table_bytes,
               (table.ctl.design == CTF_FSW_DESIGN_LQR) ? "lqr" : "theta_d");
        printf("  Riccati residual %.3e (Schur %.3e, %d Newton step(s), %s, rcond(U11) "
               "%.3e)\n",
               rep.care.residual, rep.care.residual_schur, rep.care.newton_steps,
               rep.care.scaled ? "scaled by diag(Q)^-1/2" : "unscaled", rep.care.cond_u11);
        printf("  ||T0||_F %.6e, Schur residual %.3e, ||Z^T Z - I|| %.3e\n", rep.t0_norm_fro,
               rep.schur_residual, rep.orth_residual);
        printf("  eig(Acl): fastest % .6e %+.6e i, slowest % .6e %+.6e i\n", rep.eig_re[0],
               rep.eig_im[0], rep.eig_re[CTF_NX - 1], rep.eig_im[CTF_NX - 1]);
    }
    return 0;
}

static int cmd_dump(const char *path, int full)
{
    static ctf_table_t table;
    char err[512];
    ctf_gen_status_t gs = ctf_gen_read(path, &table, err, sizeof err);
    if (gs != CTF_GEN_OK) {
        fprintf(stderr, "ctf-gen: %s\n", err);
        return (int)gs;
    }
    ctf_gen_dump(stdout, &table, full);
    return 0;
}

int main(int argc, char **argv)
{
    const char *scn = NULL, *out = NULL, *dump = NULL;
    int full = 0, quiet = 0, nav_json = 0, i;

    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--scenario") == 0 && i + 1 < argc) {
            scn = argv[++i];
        } else if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            out = argv[++i];
        } else if (strcmp(argv[i], "--dump") == 0 && i + 1 < argc) {
            dump = argv[++i];
        } else if (strcmp(argv[i], "--full") == 0) {
            full = 1;
        } else if (strcmp(argv[i], "--nav-json") == 0) {
            nav_json = 1;
        } else if (strcmp(argv[i], "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "ctf-gen: unknown or incomplete argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (dump != NULL && scn == NULL && out == NULL) {
        return cmd_dump(dump, full);
    }
    if (dump == NULL && scn != NULL && out == NULL && nav_json && !full) {
        return cmd_build(scn, NULL, 1, 1);
    }
    if (dump == NULL && scn != NULL && out != NULL && !full && !nav_json) {
        return cmd_build(scn, out, quiet, 0);
    }
    usage(stderr);
    return 2;
}
