/*
 * ctf_bench.c - `ctf-bench`: controller and plant step timings for `make bench`
 * (bench/bench.py, docs/performance.md). Not part of `make test`.
 *
 *   ctf-bench steps --scenario FILE --history HIST [--n N] [--sdre-n M] [--plant-n K]
 *       Replays the states (tau, X) of a ctf-batch history (a closed-loop path) through
 *       the flight-software step through its one entry point (ctf_app_update: checks,
 *       modes, theta-D, residual check, limits, charges, health), the controller
 *       alone (ctf_thetad_step) and the dense reference controller of the tests
 *       (tests/oracle/ctf_oracle_thetad.c), an SDRE step
 *       (ctf_gen_sdre: the Riccati equation of F(X), Bm(X) solved with LAPACKE, Newton
 *       refinement, then U = -R^-1 Bm(X)^T P e) and a minimal SDRE step (one scaled
 *       Hamiltonian Schur solve, ctf_care_schur_scaled) on M states spread evenly over the
 *       path, the flight step and the minimal SDRE step again in B alternating blocks
 *       (--pair-blocks B, default 50: the paired ratio), and the plant RK4
 *       step (ctf_plant_rk4 with the recorded command) on K states. Each call is timed
 *       alone with CLOCK_MONOTONIC; prints one JSON object with median/p99/max/mean [us].
 *   ctf-bench callgrind --scenario FILE --history HIST --what fsw|thetad|dense|sdre|sdre_min --n N
 *       Runs N calls of one step only (for valgrind --tool=callgrind --toggle-collect).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ctf_app.h"
#include "ctf_batch.h"
#include "ctf_ground.h"
#include "ctf_plant.h"
#include "ctf_run.h"
#include "ctf_scenario.h"
#include "ctf_table.h"
#include "ctf_oracle_thetad.h"

#define NF ((size_t)CTF_BATCH_HIST_FIELDS) /* float64 fields per history record */

static double now_us(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e6 * (double)ts.tv_sec + 1e-3 * (double)ts.tv_nsec;
}

static int cmp_dbl(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void stats(FILE *f, const char *name, double *t, long n, int last)
{
    double sum = 0.0;
    for (long i = 0; i < n; ++i)
        sum += t[i];
    qsort(t, (size_t)n, sizeof *t, cmp_dbl);
    long p99 = (long)ceil(0.99 * (double)n) - 1;
    if (p99 < 0)
        p99 = 0;
    fprintf(f,
            "  \"%s\": {\"n\": %ld, \"median_us\": %.6g, \"p99_us\": %.6g, \"max_us\": %.6g, "
            "\"mean_us\": %.6g}%s\n",
            name, n, n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]), t[p99], t[n - 1],
            sum / (double)n, last ? "" : ",");
}

/* The median of t[0..n-1] (sorts t). */
static double median_of(double *t, long n)
{
    if (n <= 0)
        return 0.0;
    qsort(t, (size_t)n, sizeof *t, cmp_dbl);
    return n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
}

/* Reads the records of a ctf-batch history; returns the count (records in *rec, malloc'd). */
static long read_history(const char *path, double **rec)
{
    FILE *fp = fopen(path, "rb");
    unsigned char h[64];
    if (fp == NULL || fread(h, 1, sizeof h, fp) != sizeof h || memcmp(h, "CTFHIST1", 8) != 0) {
        fprintf(stderr, "ctf-bench: %s: not a ctf-batch history\n", path);
        if (fp)
            (void)fclose(fp);
        return -1;
    }
    unsigned long fields = (unsigned long)h[16] | ((unsigned long)h[17] << 8) |
                           ((unsigned long)h[18] << 16) | ((unsigned long)h[19] << 24);
    if (fields != NF) {
        fprintf(stderr, "ctf-bench: %s: %lu fields per record, expected %zu (history version %u)\n",
                path, fields, NF, (unsigned)CTF_BATCH_HIST_VERSION);
        (void)fclose(fp);
        return -1;
    }
    unsigned long long n = 0;
    for (int i = 7; i >= 0; --i)
        n = (n << 8) | h[24 + i];
    *rec = malloc((size_t)n * NF * sizeof(double));
    if (*rec == NULL || fread(*rec, sizeof(double) * NF, (size_t)n, fp) != (size_t)n) {
        fprintf(stderr, "ctf-bench: %s: short history\n", path);
        (void)fclose(fp);
        return -1;
    }
    (void)fclose(fp); /* little-endian host assumed (x86-64) */
    return (long)n;
}

static ctf_table_t g_table;
static ctf_app_t g_app; /* the flight application, as the nodes fly it */
static ctf_thetad_work_t g_tw;
static ctf_tref_work_t g_dense;
static uint8_t g_buf[CTF_TABLE_BYTES];

static int setup(const char *scn_path, ctf_scenario_t *s, ctf_plant_params_t *p)
{
    static ctf_gen_report_t rep;
    char err[1024];
    size_t len = 0;
    ctf_app_config_t cfg;
    (void)ctf_app_config_default(&cfg);
    if (ctf_scenario_load(scn_path, s, err, sizeof err) != CTF_SCN_OK ||
        ctf_gen_build(s, &g_table, &rep, err, sizeof err) != CTF_GEN_OK) {
        fprintf(stderr, "ctf-bench: %s\n", err);
        return -1;
    }
    if (ctf_table_encode(&g_table, g_buf, sizeof g_buf, &len) != CTF_OK ||
        ctf_app_init(&g_app, &cfg, g_buf, len) != CTF_OK ||
        ctf_run_plant_params(s, p) != CTF_SIM_OK) {
        fprintf(stderr, "ctf-bench: setup failed\n");
        return -1;
    }
    return 0;
}

/* U = -R^-1 Bm^T P e. */
static void sdre_law(const ctf_mat_t *P, const ctf_matw_t *Bm, const double X[CTF_NX],
                     double U[CTF_NU])
{
    double e[CTF_NX], Pe[CTF_NX];
    for (int i = 0; i < CTF_NX; ++i)
        e[i] = X[i] - g_table.ctl.Xr[i];
    (void)ctf_la_matvec(P, e, Pe);
    for (int j = 0; j < CTF_NU; ++j) {
        double s = 0.0;
        for (int i = 0; i < CTF_NX; ++i)
            s += Bm->m[i][j] * Pe[i];
        U[j] = -g_table.ctl.Rinv[j] * s;
    }
}

int sdre_min_step(const double X[CTF_NX], double U[CTF_NU], double *res);

/* The minimal SDRE step: F(X), Bm(X), G(X) = Bm R^-1 Bm^T, ONE scaled Hamiltonian Schur
 * solve (LAPACKE dgees + dgesv), the law. *res: the Riccati residual reached. */
int sdre_min_step(const double X[CTF_NX], double U[CTF_NU], double *res)
{
    static ctf_mat_t F, G, Q, P;
    ctf_matw_t Bm;
    char err[256];
    if (ctf_sdc_design(&g_table.ctl.model, g_table.ctl.sdc, X, g_table.ctl.Xr, &F) != CTF_OK ||
        ctf_sdc_Bm(&g_table.ctl.model, X, &Bm) != CTF_OK ||
        ctf_la_wdwt(&Bm, g_table.ctl.Rinv, &Bm, &G) != CTF_OK)
        return -1;
    (void)ctf_la_zero(&Q);
    for (int i = 0; i < CTF_NX; ++i)
        Q.m[i][i] = g_table.Q[i];
    if (ctf_care_schur_scaled(&F, &G, &Q, &P, err, sizeof err) != CTF_GEN_OK)
        return -1;
    sdre_law(&P, &Bm, X, U);
    if (res != NULL)
        *res = ctf_care_residual(&F, &G, &Q, &P);
    return 0;
}

/* The ground tool's SDRE (ctf_gen_sdre: unscaled and scaled Schur solves, Newton
 * refinement while the residual drops), then the law. */
static int sdre_step(const double X[CTF_NX], double U[CTF_NU], int *newton)
{
    ctf_mat_t P;
    ctf_matw_t Bm;
    ctf_care_info_t info;
    char err[256];
    if (ctf_gen_sdre(&g_table, X, &P, &info, err, sizeof err) != CTF_GEN_OK)
        return -1;
    if (ctf_sdc_Bm(&g_table.ctl.model, X, &Bm) != CTF_OK)
        return -1;
    sdre_law(&P, &Bm, X, U);
    *newton += info.newton_steps;
    return 0;
}

static long arg_long(int argc, char **argv, const char *name, long def)
{
    for (int i = 0; i + 1 < argc; ++i) {
        if (strcmp(argv[i], name) == 0)
            return strtol(argv[i + 1], NULL, 10);
    }
    return def;
}

static const char *arg_str(int argc, char **argv, const char *name)
{
    for (int i = 0; i + 1 < argc; ++i) {
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    }
    return NULL;
}

int main(int argc, char **argv)
{
    static ctf_scenario_t s;
    ctf_plant_params_t p;
    double *rec = NULL;
    const char *scn = arg_str(argc, argv, "--scenario"), *hist = arg_str(argc, argv, "--history");
    if (argc < 2 || scn == NULL || hist == NULL) {
        fprintf(stderr,
                "usage: ctf-bench steps|callgrind --scenario FILE --history HIST [--n N] ...\n");
        return 2;
    }
    if (setup(scn, &s, &p) != 0)
        return 2;
    long nrec = read_history(hist, &rec);
    if (nrec <= 0)
        return 2;
    long n = arg_long(argc, argv, "--n", nrec);
    if (n > nrec)
        n = nrec;
    volatile double sink = 0.0;

    if (strcmp(argv[1], "callgrind") == 0) {
        const char *what = arg_str(argc, argv, "--what");
        int newton = 0;
        for (long k = 0; k < n; ++k) {
            const double *r = rec + (size_t)(k * nrec / n) * NF;
            ctf_app_input_t in;
            ctf_app_output_t out;
            double U[CTF_NU];
            memset(&in, 0, sizeof in); /* a perfect state, not measured */
            in.has_state = 1;
            in.resync = 0;
            in.seq = k;
            in.tau = r[0];
            memcpy(in.X, r + 2, sizeof in.X);
            if (what != NULL && strcmp(what, "sdre") == 0) {
                if (sdre_step(in.X, U, &newton) != 0)
                    return 5;
                sink += U[0];
            } else if (what != NULL && strcmp(what, "sdre_min") == 0) {
                if (sdre_min_step(in.X, U, NULL) != 0)
                    return 5;
                sink += U[0];
            } else if (what != NULL && strcmp(what, "thetad") == 0) {
                (void)ctf_thetad_step(&g_table.ctl, &g_tw, in.tau, in.X, U);
                sink += U[0];
            } else if (what != NULL && strcmp(what, "dense") == 0) {
                (void)ctf_tref_thetad_step(&g_table.ctl, g_table.Q, &g_dense, in.tau, in.X, U);
                sink += U[0];
            } else {
                (void)ctf_app_update(&g_app, &in, &out);
                sink += out.cmd.u[0];
            }
        }
        printf("{\"calls\": %ld}\n", n);
        return 0;
    }

    long nsdre = arg_long(argc, argv, "--sdre-n", 2000),
         nplant = arg_long(argc, argv, "--plant-n", 100000);
    if (nsdre > nrec)
        nsdre = nrec;
    if (nplant > nrec)
        nplant = nrec;
    double *t = malloc((size_t)(n > nplant ? (n > nsdre ? n : nsdre) : nplant) * sizeof *t);
    if (t == NULL)
        return 5;
    long bad = 0;
    printf("{\n  \"states\": %ld,\n", nrec);
    /* the flight-software step, the controller alone, the dense reference: each timed in
     * `reps` passes over the path; reported are the first pass and, per state, the fastest
     * of the passes (what a step costs without preemption by other processes) */
    long reps = arg_long(argc, argv, "--reps", 3);
    double *tmin = malloc((size_t)n * sizeof *tmin);
    if (tmin == NULL || reps < 1)
        return 5;
    static const char *const names[3][2] = { { "fsw_step", "fsw_step_min_of_reps" },
                                             { "thetad_step", "thetad_step_min_of_reps" },
                                             { "dense_thetad_step",
                                               "dense_thetad_step_min_of_reps" } };
    for (int which = 0; which < 3; ++which) {
        for (long pass = 0; pass < reps; ++pass) {
            for (long k = 0; k < n; ++k) {
                const double *r = rec + (size_t)k * NF;
                ctf_app_input_t in;
                ctf_app_output_t out;
                double U[CTF_NU];
                ctf_status_t st;
                memset(&in, 0, sizeof in); /* a perfect state, not measured */
                in.has_state = 1;
                in.resync = k == 0; /* each pass is a new stream of states */
                in.seq = k;
                in.tau = r[0];
                memcpy(in.X, r + 2, sizeof in.X);
                double t0 = now_us();
                if (which == 0) {
                    st = ctf_app_update(&g_app, &in, &out);
                    U[0] = out.cmd.u[0];
                } else if (which == 1) {
                    st = ctf_thetad_step(&g_table.ctl, &g_tw, in.tau, in.X, U);
                } else {
                    st = ctf_tref_thetad_step(&g_table.ctl, g_table.Q, &g_dense, in.tau, in.X, U);
                }
                double dt = now_us() - t0;
                bad += st != CTF_OK;
                sink += U[0];
                if (pass == 0) {
                    t[k] = dt;
                    tmin[k] = dt;
                } else if (dt < tmin[k]) {
                    tmin[k] = dt;
                }
            }
        }
        stats(stdout, names[which][0], t, n, 0);
        stats(stdout, names[which][1], tmin, n, 0);
    }
    free(tmin);
    int newton = 0;
    for (long k = 0; k < nsdre; ++k) { /* SDRE, evenly spread over the path */
        const double *r = rec + (size_t)(k * nrec / nsdre) * NF;
        double U[CTF_NU];
        double t0 = now_us();
        int rc = sdre_step(r + 2, U, &newton);
        t[k] = now_us() - t0;
        bad += rc != 0;
        sink += U[0];
    }
    stats(stdout, "sdre_step", t, nsdre, 0);
    double res_max = 0.0, res_sum = 0.0, Udiff = 0.0;
    for (long k = 0; k < nsdre; ++k) { /* the minimal SDRE on the same states */
        const double *r = rec + (size_t)(k * nrec / nsdre) * NF;
        double U[CTF_NU], U2[CTF_NU], res = 0.0;
        double t0 = now_us();
        int rc = sdre_min_step(r + 2, U, &res);
        t[k] = now_us() - t0;
        bad += rc != 0;
        res_max = res > res_max ? res : res_max;
        res_sum += res;
        if (k % 50 == 0 && sdre_step(r + 2, U2, &newton) == 0) { /* vs the refined one */
            double um = 0.0, du = 0.0;
            for (int j = 0; j < CTF_NU; ++j) {
                um = fabs(U2[j]) > um ? fabs(U2[j]) : um;
                du = fabs(U[j] - U2[j]) > du ? fabs(U[j] - U2[j]) : du;
            }
            if (um > 0.0 && du / um > Udiff)
                Udiff = du / um;
        }
        sink += U[0];
    }
    stats(stdout, "sdre_min_step", t, nsdre, 0);
    /* The paired comparison: the flight step over the whole path and the minimal SDRE step
     * on the same nsdre states as above, in alternating blocks (a block of consecutive
     * flight steps, then a block of SDRE steps, --pair-blocks of each), so that both see the
     * same load of the shared machine; each call timed alone as above (the SDRE step without
     * its residual, as in the callgrind mode). The ratio of the two medians, and the median
     * of the per-block ratios of medians. */
    long nblk = arg_long(argc, argv, "--pair-blocks", 50);
    if (nblk > nsdre)
        nblk = nsdre;
    if (nblk > 0 && nsdre > 0) {
        double *tf = malloc((size_t)n * sizeof *tf), *ts = malloc((size_t)nsdre * sizeof *ts);
        double *bf = malloc((size_t)n * sizeof *bf), *bs = malloc((size_t)nsdre * sizeof *bs);
        double *rb = malloc((size_t)nblk * sizeof *rb);
        if (tf == NULL || ts == NULL || bf == NULL || bs == NULL || rb == NULL)
            return 5;
        for (long b = 0; b < nblk; ++b) {
            long f0 = b * n / nblk, f1 = (b + 1) * n / nblk;
            long s0 = b * nsdre / nblk, s1 = (b + 1) * nsdre / nblk;
            for (long k = f0; k < f1; ++k) {
                const double *r = rec + (size_t)k * NF;
                ctf_app_input_t in;
                ctf_app_output_t out;
                memset(&in, 0, sizeof in);
                in.has_state = 1;
                in.resync = k == 0;
                in.seq = k;
                in.tau = r[0];
                memcpy(in.X, r + 2, sizeof in.X);
                double t0 = now_us();
                ctf_status_t st = ctf_app_update(&g_app, &in, &out);
                tf[k] = now_us() - t0;
                bad += st != CTF_OK;
                sink += out.cmd.u[0];
            }
            for (long k = s0; k < s1; ++k) {
                const double *r = rec + (size_t)(k * nrec / nsdre) * NF;
                double U[CTF_NU];
                double t0 = now_us();
                int rc = sdre_min_step(r + 2, U, NULL);
                ts[k] = now_us() - t0;
                bad += rc != 0;
                sink += U[0];
            }
            memcpy(bf, tf + f0, (size_t)(f1 - f0) * sizeof *bf);
            memcpy(bs, ts + s0, (size_t)(s1 - s0) * sizeof *bs);
            double mf = median_of(bf, f1 - f0), ms = median_of(bs, s1 - s0);
            rb[b] = mf > 0.0 ? ms / mf : 0.0;
        }
        double ratio_blocks = median_of(rb, nblk);
        stats(stdout, "paired_fsw_step", tf, n, 0);
        stats(stdout, "paired_sdre_min_step", ts, nsdre, 0);
        printf("  \"paired_blocks\": %ld,\n  \"paired_sdre_min_over_fsw_median\": %.6g,\n"
               "  \"paired_sdre_min_over_fsw_block_median\": %.6g,\n",
               nblk, median_of(ts, nsdre) / median_of(tf, n), ratio_blocks);
        free(tf);
        free(ts);
        free(bf);
        free(bs);
        free(rb);
    }
    printf("  \"sdre_min_residual_max\": %.3e,\n  \"sdre_min_residual_mean\": %.3e,\n"
           "  \"sdre_min_vs_refined_U_rel_max\": %.3e,\n",
           res_max, nsdre > 0 ? res_sum / (double)nsdre : 0.0, Udiff);
    for (long k = 0; k < nplant; ++k) { /* plant RK4 step with the recorded command */
        const double *r = rec + (size_t)(k * nrec / nplant) * NF;
        ctf_plant_input_t in;
        double X[CTF_SIM_NX];
        memcpy(X, r + 2, sizeof X);
        memcpy(in.thrust_N, r + 14, sizeof in.thrust_N);
        memcpy(in.torque_Nm, r + 17, sizeof in.torque_Nm);
        memcpy(in.q_C, r + 20, sizeof in.q_C);
        double h = s.sim.rk4_step_s * p.omega;
        double t0 = now_us();
        ctf_sim_status_t st = ctf_plant_rk4(&p, r[0], h, &in, X);
        t[k] = now_us() - t0;
        bad += st != CTF_SIM_OK;
        sink += X[0];
    }
    stats(stdout, "plant_rk4", t, nplant, 0);
    printf("  \"sdre_newton_steps_mean\": %.4g,\n  \"failures\": %ld\n}\n",
           nsdre > 0 ? (double)newton / (double)(nsdre + (nsdre + 49) / 50) : 0.0, bad);
    free(t);
    free(rec);
    return bad == 0 ? 0 : 5;
}
