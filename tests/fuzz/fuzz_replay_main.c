/*
 * fuzz_replay_main.c - replays files through a fuzz target without libFuzzer (make test:
 * the regression inputs tests/fuzz/regress/TARGET/ and the seeds, built with gcc and
 * ASan+UBSan). Usage: fuzz_replay_TARGET FILE...; exit 0 if every input ran.
 */
#include <stdio.h>
#include <stdlib.h>

#include "fuzz_common.h"

int main(int argc, char **argv)
{
    static uint8_t buf[1 << 17];
    int n = 0;
    for (int i = 1; i < argc; ++i) {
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
    printf("fuzz replay: %d inputs, no crash\n", n);
    return 0;
}
