/*
 * fuzz_app.c - the flight application of the fuzz targets (fuzz_app.h).
 */
#include "fuzz_app.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fuzz_common.h"

void fuzz_app_from_env(ctf_app_t *app, const ctf_app_config_t *cfg, const char *var, int want_nav,
                       uint8_t *table, size_t cap, size_t *len)
{
    const char *path = getenv(var);
    FILE *fp = path != NULL ? fopen(path, "rb") : NULL;
    if (fp == NULL) {
        fprintf(stderr, "fuzz: %s=%s: cannot open (a valid table is required)\n", var,
                path != NULL ? path : "(unset)");
        abort();
    }
    *len = fread(table, 1, cap, fp);
    (void)fclose(fp);
    ctf_status_t st = ctf_app_init(app, cfg, table, *len);
    if (st != CTF_OK) {
        fprintf(stderr, "fuzz: %s=%s: %s\n", var, path, ctf_status_str(st));
        abort();
    }
    if ((app->fsw.table.nav.enabled > 0.5) != (want_nav != 0)) {
        fprintf(stderr, "fuzz: %s=%s: expected a table %s the navigation filter\n", var, path,
                want_nav ? "with" : "without");
        abort();
    }
}

void fuzz_require_output(const ctf_app_t *app, const ctf_app_output_t *res)
{
    for (int i = 0; i < CTF_NU; ++i)
        FUZZ_REQUIRE(isfinite(res->cmd.u[i]));
    for (int i = 0; i < 3; ++i)
        FUZZ_REQUIRE(isfinite(res->cmd.thrust_N[i]));
    for (int i = 0; i < 2; ++i)
        FUZZ_REQUIRE(isfinite(res->cmd.torque_Nm[i]) && isfinite(res->cmd.q_C[i]));
    FUZZ_REQUIRE(isfinite(res->cmd.coulomb_N));
    FUZZ_REQUIRE(res->mode >= CTF_MODE_NOMINAL && res->mode <= CTF_MODE_SAFE);
    FUZZ_REQUIRE(res->mode == app->mode && res->reason == app->reason);
    if (res->mode == CTF_MODE_SAFE)
        FUZZ_REQUIRE((res->cmd.flags & CTF_FLAG_SAFE) != 0);
}
