/*
 * ctf_pil_target.c - QEMU as the flight target (ctf_pil_target.h, docs/pil.md).
 */
#include "ctf_pil_target.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static int64_t now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + (int64_t)ts.tv_nsec;
}

int64_t ctf_pil_ticks_to_insn(uint32_t ticks, int shift)
{
    /* with -icount shift=N every instruction advances the virtual clock by 2^N ns, and
     * SysTick counts the 25 MHz system clock of that virtual time */
    double ns_per_tick = 1e9 / CTF_PIL_SYSCLK_HZ;
    return (int64_t)llround((double)ticks * ns_per_tick / ldexp(1.0, shift));
}

/* the emulator's exit, as words */
static void describe_exit(int status, char *buf, size_t n)
{
    if (WIFEXITED(status))
        snprintf(buf, n, "exited with status %d", WEXITSTATUS(status));
    else if (WIFSIGNALED(status))
        snprintf(buf, n, "was killed by signal %d", WTERMSIG(status));
    else
        snprintf(buf, n, "stopped");
}

/* After EOF on its UART: reap the emulator and say how it ended. */
static void report_death(ctf_pil_target_t *t, const char *when)
{
    int status = 0;
    char how[64] = "closed its UART";
    for (int k = 0; k < 100 && t->pid > 0; ++k) { /* up to 1 s for the exit to be visible */
        pid_t w = waitpid(t->pid, &status, WNOHANG);
        if (w == t->pid) {
            describe_exit(status, how, sizeof how);
            t->pid = 0;
            break;
        }
        struct timespec ts = { 0, 10000000L };
        (void)nanosleep(&ts, NULL);
    }
    fprintf(stderr, "ctf-pil: the target died %s: %s %s\n", when, t->qemu, how);
}

static int write_all(ctf_pil_target_t *t, const uint8_t *buf, size_t n, int64_t deadline)
{
    size_t off = 0;
    while (off < n) {
        int ms = (int)((deadline - now_ns()) / 1000000);
        struct pollfd p = { t->to_fd, POLLOUT, 0 };
        if (ms <= 0 || poll(&p, 1, ms) <= 0) {
            fprintf(stderr, "ctf-pil: the target took no input for %.3g s (hung)\n",
                    t->link_timeout_s);
            return -1;
        }
        ssize_t w = write(t->to_fd, buf + off, n - off);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            report_death(t, "while a frame was sent");
            return -1;
        }
        off += (size_t)w;
    }
    return 0;
}

/* Reads until a frame of type `want` answering seq arrives; -1 on timeout, EOF or a bad
 * frame (with a message). */
static int read_frame(ctf_pil_target_t *t, uint16_t want, uint32_t seq, int64_t deadline,
                      double timeout_s, ctf_link_frame_t *f)
{
    for (;;) {
        while (t->in_pos < t->in_len) {
            int got = 0;
            ctf_status_t st = ctf_link_rx_push(&t->rx, t->inbuf[t->in_pos++], &got, f);
            if (st != CTF_OK) {
                fprintf(stderr, "ctf-pil: corrupt frame from the target (%s)\n",
                        ctf_status_str(st));
                return -1;
            }
            if (!got)
                continue;
            if (f->type != want || f->seq != seq) {
                fprintf(stderr,
                        "ctf-pil: unexpected frame from the target: type %u seq %u "
                        "(expected type %u seq %u)\n",
                        (unsigned)f->type, (unsigned)f->seq, (unsigned)want, (unsigned)seq);
                return -1;
            }
            return 0;
        }
        int ms = (int)((deadline - now_ns()) / 1000000);
        struct pollfd p = { t->from_fd, POLLIN, 0 };
        int r = ms > 0 ? poll(&p, 1, ms) : 0;
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0) {
            fprintf(stderr,
                    "ctf-pil: the target did not answer frame %u within %.3g s (hung); "
                    "stopping %s pid %ld\n",
                    (unsigned)seq, timeout_s, t->qemu, (long)t->pid);
            return -1;
        }
        ssize_t n = read(t->from_fd, t->inbuf, sizeof t->inbuf);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            char when[48];
            snprintf(when, sizeof when, "before answering frame %u", (unsigned)seq);
            report_death(t, when);
            return -1;
        }
        t->in_pos = 0;
        t->in_len = (size_t)n;
    }
}

static int spawn(ctf_pil_target_t *t)
{
    int to[2], from[2];
    char icount[32], loader[4200];
    if (strchr(t->table, ',') != NULL || strlen(t->table) > 4000) {
        fprintf(stderr, "ctf-pil: table path %s: no commas, at most 4000 characters\n", t->table);
        return -1;
    }
    snprintf(icount, sizeof icount, "shift=%d,sleep=off", t->icount_shift);
    snprintf(loader, sizeof loader, "loader,file=%s,addr=0x%08X,force-raw=on", t->table,
             (unsigned)CTF_LINK_TABLE_ADDR);
    char *argv[] = { (char *)t->qemu,  "-nodefaults", "-M",      "mps2-an500", "-cpu",
                     "cortex-m7",      "-display",    "none",    "-nic",       "none",
                     "-serial",        "stdio",       "-icount", icount,       "-kernel",
                     (char *)t->image, "-device",     loader,    NULL };
    if (pipe(to) != 0 || pipe(from) != 0) {
        fprintf(stderr, "ctf-pil: pipe: %s\n", strerror(errno));
        return -1;
    }
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid < 0) {
        fprintf(stderr, "ctf-pil: fork: %s\n", strerror(errno));
        return -1;
    }
    if (pid == 0) {
        /* the emulator dies with the node, whatever ends the node */
        (void)prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent)
            _exit(127);
        (void)dup2(to[0], 0);
        (void)dup2(from[1], 1);
        (void)close(to[0]);
        (void)close(to[1]);
        (void)close(from[0]);
        (void)close(from[1]);
        execvp(t->qemu, argv);
        fprintf(stderr, "ctf-pil: cannot run %s: %s\n", t->qemu, strerror(errno));
        _exit(127);
    }
    (void)close(to[0]);
    (void)close(from[1]);
    t->pid = pid;
    t->to_fd = to[1];
    t->from_fd = from[0];
    fprintf(stderr, "ctf-pil: target %s -M mps2-an500 -cpu cortex-m7 -icount %s, pid %ld\n",
            t->qemu, icount, (long)pid);
    return 0;
}

int ctf_pil_start(void *ctx, const ctf_app_config_t *cfg)
{
    ctf_pil_target_t *t = ctx;
    uint8_t payload[CTF_LINK_PAYLOAD_MAX], frame[CTF_LINK_FRAME_MAX];
    size_t n = 0, len = 0;
    ctf_link_frame_t f;
    ctf_link_ready_t ready;
    (void)signal(SIGPIPE, SIG_IGN); /* a dead emulator shows as EPIPE / EOF, not a signal */
    t->pid = 0;
    t->to_fd = t->from_fd = -1;
    t->seq = 0;
    t->in_pos = t->in_len = 0;
    memset(&t->nav_health, 0, sizeof t->nav_health);
    (void)ctf_link_rx_reset(&t->rx);
    if (spawn(t) != 0)
        return -1;
    int64_t deadline = now_ns() + (int64_t)(t->boot_timeout_s * 1e9);
    if (ctf_link_pack_config(cfg, payload, &n) != CTF_OK ||
        ctf_link_encode(CTF_LINK_T_INIT, t->seq, payload, n, frame, sizeof frame, &len) != CTF_OK ||
        write_all(t, frame, len, deadline) != 0 ||
        read_frame(t, CTF_LINK_T_READY, t->seq, deadline, t->boot_timeout_s, &f) != 0 ||
        ctf_link_unpack_ready(f.payload, f.len, &ready) != CTF_OK) {
        fprintf(stderr, "ctf-pil: the target did not start (image %s)\n", t->image);
        ctf_pil_stop(t);
        return -1;
    }
    t->seq++;
    if (ready.table_addr != CTF_LINK_TABLE_ADDR || ready.table_len != CTF_TABLE_BYTES) {
        fprintf(stderr,
                "ctf-pil: image %s reads its table at 0x%08X (%u bytes), not where it was "
                "loaded (0x%08X, %u bytes)\n",
                t->image, (unsigned)ready.table_addr, (unsigned)ready.table_len,
                (unsigned)CTF_LINK_TABLE_ADDR, (unsigned)CTF_TABLE_BYTES);
        ctf_pil_stop(t);
        return -1;
    }
    if (ready.status != CTF_OK) {
        fprintf(stderr, "ctf-pil: the target rejected table %s at 0x%08X (%u bytes): %s\n",
                t->table, (unsigned)ready.table_addr, (unsigned)ready.table_len,
                ctf_status_str(ready.status));
        ctf_pil_stop(t);
        return -1;
    }
    return 0;
}

int ctf_pil_step(void *ctx, const ctf_app_input_t *in, ctf_fsw_step_result_t *r)
{
    ctf_pil_target_t *t = ctx;
    uint8_t payload[CTF_LINK_PAYLOAD_MAX], frame[CTF_LINK_FRAME_MAX];
    size_t n = 0, len = 0;
    ctf_link_frame_t f;
    ctf_link_command_t c;
    if (t->pid <= 0)
        return -1;
    int64_t deadline = now_ns() + (int64_t)(t->link_timeout_s * 1e9);
    if (ctf_link_pack_state(in, payload, &n) != CTF_OK ||
        ctf_link_encode(CTF_LINK_T_STATE, t->seq, payload, n, frame, sizeof frame, &len) !=
            CTF_OK ||
        write_all(t, frame, len, deadline) != 0 ||
        read_frame(t, CTF_LINK_T_COMMAND, t->seq, deadline, t->link_timeout_s, &f) != 0)
        return -1;
    if (ctf_link_unpack_command(f.payload, f.len, &c) != CTF_OK) {
        fprintf(stderr, "ctf-pil: bad command payload from the target (frame %u)\n",
                (unsigned)t->seq);
        return -1;
    }
    for (uint32_t i = 0; c.out.has_nav && i < CTF_LINK_NAV_CHUNKS; ++i) {
        if (read_frame(t, CTF_LINK_T_NAV, t->seq, deadline, t->link_timeout_s, &f) != 0)
            return -1;
        if (ctf_link_unpack_nav(f.payload, f.len, i, t->nav_block) != CTF_OK) {
            fprintf(stderr, "ctf-pil: bad NAV chunk %u of frame %u from the target\n", (unsigned)i,
                    (unsigned)t->seq);
            return -1;
        }
    }
    if (c.out.has_nav && ctf_link_decode_nav(t->nav_block, &t->nav, &t->nav_health) != CTF_OK) {
        fprintf(stderr, "ctf-pil: the NAV block of frame %u does not decode\n", (unsigned)t->seq);
        return -1;
    }
    t->seq++;
    r->out = c.out;
    r->out.nav = c.out.has_nav ? &t->nav : NULL;
    r->ret = c.ret;
    r->health = c.health;
    /* the filter's counters come with its output; between filter steps they stand */
    memcpy(r->health.nav_accepted, t->nav_health.nav_accepted, sizeof r->health.nav_accepted);
    memcpy(r->health.nav_rejected, t->nav_health.nav_rejected, sizeof r->health.nav_rejected);
    r->health.nav_unmatched_od = t->nav_health.nav_unmatched_od;
    r->health.nav_resets = t->nav_health.nav_resets;
    r->insn = ctf_pil_ticks_to_insn(c.ticks, t->icount_shift);
    return 0;
}

void ctf_pil_stop(void *ctx)
{
    ctf_pil_target_t *t = ctx;
    if (t->to_fd >= 0)
        (void)close(t->to_fd);
    if (t->from_fd >= 0)
        (void)close(t->from_fd);
    t->to_fd = t->from_fd = -1;
    if (t->pid <= 0)
        return;
    int status = 0;
    (void)kill(t->pid, SIGTERM);
    for (int k = 0; k < 100; ++k) { /* up to 1 s for a clean exit, then SIGKILL */
        if (waitpid(t->pid, &status, WNOHANG) == t->pid) {
            t->pid = 0;
            return;
        }
        struct timespec ts = { 0, 10000000L };
        (void)nanosleep(&ts, NULL);
    }
    (void)kill(t->pid, SIGKILL);
    (void)waitpid(t->pid, &status, 0);
    t->pid = 0;
}
