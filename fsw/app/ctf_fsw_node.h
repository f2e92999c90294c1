/*
 * ctf_fsw_node.h - `ctf-fsw run`: the flight software as an LCM node (docs/sil.md).
 */
#ifndef CTF_FSW_NODE_H
#define CTF_FSW_NODE_H

#define CTF_FSW_EXIT_OK 0       /* the plant's END_OF_RUN was answered */
#define CTF_FSW_EXIT_USAGE 2    /* bad arguments or table */
#define CTF_FSW_EXIT_IDLE 3     /* no state message within --idle-timeout-s */
#define CTF_FSW_EXIT_INTERNAL 5 /* LCM failure */
#define CTF_FSW_EXIT_TARGET 6   /* the flight target failed (PIL: hung, died, bad frame) */

#include <stdint.h>

#include "ctf_app.h"

/* One update's result as the node publishes it. */
typedef struct {
    ctf_app_output_t out;    /* command, mode, reason */
    ctf_status_t ret;        /* ctf_app_update's return value */
    ctf_app_health_t health; /* the application's counters after the update */
    int64_t insn;            /* emulated instructions of the update (PIL), -1: not measured */
} ctf_fsw_step_result_t;

/* Where the updates run: the host's application (NULL, `ctf-fsw run`) or a flight target
 * (`ctf-pil`, docs/pil.md). start is called once after the options and the table are
 * checked, with the application configuration; step runs one ctf_app_update; stop ends the
 * target. start and step return 0, or -1 after a message on stderr (the node then exits
 * with CTF_FSW_EXIT_TARGET). */
typedef struct {
    int (*start)(void *ctx, const ctf_app_config_t *cfg);
    int (*step)(void *ctx, const ctf_app_input_t *in, ctf_fsw_step_result_t *r);
    void (*stop)(void *ctx);
    void *ctx;
} ctf_fsw_stepper_t;

/* argv holds the options that follow "run" (argv[0] is the first option); returns the
 * process exit status. */
int ctf_fsw_node_main(int argc, char **argv);

/* The same node with the updates run by stepper (NULL: on the host). */
int ctf_fsw_node_run(int argc, char **argv, const ctf_fsw_stepper_t *stepper);

#endif /* CTF_FSW_NODE_H */
