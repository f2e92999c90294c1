/*
 * ctf_target_bsp.c - UART0 and SysTick of the MPS2 AN500 (ctf_target.h, docs/pil.md §2).
 */
#include "ctf_target.h"

/* a memory-mapped register: an integer address made a pointer, what MMIO is */
#define REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* NOLINTBEGIN(performance-no-int-to-ptr) */

ctf_status_t ctf_uart_init(void)
{
    REG(CTF_UART0_BASE + CTF_UART_BAUDDIV) = 16u; /* the CMSDK UART's minimum divisor */
    REG(CTF_UART0_BASE + CTF_UART_CTRL) = 0x3u;   /* TX and RX enabled, no interrupts */
    return CTF_OK;
}

ctf_status_t ctf_uart_write(const uint8_t *buf, size_t n)
{
    size_t i;
    if (buf == NULL) {
        return CTF_E_ARG;
    }
    for (i = 0u; i < n; ++i) {
        while ((REG(CTF_UART0_BASE + CTF_UART_STATE) & CTF_UART_STATE_TXFULL) != 0u) {
        }
        REG(CTF_UART0_BASE + CTF_UART_DATA) = buf[i];
    }
    return CTF_OK;
}

ctf_status_t ctf_uart_getc(uint8_t *b)
{
    uint32_t k;
    if (b == NULL) {
        return CTF_E_ARG;
    }
    for (k = 0u; k < CTF_UART_POLLS; ++k) {
        if ((REG(CTF_UART0_BASE + CTF_UART_STATE) & CTF_UART_STATE_RXFULL) != 0u) {
            *b = (uint8_t)(REG(CTF_UART0_BASE + CTF_UART_DATA) & 0xFFu);
            return CTF_OK;
        }
    }
    return CTF_E_INPUT_STALE;
}

ctf_status_t ctf_timer_init(void)
{
    REG(CTF_SYST_RVR) = CTF_SYST_MASK;
    REG(CTF_SYST_CVR) = 0u;   /* any write clears the counter; it reloads on the next tick */
    REG(CTF_SYST_CSR) = 0x5u; /* ENABLE | CLKSOURCE (processor clock), no interrupt */
    return CTF_OK;
}

uint32_t ctf_timer_now(void)
{
    return REG(CTF_SYST_CVR) & CTF_SYST_MASK;
}

uint32_t ctf_timer_elapsed(uint32_t t0, uint32_t t1)
{
    return (t0 - t1) & CTF_SYST_MASK; /* a down counter */
}
/* NOLINTEND(performance-no-int-to-ptr) */
