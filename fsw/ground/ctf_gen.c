/*
 * ctf_gen.c - scenario -> flight parameter table, its checks, table files and the dump
 * (ctf_ground.h). Host only.
 */
#include "ctf_ground.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <lapacke.h>

#include "ctf_l2.h"
#include "ctf_linalg.h"
#include "ctf_sdc.h"

#define N CTF_NX

/* Eigenvalues of a quasi-triangular S (1x1 and 2x2 blocks), in row order. */
static void schur_eigs(const ctf_mat_t *S, double re[N], double im[N])
{
    int i = 0;
    while (i < N) {
        if (i + 1 < N && fabs(S->m[i + 1][i]) > 0.0) {
            double a = S->m[i][i], b = S->m[i][i + 1], c = S->m[i + 1][i], d = S->m[i + 1][i + 1];
            double p = 0.5 * (a - d), disc = p * p + b * c;
            if (disc < 0.0) {
                re[i] = re[i + 1] = 0.5 * (a + d);
                im[i] = sqrt(-disc);
                im[i + 1] = -im[i];
            } else { /* not standardised: two real eigenvalues */
                re[i] = 0.5 * (a + d) + sqrt(disc);
                re[i + 1] = 0.5 * (a + d) - sqrt(disc);
                im[i] = im[i + 1] = 0.0;
            }
            i += 2;
        } else {
            re[i] = S->m[i][i];
            im[i] = 0.0;
            i += 1;
        }
    }
}

/* Sort eigenvalues by real part, most negative (fastest) first. */
static void sort_eigs(double re[N], double im[N])
{
    int i, j;
    for (i = 1; i < N; ++i) {
        double r = re[i], m = im[i];
        for (j = i - 1; j >= 0 && (re[j] > r || (!(re[j] < r) && im[j] < m)); --j) {
            re[j + 1] = re[j];
            im[j + 1] = im[j];
        }
        re[j + 1] = r;
        im[j + 1] = m;
    }
}

static ctf_gen_status_t fail(char *err, size_t errlen, ctf_gen_status_t st, const char *msg)
{
    if (err != NULL && errlen > 0) {
        snprintf(err, errlen, "%s", msg);
    }
    return st;
}

ctf_gen_status_t ctf_gen_check(const ctf_table_t *t, ctf_gen_report_t *rep, char *err,
                               size_t errlen)
{
    const ctf_thetad_config_t *c;
    ctf_mat_t Q, tmp, M;
    double a[N * N], amax, res;
    lapack_int info;
    int i, j;
    char msg[512];

    if (t == NULL || rep == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    c = &t->ctl;
    (void)ctf_la_zero(&Q);
    for (i = 0; i < N; ++i) {
        Q.m[i][i] = t->Q[i];
    }
    /* 1. Riccati residual */
    res = ctf_care_residual(&c->A0, &c->G0, &Q, &c->T0);
    rep->care.residual = res;
    if (!(res < CTF_GEN_RICCATI_TOL)) {
        snprintf(msg, sizeof msg,
                 "check failed: Riccati residual ||T0 A0 + A0^T T0 - T0 G0 T0 + Q||/||Q|| = "
                 "%.3e, limit %.1e",
                 res, CTF_GEN_RICCATI_TOL);
        return fail(err, errlen, CTF_GEN_ECHECK, msg);
    }
    /* 2. T0 symmetric positive definite (Cholesky) */
    if (ctf_la_asym(&c->T0) > 0.0) {
        snprintf(msg, sizeof msg, "check failed: T0 not symmetric (max |T0 - T0^T| = %.3e)",
                 ctf_la_asym(&c->T0));
        return fail(err, errlen, CTF_GEN_ECHECK, msg);
    }
    for (i = 0; i < N; ++i) {
        for (j = 0; j < N; ++j) {
            a[i * N + j] = c->T0.m[i][j];
        }
    }
    info = LAPACKE_dpotrf(LAPACK_ROW_MAJOR, 'L', N, a, N);
    if (info != 0) {
        snprintf(msg, sizeof msg,
                 "check failed: T0 not positive definite (dpotrf: leading minor %d)", (int)info);
        return fail(err, errlen, CTF_GEN_ECHECK, msg);
    }
    rep->t0_min_eig_bound = HUGE_VAL;
    for (i = 0; i < N; ++i) {
        double d = a[i * N + i] * a[i * N + i];
        if (d < rep->t0_min_eig_bound) {
            rep->t0_min_eig_bound = d;
        }
    }
    rep->t0_norm_fro = ctf_la_norm_fro(&c->T0);
    /* 3. Acl Hurwitz (eigenvalues from its Schur form) */
    schur_eigs(&c->S, rep->eig_re, rep->eig_im);
    sort_eigs(rep->eig_re, rep->eig_im);
    if (!(rep->eig_re[N - 1] < 0.0)) {
        snprintf(msg, sizeof msg,
                 "check failed: Acl not Hurwitz (max real part of its eigenvalues %.6e >= 0)",
                 rep->eig_re[N - 1]);
        return fail(err, errlen, CTF_GEN_ECHECK, msg);
    }
    /* 4. the Schur factors */
    (void)ctf_la_mul(&c->Z, &c->S, &tmp);
    (void)ctf_la_mul_nt(&tmp, &c->Z, &M);
    for (i = 0; i < N; ++i) {
        int jj;
        for (jj = 0; jj < N; ++jj) {
            tmp.m[i][jj] = c->Acl.m[i][jj] * c->D[jj] / c->D[i]; /* D^-1 Acl D */
        }
    }
    (void)ctf_la_axpby(1.0, &M, -1.0, &tmp, &M);
    amax = ctf_la_norm_fro(&tmp);
    rep->schur_residual = ctf_la_norm_fro(&M) / amax;
    (void)ctf_la_mul_tn(&c->Z, &c->Z, &M);
    for (i = 0; i < N; ++i) {
        M.m[i][i] -= 1.0;
    }
    rep->orth_residual = ctf_la_norm_fro(&M);
    /* 5. the flight core's own validation of the encoded table */
    {
        static uint8_t buf[CTF_TABLE_BYTES];
        static ctf_table_t back;
        static ctf_table_work_t work;
        size_t len = 0;
        ctf_status_t st = ctf_table_encode(t, buf, sizeof buf, &len);
        if (st == CTF_OK) {
            st = ctf_table_load(buf, len, &back, &work);
        }
        if (st != CTF_OK) {
            snprintf(msg, sizeof msg,
                     "check failed: the flight core rejects the table: %s (status %d)",
                     ctf_status_str(st), (int)st);
            return fail(err, errlen, CTF_GEN_ECHECK, msg);
        }
        rep->table_bytes = len;
    }
    return CTF_GEN_OK;
}

/* The filter's table block from the scenario's `sensors` and `nav` sections (physical
 * units) in the model's units (docs/model.md §1; docs/navigation.md §3.3, §3.5): lengths
 * (x y z eps) divided by l, rates by l omega, accelerations by l omega^2, angles kept, their
 * rates divided by omega and accelerations by omega^2, times multiplied by omega; the white
 * acceleration density q_nd = q_phys c^2 / omega^3 (c = 1/l for a length, 1 for an angle).
 * Without `sensors` every entry is zero (the filter does not fly). */
ctf_gen_status_t ctf_gen_nav(const ctf_scenario_t *s, ctf_nav_table_t *nav)
{
    const double l = s->l_m, w = s->omega;
    /* per axis i = 0..5 (x y z alpha beta eps): the length factor c_i */
    double c[CTF_NAV_NA];
    int i, g;

    memset(nav, 0, sizeof *nav);
    if (!s->has_sensors) {
        return CTF_GEN_OK;
    }
    for (i = 0; i < CTF_NAV_NA; ++i) {
        c[i] = (i == CTF_IX_ALPHA || i == CTF_IX_BETA) ? 1.0 : 1.0 / l;
    }
    nav->enabled = 1.0;
    nav->od_interval = s->sensors.group[CTF_SCN_SENSOR_OD].interval_s * w;
    for (g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        nav->latency_max[g] = s->sensors.group[g].latency_s * w;
    }
    for (i = 0; i < CTF_NAV_NA; ++i) {
        nav->p0_sigma[i] = s->nav.p0_sigma[i] * c[i];
        nav->p0_sigma[CTF_NU + i] = s->nav.p0_sigma[CTF_NU + i] * c[i] / w;
        nav->p0_sigma[CTF_NAV_IA + i] = s->nav.p0_sigma[CTF_NAV_IA + i] * c[i] / (w * w);
        nav->sigma_a[i] = s->nav.sigma_a[i] * c[i] / (w * w);
        nav->q[i] = s->nav.q[i] * c[i] * c[i] / (w * w * w);
    }
    nav->tau_a = s->nav.tau_a_s * w;
    /* the measured components: OD x y z (m), x' y' z' (m/s), range (m), angles (rad) */
    for (i = 0; i < CTF_MEAS_NZ; ++i) {
        double f = 1.0;
        const double *sig = (i < 6)   ? &s->sensors.group[CTF_SCN_SENSOR_OD].sigma[i]
                            : (i < 7) ? &s->sensors.group[CTF_SCN_SENSOR_RANGE].sigma[0]
                                      : &s->sensors.group[CTF_SCN_SENSOR_ANGLES].sigma[i - 7];
        if (i < 3 || i == 6) {
            f = 1.0 / l;
        } else if (i < 6) {
            f = 1.0 / (l * w);
        }
        nav->r_sigma[i] = *sig * f;
        nav->bias_sigma[i] = s->nav.bias_sigma[i] * f;
    }
    for (g = 0; g < CTF_MEAS_NGROUPS; ++g) {
        nav->gate[g] = s->nav.gate[g];
    }
    nav->reject_hold = (double)s->nav.reject_hold;
    nav->reject_safe = (double)s->nav.reject_safe;
    return CTF_GEN_OK;
}

/* Prints the nav block as one JSON object (the fields nav.* of the table's field list, by
 * name without the prefix; reals in %.17g). */
void ctf_gen_nav_json(FILE *f, const ctf_table_t *t)
{
    const unsigned char *base = (const unsigned char *)t;
    uint32_t i, k;
    int first = 1;
    fputc('{', f);
    for (i = 0; i < ctf_table_field_count(); ++i) {
        const ctf_table_field_t *fd = ctf_table_field(i);
        if (strncmp(fd->name, "nav.", 4) != 0) {
            continue;
        }
        fprintf(f, "%s\"%s\": ", first ? "" : ", ", fd->name + 4);
        first = 0;
        if (fd->count > 1u) {
            fputc('[', f);
        }
        for (k = 0; k < fd->count; ++k) {
            double v;
            memcpy(&v, base + fd->offset + k * sizeof(double), sizeof v);
            fprintf(f, "%s%.17g", k ? ", " : "", v);
        }
        if (fd->count > 1u) {
            fputc(']', f);
        }
    }
    fputs("}\n", f);
}

ctf_gen_status_t ctf_gen_build(const ctf_scenario_t *s, ctf_table_t *t, ctf_gen_report_t *rep,
                               char *err, size_t errlen)
{
    ctf_thetad_config_t *c;
    ctf_mat_t Q, GT;
    double wr[N], wi[N];
    ctf_status_t st;
    ctf_gen_status_t gs;
    int i;
    char msg[512];

    if (s == NULL || t == NULL || rep == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    memset(t, 0, sizeof *t);
    memset(rep, 0, sizeof *rep);
    c = &t->ctl;

    if (s->control.design == CTF_DESIGN_SDRE) {
        snprintf(msg, sizeof msg,
                 "scenario %s: key control.design: value \"sdre\": expected \"theta_d\" or "
                 "\"lqr\" (the SDRE baseline is host-only; no flight table)",
                 s->path);
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    t->version = CTF_TABLE_VERSION;
    c->sdc = (s->control.sdc == CTF_SDC_TARGET) ? CTF_FSW_SDC_TARGET : CTF_FSW_SDC_MOON;
    t->feedforward = s->control.feedforward ? 1u : 0u;
    c->design = (s->control.design == CTF_DESIGN_LQR) ? CTF_FSW_DESIGN_LQR : CTF_FSW_DESIGN_THETA_D;
    c->model.nu = s->nu;
    c->model.l = s->l_m;
    t->omega = s->omega;
    t->m1 = s->m1;
    t->m2 = s->m2;
    t->m = s->m1 + s->m2;
    c->model.b = s->m1 * s->m2 / (t->m * t->m);
    t->charge.kc = s->kc;
    t->charge.debye_m = s->control.debye_m;
    t->period_s = s->control.period_s;
    for (i = 0; i < 2; ++i) {
        c->k[i] = s->control.k[i];
        c->c[i] = s->control.c[i];
    }
    t->thrust_N = s->limits.thrust_N;
    t->torque_Nm = s->limits.torque_Nm;
    (void)ctf_gen_nav(s, &t->nav);
    t->charge_C = s->limits.charge_C;
    if (ctf_l2_x(s->nu, &t->x_l2) != CTF_SCN_OK) {
        snprintf(msg, sizeof msg, "scenario %s: key nu: value %.17g: no L2 found", s->path, s->nu);
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }

    /* target (Eq. 64): C at L2, tether along X, Ld = target.Ld_m, at rest */
    for (i = 0; i < N; ++i) {
        c->Xr[i] = 0.0;
    }
    c->Xr[CTF_IX_X] = t->x_l2;
    c->Xr[CTF_IX_EPS] = s->target.Ld_m / s->l_m;
    /* initial state: L2 + offset, angles, length, non-dimensional rates as given */
    t->X0[CTF_IX_X] = t->x_l2 + s->initial.dpos_km[0] * 1e3 / s->l_m;
    t->X0[CTF_IX_Y] = s->initial.dpos_km[1] * 1e3 / s->l_m;
    t->X0[CTF_IX_Z] = s->initial.dpos_km[2] * 1e3 / s->l_m;
    t->X0[CTF_IX_ALPHA] = s->initial.alpha;
    t->X0[CTF_IX_BETA] = s->initial.beta;
    t->X0[CTF_IX_EPS] = s->initial.Ld_m / s->l_m;
    for (i = 0; i < CTF_NU; ++i) {
        t->X0[CTF_NU + i] = s->initial.rates[i];
    }
    /* weights: R^-1 = diag(1/R_u, 1/rho^2 x 12) (docs/model.md §8: rho^2 I12) */
    for (i = 0; i < CTF_NU; ++i) {
        c->Rinv[i] = 1.0 / s->control.R_u[i];
    }
    for (i = CTF_NU; i < CTF_NM; ++i) {
        c->Rinv[i] = 1.0 / (s->control.rho * s->control.rho);
    }
    for (i = 0; i < N; ++i) {
        t->Q[i] = s->control.Q[i];
    }

    /* design model at X0, with the flight core's own F and Bm */
    st = ctf_sdc_design(&c->model, c->sdc, t->X0, c->Xr, &c->A0);
    if (st == CTF_OK) {
        st = ctf_sdc_Bm(&c->model, t->X0, &c->Bm0);
    }
    if (st != CTF_OK) {
        snprintf(msg, sizeof msg,
                 "scenario %s: key initial: the initial state is outside the design model's "
                 "domain: %s",
                 s->path, ctf_status_str(st));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    st = ctf_sdc_feedforward(&c->model, c->Xr, t->Uff);
    if (st != CTF_OK) {
        snprintf(msg, sizeof msg, "scenario %s: key target: feed-forward at the target: %s",
                 s->path, ctf_status_str(st));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    (void)ctf_la_wdwt(&c->Bm0, c->Rinv, &c->Bm0, &c->G0);
    (void)ctf_la_symmetrize(&c->G0);

    /* T0 */
    (void)ctf_la_zero(&Q);
    for (i = 0; i < N; ++i) {
        Q.m[i][i] = t->Q[i];
    }
    gs = ctf_care_solve(&c->A0, &c->G0, &Q, &c->T0, &rep->care, err, errlen);
    if (gs != CTF_GEN_OK) {
        return gs;
    }
    t->riccati_residual = rep->care.residual;

    /* Acl and the real Schur form of D^-1 Acl D (ctf_thetad_scaling: the online Lyapunov
     * equations are solved in the scaled state) */
    (void)ctf_la_mul(&c->G0, &c->T0, &GT);
    (void)ctf_la_axpby(1.0, &c->A0, -1.0, &GT, &c->Acl);
    (void)ctf_thetad_scaling(t->Q, c->D);
    for (i = 0; i < N; ++i) {
        int j;
        for (j = 0; j < N; ++j) {
            GT.m[i][j] = c->Acl.m[i][j] * c->D[j] / c->D[i];
        }
    }
    if (ctf_gen_schur(&GT, &c->Z, &c->S, wr, wi) != CTF_GEN_OK) {
        return fail(err, errlen, CTF_GEN_ECHECK, "check failed: dgees of Acl failed");
    }
    t->acl_max_real = wr[0];
    for (i = 1; i < N; ++i) {
        if (wr[i] > t->acl_max_real) {
            t->acl_max_real = wr[i];
        }
    }
    return ctf_gen_check(t, rep, err, errlen);
}

ctf_gen_status_t ctf_gen_write(const char *path, const ctf_table_t *t, char *err, size_t errlen)
{
    static uint8_t buf[CTF_TABLE_BYTES];
    size_t len = 0;
    FILE *f;
    ctf_status_t st;
    char msg[512];
    if (path == NULL || t == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    st = ctf_table_encode(t, buf, sizeof buf, &len);
    if (st != CTF_OK) {
        snprintf(msg, sizeof msg, "table %s: encode: %s", path, ctf_status_str(st));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    f = fopen(path, "wb");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "table %s: cannot open for writing: %s", path, strerror(errno));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    if (fwrite(buf, 1, len, f) != len) {
        snprintf(msg, sizeof msg, "table %s: write failed: %s", path, strerror(errno));
        (void)fclose(f);
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    if (fclose(f) != 0) {
        snprintf(msg, sizeof msg, "table %s: close failed: %s", path, strerror(errno));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    return CTF_GEN_OK;
}

ctf_gen_status_t ctf_gen_read(const char *path, ctf_table_t *t, char *err, size_t errlen)
{
    static uint8_t buf[CTF_TABLE_BYTES + 1];
    static ctf_table_work_t work;
    size_t len;
    FILE *f;
    ctf_status_t st;
    char msg[512];
    if (path == NULL || t == NULL || err == NULL) {
        return CTF_GEN_EINPUT;
    }
    f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "table %s: cannot open: %s", path, strerror(errno));
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    len = fread(buf, 1, sizeof buf, f);
    if (ferror(f)) {
        snprintf(msg, sizeof msg, "table %s: read failed", path);
        (void)fclose(f);
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    (void)fclose(f);
    st = ctf_table_load(buf, len, t, &work);
    if (st != CTF_OK) {
        snprintf(msg, sizeof msg, "table %s: %s (status %d)", path, ctf_status_str(st), (int)st);
        return fail(err, errlen, CTF_GEN_EINPUT, msg);
    }
    return CTF_GEN_OK;
}

/* ---- dump ----------------------------------------------------------------------------- */

static void print_vec(FILE *f, const char *name, const double *v, int n)
{
    int i;
    fprintf(f, "%-18s", name);
    for (i = 0; i < n; ++i) {
        fprintf(f, " % .17g", v[i]);
    }
    fputc('\n', f);
}

static void print_row(FILE *f, const double *row, int cols)
{
    int j;
    fprintf(f, "  ");
    for (j = 0; j < cols; ++j) {
        fprintf(f, " % .17g", row[j]);
    }
    fputc('\n', f);
}

static void print_mat_sq(FILE *f, const char *name, const ctf_mat_t *A)
{
    int i;
    fprintf(f, "%s (%d x %d, row-major):\n", name, CTF_NX, CTF_NX);
    for (i = 0; i < CTF_NX; ++i) {
        print_row(f, A->m[i], CTF_NX);
    }
}

static void print_mat_w(FILE *f, const char *name, const ctf_matw_t *A)
{
    int i;
    fprintf(f, "%s (%d x %d, row-major):\n", name, CTF_NX, CTF_NM);
    for (i = 0; i < CTF_NX; ++i) {
        print_row(f, A->m[i], CTF_NM);
    }
}

static const char *design_name(uint32_t d)
{
    return (d == CTF_FSW_DESIGN_THETA_D) ? "theta_d"
           : (d == CTF_FSW_DESIGN_LQR)   ? "lqr"
                                         : "unknown";
}

void ctf_gen_dump(FILE *f, const ctf_table_t *t, int full)
{
    const ctf_thetad_config_t *c = &t->ctl;
    ctf_gen_report_t rep;
    char err[512] = "";
    ctf_gen_status_t gs;
    ctf_mat_t Q;
    double off = CTF_TABLE_HEADER_BYTES;
    uint32_t i;
    int k;

    fprintf(f, "# ctf parameter table, format version %u, %u bytes, %u reals\n",
            (unsigned)t->version, (unsigned)CTF_TABLE_BYTES, (unsigned)CTF_TABLE_NREAL);
    fprintf(f, "design            %s\n", design_name(c->design));
    fprintf(f, "sdc               %s\n", (c->sdc == CTF_FSW_SDC_MOON) ? "moon" : "target");
    fprintf(f, "feedforward       %u\n", (unsigned)t->feedforward);
    fprintf(f, "nu                %.17g\n", c->model.nu);
    fprintf(f, "l_m               %.17g\n", c->model.l);
    fprintf(f, "omega             %.17g rad/s\n", t->omega);
    fprintf(f, "m1 m2 m           %.17g %.17g %.17g kg\n", t->m1, t->m2, t->m);
    fprintf(f, "b                 %.17g\n", c->model.b);
    fprintf(f, "kc                %.17g N m^2/C^2\n", t->charge.kc);
    fprintf(f, "debye (assumed)   %.17g m\n", t->charge.debye_m);
    fprintf(f, "period            %.17g s\n", t->period_s);
    fprintf(f, "k c               %.17g %.17g  %.17g %.17g\n", c->k[0], c->k[1], c->c[0], c->c[1]);
    fprintf(f, "limits            thrust %.17g N, torque %.17g N m, charge %.17g C\n", t->thrust_N,
            t->torque_Nm, t->charge_C);
    fprintf(f, "x_L2              %.17g (%.6f km from the Moon)\n", t->x_l2,
            t->x_l2 * c->model.l / 1e3);
    print_vec(f, "Xr", c->Xr, CTF_NX);
    print_vec(f, "X0", t->X0, CTF_NX);
    print_vec(f, "Q", t->Q, CTF_NX);
    print_vec(f, "Rinv", c->Rinv, CTF_NM);
    print_vec(f, "Uff", t->Uff, CTF_NU);
    fprintf(f, "stored residual   %.6e (Riccati, relative), max Re eig(Acl) %.9g\n",
            t->riccati_residual, t->acl_max_real);

    gs = ctf_gen_check(t, &rep, err, sizeof err);
    fprintf(f, "check             %s\n", (gs == CTF_GEN_OK) ? "ok" : err);
    (void)ctf_la_zero(&Q);
    for (k = 0; k < CTF_NX; ++k) {
        Q.m[k][k] = t->Q[k];
    }
    fprintf(f, "Riccati residual  %.6e (recomputed)\n",
            ctf_care_residual(&c->A0, &c->G0, &Q, &c->T0));
    fprintf(f, "||T0||_F          %.9e   max|T0| %.9e   min Cholesky pivot^2 %.9e\n",
            ctf_la_norm_fro(&c->T0), ctf_la_maxabs(&c->T0), rep.t0_min_eig_bound);
    fprintf(f, "||Z S Z^T - D^-1 Acl D||/||D^-1 Acl D|| %.3e   ||Z^T Z - I|| %.3e\n",
            rep.schur_residual, rep.orth_residual);
    fprintf(f, "eig(Acl), fastest first (non-dimensional; time constant = 1/(|Re| omega)):\n");
    for (k = 0; k < CTF_NX; ++k) {
        fprintf(f, "  %2d  % .9e %+.9e i   tc %.6g s\n", k, rep.eig_re[k], rep.eig_im[k],
                1.0 / (fabs(rep.eig_re[k]) * t->omega));
    }
    fprintf(f, "layout (byte offset, reals, field):\n");
    fprintf(f, "  %6d  header (magic, version, size, nx, nu, nv, nreal, design, sdc, ff, 0)\n", 0);
    for (i = 0; i < ctf_table_field_count(); ++i) {
        const ctf_table_field_t *fd = ctf_table_field(i);
        fprintf(f, "  %6.0f  %4u  %s\n", off, (unsigned)fd->count, fd->name);
        off += 8.0 * fd->count;
    }
    fprintf(f, "  %6.0f     -  CRC-32\n", off);
    if (full) {
        print_mat_sq(f, "A0", &c->A0);
        print_mat_w(f, "Bm0", &c->Bm0);
        print_mat_sq(f, "G0", &c->G0);
        print_mat_sq(f, "T0", &c->T0);
        print_mat_sq(f, "Acl", &c->Acl);
        print_mat_sq(f, "Z", &c->Z);
        print_mat_sq(f, "S", &c->S);
    }
}
