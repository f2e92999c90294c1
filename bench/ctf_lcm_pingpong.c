/*
 * ctf_lcm_pingpong.c - `ctf-lcm-pingpong`: the raw LCM round-trip rate, for comparison
 * with the lockstep SIL rate (`make bench`, docs/performance.md). Run inside the
 * harness's private network namespace only (bench/bench.py uses ctfsil.netns).
 *
 *   ctf-lcm-pingpong echo  --lcm-url URL        answers every PING with a PONG of the
 *                                               same bytes; exits on a PING of seq -1
 *   ctf-lcm-pingpong drive --lcm-url URL --n N [--bytes B]
 *       publishes PING k (B bytes, default 160: about a ctf.state_t), waits for PONG k
 *       (1 s timeout, then re-send), N times; prints {"round_trips", "wall_s", "rate_hz"}.
 * The same LCM C library and one publish + one handle per direction, as the SIL nodes.
 */
#include <lcm/lcm.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <time.h>

static lcm_t *g_lc;
static int64_t g_got = -2;
static int g_done;

static double now_s(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int64_t seq_of(const lcm_recv_buf_t *rb)
{
    int64_t k = 0;
    if (rb->data_size >= 8)
        memcpy(&k, rb->data, 8);
    return k;
}

static void on_ping(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void)ch;
    (void)u;
    if (seq_of(rb) < 0) {
        g_done = 1;
        return;
    }
    (void)lcm_publish(g_lc, "PP_PONG", rb->data, rb->data_size);
}

static void on_pong(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void)ch;
    (void)u;
    g_got = seq_of(rb);
}

static int wait_fd(double timeout_s)
{
    int fd = lcm_get_fileno(g_lc);
    fd_set fs;
    struct timeval tv;
    FD_ZERO(&fs);
    FD_SET(fd, &fs);
    tv.tv_sec = (long)timeout_s;
    tv.tv_usec = (long)((timeout_s - (double)tv.tv_sec) * 1e6);
    int r = select(fd + 1, &fs, NULL, NULL, &tv);
    if (r > 0)
        return lcm_handle(g_lc);
    return r; /* 0: timeout */
}

int main(int argc, char **argv)
{
    const char *url = NULL;
    long n = 10000, bytes = 160;
    for (int i = 2; i + 1 < argc; ++i) {
        if (strcmp(argv[i], "--lcm-url") == 0)
            url = argv[i + 1];
        if (strcmp(argv[i], "--n") == 0)
            n = strtol(argv[i + 1], NULL, 10);
        if (strcmp(argv[i], "--bytes") == 0)
            bytes = strtol(argv[i + 1], NULL, 10);
    }
    if (argc < 2 || bytes < 8 || bytes > 65000) {
        fprintf(stderr, "usage: ctf-lcm-pingpong echo|drive --lcm-url URL [--n N] [--bytes B]\n");
        return 2;
    }
    g_lc = lcm_create(url);
    if (g_lc == NULL) {
        fprintf(stderr, "ctf-lcm-pingpong: cannot open LCM\n");
        return 5;
    }
    if (strcmp(argv[1], "echo") == 0) {
        (void)lcm_subscribe(g_lc, "PP_PING", on_ping, NULL);
        (void)lcm_publish(g_lc, "PP_READY", "1", 1);
        double end = now_s() + 600.0;
        while (!g_done && now_s() < end)
            (void)wait_fd(0.1);
        lcm_destroy(g_lc);
        return g_done ? 0 : 3;
    }
    unsigned char *msg = calloc((size_t)bytes, 1);
    if (msg == NULL)
        return 5;
    (void)lcm_subscribe(g_lc, "PP_PONG", on_pong, NULL);
    long resends = 0;
    double t0 = now_s();
    for (int64_t k = 0; k < n; ++k) {
        memcpy(msg, &k, 8);
        int tries = 0;
        for (; tries < 10 && g_got != k; ++tries) {
            if (tries)
                resends++;
            (void)lcm_publish(g_lc, "PP_PING", msg, (unsigned)bytes);
            double end = now_s() + 1.0;
            while (g_got != k && now_s() < end)
                (void)wait_fd(end - now_s());
        }
        if (g_got != k) {
            fprintf(stderr, "ctf-lcm-pingpong: no PONG for %lld\n", (long long)k);
            return 3;
        }
    }
    double wall = now_s() - t0;
    int64_t stop = -1;
    memcpy(msg, &stop, 8);
    for (int i = 0; i < 5; ++i)
        (void)lcm_publish(g_lc, "PP_PING", msg, (unsigned)bytes);
    printf("{\"round_trips\": %ld, \"bytes\": %ld, \"wall_s\": %.6f, \"rate_hz\": %.1f, "
           "\"resends\": %ld}\n",
           n, bytes, wall, (double)n / wall, resends);
    free(msg);
    lcm_destroy(g_lc);
    return 0;
}
