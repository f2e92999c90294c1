/*
 * ctf_faultproxy_main.c - ctf-faultproxy, the fault-injection node of SIL runs
 * (docs/robustness.md).
 *
 *   ctf-faultproxy [--lcm-url URL] [--seed S] [--reorder-max-ms M]
 *                  --chan IN OUT DROP DUP REORDER DELAY_MS CORRUPT CUT_FROM CUT_TO  (1-4 times)
 *
 * For each --chan it subscribes to channel IN and republishes every message on channel OUT
 * after the faults, decided per message with a seeded generator (one stream per channel,
 * so a run is reproducible for the same message sequence):
 *   CUT_FROM CUT_TO  messages with index i (0-based, per channel) in [CUT_FROM, CUT_TO) are
 *                    removed (a link outage; -1 -1: none)
 *   DROP             fraction of messages removed
 *   CORRUPT          fraction with one bit flipped (uniform over the message's bits)
 *   DUP              fraction sent twice
 *   DELAY_MS         every message is held this long [ms] before it is sent
 *   REORDER          fraction held back until the next message of the channel has been sent
 *                    (so that one overtakes it), at most --reorder-max-ms (default 200)
 * The nodes are told to listen on OUT (ctf-fsw --state-chan, ctf-sim --command-chan), so
 * the log has both the sent (IN) and the delivered (OUT) streams. On SIGINT/SIGTERM it
 * prints one line per channel on stderr and exits 0:
 *   ctf-faultproxy: IN->OUT in N out N cut N dropped N corrupted N duplicated N reordered N
 * Static buffers only; exit 2 on bad arguments, 5 on an LCM failure.
 */
#include <lcm/lcm.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_lcmio.h"

#define MAX_CHANS 4
#define QUEUE_SLOTS 256
#define MSG_MAX 2048

typedef struct {
    int used;
    int held;           /* reorder: waits for the next message of the channel */
    int64_t release_ns; /* when to send (held: the latest time) */
    uint64_t order;     /* enqueue order (FIFO among equal release times) */
    size_t len;
    uint8_t data[MSG_MAX];
} slot_t;

typedef struct {
    const char *in, *out;
    double drop, dup, reorder, corrupt;
    double delay_ms;
    long cut_from, cut_to;
    uint64_t rng;
    long n_in, n_out, n_cut, n_drop, n_corrupt, n_dup, n_reorder, n_overflow;
    slot_t q[QUEUE_SLOTS];
} chan_t;

static chan_t g_ch[MAX_CHANS];
static int g_nch;
static lcm_t *g_lc;
static uint64_t g_order;
static double g_reorder_max_ms = 200.0;
static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* splitmix64: small, seedable, good enough to pick faults */
static uint64_t next_u64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform(uint64_t *s)
{
    return (double)(next_u64(s) >> 11) * (1.0 / 9007199254740992.0);
}

static int enqueue(chan_t *c, const uint8_t *data, size_t len, int held, int64_t now)
{
    for (int i = 0; i < QUEUE_SLOTS; ++i) {
        slot_t *s = &c->q[i];
        if (s->used)
            continue;
        s->used = 1;
        s->held = held;
        s->release_ns =
            now + (int64_t)(c->delay_ms * 1e6) + (held ? (int64_t)(g_reorder_max_ms * 1e6) : 0);
        s->order = g_order++;
        s->len = len;
        memcpy(s->data, data, len);
        return 0;
    }
    c->n_overflow++;
    return -1;
}

static void on_msg(const lcm_recv_buf_t *rb, const char *chan, void *user)
{
    (void)chan;
    chan_t *c = (chan_t *)user;
    static uint8_t buf[MSG_MAX];
    long idx = c->n_in++;
    /* four draws per message whatever happens, so later decisions do not shift */
    double u_drop = uniform(&c->rng), u_cor = uniform(&c->rng), u_dup = uniform(&c->rng);
    double u_reo = uniform(&c->rng);
    uint64_t bit = next_u64(&c->rng);
    if (idx >= c->cut_from && idx < c->cut_to) {
        c->n_cut++;
        return;
    }
    if (u_drop < c->drop) {
        c->n_drop++;
        return;
    }
    if (rb->data_size > MSG_MAX) {
        c->n_overflow++;
        return;
    }
    size_t len = rb->data_size;
    memcpy(buf, rb->data, len);
    if (u_cor < c->corrupt && len > 0) {
        uint64_t b = bit % (uint64_t)(len * 8u);
        buf[b / 8u] ^= (uint8_t)(1u << (b % 8u));
        c->n_corrupt++;
    }
    int64_t now = ctf_lcmio_now_ns();
    int held = u_reo < c->reorder;
    if (held)
        c->n_reorder++;
    (void)enqueue(c, buf, len, held, now);
    if (u_dup < c->dup) {
        c->n_dup++;
        (void)enqueue(c, buf, len, 0, now);
    }
}

static void publish_slot(chan_t *c, slot_t *s)
{
    if (lcm_publish(g_lc, c->out, s->data, (unsigned int)s->len) == 0)
        c->n_out++;
    s->used = 0;
}

/* Sends every due message in release order; after each non-held one, the channel's held
 * messages follow (they have been overtaken). Returns the next release time. */
static int64_t release_due(int64_t now)
{
    int64_t next = now + 50000000LL;
    for (int guard = 0; guard < MAX_CHANS * QUEUE_SLOTS; ++guard) {
        chan_t *bc = NULL;
        slot_t *bs = NULL;
        for (int k = 0; k < g_nch; ++k) {
            for (int i = 0; i < QUEUE_SLOTS; ++i) {
                slot_t *s = &g_ch[k].q[i];
                if (!s->used || s->release_ns > now)
                    continue;
                if (bs == NULL || s->release_ns < bs->release_ns ||
                    (s->release_ns == bs->release_ns && s->order < bs->order)) {
                    bc = &g_ch[k];
                    bs = s;
                }
            }
        }
        if (bs == NULL)
            break;
        int was_held = bs->held;
        publish_slot(bc, bs);
        if (!was_held) {
            for (int i = 0; i < QUEUE_SLOTS; ++i) {
                if (bc->q[i].used && bc->q[i].held)
                    publish_slot(bc, &bc->q[i]);
            }
        }
    }
    for (int k = 0; k < g_nch; ++k) {
        for (int i = 0; i < QUEUE_SLOTS; ++i) {
            if (g_ch[k].q[i].used && g_ch[k].q[i].release_ns < next)
                next = g_ch[k].q[i].release_ns;
        }
    }
    return next;
}

static int parse_num(const char *s, double lo, double hi, double *v)
{
    char *end = NULL;
    double x = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(x) || x < lo || x > hi)
        return -1;
    *v = x;
    return 0;
}

static void usage(void)
{
    fprintf(stderr,
            "usage: ctf-faultproxy [--lcm-url URL] [--seed S] [--reorder-max-ms M]\n"
            "  --chan IN OUT DROP DUP REORDER DELAY_MS CORRUPT CUT_FROM CUT_TO (1-4 times)\n");
}

int main(int argc, char **argv)
{
    const char *url = NULL;
    double seed = 1.0;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        if (strcmp(a, "--lcm-url") == 0 && i + 1 < argc) {
            url = argv[++i];
        } else if (strcmp(a, "--seed") == 0 && i + 1 < argc) {
            if (parse_num(argv[++i], 0.0, 9007199254740992.0, &seed) != 0)
                goto bad;
        } else if (strcmp(a, "--reorder-max-ms") == 0 && i + 1 < argc) {
            if (parse_num(argv[++i], 0.0, 1e6, &g_reorder_max_ms) != 0)
                goto bad;
        } else if (strcmp(a, "--chan") == 0 && i + 9 < argc && g_nch < MAX_CHANS) {
            chan_t *c = &g_ch[g_nch];
            double cf = 0.0, ct = 0.0;
            c->in = argv[i + 1];
            c->out = argv[i + 2];
            if (parse_num(argv[i + 3], 0.0, 1.0, &c->drop) != 0 ||
                parse_num(argv[i + 4], 0.0, 1.0, &c->dup) != 0 ||
                parse_num(argv[i + 5], 0.0, 1.0, &c->reorder) != 0 ||
                parse_num(argv[i + 6], 0.0, 1e6, &c->delay_ms) != 0 ||
                parse_num(argv[i + 7], 0.0, 1.0, &c->corrupt) != 0 ||
                parse_num(argv[i + 8], -1.0, 1e15, &cf) != 0 ||
                parse_num(argv[i + 9], -1.0, 1e15, &ct) != 0 || strcmp(c->in, c->out) == 0) {
                goto bad;
            }
            c->cut_from = (long)cf;
            c->cut_to = (long)ct;
            c->rng = (uint64_t)seed * (uint64_t)1000003 + (uint64_t)g_nch;
            ++g_nch;
            i += 9;
        } else {
            goto bad;
        }
    }
    if (g_nch == 0)
        goto bad;
    g_lc = lcm_create(url);
    if (g_lc == NULL) {
        fprintf(stderr, "ctf-faultproxy: cannot open LCM\n");
        return 5;
    }
    for (int k = 0; k < g_nch; ++k)
        (void)lcm_subscribe(g_lc, g_ch[k].in, on_msg, &g_ch[k]);
    (void)signal(SIGINT, on_signal);
    (void)signal(SIGTERM, on_signal);
    fprintf(stderr, "ctf-faultproxy: ready, %d channels, seed %.0f\n", g_nch, seed);
    while (!g_stop) {
        int64_t now = ctf_lcmio_now_ns();
        int64_t next = release_due(now);
        int64_t wait_ns = next - ctf_lcmio_now_ns();
        int ms = wait_ns <= 0 ? 0 : (int)((wait_ns + 999999) / 1000000);
        if (ms > 0 || wait_ns > 0) {
            if (lcm_handle_timeout(g_lc, ms > 50 ? 50 : ms) < 0)
                break;
        }
    }
    for (int k = 0; k < g_nch; ++k) {
        const chan_t *c = &g_ch[k];
        fprintf(stderr,
                "ctf-faultproxy: %s->%s in %ld out %ld cut %ld dropped %ld corrupted %ld "
                "duplicated %ld reordered %ld overflow %ld\n",
                c->in, c->out, c->n_in, c->n_out, c->n_cut, c->n_drop, c->n_corrupt, c->n_dup,
                c->n_reorder, c->n_overflow);
    }
    lcm_destroy(g_lc);
    return 0;
bad:
    usage();
    return 2;
}
