/* mps2_an500.ld - memory map of the flight target (docs/pil.md §2): the Cortex-M7 of the
 * MPS2 AN500 board (QEMU machine mps2-an500). Code and constants in SSRAM1 at 0 (the
 * board's boot memory; the vector table is at address 0), used as flash; the parameter
 * table in its own flash region TABLE at 0x000F0000 (CTF_LINK_TABLE_ADDR, fsw/link/ctf_link.h),
 * written by the loader (QEMU: -device loader) and never by the image; 128 KiB of RAM at
 * 0x20000000 (SSRAM2/3; an STM32F7/H7-class DTCM size). The stack is the top of RAM. */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 960K
  TABLE (r)  : ORIGIN = 0x000F0000, LENGTH = 64K
  RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
}
ENTRY(ctf_reset_handler)
_estack = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.glue_7) *(.glue_7t) *(.eh_frame) } > FLASH
  .rodata : { . = ALIGN(8); *(.rodata*) . = ALIGN(8); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  /* COPY: allocated in TABLE but in no loadable segment, so the image itself writes
     nothing there (the loader's table must not overlap a segment of the image) */
  .table (COPY) : { KEEP(*(.ctf_table)) } > TABLE
  _sidata = LOADADDR(.data);
  .data : { . = ALIGN(8); _sdata = .; *(.data*) . = ALIGN(8); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { . = ALIGN(8); _sbss = .; *(.bss*) *(COMMON) . = ALIGN(8); _ebss = .; } > RAM
  /DISCARD/ : { *(.ARM.attributes) }
}
