/*
 * ctf_pil_target.h - the flight target in QEMU, seen from the PIL node (docs/pil.md): starts
 * qemu-system-arm (machine mps2-an500, a Cortex-M7) with the target image and the table,
 * talks to it over UART0 (the emulator's stdio chardev, a pair of pipes here) in frames of
 * fsw/link/ctf_link.h, and stops it by its pid. Implements the node's stepper
 * (fsw/app/ctf_fsw_node.h).
 */
#ifndef CTF_PIL_TARGET_H
#define CTF_PIL_TARGET_H

#include <stdint.h>
#include <sys/types.h>

#include "ctf_fsw_node.h"
#include "ctf_link.h"

/* the mps2 boards' system clock, which clocks SysTick (docs/pil.md §4) */
#define CTF_PIL_SYSCLK_HZ 25000000.0
#define CTF_PIL_ICOUNT_SHIFT_DEFAULT 6 /* 64 ns of virtual time per instruction */
#define CTF_PIL_LINK_TIMEOUT_S_DEFAULT 5.0
#define CTF_PIL_BOOT_TIMEOUT_S_DEFAULT 30.0

typedef struct {
    const char *qemu;  /* the emulator executable */
    const char *image; /* the target ELF */
    const char *table; /* the table file, loaded at CTF_LINK_TABLE_ADDR */
    int icount_shift;
    double link_timeout_s; /* an answer to a state within this, else the target hung */
    double boot_timeout_s; /* READY within this after the start */
    pid_t pid;             /* the emulator, 0 when not running */
    int to_fd, from_fd;    /* its UART0 */
    uint32_t seq;          /* frames sent */
    ctf_link_rx_t rx;
    uint8_t inbuf[512];
    size_t in_pos, in_len;
    uint8_t nav_block[CTF_LINK_NAV_BYTES]; /* the NAV frames of one step, put together */
    ctf_nav_output_t nav;                  /* the target filter's output of the last step */
    ctf_app_health_t nav_health;           /* its nav counters, carried into every step */
} ctf_pil_target_t;

/* The stepper callbacks; ctx is a ctf_pil_target_t. */
int ctf_pil_start(void *ctx, const ctf_app_config_t *cfg);
int ctf_pil_step(void *ctx, const ctf_app_input_t *in, ctf_fsw_step_result_t *r);
void ctf_pil_stop(void *ctx);

/* Emulated instructions of `ticks` SysTick ticks at icount shift `shift`. */
int64_t ctf_pil_ticks_to_insn(uint32_t ticks, int shift);

#endif /* CTF_PIL_TARGET_H */
