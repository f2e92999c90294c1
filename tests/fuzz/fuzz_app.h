/*
 * fuzz_app.h - the flight application as the fuzz targets that reach it use it (the state
 * target, tests/fuzz/fuzz_msg.c, and the link target, tests/fuzz/fuzz_link.c): a table
 * from the environment, and the properties every output of ctf_app_update must have.
 */
#ifndef FUZZ_APP_H
#define FUZZ_APP_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_app.h"

/* Reads the table file named by $var into table (cap bytes; *len its length) and
 * initialises app with cfg on it; aborts if the file is missing, the table is refused or
 * its navigation filter is not as want_nav says (a target that only ever reached SAFE
 * would test nothing of the controller). */
void fuzz_app_from_env(ctf_app_t *app, const ctf_app_config_t *cfg, const char *var, int want_nav,
                       uint8_t *table, size_t cap, size_t *len);

/* The properties of one update's output (aborts on a violation): a finite command, a mode
 * of the three with the application's own mode and reason, the SAFE flag in SAFE. */
void fuzz_require_output(const ctf_app_t *app, const ctf_app_output_t *res);

#endif /* FUZZ_APP_H */
