/*
 * fuzz_table.c - libFuzzer target of the flight table loader (fsw/core/ctf_table.c through
 * ctf_fsw_init). The first byte is a flag: bit 0 set = recompute the CRC-32 of a
 * full-size table before loading (so the decoder and the value checks behind the CRC are
 * explored). Properties: never a crash or sanitizer report; the status is a table status;
 * a table that loads gives a finite command (or a documented error) for its own X0.
 */
#include <math.h>
#include <string.h>

#include "ctf_fsw.h"
#include "fuzz_common.h"

fuzz_counts_t fuzz_counts;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static uint8_t buf[CTF_TABLE_BYTES + 64];
    static ctf_fsw_t ws;
    if (size < 1 || size - 1 > sizeof buf)
        return 0;
    size_t n = size - 1;
    memcpy(buf, data + 1, n);
    if ((data[0] & 1u) != 0 && n == CTF_TABLE_BYTES) {
        uint32_t crc = ctf_crc32(buf, n - 4u);
        for (int i = 0; i < 4; ++i)
            buf[n - 4u + (size_t)i] = (uint8_t)(crc >> (8 * i));
    }
    ctf_status_t st = ctf_fsw_init(&ws, buf, n);
    FUZZ_REQUIRE(st == CTF_OK || st == CTF_E_ARG ||
                 (st >= CTF_E_TABLE_SIZE && st <= CTF_E_UNSUPPORTED));
    if (st != CTF_OK)
        return 0;
    fuzz_counts.accepted++;
    ctf_fsw_input_t in;
    ctf_fsw_output_t o;
    in.tau = 0.5;
    memcpy(in.X, ws.table.X0, sizeof in.X);
    if (ctf_fsw_step(&ws, &in, &o) == CTF_OK)
        fuzz_counts.nominal++;
    for (int i = 0; i < 3; ++i)
        FUZZ_REQUIRE(isfinite(o.thrust_N[i]));
    for (int i = 0; i < 2; ++i)
        FUZZ_REQUIRE(isfinite(o.torque_Nm[i]) && isfinite(o.q_C[i]));
    return 0;
}
