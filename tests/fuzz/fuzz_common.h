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

/* What a target accepted, counted by each target (one definition per target file) and
 * reported by the replay (fuzz_replay_main.c; make fuzz-regress requires at least one of
 * each for every target, so that a seed set that no longer reaches the code behind the
 * checks fails instead of passing without testing anything):
 *   accepted  inputs that passed the target's check (message integrity, scenario
 *             validation, table load);
 *   nominal   accepted inputs that went through the whole path: for states a NOMINAL
 *             command from the flight application, for tables a controller step with
 *             CTF_OK; for the other targets equal to accepted;
 *   measured  for states: accepted measured states that the navigation table's application
 *             filtered (has_nav) and flew NOMINAL; 0 for the other targets. */
typedef struct {
    long accepted;
    long nominal;
    long measured;
} fuzz_counts_t;
extern fuzz_counts_t fuzz_counts;

#endif /* FUZZ_COMMON_H */
