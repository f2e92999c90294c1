/*
 * ctf_lcmio.h - LCM transport helpers for the ctf messages, shared by the two nodes' mains.
 *
 * lcm-gen's ctf_<type>_publish() allocates a buffer on every call; these encode into a
 * static buffer of the message's fixed size and call lcm_publish(), so a node allocates
 * nothing per message. Messages have fixed-size fields only, so decoding allocates nothing.
 * Each message is sealed with its CRC (ctf_msgcheck.h) before it is sent.
 * Not reentrant (one static buffer per type): call from one thread.
 */
#ifndef CTF_LCMIO_H
#define CTF_LCMIO_H

#include <stdint.h>
#include <lcm/lcm.h>

#include "ctf_command_t.h"
#include "ctf_health_t.h"
#include "ctf_nav_t.h"
#include "ctf_state_t.h"
#include "ctf_truth_t.h"

#define CTF_CHAN_STATE "CTF_STATE"
#define CTF_CHAN_COMMAND "CTF_COMMAND"
#define CTF_CHAN_TRUTH "CTF_TRUTH"
#define CTF_CHAN_HEALTH "CTF_HEALTH"
#define CTF_CHAN_NAV "CTF_NAV"

/* The isolated default for a run inside a private network namespace (docs/sil.md). */
#define CTF_LCM_URL_NETNS "udpm://239.255.76.67:7667?ttl=0"

/* 0 on success, -1 if the message does not fit or lcm_publish fails. */
int ctf_lcmio_publish_state(lcm_t *lc, const char *chan, const ctf_state_t *m);
int ctf_lcmio_publish_command(lcm_t *lc, const char *chan, const ctf_command_t *m);
int ctf_lcmio_publish_truth(lcm_t *lc, const char *chan, const ctf_truth_t *m);
int ctf_lcmio_publish_health(lcm_t *lc, const char *chan, const ctf_health_t *m);
int ctf_lcmio_publish_nav(lcm_t *lc, const char *chan, const ctf_nav_t *m);

/* CLOCK_MONOTONIC in nanoseconds. */
int64_t ctf_lcmio_now_ns(void);

/* Dispatches incoming messages until deadline_ns (CLOCK_MONOTONIC) or until *done becomes
 * non-zero (set by a handler). Returns 1 if *done, 0 at the deadline, -1 on an LCM error.
 * Called after its deadline it still handles the messages already queued, without blocking. */
int ctf_lcmio_wait(lcm_t *lc, int64_t deadline_ns, const volatile int *done);

/* Sleeps until the absolute CLOCK_MONOTONIC time deadline_ns (clock_nanosleep, TIMER_ABSTIME). */
void ctf_lcmio_sleep_until(int64_t deadline_ns);

#endif /* CTF_LCMIO_H */
