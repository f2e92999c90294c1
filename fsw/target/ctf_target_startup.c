/*
 * ctf_target_startup.c - reset handler and vector table of the flight target (docs/pil.md §2):
 * enable the FPU (CPACR CP10/CP11), copy .data, zero .bss, call main.
 */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void ctf_reset_handler(void);
void ctf_default_handler(void);

void ctf_reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20); /* CPACR: full access to CP10, CP11 */
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    (void)main();
    for (;;) {
    }
}

void ctf_default_handler(void)
{
    for (;;) {
    }
}

/* initial SP, reset, NMI, HardFault, MemManage, BusFault, UsageFault */
__attribute__((section(".isr_vector"), used)) const uintptr_t ctf_vectors[7] = {
    (uintptr_t)&_estack,
    (uintptr_t)ctf_reset_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
};
