/* ctf_lcmio.c - see ctf_lcmio.h. */
#include "ctf_lcmio.h"

#include <errno.h>
#include <time.h>

#include "ctf_msgcheck.h"

#define CTF_LCMIO_BUF 4096      /* every ctf message is a few hundred bytes, nav_t about 2 kB */
#define CTF_LCMIO_DRAIN_MAX 256 /* messages handled at most by one late wait */

/* One static buffer per message type: encode, then lcm_publish (no allocation). */
#define CTF_LCMIO_PUBLISHER(type)                                                                  \
    int ctf_lcmio_publish_##type(lcm_t *lc, const char *chan, const ctf_##type##_t *m)             \
    {                                                                                              \
        static uint8_t buf[CTF_LCMIO_BUF];                                                         \
        int n = ctf_##type##_t_encode(buf, 0, (int)sizeof buf, m);                                 \
        if (n < 0 || ctf_msg_seal(buf, (size_t)n) != 0)                                            \
            return -1;                                                                             \
        return lcm_publish(lc, chan, buf, (unsigned int)n) == 0 ? 0 : -1;                          \
    }

CTF_LCMIO_PUBLISHER(state)
CTF_LCMIO_PUBLISHER(command)
CTF_LCMIO_PUBLISHER(truth)
CTF_LCMIO_PUBLISHER(health)
CTF_LCMIO_PUBLISHER(nav)

int64_t ctf_lcmio_now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + (int64_t)ts.tv_nsec;
}

int ctf_lcmio_wait(lcm_t *lc, int64_t deadline_ns, const volatile int *done)
{
    while (!*done) {
        int64_t left_ns = deadline_ns - ctf_lcmio_now_ns();
        if (left_ns <= 0) {
            /* past the deadline (a late caller): still drain what is queued, never block */
            for (int i = 0; i < CTF_LCMIO_DRAIN_MAX && !*done; ++i) {
                int r = lcm_handle_timeout(lc, 0);
                if (r < 0)
                    return -1;
                if (r == 0)
                    break;
            }
            return *done ? 1 : 0;
        }
        int left_ms = (int)((left_ns + 999999) / 1000000);
        if (lcm_handle_timeout(lc, left_ms) < 0)
            return -1;
    }
    return 1;
}

void ctf_lcmio_sleep_until(int64_t deadline_ns)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(deadline_ns / 1000000000LL);
    ts.tv_nsec = (long)(deadline_ns % 1000000000LL);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}
