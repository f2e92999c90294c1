/*
 * ctf_alloc_count.c - an LD_PRELOAD shim that counts heap allocations of a process
 * (tests/py/test_robust.py: the flight node allocates nothing after start-up).
 *
 * It interposes malloc, calloc, realloc, aligned_alloc, posix_memalign and free
 * (forwarding to the next definition, found with dlsym(RTLD_NEXT)), and lcm_handle_timeout:
 * the return of the first lcm_handle_timeout marks the end of start-up (the node has read
 * its table, made its LCM instance and subscribed, and LCM has started its receive thread;
 * from then on the node only waits, steps and publishes). The steady-state window ends at
 * the entry of the last lcm_handle_timeout (after it: shutdown). At exit it writes to the
 * file named by CTF_ALLOC_REPORT:
 *   startup_allocs N    (before the end of start-up, all threads)
 *   main_steady N       (in the window, by the node's own thread: the one that calls
 *                        lcm_handle_timeout, where every step runs)
 *   other_steady N      (in the window, by other threads: LCM's receive thread, which
 *                        allocates once per channel name it sees for the first time)
 *   handle_calls N
 * dlsym itself may call calloc before the real one is known: those few calls are served
 * from a static arena (and counted as start-up).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct _lcm_t lcm_t;

static void *(*real_malloc)(size_t);
static void *(*real_calloc)(size_t, size_t);
static void *(*real_realloc)(void *, size_t);
static void (*real_free)(void *);
static void *(*real_aligned_alloc)(size_t, size_t);
static int (*real_posix_memalign)(void **, size_t, size_t);
static int (*real_handle_timeout)(lcm_t *, int);

static volatile long g_startup, g_handles;
static volatile long g_main_run, g_other_run, g_main_at_last, g_other_at_last;
static __thread int t_is_main;
static volatile int g_started;
static char g_arena[65536];
static size_t g_arena_used;
static int g_resolving;

static void resolve(void)
{
    if (real_malloc != NULL || g_resolving)
        return;
    g_resolving = 1;
    real_calloc = (void *(*)(size_t, size_t))dlsym(RTLD_NEXT, "calloc");
    real_malloc = (void *(*)(size_t))dlsym(RTLD_NEXT, "malloc");
    real_realloc = (void *(*)(void *, size_t))dlsym(RTLD_NEXT, "realloc");
    real_free = (void (*)(void *))dlsym(RTLD_NEXT, "free");
    real_aligned_alloc = (void *(*)(size_t, size_t))dlsym(RTLD_NEXT, "aligned_alloc");
    real_posix_memalign = (int (*)(void **, size_t, size_t))dlsym(RTLD_NEXT, "posix_memalign");
    g_resolving = 0;
}

static void count(void)
{
    if (!g_started)
        __atomic_add_fetch(&g_startup, 1, __ATOMIC_RELAXED);
    else if (t_is_main)
        __atomic_add_fetch(&g_main_run, 1, __ATOMIC_RELAXED);
    else
        __atomic_add_fetch(&g_other_run, 1, __ATOMIC_RELAXED);
}

static int in_arena(const void *p)
{
    return (const char *)p >= g_arena && (const char *)p < g_arena + sizeof g_arena;
}

static void *arena_alloc(size_t n)
{
    size_t a = (n + 15u) & ~(size_t)15u;
    if (g_arena_used + a > sizeof g_arena)
        return NULL;
    void *p = g_arena + g_arena_used;
    g_arena_used += a;
    memset(p, 0, a);
    return p;
}

void *malloc(size_t n)
{
    resolve();
    if (real_malloc == NULL)
        return arena_alloc(n);
    count();
    return real_malloc(n);
}

void *calloc(size_t a, size_t b)
{
    resolve();
    if (real_calloc == NULL)
        return arena_alloc(a * b);
    count();
    return real_calloc(a, b);
}

void *realloc(void *p, size_t n)
{
    resolve();
    count();
    if (in_arena(p)) {
        void *q = real_malloc(n);
        if (q != NULL)
            memcpy(q, p, n);
        return q;
    }
    return real_realloc(p, n);
}

void *aligned_alloc(size_t al, size_t n)
{
    resolve();
    count();
    return real_aligned_alloc(al, n);
}

int posix_memalign(void **p, size_t al, size_t n)
{
    resolve();
    count();
    return real_posix_memalign(p, al, n);
}

void free(void *p)
{
    if (p == NULL || in_arena(p))
        return;
    resolve();
    real_free(p);
}

int lcm_handle_timeout(lcm_t *lc, int ms)
{
    if (real_handle_timeout == NULL) {
        real_handle_timeout = (int (*)(lcm_t *, int))dlsym(RTLD_NEXT, "lcm_handle_timeout");
    }
    t_is_main = 1;
    g_handles++;
    g_main_at_last = g_main_run;
    g_other_at_last = g_other_run;
    int r = real_handle_timeout(lc, ms);
    g_started = 1; /* start-up ends when the first call returns */
    return r;
}

__attribute__((destructor)) static void report(void)
{
    const char *path = getenv("CTF_ALLOC_REPORT");
    if (path == NULL)
        return;
    FILE *fp = fopen(path, "w");
    if (fp == NULL)
        return;
    fprintf(fp, "startup_allocs %ld\nmain_steady %ld\nother_steady %ld\nhandle_calls %ld\n",
            (long)g_startup, (long)g_main_at_last, (long)g_other_at_last, (long)g_handles);
    (void)fclose(fp);
}
