/*
 * ctf_scenario.c - scenario parser and validator (see ctf_scenario.h).
 *
 * The schema is one table (kSchema below): each key with its JSON type, where it goes in
 * ctf_scenario_t, the array length, and its allowed range. The walker rejects missing,
 * unknown and duplicate keys, wrong types and lengths, non-finite and out-of-range values,
 * and reports the first problem as one line naming the file, the key path and the value.
 */
#include "ctf_scenario.h"
#include "ctf_nav_defaults.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SCN_MAX_BYTES (1L << 20) /* a scenario is small; refuse anything larger */

typedef enum { K_NUM, K_BOOL, K_OBJ, K_ENUM, K_INT } kind_t;

/* Range of a number: lo/hi with open/closed ends; -HUGE_VAL/HUGE_VAL for no bound. */
typedef struct {
    double lo, hi;
    int lo_open, hi_open;
    const char *expect; /* the words used in messages */
} range_t;

typedef struct field {
    const char *name;
    kind_t kind;
    size_t off;    /* offset into ctf_scenario_t (K_NUM: double, K_INT: int64_t, else int) */
    int count;     /* 0: scalar, n > 0: array of exactly n numbers */
    range_t range; /* K_NUM only */
    const struct field *children; /* K_OBJ only, terminated by name == NULL */
    const char *const *enums;     /* K_ENUM only, terminated by NULL; stored as index */
    int optional;                 /* may be absent (keeps the default set by the loader) */
} field_t;

#define OFF(member) offsetof(ctf_scenario_t, member)
#define RANGE(lo, hi, lo_open, hi_open, txt)                                                       \
    {                                                                                              \
        lo, hi, lo_open, hi_open, txt                                                              \
    }
#define R_POS RANGE(0.0, HUGE_VAL, 1, 0, "a finite number > 0")
#define R_NONNEG RANGE(0.0, HUGE_VAL, 0, 0, "a finite number >= 0")
#define R_ANY RANGE(-HUGE_VAL, HUGE_VAL, 0, 0, "a finite number")
#define R_NONE RANGE(-HUGE_VAL, HUGE_VAL, 0, 0, NULL)
#define NUM(n, m, r)                                                                               \
    {                                                                                              \
        n, K_NUM, OFF(m), 0, r, NULL, NULL, 0                                                      \
    }
#define ARR(n, m, c, r)                                                                            \
    {                                                                                              \
        n, K_NUM, OFF(m), c, r, NULL, NULL, 0                                                      \
    }
#define BOOL(n, m)                                                                                 \
    {                                                                                              \
        n, K_BOOL, OFF(m), 0, R_NONE, NULL, NULL, 0                                                \
    }
#define OBJ(n, ch)                                                                                 \
    {                                                                                              \
        n, K_OBJ, 0, 0, R_NONE, ch, NULL, 0                                                        \
    }
#define ENUM(n, m, e)                                                                              \
    {                                                                                              \
        n, K_ENUM, OFF(m), 0, R_NONE, NULL, e, 1                                                   \
    }
#define OPT_ARR(n, m, c, r)                                                                        \
    {                                                                                              \
        n, K_NUM, OFF(m), c, r, NULL, NULL, 1                                                      \
    }
#define OPT_NUM(n, m, r)                                                                           \
    {                                                                                              \
        n, K_NUM, OFF(m), 0, r, NULL, NULL, 1                                                      \
    }
#define OPT_BOOL(n, m)                                                                             \
    {                                                                                              \
        n, K_BOOL, OFF(m), 0, R_NONE, NULL, NULL, 1                                                \
    }
#define OPT_INT(n, m, r)                                                                           \
    {                                                                                              \
        n, K_INT, OFF(m), 0, r, NULL, NULL, 1                                                      \
    }
#define OPT_OBJ(n, ch)                                                                             \
    {                                                                                              \
        n, K_OBJ, 0, 0, R_NONE, ch, NULL, 1                                                        \
    }
#define END                                                                                        \
    {                                                                                              \
        NULL, K_NUM, 0, 0, R_NONE, NULL, NULL, 0                                                   \
    }

static const char *const kDesigns[] = { "theta_d", "lqr", "sdre", NULL };
static const char *const kSdcs[] = { "moon", "target", NULL };

static const field_t kSrp[] = {
    BOOL("enabled", srp.enabled),
    NUM("A1", srp.A1, R_NONNEG),
    NUM("A2", srp.A2, R_NONNEG),
    NUM("cone_deg", srp.cone_deg, RANGE(-90.0, 90.0, 0, 0, "a number in [-90, 90]")),
    NUM("clock_deg", srp.clock_deg, RANGE(-360.0, 360.0, 0, 0, "a number in [-360, 360]")),
    END
};

static const field_t kInitial[] = {
    ARR("dpos_km", initial.dpos_km, 3, RANGE(-1e5, 1e5, 0, 0, "a number in [-1e5, 1e5] km")),
    NUM("alpha", initial.alpha,
        RANGE(-1.5707963, 1.5707963, 1, 1, "an angle in (-pi/2, pi/2) rad")),
    NUM("beta", initial.beta, RANGE(-1.5707963, 1.5707963, 1, 1, "an angle in (-pi/2, pi/2) rad")),
    NUM("Ld_m", initial.Ld_m, R_POS),
    ARR("rates", initial.rates, CTF_SCN_NU, R_ANY),
    OPT_ARR("vel_mps", initial.vel_mps, 3, RANGE(-1e3, 1e3, 0, 0, "a number in [-1e3, 1e3] m/s")),
    END
};

static const field_t kTarget[] = { NUM("Ld_m", target.Ld_m, R_POS), END };

static const field_t kControl[] = { ARR("Q", control.Q, CTF_SCN_NX, R_NONNEG),
                                    ARR("R_u", control.R_u, CTF_SCN_NU, R_POS),
                                    NUM("rho", control.rho, R_POS),
                                    ARR("k", control.k, 2, R_ANY),
                                    ARR("c", control.c, 2, R_NONNEG),
                                    NUM("period_s", control.period_s, R_POS),
                                    NUM("debye_m", control.debye_m, R_POS),
                                    BOOL("feedforward", control.feedforward),
                                    ENUM("design", control.design, kDesigns),
                                    ENUM("sdc", control.sdc, kSdcs),
                                    END };

static const field_t kLimits[] = { NUM("thrust_N", limits.thrust_N, R_POS),
                                   NUM("torque_Nm", limits.torque_Nm, R_POS),
                                   NUM("charge_C", limits.charge_C, R_POS), END };

static const field_t kSim[] = { NUM("rk4_step_s", sim.rk4_step_s, R_POS),
                                NUM("duration_days", sim.duration_days,
                                    RANGE(0.0, 1000.0, 1, 0, "a number in (0, 1000] days")),
                                END };

/* docs/model.md §11: scales in [0, 2] (mass in (0, 10]), misalignment components within
 * 1 rad (a small rotation; larger is not a misalignment). */
#define R_SCALE RANGE(0.0, 2.0, 0, 0, "a number in [0, 2]")
static const field_t kPlantErrors[] = {
    OPT_ARR("mass_scale", plant_errors.mass_scale, 2,
            RANGE(0.0, 10.0, 1, 0, "a number in (0, 10]")),
    OPT_ARR("thrust_scale", plant_errors.thrust_scale, 3, R_SCALE),
    OPT_ARR("thrust_rot_rad", plant_errors.thrust_rot_rad, 3,
            RANGE(-1.0, 1.0, 0, 0, "a number in [-1, 1] rad")),
    OPT_ARR("torque_scale", plant_errors.torque_scale, 2, R_SCALE),
    OPT_NUM("coulomb_scale", plant_errors.coulomb_scale, R_SCALE),
    END
};

/* docs/navigation.md §2: one table per group (the arrays have the group's size). */
#define R_PROB RANGE(0.0, 1.0, 0, 1, "a probability in [0, 1)")
static const field_t kSensorOd[] = {
    OPT_BOOL("enabled", sensors.group[CTF_SCN_SENSOR_OD].enabled),
    OPT_ARR("sigma", sensors.group[CTF_SCN_SENSOR_OD].sigma, 6, R_POS),
    OPT_ARR("bias", sensors.group[CTF_SCN_SENSOR_OD].bias, 6, R_ANY),
    OPT_NUM("interval_s", sensors.group[CTF_SCN_SENSOR_OD].interval_s, R_POS),
    OPT_NUM("latency_s", sensors.group[CTF_SCN_SENSOR_OD].latency_s, R_NONNEG),
    OPT_NUM("dropout", sensors.group[CTF_SCN_SENSOR_OD].dropout, R_PROB),
    END
};
static const field_t kSensorRange[] = {
    OPT_BOOL("enabled", sensors.group[CTF_SCN_SENSOR_RANGE].enabled),
    OPT_ARR("sigma", sensors.group[CTF_SCN_SENSOR_RANGE].sigma, 1, R_POS),
    OPT_ARR("bias", sensors.group[CTF_SCN_SENSOR_RANGE].bias, 1, R_ANY),
    OPT_NUM("interval_s", sensors.group[CTF_SCN_SENSOR_RANGE].interval_s, R_POS),
    OPT_NUM("latency_s", sensors.group[CTF_SCN_SENSOR_RANGE].latency_s, R_NONNEG),
    OPT_NUM("dropout", sensors.group[CTF_SCN_SENSOR_RANGE].dropout, R_PROB),
    END
};
static const field_t kSensorAngles[] = {
    OPT_BOOL("enabled", sensors.group[CTF_SCN_SENSOR_ANGLES].enabled),
    OPT_ARR("sigma", sensors.group[CTF_SCN_SENSOR_ANGLES].sigma, 2, R_POS),
    OPT_ARR("bias", sensors.group[CTF_SCN_SENSOR_ANGLES].bias, 2, R_ANY),
    OPT_NUM("interval_s", sensors.group[CTF_SCN_SENSOR_ANGLES].interval_s, R_POS),
    OPT_NUM("latency_s", sensors.group[CTF_SCN_SENSOR_ANGLES].latency_s, R_NONNEG),
    OPT_NUM("dropout", sensors.group[CTF_SCN_SENSOR_ANGLES].dropout, R_PROB),
    END
};
static const field_t kSensors[] = {
    OPT_INT("seed", sensors.seed, RANGE(0.0, CTF_SCN_SEED_MAX, 0, 1, "an integer in [0, 2^53)")),
    OPT_OBJ("od", kSensorOd), OPT_OBJ("range", kSensorRange), OPT_OBJ("angles", kSensorAngles), END
};

/* docs/navigation.md §3.5 */
#define R_REJECT RANGE(1.0, (double)CTF_NAVDEF_REJECT_MAX, 0, 0, "an integer in [1, 1000000]")
static const field_t kNav[] = { OPT_ARR("p0_sigma", nav.p0_sigma, CTF_SCN_NAV_NXI, R_POS),
                                OPT_NUM("tau_a_s", nav.tau_a_s, R_POS),
                                OPT_ARR("sigma_a", nav.sigma_a, CTF_SCN_NAV_NA, R_NONNEG),
                                OPT_ARR("q", nav.q, CTF_SCN_NAV_NA, R_NONNEG),
                                OPT_ARR("bias_sigma", nav.bias_sigma, CTF_SCN_NAV_NZ, R_NONNEG),
                                OPT_ARR("gate", nav.gate, CTF_SCN_SENSOR_GROUPS, R_POS),
                                OPT_INT("reject_hold", nav.reject_hold, R_REJECT),
                                OPT_INT("reject_safe", nav.reject_safe, R_REJECT),
                                END };

static const field_t kSchema[] = { NUM("nu", nu, RANGE(0.0, 0.5, 1, 1, "a number in (0, 0.5)")),
                                   NUM("l_m", l_m, R_POS),
                                   NUM("omega", omega, R_POS),
                                   NUM("omega_B", omega_B, R_NONNEG),
                                   NUM("m1", m1, R_POS),
                                   NUM("m2", m2, R_POS),
                                   NUM("kc", kc, R_POS),
                                   NUM("Cr", Cr, RANGE(0.0, 2.0, 0, 0, "a number in [0, 2]")),
                                   NUM("solar_flux", solar_flux, R_POS),
                                   NUM("c_light", c_light, R_POS),
                                   OBJ("srp", kSrp),
                                   NUM("debye_m", debye_m, R_POS),
                                   OBJ("initial", kInitial),
                                   OBJ("target", kTarget),
                                   OBJ("control", kControl),
                                   OBJ("limits", kLimits),
                                   OBJ("sim", kSim),
                                   OPT_OBJ("plant_errors", kPlantErrors),
                                   OPT_OBJ("sensors", kSensors),
                                   OPT_OBJ("nav", kNav),
                                   END };

/* ---------------------------------------------------------------------------------------- */

typedef struct {
    const char *name; /* file, for messages */
    char *err;
    size_t errlen;
} ctx_t;

static ctf_scn_status_t fail(const ctx_t *c, ctf_scn_status_t st, const char *path,
                             const char *value, const char *expected)
{
    if (c->err != NULL && c->errlen > 0) {
        (void)snprintf(c->err, c->errlen, "scenario %s: key %s: value %s: expected %s", c->name,
                       path, value, expected);
    }
    return st;
}

/* The JSON text of an item, shortened for a message. */
static void describe(const cJSON *item, char *buf, size_t len)
{
    char *txt = cJSON_PrintUnformatted(item);
    if (txt == NULL) {
        (void)snprintf(buf, len, "(unprintable)");
        return;
    }
    if (strlen(txt) > 60) {
        (void)snprintf(buf, len, "%.57s...", txt);
    } else {
        (void)snprintf(buf, len, "%s", txt);
    }
    cJSON_free(txt);
}

static const char *type_name(const cJSON *item)
{
    if (cJSON_IsBool(item))
        return "a boolean";
    if (cJSON_IsNumber(item))
        return "a number";
    if (cJSON_IsString(item))
        return "a string";
    if (cJSON_IsArray(item))
        return "an array";
    if (cJSON_IsObject(item))
        return "an object";
    if (cJSON_IsNull(item))
        return "null";
    return "an invalid item";
}

static int in_range(const range_t *r, double v)
{
    if (!isfinite(v))
        return 0;
    if (r->lo_open ? !(v > r->lo) : !(v >= r->lo))
        return 0;
    if (r->hi_open ? !(v < r->hi) : !(v <= r->hi))
        return 0;
    return 1;
}

static ctf_scn_status_t check_number(const ctx_t *c, const cJSON *item, const range_t *r,
                                     const char *path, double *out)
{
    char val[96];
    describe(item, val, sizeof val);
    if (!cJSON_IsNumber(item)) {
        char exp[160];
        (void)snprintf(exp, sizeof exp, "%s (got %s)", r->expect, type_name(item));
        return fail(c, CTF_SCN_ETYPE, path, val, exp);
    }
    if (!in_range(r, item->valuedouble)) {
        char num[40];
        (void)snprintf(num, sizeof num, "%.17g", item->valuedouble);
        return fail(c, CTF_SCN_ERANGE, path, num, r->expect);
    }
    *out = item->valuedouble;
    return CTF_SCN_OK;
}

static ctf_scn_status_t walk(const ctx_t *c, const cJSON *obj, const field_t *fields,
                             const char *prefix, ctf_scenario_t *s);

/* "prefix.name" (or "name" at the top level), truncated to fit. */
static void join_path(char *dst, size_t n, const char *prefix, const char *name)
{
    if (snprintf(dst, n, "%s%s%s", prefix, prefix[0] ? "." : "", name) >= (int)n) {
        dst[n - 1] = '\0';
    }
}

static ctf_scn_status_t parse_field(const ctx_t *c, const cJSON *item, const field_t *f,
                                    const char *path, ctf_scenario_t *s)
{
    unsigned char *base = (unsigned char *)s;
    char val[96];
    describe(item, val, sizeof val);

    switch (f->kind) {
        case K_OBJ:
            if (!cJSON_IsObject(item)) {
                char exp[96];
                (void)snprintf(exp, sizeof exp, "an object (got %s)", type_name(item));
                return fail(c, CTF_SCN_ETYPE, path, val, exp);
            }
            return walk(c, item, f->children, path, s);
        case K_BOOL:
            if (!cJSON_IsBool(item)) {
                char exp[96];
                (void)snprintf(exp, sizeof exp, "true or false (got %s)", type_name(item));
                return fail(c, CTF_SCN_ETYPE, path, val, exp);
            }
            *(int *)(void *)(base + f->off) = cJSON_IsTrue(item) ? 1 : 0;
            return CTF_SCN_OK;
        case K_ENUM: {
            char exp[160] = "one of";
            for (int i = 0; f->enums[i] != NULL; ++i) {
                size_t used = strlen(exp);
                (void)snprintf(exp + used, sizeof exp - used, "%s \"%s\"", i ? "," : "",
                               f->enums[i]);
            }
            if (cJSON_IsString(item)) {
                for (int i = 0; f->enums[i] != NULL; ++i) {
                    if (strcmp(item->valuestring, f->enums[i]) == 0) {
                        *(int *)(void *)(base + f->off) = i;
                        return CTF_SCN_OK;
                    }
                }
                return fail(c, CTF_SCN_ERANGE, path, val, exp);
            }
            return fail(c, CTF_SCN_ETYPE, path, val, exp);
        }
        case K_INT: {
            double v = 0.0;
            ctf_scn_status_t st = check_number(c, item, &f->range, path, &v);
            if (st != CTF_SCN_OK)
                return st;
            if (floor(v) < v) { /* in range, so finite: a fraction is not an integer */
                char num[40];
                (void)snprintf(num, sizeof num, "%.17g", v);
                return fail(c, CTF_SCN_ERANGE, path, num, f->range.expect);
            }
            *(int64_t *)(void *)(base + f->off) = (int64_t)v;
            return CTF_SCN_OK;
        }
        case K_NUM:
        default:
            break;
    }

    double *dst = (double *)(void *)(base + f->off);
    if (f->count == 0) {
        return check_number(c, item, &f->range, path, dst);
    }
    if (!cJSON_IsArray(item) || cJSON_GetArraySize(item) != f->count) {
        char exp[160];
        (void)snprintf(exp, sizeof exp, "an array of %d numbers (got %s%s)", f->count,
                       type_name(item), cJSON_IsArray(item) ? " of another length" : "");
        return fail(c, CTF_SCN_ETYPE, path, val, exp);
    }
    for (int i = 0; i < f->count; ++i) {
        char ipath[160];
        if (snprintf(ipath, sizeof ipath, "%s[%d]", path, i) >= (int)sizeof ipath) {
            ipath[sizeof ipath - 1] = '\0'; /* a key path is short; keep what fits */
        }
        ctf_scn_status_t st =
            check_number(c, cJSON_GetArrayItem(item, i), &f->range, ipath, &dst[i]);
        if (st != CTF_SCN_OK)
            return st;
    }
    return CTF_SCN_OK;
}

static ctf_scn_status_t walk(const ctx_t *c, const cJSON *obj, const field_t *fields,
                             const char *prefix, ctf_scenario_t *s)
{
    char path[160];
    /* unknown and duplicate keys first: a misspelt key is the likelier mistake */
    for (const cJSON *it = obj->child; it != NULL; it = it->next) {
        const field_t *f = fields;
        while (f->name != NULL && strcmp(f->name, it->string) != 0)
            ++f;
        join_path(path, sizeof path, prefix, it->string);
        if (f->name == NULL) {
            char known[256] = "";
            for (const field_t *g = fields; g->name != NULL; ++g) {
                size_t used = strlen(known);
                (void)snprintf(known + used, sizeof known - used, "%s%s", used ? ", " : "",
                               g->name);
            }
            char exp[320];
            (void)snprintf(exp, sizeof exp, "no such key (known here: %s)", known);
            char val[96];
            describe(it, val, sizeof val);
            return fail(c, CTF_SCN_EKEY, path, val, exp);
        }
        for (const cJSON *jt = it->next; jt != NULL; jt = jt->next) {
            if (strcmp(jt->string, it->string) == 0) {
                char val[96];
                describe(jt, val, sizeof val);
                return fail(c, CTF_SCN_EKEY, path, val, "the key once (it appears twice)");
            }
        }
    }
    for (const field_t *f = fields; f->name != NULL; ++f) {
        join_path(path, sizeof path, prefix, f->name);
        const cJSON *item = cJSON_GetObjectItemCaseSensitive(obj, f->name);
        if (item == NULL) {
            if (f->optional)
                continue;
            return fail(c, CTF_SCN_EKEY, path, "(missing)",
                        f->kind == K_OBJ ? "an object (required key)" : "a value (required key)");
        }
        ctf_scn_status_t st = parse_field(c, item, f, path, s);
        if (st != CTF_SCN_OK)
            return st;
    }
    return CTF_SCN_OK;
}

/* Checks that need more than one key. */
static ctf_scn_status_t cross_check(const ctx_t *c, const ctf_scenario_t *s)
{
    char val[64];
    double ratio = s->control.period_s / s->sim.rk4_step_s;
    double whole = floor(ratio + 0.5);
    if (s->sim.rk4_step_s > s->control.period_s || whole < 1.0 ||
        fabs(ratio - whole) > 1e-9 * whole) {
        (void)snprintf(val, sizeof val, "%.17g", s->sim.rk4_step_s);
        return fail(c, CTF_SCN_ERANGE, "sim.rk4_step_s", val,
                    "a step that divides control.period_s a whole number of times");
    }
    for (int i = 0; i < 3; ++i) {
        if (fabs(s->initial.vel_mps[i]) > 0.0 && fabs(s->initial.rates[i]) > 0.0) {
            char path[48];
            (void)snprintf(path, sizeof path, "initial.vel_mps[%d]", i);
            (void)snprintf(val, sizeof val, "%.17g", s->initial.vel_mps[i]);
            return fail(c, CTF_SCN_ERANGE, path, val,
                        "0 where initial.rates gives the same rate (one of the two, not both)");
        }
    }
    double steps = s->sim.duration_days * 86400.0 / s->control.period_s;
    if (steps < 1.0 || steps > 1e9) {
        (void)snprintf(val, sizeof val, "%.17g", s->sim.duration_days);
        return fail(c, CTF_SCN_ERANGE, "sim.duration_days", val,
                    "a duration of 1 to 1e9 control periods");
    }
    /* docs/navigation.md §2: a group measures every N_g steps and delivers L_g steps later,
     * both whole numbers of control periods, L_g < N_g (at most one in flight) */
    static const char *const kGroupNames[CTF_SCN_SENSOR_GROUPS] = { "od", "range", "angles" };
    for (int g = 0; g < CTF_SCN_SENSOR_GROUPS; ++g) {
        char path[48];
        double iv = s->sensors.group[g].interval_s, lat = s->sensors.group[g].latency_s;
        double n = iv / s->control.period_s, l = lat / s->control.period_s;
        double nw = floor(n + 0.5), lw = floor(l + 0.5);
        if (nw < 1.0 || fabs(n - nw) > 1e-9 * nw) {
            (void)snprintf(path, sizeof path, "sensors.%s.interval_s", kGroupNames[g]);
            (void)snprintf(val, sizeof val, "%.17g", iv);
            return fail(c, CTF_SCN_ERANGE, path, val,
                        "a whole multiple (>= 1) of control.period_s");
        }
        if (fabs(l - lw) > 1e-9 * (lw > 1.0 ? lw : 1.0)) {
            (void)snprintf(path, sizeof path, "sensors.%s.latency_s", kGroupNames[g]);
            (void)snprintf(val, sizeof val, "%.17g", lat);
            return fail(c, CTF_SCN_ERANGE, path, val,
                        "a whole multiple (>= 0) of control.period_s");
        }
        if (lw >= nw) {
            (void)snprintf(path, sizeof path, "sensors.%s.latency_s", kGroupNames[g]);
            (void)snprintf(val, sizeof val, "%.17g", lat);
            return fail(c, CTF_SCN_ERANGE, path, val, "a latency below the group's interval_s");
        }
    }
    if (s->nav.reject_hold >= s->nav.reject_safe) {
        (void)snprintf(val, sizeof val, "%lld", (long long)s->nav.reject_hold);
        return fail(c, CTF_SCN_ERANGE, "nav.reject_hold", val, "an integer below nav.reject_safe");
    }
    return CTF_SCN_OK;
}

/* The defaults of the sensors and nav sections (ctf_nav_defaults.h); the range and angle
 * intervals are filled in after the walk (one control period), marked -1 until then. */
static void sensor_defaults(ctf_scenario_t *s)
{
    s->sensors.seed = CTF_NAVDEF_SEED;
    for (int g = 0; g < CTF_SCN_SENSOR_GROUPS; ++g) {
        s->sensors.group[g].enabled = 1;
        for (int j = 0; j < CTF_SCN_SENSOR_M_MAX; ++j) {
            s->sensors.group[g].sigma[j] = 0.0;
            s->sensors.group[g].bias[j] = 0.0;
        }
        s->sensors.group[g].dropout = CTF_NAVDEF_DROPOUT;
    }
    for (int j = 0; j < 3; ++j) {
        s->sensors.group[CTF_SCN_SENSOR_OD].sigma[j] = CTF_NAVDEF_OD_SIGMA_POS_M;
        s->sensors.group[CTF_SCN_SENSOR_OD].sigma[3 + j] = CTF_NAVDEF_OD_SIGMA_VEL_MPS;
        s->sensors.group[CTF_SCN_SENSOR_OD].bias[j] = CTF_NAVDEF_BIAS;
        s->sensors.group[CTF_SCN_SENSOR_OD].bias[3 + j] = CTF_NAVDEF_BIAS;
    }
    s->sensors.group[CTF_SCN_SENSOR_OD].interval_s = CTF_NAVDEF_OD_INTERVAL_S;
    s->sensors.group[CTF_SCN_SENSOR_OD].latency_s = CTF_NAVDEF_OD_LATENCY_S;
    s->sensors.group[CTF_SCN_SENSOR_RANGE].sigma[0] = CTF_NAVDEF_RANGE_SIGMA_M;
    s->sensors.group[CTF_SCN_SENSOR_RANGE].bias[0] = CTF_NAVDEF_BIAS;
    s->sensors.group[CTF_SCN_SENSOR_RANGE].interval_s = -1.0;
    s->sensors.group[CTF_SCN_SENSOR_RANGE].latency_s = CTF_NAVDEF_RANGE_LATENCY_S;
    for (int j = 0; j < 2; ++j) {
        s->sensors.group[CTF_SCN_SENSOR_ANGLES].sigma[j] = CTF_NAVDEF_ANGLES_SIGMA_RAD;
        s->sensors.group[CTF_SCN_SENSOR_ANGLES].bias[j] = CTF_NAVDEF_BIAS;
    }
    s->sensors.group[CTF_SCN_SENSOR_ANGLES].interval_s = -1.0;
    s->sensors.group[CTF_SCN_SENSOR_ANGLES].latency_s = CTF_NAVDEF_ANGLES_LATENCY_S;

    for (int i = 0; i < 3; ++i) {
        s->nav.p0_sigma[i] = CTF_NAVDEF_P0_POS_M;
        s->nav.p0_sigma[6 + i] = CTF_NAVDEF_P0_VEL_MPS;
        s->nav.sigma_a[i] = CTF_NAVDEF_SIGMA_A_POS_MPS2;
        s->nav.q[i] = CTF_NAVDEF_Q_POS;
    }
    for (int i = 3; i < 5; ++i) {
        s->nav.p0_sigma[i] = CTF_NAVDEF_P0_ANGLE_RAD;
        s->nav.p0_sigma[6 + i] = CTF_NAVDEF_P0_ANGLE_RATE_RPS;
        s->nav.sigma_a[i] = CTF_NAVDEF_SIGMA_A_ANGLE_RPS2;
        s->nav.q[i] = CTF_NAVDEF_Q_ANGLE;
    }
    s->nav.p0_sigma[5] = CTF_NAVDEF_P0_EPS_M;
    s->nav.p0_sigma[11] = CTF_NAVDEF_P0_EPS_RATE_MPS;
    s->nav.sigma_a[5] = CTF_NAVDEF_SIGMA_A_EPS_MPS2;
    s->nav.q[5] = CTF_NAVDEF_Q_EPS;
    /* the accelerations' scales are their steady-state sigmas (docs/navigation.md §3.5) */
    for (int i = 0; i < CTF_SCN_NAV_NA; ++i)
        s->nav.p0_sigma[12 + i] = s->nav.sigma_a[i];
    s->nav.tau_a_s = CTF_NAVDEF_TAU_A_S;
    for (int i = 0; i < CTF_SCN_NAV_NZ; ++i)
        s->nav.bias_sigma[i] = CTF_NAVDEF_BIAS_SIGMA;
    s->nav.gate[CTF_SCN_SENSOR_OD] = CTF_NAVDEF_GATE_OD;
    s->nav.gate[CTF_SCN_SENSOR_RANGE] = CTF_NAVDEF_GATE_RANGE;
    s->nav.gate[CTF_SCN_SENSOR_ANGLES] = CTF_NAVDEF_GATE_ANGLES;
    s->nav.reject_hold = CTF_NAVDEF_REJECT_HOLD;
    s->nav.reject_safe = CTF_NAVDEF_REJECT_SAFE;
}

/* After the walk: intervals left at their default take one control period. */
static void sensor_period_defaults(ctf_scenario_t *s)
{
    if (s->sensors.group[CTF_SCN_SENSOR_RANGE].interval_s < 0.0)
        s->sensors.group[CTF_SCN_SENSOR_RANGE].interval_s =
            CTF_NAVDEF_RANGE_INTERVAL_PERIODS * s->control.period_s;
    if (s->sensors.group[CTF_SCN_SENSOR_ANGLES].interval_s < 0.0)
        s->sensors.group[CTF_SCN_SENSOR_ANGLES].interval_s =
            CTF_NAVDEF_ANGLES_INTERVAL_PERIODS * s->control.period_s;
}

/* Finds (or, for the last segment, creates) the item that one override "a.b[i].c=value"
 * names and replaces it by the value: JSON if it parses as JSON, else a JSON string (so
 * control.design=lqr works). An intermediate key must exist and be an object; an index
 * must exist. A new last key is added as given and the walker then rejects or accepts it
 * like a key of the file. */
static ctf_scn_status_t apply_override(const ctx_t *c, cJSON *root, const char *set)
{
    const char *eq = strchr(set, '=');
    char path[CTF_SCN_PATHLEN];
    if (eq == NULL || eq == set || (size_t)(eq - set) >= sizeof path) {
        char val[96];
        (void)snprintf(val, sizeof val, "\"%.80s\"", set);
        return fail(c, CTF_SCN_EARG, "(--set)", val, "key.path=value");
    }
    char key[CTF_SCN_PATHLEN];
    memcpy(path, set, (size_t)(eq - set));
    path[eq - set] = '\0';
    memcpy(key, path, sizeof key);
    const char *text = eq + 1;
    cJSON *value = cJSON_Parse(text);
    if (value == NULL)
        value = cJSON_CreateString(text);
    if (value == NULL)
        return fail(c, CTF_SCN_EARG, path, text, "memory for the value");

    cJSON *obj = root;
    char *seg = path;
    for (int depth = 0; depth < CTF_SCN_PATHLEN; ++depth) {
        char *dot = strchr(seg, '.');
        if (dot != NULL)
            *dot = '\0';
        char *br = strchr(seg, '[');
        long idx = -1;
        if (br != NULL) {
            char *end = NULL;
            idx = strtol(br + 1, &end, 10);
            if (end == br + 1 || *end != ']' || end[1] != '\0' || idx < 0) {
                cJSON_Delete(value);
                return fail(c, CTF_SCN_EKEY, key, text, "a key, or key[index] with index >= 0");
            }
            *br = '\0';
        }
        if (!cJSON_IsObject(obj) || seg[0] == '\0') {
            cJSON_Delete(value);
            return fail(c, CTF_SCN_EKEY, key, text, "a key path into objects of the scenario");
        }
        cJSON *item = cJSON_GetObjectItemCaseSensitive(obj, seg);
        if (dot == NULL && idx < 0) { /* last segment: replace or add */
            if (item != NULL) {
                (void)cJSON_ReplaceItemInObjectCaseSensitive(obj, seg, value);
            } else {
                (void)cJSON_AddItemToObject(obj, seg, value);
            }
            return CTF_SCN_OK;
        }
        if (item == NULL) {
            cJSON_Delete(value);
            return fail(c, CTF_SCN_EKEY, key, text,
                        "an existing key for every segment but the last");
        }
        if (idx >= 0) {
            if (!cJSON_IsArray(item) || idx >= cJSON_GetArraySize(item)) {
                cJSON_Delete(value);
                return fail(c, CTF_SCN_EKEY, key, text, "an index inside an existing array");
            }
            if (dot == NULL) {
                (void)cJSON_ReplaceItemInArray(item, (int)idx, value);
                return CTF_SCN_OK;
            }
            item = cJSON_GetArrayItem(item, (int)idx);
        }
        obj = item;
        seg = dot + 1;
    }
    cJSON_Delete(value);
    return fail(c, CTF_SCN_EKEY, key, text, "a shorter key path");
}

static ctf_scn_status_t parse_text(const char *json, const char *name, const char *const *sets,
                                   int nsets, ctf_scenario_t *out, char *err, size_t errlen)
{
    ctx_t c = { name != NULL ? name : "(memory)", err, errlen };
    if (err != NULL && errlen > 0)
        err[0] = '\0';
    if (json == NULL || out == NULL)
        return fail(&c, CTF_SCN_EARG, "(none)", "(null)", "arguments");

    ctf_scenario_t s;
    memset(&s, 0, sizeof s);
    (void)snprintf(s.path, sizeof s.path, "%s", c.name);
    s.control.design = CTF_DESIGN_THETA_D;
    s.control.sdc = CTF_SDC_MOON;
    /* plant_errors absent or partial: the nominal plant (docs/model.md §11) */
    s.plant_errors.mass_scale[0] = s.plant_errors.mass_scale[1] = 1.0;
    for (int i = 0; i < 3; ++i)
        s.plant_errors.thrust_scale[i] = 1.0;
    s.plant_errors.torque_scale[0] = s.plant_errors.torque_scale[1] = 1.0;
    s.plant_errors.coulomb_scale = 1.0;
    sensor_defaults(&s);

    const char *end = NULL;
    cJSON *root = cJSON_ParseWithOpts(json, &end, 1);
    if (root == NULL) {
        const char *at = cJSON_GetErrorPtr();
        if (at == NULL)
            at = end != NULL ? end : json;
        char val[96];
        long offset = (long)(at - json);
        int line = 1;
        for (const char *p = json; p < at && *p != '\0'; ++p)
            line += (*p == '\n');
        char near[24];
        size_t k = 0;
        for (; k + 1 < sizeof near && at[k] != '\0'; ++k) {
            near[k] = (at[k] == '\n' || at[k] == '\r' || at[k] == '\t') ? ' ' : at[k];
        }
        near[k] = '\0';
        (void)snprintf(val, sizeof val, "at line %d (byte %ld) %s%s%s", line, offset, k ? "\"" : "",
                       k ? near : "end of text", k ? "\"" : "");
        return fail(&c, CTF_SCN_ESYNTAX, "(document)", val, "valid JSON");
    }
    ctf_scn_status_t st;
    if (!cJSON_IsObject(root)) {
        char val[96];
        describe(root, val, sizeof val);
        st = fail(&c, CTF_SCN_ETYPE, "(document)", val, "a JSON object at the top level");
    } else {
        st = CTF_SCN_OK;
        for (int i = 0; i < nsets && st == CTF_SCN_OK; ++i) {
            st = apply_override(&c, root, sets[i]);
        }
        if (st == CTF_SCN_OK)
            st = walk(&c, root, kSchema, "", &s);
        s.plant_errors.present = cJSON_GetObjectItemCaseSensitive(root, "plant_errors") != NULL;
        s.has_sensors = cJSON_GetObjectItemCaseSensitive(root, "sensors") != NULL;
        sensor_period_defaults(&s);
    }
    cJSON_Delete(root);
    if (st == CTF_SCN_OK)
        st = cross_check(&c, &s);
    if (st == CTF_SCN_OK) {
        /* x' y' z' given in m/s: non-dimensional d/dtau = v / (l omega) */
        for (int i = 0; i < 3; ++i)
            s.initial.rates[i] += s.initial.vel_mps[i] / (s.l_m * s.omega);
        *out = s;
    }
    return st;
}

ctf_scn_status_t ctf_scenario_parse(const char *json, const char *name, ctf_scenario_t *out,
                                    char *err, size_t errlen)
{
    return parse_text(json, name, NULL, 0, out, err, errlen);
}

ctf_scn_status_t ctf_scenario_load(const char *path, ctf_scenario_t *out, char *err, size_t errlen)
{
    return ctf_scenario_load_overrides(path, NULL, 0, out, err, errlen);
}

ctf_scn_status_t ctf_scenario_load_overrides(const char *path, const char *const *sets, int nsets,
                                             ctf_scenario_t *out, char *err, size_t errlen)
{
    ctx_t c = { path != NULL ? path : "(null)", err, errlen };
    if (path == NULL || out == NULL)
        return fail(&c, CTF_SCN_EARG, "(none)", "(null)", "arguments");

    FILE *fp = fopen(path, "rb");
    if (fp == NULL) {
        return fail(&c, CTF_SCN_EIO, "(file)", strerror(errno), "a readable file");
    }
    char *buf = malloc((size_t)SCN_MAX_BYTES + 1);
    if (buf == NULL) {
        (void)fclose(fp);
        return fail(&c, CTF_SCN_EIO, "(file)", "out of memory", "a readable file");
    }
    size_t n = fread(buf, 1, (size_t)SCN_MAX_BYTES + 1, fp);
    int rd_err = ferror(fp);
    (void)fclose(fp);
    ctf_scn_status_t st;
    if (rd_err) {
        st = fail(&c, CTF_SCN_EIO, "(file)", "read error", "a readable file");
    } else if (n > (size_t)SCN_MAX_BYTES) {
        st = fail(&c, CTF_SCN_EIO, "(file)", "more than 1 MiB", "a scenario of at most 1 MiB");
    } else if (n == 0) {
        st = fail(&c, CTF_SCN_ESYNTAX, "(document)", "an empty file", "a JSON object");
    } else if (memchr(buf, '\0', n) != NULL) {
        st = fail(&c, CTF_SCN_ESYNTAX, "(document)", "a NUL byte", "a JSON text");
    } else {
        buf[n] = '\0';
        st = parse_text(buf, path, sets, nsets, out, err, errlen);
    }
    free(buf);
    return st;
}

long ctf_scenario_substeps(const ctf_scenario_t *s)
{
    return (long)floor(s->control.period_s / s->sim.rk4_step_s + 0.5);
}

long ctf_scenario_sensor_interval_steps(const ctf_scenario_t *s, int g)
{
    if (g < 0 || g >= CTF_SCN_SENSOR_GROUPS)
        return 0;
    return (long)floor(s->sensors.group[g].interval_s / s->control.period_s + 0.5);
}

long ctf_scenario_sensor_latency_steps(const ctf_scenario_t *s, int g)
{
    if (g < 0 || g >= CTF_SCN_SENSOR_GROUPS)
        return 0;
    return (long)floor(s->sensors.group[g].latency_s / s->control.period_s + 0.5);
}

long ctf_scenario_steps(const ctf_scenario_t *s)
{
    return (long)floor(s->sim.duration_days * 86400.0 / s->control.period_s + 0.5);
}
