/*
 * ctf_arm_main.c - the minimal Cortex-M7 image of the flight core (`make fsw-arm`,
 * docs/performance.md): the parameter table in flash (.rodata, generated from paper.json
 * by ctf-gen into ctf_arm_table.c), the one workspace in .bss, init once, then one
 * control step after another. Measures the footprint only (no I/O, no timer).
 */
#include <stddef.h>
#include <stdint.h>

#include "ctf_fsw.h"

extern const uint8_t ctf_arm_table[];
extern const size_t ctf_arm_table_len;

int main(void);

static ctf_fsw_t g_ws;       /* the flight software's whole mutable state */
volatile double g_arm_sink;  /* keeps the step's result alive */

int main(void)
{
    ctf_fsw_input_t in;
    ctf_fsw_output_t out;
    int i;
    if (ctf_fsw_init(&g_ws, ctf_arm_table, ctf_arm_table_len) != CTF_OK) {
        for (;;) {
        }
    }
    in.tau = 0.0;
    in.stale = 0;
    for (i = 0; i < CTF_NX; ++i) {
        in.X[i] = g_ws.table.X0[i];
    }
    for (;;) {
        (void)ctf_fsw_step(&g_ws, &in, &out);
        g_arm_sink = out.u[0];
        in.tau += 1e-5;
    }
}
