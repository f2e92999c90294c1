/*
 * ctf_fsw_app.h - the program's one flight application struct and its table file: shared by
 * `ctf-fsw eval` (ctf_fsw_main.c) and `ctf-fsw run` (ctf_fsw_node.c), of which a process
 * runs exactly one.
 */
#ifndef CTF_FSW_APP_H
#define CTF_FSW_APP_H

#include "ctf_app.h"

/* The flight application: all mutable state of the flight core, allocated once. */
extern ctf_app_t g_ctf_fsw_app;

/* Reads the table file at path and initialises g_ctf_fsw_app with cfg. 0, or -1 after one
 * line on stderr naming the file and what failed (cannot open, read error, the load status
 * with the bytes read and expected). */
int ctf_fsw_app_load(const char *path, const ctf_app_config_t *cfg);

#endif /* CTF_FSW_APP_H */
