/*
 * ctf_target_table.c - the parameter table's place in flash (mps2_an500.ld, region TABLE,
 * docs/pil.md §2). The image holds no table bytes: the loader writes the table file there,
 * and ctf_app_init validates it (size, magic, CRC, values) before the first step. Alone in
 * its file so that no reader of it can assume the zero initial value.
 */
#include "ctf_target.h"

__attribute__((section(".ctf_table"), used)) const uint8_t ctf_target_table[CTF_TABLE_BYTES];
