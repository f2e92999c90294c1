/*
 * ctf_target_main.c - the flight target (docs/pil.md): the flight application on a
 * Cortex-M7 (MPS2 AN500), flown through its one entry point ctf_app_update over the PIL
 * link (fsw/link/ctf_link.h) on UART0. The parameter table is in flash (ctf_target_table),
 * the one application struct in .bss; no heap. `make fsw-arm` measures this image, and
 * `ctf-pil` flies it in QEMU.
 *
 * Loop: read bytes into the frame receiver; an INIT frame (re)initialises the application
 * with the configuration it carries and the table in flash and is answered with READY (the
 * init status); a STATE frame is one update, answered with COMMAND (the output, the return
 * status, the health counters and the SysTick ticks the update took: docs/pil.md §4). A
 * frame that fails its CRC, or a STATE before a successful INIT, is not answered: the host
 * times out and reports it.
 * RAM: the receiver lives in main's frame, and each answer is built in the receiver's buffer
 * once the frame it answers has been decoded (the next frame starts from an empty
 * receiver), so .data + .bss stay the application struct's and the stack grows by one frame
 * buffer only (docs/performance.md §3).
 */
#include <stddef.h>
#include <stdint.h>

#include "ctf_app.h"
#include "ctf_link.h"
#include "ctf_target.h"

int main(void);

static ctf_app_t g_app; /* the flight software's whole mutable state */
static int g_ready;     /* an INIT succeeded */

/* rx->buf holds the answer's payload (n bytes) at CTF_LINK_HEADER_BYTES */
static ctf_status_t send(uint16_t type, uint32_t seq, ctf_link_rx_t *rx, size_t n)
{
    size_t len = 0u;
    ctf_status_t st = ctf_link_seal(type, seq, n, rx->buf, sizeof rx->buf, &len);
    if (st != CTF_OK) {
        return st;
    }
    return ctf_uart_write(rx->buf, len);
}

/* not inlined into main: the frames of init and of a step are then alternatives on the
 * stack, not a sum (docs/performance.md §3) */
__attribute__((noinline)) static ctf_status_t on_init(ctf_link_rx_t *rx, const ctf_link_frame_t *f)
{
    ctf_app_config_t cfg;
    ctf_link_ready_t r;
    uint32_t seq = f->seq;
    size_t n = 0u;
    ctf_status_t st = ctf_link_unpack_config(f->payload, f->len, &cfg);
    if (st == CTF_OK) {
        st = ctf_app_init(&g_app, &cfg, ctf_target_table, CTF_TABLE_BYTES);
    }
    g_ready = st == CTF_OK;
    r.status = st;
    r.table_addr = (uint32_t)(uintptr_t)ctf_target_table;
    r.table_len = CTF_TABLE_BYTES;
    st = ctf_link_pack_ready(&r, rx->buf + CTF_LINK_HEADER_BYTES, &n);
    return st == CTF_OK ? send(CTF_LINK_T_READY, seq, rx, n) : st;
}

__attribute__((noinline)) static ctf_status_t on_state(ctf_link_rx_t *rx, const ctf_link_frame_t *f)
{
    ctf_app_input_t in;
    ctf_link_command_t c;
    uint32_t seq = f->seq;
    size_t n = 0u;
    uint32_t t0, t1;
    ctf_status_t st = ctf_link_unpack_state(f->payload, f->len, &in);
    if (st != CTF_OK || !g_ready) {
        return st != CTF_OK ? st : CTF_E_NOT_INIT;
    }
    t0 = ctf_timer_now();
    c.ret = ctf_app_update(&g_app, &in, &c.out);
    t1 = ctf_timer_now();
    c.ticks = ctf_timer_elapsed(t0, t1);
    c.health = g_app.health;
    st = ctf_link_pack_command(&c, rx->buf + CTF_LINK_HEADER_BYTES, &n);
    if (st == CTF_OK) {
        st = send(CTF_LINK_T_COMMAND, seq, rx, n);
    }
    if (st != CTF_OK || !c.out.has_nav || c.out.nav == NULL) {
        return st;
    }
    /* the filter's output, chunk by chunk, each packed straight from the application */
    for (uint32_t i = 0u; i < CTF_LINK_NAV_CHUNKS && st == CTF_OK; ++i) {
        st = ctf_link_pack_nav(c.out.nav, &g_app.health, i, rx->buf + CTF_LINK_HEADER_BYTES, &n);
        if (st == CTF_OK) {
            st = send(CTF_LINK_T_NAV, seq, rx, n);
        }
    }
    return st;
}

int main(void)
{
    ctf_link_rx_t rx;
    if (ctf_uart_init() != CTF_OK || ctf_timer_init() != CTF_OK ||
        ctf_link_rx_reset(&rx) != CTF_OK) {
        for (;;) {
        }
    }
    for (;;) { /* the target's main loop: it runs until reset */
        uint8_t b = 0u;
        int got = 0;
        ctf_link_frame_t f;
        if (ctf_uart_getc(&b) != CTF_OK) {
            continue; /* nothing yet */
        }
        if (ctf_link_rx_push(&rx, b, &got, &f) != CTF_OK || !got) {
            continue; /* partial, or a corrupt frame dropped */
        }
        if (f.type == CTF_LINK_T_INIT) {
            (void)on_init(&rx, &f); /* a failed send: the host times out */
        } else if (f.type == CTF_LINK_T_STATE) {
            (void)on_state(&rx, &f); /* not answered on failure: the host times out */
        }
    }
}
