/*
 * ctf_target_startup.c - reset handler and vector table of the flight target (docs/pil.md §2):
 * enable the FPU (CPACR CP10/CP11), copy .data, zero .bss, call main.
 */
#include <stdint.h>

/* the linker's symbols (mps2_an500.ld): their addresses are the section bounds */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];
int main(void);
void ctf_reset_handler(void);
void ctf_default_handler(void);

/* the linker's section bounds (mps2_an500.ld), as word counts: bounded loops, and no
 * comparison of pointers to distinct objects */
static uintptr_t words(const uint32_t *begin, const uint32_t *end)
{
    return ((uintptr_t)end - (uintptr_t)begin) / sizeof(uint32_t);
}

void ctf_reset_handler(void)
{
    uintptr_t i, n;
    /* CPACR: full access to CP10, CP11 (the FPU) */
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20); // NOLINT(performance-no-int-to-ptr)
    n = words(_sdata, _edata);
    for (i = 0u; i < n; ++i) {
        _sdata[i] = _sidata[i];
    }
    n = words(_sbss, _ebss);
    for (i = 0u; i < n; ++i) {
        _sbss[i] = 0u;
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
    (uintptr_t)_estack,
    (uintptr_t)ctf_reset_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
    (uintptr_t)ctf_default_handler,
};
