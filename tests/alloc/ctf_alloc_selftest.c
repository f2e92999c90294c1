/*
 * ctf_alloc_selftest.c - proves that the allocation counter (ctf_alloc_count.c) sees an
 * allocation made by the node's thread after start-up: start-up (one lcm_handle_timeout on
 * an LCM memq instance), then argv[1] mallocs, then one more lcm_handle_timeout (the end
 * of the window). Run with LD_PRELOAD=ctf_alloc_count.so; main_steady must be argv[1].
 */
#include <lcm/lcm.h>
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
    long n = argc > 1 ? strtol(argv[1], NULL, 10) : 1;
    static void *keep[64];
    lcm_t *lc = lcm_create("memq://");
    if (lc == NULL || n < 0 || n > 64)
        return 2;
    (void)lcm_handle_timeout(lc, 0);
    for (long i = 0; i < n; ++i) {
        keep[i] = malloc(16);
        if (keep[i] == NULL)
            return 2;
    }
    (void)lcm_handle_timeout(lc, 0);
    for (long i = 0; i < n; ++i)
        free(keep[i]);
    lcm_destroy(lc);
    return 0;
}
