/*
 * fuzz_link.c - libFuzzer target of the PIL link (fsw/link/ctf_link.h, docs/pil.md §3): the
 * byte stream a UART can carry, into the frame receiver and the flight target's dispatch
 * (fsw/target/ctf_target_main.c: INIT initialises the application, STATE is one
 * ctf_app_update), and the frames the host's ctf-pil decodes (COMMAND, NAV).
 *
 * Input: a flag byte, then
 * - bit 0 clear: raw bytes, pushed one by one into the receiver (the magic hunt, the length
 *   and CRC checks);
 * - bit 0 set: records [type (u8), length (u16 LE), payload], each sealed into a frame with
 *   a right CRC (ctf_link_encode, seq = the record's index) and pushed, so that the
 *   payload decoders behind the CRC are reached.
 * Properties (beside no crash and no sanitizer report): the receiver returns only OK or
 * INPUT_CORRUPT and never a frame longer than the format allows; a sealed record comes out
 * as exactly that frame (type, seq, payload); every decoded payload packs back to the same
 * bytes (COMMAND: unless a status code was out of range and so became INPUT_CORRUPT); an
 * update's output has fuzz_require_output's properties, its COMMAND round-trips, and the
 * filter's output of a measured state crosses the NAV chunks unchanged. As on the target,
 * STATE frames are flown only after a successful INIT; perfect states by the application
 * of $CTF_FUZZ_TABLE, measured ones by that of $CTF_FUZZ_NAV_TABLE (fuzz_msg.c's reason).
 * Counts per input (fuzz_common.h): accepted = a payload decoded, nominal = a state flown
 * NOMINAL, measured = a measured state flown NOMINAL whose filter output crossed the NAV
 * chunks.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctf_app.h"
#include "ctf_link.h"
#include "fuzz_app.h"
#include "fuzz_common.h"

fuzz_counts_t fuzz_counts;

static ctf_app_t g_app, g_nav_app;
static uint8_t g_table[CTF_TABLE_BYTES + 1], g_nav_table[CTF_TABLE_BYTES + 1];
static size_t g_table_len, g_nav_table_len;
static int g_ready, g_nav_ready; /* an INIT succeeded for that application */

typedef struct {
    int accepted, nominal, measured;
} input_counts_t;

static void init_once(void)
{
    static int done;
    ctf_app_config_t cfg;
    if (done)
        return;
    done = 1;
    (void)ctf_app_config_default(&cfg);
    fuzz_app_from_env(&g_app, &cfg, "CTF_FUZZ_TABLE", 0, g_table, sizeof g_table, &g_table_len);
    fuzz_app_from_env(&g_nav_app, &cfg, "CTF_FUZZ_NAV_TABLE", 1, g_nav_table, sizeof g_nav_table,
                      &g_nav_table_len);
}

/* The filter's output of an update, through the NAV chunks and back: the same bytes. */
static void nav_round_trip(const ctf_app_t *app, const ctf_app_output_t *res)
{
    static uint8_t block[CTF_LINK_NAV_BYTES], again[CTF_LINK_NAV_BYTES];
    static ctf_nav_output_t back;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    ctf_app_health_t h;
    size_t n = 0;
    for (uint32_t i = 0; i < CTF_LINK_NAV_CHUNKS; ++i) {
        FUZZ_REQUIRE(ctf_link_pack_nav(res->nav, &app->health, i, buf, &n) == CTF_OK);
        FUZZ_REQUIRE(ctf_link_unpack_nav(buf, n, i, block) == CTF_OK);
    }
    memset(&h, 0, sizeof h);
    FUZZ_REQUIRE(ctf_link_decode_nav(block, &back, &h) == CTF_OK);
    for (uint32_t i = 0; i < CTF_LINK_NAV_CHUNKS; ++i) {
        FUZZ_REQUIRE(ctf_link_pack_nav(&back, &h, i, buf, &n) == CTF_OK);
        FUZZ_REQUIRE(ctf_link_unpack_nav(buf, n, i, again) == CTF_OK);
    }
    FUZZ_REQUIRE(memcmp(block, again, sizeof block) == 0);
    FUZZ_REQUIRE(memcmp(back.xhat, res->nav->xhat, sizeof back.xhat) == 0);
    FUZZ_REQUIRE(memcmp(back.p, res->nav->p, sizeof back.p) == 0);
    FUZZ_REQUIRE(h.nav_resets == app->health.nav_resets);
}

/* The target's INIT: both applications with the frame's configuration (it may be refused). */
static void on_init(const ctf_link_frame_t *f, input_counts_t *c)
{
    ctf_app_config_t cfg;
    ctf_link_ready_t r, back;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0;
    if (ctf_link_unpack_config(f->payload, f->len, &cfg) != CTF_OK)
        return;
    c->accepted = 1;
    FUZZ_REQUIRE(ctf_link_pack_config(&cfg, buf, &n) == CTF_OK);
    FUZZ_REQUIRE(n == f->len && memcmp(buf, f->payload, n) == 0);
    r.status = ctf_app_init(&g_app, &cfg, g_table, g_table_len);
    g_ready = r.status == CTF_OK;
    g_nav_ready = ctf_app_init(&g_nav_app, &cfg, g_nav_table, g_nav_table_len) == CTF_OK;
    r.table_addr = CTF_LINK_TABLE_ADDR;
    r.table_len = (uint32_t)g_table_len;
    FUZZ_REQUIRE(ctf_link_pack_ready(&r, buf, &n) == CTF_OK && n == CTF_LINK_READY_BYTES);
    FUZZ_REQUIRE(ctf_link_unpack_ready(buf, n, &back) == CTF_OK);
    FUZZ_REQUIRE(back.status == r.status && back.table_len == r.table_len);
}

/* The target's STATE: one update, its COMMAND and NAV frames. */
static void on_state(const ctf_link_frame_t *f, input_counts_t *c)
{
    ctf_app_input_t in;
    ctf_link_command_t cmd, back;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0;
    if (ctf_link_unpack_state(f->payload, f->len, &in) != CTF_OK)
        return;
    c->accepted = 1;
    FUZZ_REQUIRE(ctf_link_pack_state(&in, buf, &n) == CTF_OK);
    /* the three flag bytes (has_state, resync; measured after X) are read as booleans:
     * the rest must come back bit for bit */
    const size_t at_measured = 2u + 8u * (2u + CTF_NX);
    FUZZ_REQUIRE(n == f->len && memcmp(buf + 2, f->payload + 2, at_measured - 2u) == 0);
    FUZZ_REQUIRE(
        memcmp(buf + at_measured + 1u, f->payload + at_measured + 1u, n - at_measured - 1u) == 0);
    ctf_app_t *app = in.measured ? &g_nav_app : &g_app;
    if (!(in.measured ? g_nav_ready : g_ready))
        return; /* the target answers no state before a successful INIT */
    memset(&cmd, 0, sizeof cmd);
    cmd.ret = ctf_app_update(app, &in, &cmd.out);
    fuzz_require_output(app, &cmd.out);
    cmd.health = app->health;
    FUZZ_REQUIRE(ctf_link_pack_command(&cmd, buf, &n) == CTF_OK && n == CTF_LINK_COMMAND_BYTES);
    FUZZ_REQUIRE(ctf_link_unpack_command(buf, n, &back) == CTF_OK);
    FUZZ_REQUIRE(memcmp(back.out.cmd.u, cmd.out.cmd.u, sizeof back.out.cmd.u) == 0);
    FUZZ_REQUIRE(back.out.mode == cmd.out.mode && back.out.reason == cmd.out.reason);
    FUZZ_REQUIRE(back.ret == cmd.ret && back.health.steps == cmd.health.steps);
    FUZZ_REQUIRE(back.out.has_nav == (cmd.out.has_nav && cmd.out.nav != NULL));
    if (cmd.out.mode != CTF_MODE_NOMINAL)
        return;
    c->nominal = 1;
    if (in.measured && cmd.out.has_nav && cmd.out.nav != NULL) {
        nav_round_trip(app, &cmd.out);
        c->measured = 1;
    }
}

/* The host's side: a COMMAND or a NAV chunk from the target. */
static void on_answer(const ctf_link_frame_t *f, input_counts_t *c)
{
    static uint8_t block[CTF_LINK_NAV_BYTES];
    static ctf_nav_output_t nav;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0;
    if (f->type == CTF_LINK_T_COMMAND) {
        ctf_link_command_t cmd;
        if (ctf_link_unpack_command(f->payload, f->len, &cmd) != CTF_OK)
            return;
        c->accepted = 1;
        static ctf_nav_output_t none;
        cmd.out.nav = cmd.out.has_nav ? &none : NULL; /* has_nav packs back only with one */
        FUZZ_REQUIRE(ctf_link_pack_command(&cmd, buf, &n) == CTF_OK && n == f->len);
        int clipped = cmd.out.cmd.status == CTF_E_INPUT_CORRUPT ||
                      cmd.out.reason == CTF_E_INPUT_CORRUPT || cmd.ret == CTF_E_INPUT_CORRUPT ||
                      cmd.health.last_error == CTF_E_INPUT_CORRUPT;
        /* the has_nav byte is read as a boolean */
        FUZZ_REQUIRE(clipped || memcmp(buf, f->payload, n - 1u) == 0);
    } else if (f->type == CTF_LINK_T_NAV && f->len >= 1u) {
        ctf_app_health_t h;
        if (ctf_link_unpack_nav(f->payload, f->len, f->payload[0], block) != CTF_OK)
            return;
        c->accepted = 1;
        memset(&h, 0, sizeof h);
        FUZZ_REQUIRE(ctf_link_decode_nav(block, &nav, &h) == CTF_OK);
        FUZZ_REQUIRE(ctf_link_pack_nav(&nav, &h, f->payload[0], buf, &n) == CTF_OK);
        FUZZ_REQUIRE(n == f->len && memcmp(buf, f->payload, n) == 0);
    }
}

static void on_frame(const ctf_link_frame_t *f, input_counts_t *c)
{
    FUZZ_REQUIRE(f->len <= CTF_LINK_PAYLOAD_MAX);
    if (f->type == CTF_LINK_T_INIT)
        on_init(f, c);
    else if (f->type == CTF_LINK_T_STATE)
        on_state(f, c);
    else
        on_answer(f, c);
}

/* Pushes n bytes; returns the frames completed (each dispatched). */
static int push(ctf_link_rx_t *rx, const uint8_t *p, size_t n, input_counts_t *c,
                ctf_link_frame_t *last)
{
    int frames = 0;
    for (size_t i = 0; i < n; ++i) {
        int got = 0;
        ctf_link_frame_t f;
        ctf_status_t st = ctf_link_rx_push(rx, p[i], &got, &f);
        FUZZ_REQUIRE(st == CTF_OK || st == CTF_E_INPUT_CORRUPT);
        if (st == CTF_OK && got) {
            ++frames;
            *last = f;
            on_frame(&f, c);
        }
    }
    return frames;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ctf_link_rx_t rx;
    static uint8_t frame[CTF_LINK_FRAME_MAX];
    input_counts_t c = { 0, 0, 0 };
    ctf_link_frame_t f;
    init_once();
    if (size < 1)
        return 0;
    FUZZ_REQUIRE(ctf_link_rx_reset(&rx) == CTF_OK);
    if ((data[0] & 1u) == 0) {
        (void)push(&rx, data + 1, size - 1, &c, &f);
    } else {
        size_t pos = 1;
        for (uint32_t seq = 0; pos + 3 <= size; ++seq) {
            uint16_t type = data[pos];
            size_t n = (size_t)data[pos + 1] | ((size_t)data[pos + 2] << 8);
            pos += 3;
            if (n > size - pos)
                n = size - pos;
            if (n > CTF_LINK_PAYLOAD_MAX)
                n = CTF_LINK_PAYLOAD_MAX;
            size_t len = 0;
            FUZZ_REQUIRE(ctf_link_encode(type, seq, data + pos, n, frame, sizeof frame, &len) ==
                         CTF_OK);
            /* a sealed frame after a whole one comes out as itself */
            FUZZ_REQUIRE(push(&rx, frame, len, &c, &f) == 1);
            FUZZ_REQUIRE(f.type == type && f.seq == seq && f.len == n);
            FUZZ_REQUIRE(memcmp(f.payload, data + pos, n) == 0);
            pos += n;
        }
    }
    fuzz_counts.accepted += c.accepted;
    fuzz_counts.nominal += c.nominal;
    fuzz_counts.measured += c.measured;
    return 0;
}
