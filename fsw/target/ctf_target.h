/*
 * ctf_target.h - the flight target's board support (docs/pil.md §2): the MPS2 AN500 memory
 * map (QEMU machine mps2-an500), its CMSDK APB UART0 and the Cortex-M7 SysTick timer.
 */
#ifndef CTF_TARGET_H
#define CTF_TARGET_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_status.h"
#include "ctf_table.h"

/* CMSDK APB UART0 of the AN500 memory map */
#define CTF_UART0_BASE 0x40004000u
#define CTF_UART_DATA 0x00u
#define CTF_UART_STATE 0x04u /* bit 0 TX buffer full, bit 1 RX buffer full */
#define CTF_UART_CTRL 0x08u  /* bit 0 TX enable, bit 1 RX enable */
#define CTF_UART_BAUDDIV 0x10u
#define CTF_UART_STATE_TXFULL 0x1u
#define CTF_UART_STATE_RXFULL 0x2u

/* polls of the UART status per byte before a read gives up (the caller retries) */
#define CTF_UART_POLLS 1000000u

/* SysTick (ARMv7-M system timer): a 24-bit down counter on the processor clock */
#define CTF_SYST_CSR 0xE000E010u
#define CTF_SYST_RVR 0xE000E014u
#define CTF_SYST_CVR 0xE000E018u
#define CTF_SYST_MASK 0x00FFFFFFu

/* The table in flash (ctf_target_table.c): CTF_TABLE_BYTES at CTF_LINK_TABLE_ADDR. */
extern const uint8_t ctf_target_table[CTF_TABLE_BYTES];

/* UART0 on, at the smallest divisor the CMSDK UART accepts. */
ctf_status_t ctf_uart_init(void);
/* Writes n bytes (waits while the TX buffer is full). */
ctf_status_t ctf_uart_write(const uint8_t *buf, size_t n);
/* Reads one byte: CTF_OK, or CTF_E_INPUT_STALE after CTF_UART_POLLS empty polls. */
ctf_status_t ctf_uart_getc(uint8_t *b);

/* SysTick free-running from CTF_SYST_MASK on the processor clock. */
ctf_status_t ctf_timer_init(void);
/* The counter now (counts down). */
uint32_t ctf_timer_now(void);
/* Ticks from t0 to t1 (both ctf_timer_now), modulo 2^24. */
uint32_t ctf_timer_elapsed(uint32_t t0, uint32_t t1);

#endif /* CTF_TARGET_H */
