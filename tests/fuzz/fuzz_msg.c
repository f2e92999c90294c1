/*
 * fuzz_msg.c - libFuzzer target of one message type's integrity check (ctf_msgcheck.h),
 * compiled once per type with -DFUZZ_TYPE=state|command|truth|health. Properties: never a
 * crash or sanitizer report; an accepted message re-encodes to the same bytes (the decoder
 * read exactly what was sent) and satisfies the documented field checks.
 * For states, an accepted message also goes through the flight application's entry point
 * (ctf_app_update): a perfect state with the table named by $CTF_FUZZ_TABLE, a measured one
 * (FLAG_MEASURED) with the navigation table named by $CTF_FUZZ_NAV_TABLE, each in its own
 * application, so that the onboard filter is fuzzed with what a hostile bus can carry and
 * a measured state does not put the perfect-state application in SAFE (NAV_CONFIG) for
 * the inputs after it. The command must be finite. A missing or invalid table is an error
 * (the target would otherwise only ever reach SAFE and test nothing of the controller).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_app.h"
#include "ctf_msgcheck.h"
#include "fuzz_app.h"
#include "fuzz_common.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define MSG_T CAT(CAT(ctf_, FUZZ_TYPE), _t)
#define CHECK CAT(ctf_msg_check_, FUZZ_TYPE)
#define ENCODE CAT(MSG_T, _encode)

fuzz_counts_t fuzz_counts;

#if FUZZ_IS_STATE
static ctf_app_t g_app;     /* perfect states: $CTF_FUZZ_TABLE */
static ctf_app_t g_nav_app; /* measured states: $CTF_FUZZ_NAV_TABLE */
static uint8_t g_table[CTF_TABLE_BYTES + 1];

static void app_from_env(ctf_app_t *app, const char *var, int want_nav)
{
    ctf_app_config_t cfg;
    size_t n = 0;
    (void)ctf_app_config_default(&cfg);
    fuzz_app_from_env(app, &cfg, var, want_nav, g_table, sizeof g_table, &n);
}
#endif

static void init_once(void)
{
#if FUZZ_IS_STATE
    static int done;
    if (done)
        return;
    done = 1;
    app_from_env(&g_app, "CTF_FUZZ_TABLE", 0);
    app_from_env(&g_nav_app, "CTF_FUZZ_NAV_TABLE", 1);
#endif
}

#if FUZZ_IS_STATE
static void state_through_modes(const ctf_state_t *m)
{
    ctf_app_input_t in;
    ctf_app_output_t res;
    in.has_state = 1;
    /* start the history again now and then, so that later inputs are not all "old" */
    in.resync = (m->seq & 7) == 0;
    in.seq = m->seq;
    in.tau = m->tau;
    memcpy(in.X, m->x, sizeof in.X);
    /* the measurements as the flight node decodes them (docs/navigation.md §2) */
    memset(&in.meas, 0, sizeof in.meas);
    in.measured = (m->flags & CTF_STATE_T_FLAG_MEASURED) != 0;
    if (in.measured) {
        in.meas.valid = (uint32_t)(uint8_t)m->valid & CTF_MEAS_VALID_ALL;
        in.meas.od_tau = m->od_tau;
        memcpy(in.meas.od, m->od, sizeof in.meas.od);
        in.meas.range_tau = m->range_tau;
        in.meas.eps = m->range_eps;
        in.meas.angles_tau = m->angles_tau;
        memcpy(in.meas.angles, m->angles, sizeof in.meas.angles);
    }
    ctf_app_t *app = in.measured ? &g_nav_app : &g_app;
    (void)ctf_app_update(app, &in, &res);
    fuzz_require_output(app, &res);
    if (res.mode == CTF_MODE_NOMINAL)
        fuzz_counts.nominal++;
    if (in.measured && res.mode == CTF_MODE_NOMINAL && res.has_nav)
        fuzz_counts.measured++; /* the filter ran on it and the controller flew its estimate */
}
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static uint8_t buf[FUZZ_MSG_MAX];
    static uint8_t again[FUZZ_MSG_MAX];
    MSG_T m;
    init_once();
    if (size < 1 || size - 1 > sizeof buf)
        return 0;
    size_t n = size - 1;
    memcpy(buf, data + 1, n);
    if ((data[0] & 1u) != 0 && n >= 12)
        (void)ctf_msg_seal(buf, n);
    ctf_msg_status_t st = CHECK(buf, n, &m);
    FUZZ_REQUIRE(st >= CTF_MSG_OK && st <= CTF_MSG_EFIELD);
    FUZZ_REQUIRE(ctf_msg_status_str(st) != NULL);
    if (st != CTF_MSG_OK)
        return 0;
    int k = ENCODE(again, 0, (int)sizeof again, &m);
    FUZZ_REQUIRE(k == (int)n);
    FUZZ_REQUIRE(memcmp(again, buf, n) == 0);
    FUZZ_REQUIRE(m.seq >= 0);
    fuzz_counts.accepted++;
#if FUZZ_IS_STATE
    state_through_modes(&m);
#else
    fuzz_counts.nominal++;
#endif
    return 0;
}
