/*
 * fuzz_common.h - shared helpers of the libFuzzer targets (tests/fuzz/fuzz_*.c, make fuzz,
 * docs/robustness.md).
 *
 * Message targets read one flag byte first: bit 0 set = recompute the message CRC before
 * the check (so the fuzzer also explores the decoder and the field checks behind the CRC,
 * which random bytes would almost never pass). FUZZ_REQUIRE aborts on a violated property,
 * which libFuzzer reports as a crash.
 */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define FUZZ_MSG_MAX 4096

#define FUZZ_REQUIRE(cond)                                                                         \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            fprintf(stderr, "fuzz: property violated: %s (%s:%d)\n", #cond, __FILE__, __LINE__);   \
            abort();                                                                               \
        }                                                                                          \
    } while (0)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#endif /* FUZZ_COMMON_H */
