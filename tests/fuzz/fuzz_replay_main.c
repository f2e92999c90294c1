/*
 * fuzz_replay_main.c - replays files through a fuzz target without libFuzzer (make test:
 * the regression inputs tests/fuzz/regress/TARGET/ and the seeds, built with gcc and
 * ASan+UBSan). Usage: fuzz_replay_TARGET [--min-accepted N] [--min-nominal N] FILE...
 * Prints how many inputs the target accepted and how many went through its whole path
 * (fuzz_counts_t, fuzz_common.h). Exit 0 if every input ran and the minimum counts were
 * reached; 1 with no input at all (a missing or empty seed folder tests nothing) or below
 * a minimum; 2 if a file cannot be read. --min-measured N: the state target's measured
 * states flown through the filter (fuzz_counts_t.measured). A violated property aborts (exit by signal).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"

int main(int argc, char **argv)
{
    static uint8_t buf[1 << 17];
    long min_accepted = 0, min_nominal = 0, min_measured = 0;
    int n = 0, i = 1;
    for (; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--min-accepted") == 0)
            min_accepted = strtol(argv[i + 1], NULL, 10);
        else if (strcmp(argv[i], "--min-nominal") == 0)
            min_nominal = strtol(argv[i + 1], NULL, 10);
        else if (strcmp(argv[i], "--min-measured") == 0)
            min_measured = strtol(argv[i + 1], NULL, 10);
        else
            break;
    }
    for (; i < argc; ++i) {
        FILE *fp = fopen(argv[i], "rb");
        if (fp == NULL) {
            fprintf(stderr, "fuzz replay: %s: cannot open\n", argv[i]);
            return 2;
        }
        size_t len = fread(buf, 1, sizeof buf, fp);
        (void)fclose(fp);
        (void)LLVMFuzzerTestOneInput(buf, len);
        ++n;
    }
    printf("fuzz replay: %d inputs, no crash; %ld accepted (%ld through the whole path, %ld "
           "measured through the filter), %ld rejected\n",
           n, fuzz_counts.accepted, fuzz_counts.nominal, fuzz_counts.measured,
           (long)n - fuzz_counts.accepted);
    if (n == 0) {
        fprintf(stderr, "fuzz replay: no input (missing or empty seed folder?): FAILED\n");
        return 1;
    }
    if (fuzz_counts.accepted < min_accepted || fuzz_counts.nominal < min_nominal) {
        fprintf(stderr,
                "fuzz replay: %ld accepted, %ld through the whole path; at least %ld and %ld "
                "required: FAILED (the seeds no longer reach the code behind the checks)\n",
                fuzz_counts.accepted, fuzz_counts.nominal, min_accepted, min_nominal);
        return 1;
    }
    if (fuzz_counts.measured < min_measured) {
        fprintf(stderr,
                "fuzz replay: %ld measured states through the filter; at least %ld required: "
                "FAILED\n",
                fuzz_counts.measured, min_measured);
        return 1;
    }
    return 0;
}
