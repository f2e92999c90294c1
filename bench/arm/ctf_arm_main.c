/*
 * ctf_arm_main.c - the minimal Cortex-M7 image of the flight software (`make fsw-arm`,
 * docs/performance.md): the parameter table in flash (.rodata, generated from paper.json
 * by ctf-gen into ctf_arm_table.c), the one application struct in .bss, init once, then
 * one update of the flight entry point (ctf_app_update) after another. Measures the
 * footprint only (no I/O, no timer).
 */
#include <stddef.h>
#include <stdint.h>

#include "ctf_app.h"

extern const uint8_t ctf_arm_table[];
extern const size_t ctf_arm_table_len;

int main(void);

static ctf_app_t g_app;     /* the flight software's whole mutable state */
volatile double g_arm_sink; /* keeps the step's result alive */

int main(void)
{
    ctf_app_config_t cfg;
    ctf_app_input_t in;
    ctf_app_output_t out;
    int i;
    if (ctf_app_config_default(&cfg) != CTF_OK ||
        ctf_app_init(&g_app, &cfg, ctf_arm_table, ctf_arm_table_len) != CTF_OK) {
        for (;;) {
        }
    }
    in.has_state = 1;
    in.resync = 0;
    in.seq = 0;
    in.tau = 0.0;
    for (i = 0; i < CTF_NX; ++i) {
        in.X[i] = g_app.fsw.table.X0[i];
    }
    for (;;) {
        (void)ctf_app_update(&g_app, &in, &out);
        g_arm_sink = out.cmd.u[0];
        in.seq++;
        in.tau += 1e-5;
    }
}
