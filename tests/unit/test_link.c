/*
 * test_link.c - the PIL link's frames and payload codecs (fsw/link/ctf_link.c, docs/pil.md
 * §3): the frame layout and CRC against a bitwise CRC-32 written here (with its published
 * check value), payload round trips, the navigation block in chunks, the receiver's hunt for
 * the magic, a flipped bit, an
 * oversize length, wrong payload lengths and out-of-range status codes.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "ctf_link.h"

/* CRC-32 (IEEE 802.3, reflected 0xEDB88320), bit by bit */
static uint32_t crc32_bitwise(const uint8_t *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        c ^= p[i];
        for (int k = 0; k < 8; ++k)
            c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return c ^ 0xFFFFFFFFu;
}

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void test_crc_reference_check_value(void **state)
{
    (void)state;
    /* the published check value of CRC-32/ISO-HDLC: "123456789" -> 0xCBF43926 */
    assert_int_equal(crc32_bitwise((const uint8_t *)"123456789", 9), 0xCBF43926u);
}

static void test_frame_layout(void **state)
{
    (void)state;
    uint8_t payload[5] = { 1, 2, 3, 4, 5 }, frame[CTF_LINK_FRAME_MAX];
    size_t len = 0;
    assert_int_equal(
        ctf_link_encode(CTF_LINK_T_STATE, 0x01020304u, payload, 5, frame, sizeof frame, &len),
        CTF_OK);
    assert_int_equal(len, 12 + 5 + 4);
    const uint8_t head[12] = { 'C', 'T', 'F', 'L', 3, 0, 5, 0, 4, 3, 2, 1 };
    assert_memory_equal(frame, head, 12);
    assert_memory_equal(frame + 12, payload, 5);
    assert_int_equal(le32(frame + 17), crc32_bitwise(frame, 17));
}

static void push_all(ctf_link_rx_t *rx, const uint8_t *b, size_t n, int *frames,
                     ctf_link_frame_t *last, int *corrupt)
{
    for (size_t i = 0; i < n; ++i) {
        int got = 0;
        ctf_link_frame_t f;
        ctf_status_t st = ctf_link_rx_push(rx, b[i], &got, &f);
        if (st == CTF_E_INPUT_CORRUPT)
            ++*corrupt;
        else
            assert_int_equal(st, CTF_OK);
        if (got) {
            ++*frames;
            *last = f;
        }
    }
}

static void test_receiver_hunts_rejects_and_recovers(void **state)
{
    (void)state;
    uint8_t payload[CTF_LINK_STATE_BYTES], frame[CTF_LINK_FRAME_MAX];
    uint8_t junk[] = { 0x00, 'C', 'T', 'F', 'X', 'C', 'C', 'T' }; /* partial magics */
    size_t n = 0, len = 0;
    ctf_app_input_t in, out;
    memset(&in, 0, sizeof in);
    in.has_state = 1;
    in.seq = 42;
    in.tau = 0.125;
    for (int k = 0; k < CTF_NX; ++k)
        in.X[k] = (double)k - 5.5;
    /* the measurement record travels bit for bit too (docs/navigation.md §2) */
    in.measured = 1;
    in.meas.valid = CTF_MEAS_VALID_OD | CTF_MEAS_VALID_ANGLES;
    in.meas.od_tau = 0.0625;
    for (int k = 0; k < CTF_MEAS_OD_M; ++k)
        in.meas.od[k] = 1.0 / (double)(k + 3);
    in.meas.range_tau = -0.0;
    in.meas.eps = 9.25e-8;
    in.meas.angles_tau = 0.1;
    in.meas.angles[0] = -3e-5;
    in.meas.angles[1] = 0.7;
    assert_int_equal(ctf_link_pack_state(&in, payload, &n), CTF_OK);
    assert_int_equal(n, CTF_LINK_STATE_BYTES);
    assert_int_equal(ctf_link_encode(CTF_LINK_T_STATE, 9, payload, n, frame, sizeof frame, &len),
                     CTF_OK);
    ctf_link_rx_t rx;
    ctf_link_frame_t f;
    int frames = 0, corrupt = 0;
    assert_int_equal(ctf_link_rx_reset(&rx), CTF_OK);
    push_all(&rx, junk, sizeof junk, &frames, &f, &corrupt);
    push_all(&rx, frame, len, &frames, &f, &corrupt);
    assert_int_equal(frames, 1);
    assert_int_equal(corrupt, 0);
    assert_int_equal(f.type, CTF_LINK_T_STATE);
    assert_int_equal(f.seq, 9);
    assert_int_equal(ctf_link_unpack_state(f.payload, f.len, &out), CTF_OK);
    assert_int_equal(out.seq, 42);
    assert_true(out.has_state == 1 && out.resync == 0);
    assert_memory_equal(out.X, in.X, sizeof in.X);
    assert_int_equal(out.measured, 1);
    assert_int_equal(out.meas.valid, in.meas.valid);
    assert_memory_equal(&out.meas.od_tau, &in.meas.od_tau, sizeof in.meas.od_tau);
    assert_memory_equal(out.meas.od, in.meas.od, sizeof in.meas.od);
    assert_memory_equal(&out.meas.range_tau, &in.meas.range_tau, sizeof in.meas.range_tau);
    assert_memory_equal(&out.meas.eps, &in.meas.eps, sizeof in.meas.eps);
    assert_memory_equal(&out.meas.angles_tau, &in.meas.angles_tau, sizeof in.meas.angles_tau);
    assert_memory_equal(out.meas.angles, in.meas.angles, sizeof in.meas.angles);
    /* one flipped payload bit: rejected; the next good frame is received */
    frame[30] ^= 0x10;
    push_all(&rx, frame, len, &frames, &f, &corrupt);
    assert_int_equal(frames, 1);
    assert_int_equal(corrupt, 1);
    frame[30] ^= 0x10;
    push_all(&rx, frame, len, &frames, &f, &corrupt);
    assert_int_equal(frames, 2);
    /* a header with a length above the maximum: rejected at the header */
    uint8_t big[12] = { 'C', 'T', 'F', 'L', 3, 0, 0xFF, 0x00, 0, 0, 0, 0 };
    push_all(&rx, big, sizeof big, &frames, &f, &corrupt);
    assert_int_equal(corrupt, 2);
    push_all(&rx, frame, len, &frames, &f, &corrupt);
    assert_int_equal(frames, 3);
}

static void test_command_round_trip(void **state)
{
    (void)state;
    ctf_link_command_t c, d;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0;
    memset(&c, 0, sizeof c);
    for (int k = 0; k < CTF_NU; ++k)
        c.out.cmd.u[k] = ldexp(1.0 + k, -k * 100); /* down to subnormal scales */
    c.out.cmd.u[5] = -0.0;
    c.out.cmd.thrust_N[0] = 0.01;
    c.out.cmd.thrust_N[2] = -1e300;
    c.out.cmd.torque_Nm[1] = 2.5e-7;
    c.out.cmd.coulomb_cmd_N = 3.0;
    c.out.cmd.coulomb_N = 1.0 / 3.0;
    c.out.cmd.q_C[0] = -3e-6;
    c.out.cmd.flags = 0x25;
    c.out.cmd.status = CTF_E_INPUT_STALE;
    c.out.mode = CTF_MODE_HOLD;
    c.out.reason = CTF_E_INPUT_STALE;
    c.ret = CTF_E_INPUT_STALE;
    c.health.steps = 0x0102030405060708ull;
    c.health.transitions = 7;
    c.health.last_error = CTF_E_RESIDUAL;
    c.ticks = 0x00FFFFFEu;
    assert_int_equal(ctf_link_pack_command(&c, buf, &n), CTF_OK);
    assert_int_equal(n, CTF_LINK_COMMAND_BYTES);
    assert_true(n <= CTF_LINK_PAYLOAD_MAX);
    memset(&d, 0xA5, sizeof d);
    assert_int_equal(ctf_link_unpack_command(buf, n, &d), CTF_OK);
    assert_memory_equal(d.out.cmd.u, c.out.cmd.u, sizeof c.out.cmd.u); /* bits, -0.0 too */
    assert_memory_equal(d.out.cmd.thrust_N, c.out.cmd.thrust_N, sizeof c.out.cmd.thrust_N);
    assert_memory_equal(d.out.cmd.torque_Nm, c.out.cmd.torque_Nm, sizeof c.out.cmd.torque_Nm);
    assert_memory_equal(&d.out.cmd.coulomb_N, &c.out.cmd.coulomb_N, sizeof(double));
    assert_memory_equal(&d.out.cmd.coulomb_cmd_N, &c.out.cmd.coulomb_cmd_N, sizeof(double));
    assert_memory_equal(d.out.cmd.q_C, c.out.cmd.q_C, sizeof c.out.cmd.q_C);
    assert_int_equal(d.out.cmd.flags, 0x25);
    assert_int_equal(d.out.cmd.status, CTF_E_INPUT_STALE);
    assert_int_equal(d.out.mode, CTF_MODE_HOLD);
    assert_int_equal(d.out.reason, CTF_E_INPUT_STALE);
    assert_int_equal(d.ret, CTF_E_INPUT_STALE);
    assert_true(d.health.steps == 0x0102030405060708ull);
    assert_true(d.health.transitions == 7 && d.health.hold_steps == 0);
    assert_int_equal(d.health.last_error, CTF_E_RESIDUAL);
    assert_int_equal(d.ticks, 0x00FFFFFEu);
    assert_int_equal(d.out.has_nav, 0);
    assert_null(d.out.nav);
    /* has_nav, the last byte, is set only with an output to send after it */
    c.out.has_nav = 1;
    assert_int_equal(ctf_link_pack_command(&c, buf, &n), CTF_OK);
    assert_int_equal(buf[n - 1], 0);
    static ctf_nav_output_t no;
    c.out.nav = &no;
    assert_int_equal(ctf_link_pack_command(&c, buf, &n), CTF_OK);
    assert_int_equal(buf[n - 1], 1);
    assert_int_equal(ctf_link_unpack_command(buf, n, &d), CTF_OK);
    assert_int_equal(d.out.has_nav, 1);
    assert_null(d.out.nav); /* the NAV frames carry it */
    c.out.has_nav = 0;
    c.out.nav = NULL;
    assert_int_equal(ctf_link_pack_command(&c, buf, &n), CTF_OK);
    /* the first double on the wire is u[0] = 1.0, little-endian */
    const uint8_t one[8] = { 0, 0, 0, 0, 0, 0, 0xF0, 0x3F };
    assert_memory_equal(buf, one, 8);
    /* a status outside the codes is a corrupt payload field, not a cast */
    buf[8 * 15 + 4] = 0xFF; /* status (i32 after flags) */
    assert_int_equal(ctf_link_unpack_command(buf, n, &d), CTF_OK);
    assert_int_equal(d.out.cmd.status, CTF_E_INPUT_CORRUPT);
}

static uint64_t le64(const uint8_t *p)
{
    return (uint64_t)le32(p) | ((uint64_t)le32(p + 4) << 32);
}

static uint64_t bits(double v)
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    return b;
}

/* The NAV block in chunks: each chunk packed on its own, put together, decoded, equal in
 * bits to what was packed; the layout checked at offsets computed here from the field list
 * of docs/pil.md §3 (not from the codec); wrong chunks refused. */
static void test_nav_block_in_chunks(void **state)
{
    (void)state;
    static ctf_nav_output_t o, d;
    static uint8_t block[CTF_LINK_NAV_BYTES];
    ctf_app_health_t h, g;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0, total = 0;
    memset(&o, 0, sizeof o);
    memset(&h, 0, sizeof h);
    o.tau = 1.25;
    for (int k = 0; k < CTF_NAV_NXI; ++k) {
        o.xhat[k] = ldexp(1.0 + k, -40 * k); /* down to subnormal scales */
        o.scale[k] = 1e3 + k;
    }
    for (int k = 0; k < CTF_NAV_NP; ++k)
        o.p[k] = (k % 2 ? -1.0 : 1.0) / (1.0 + k);
    o.p[7] = -0.0;
    for (int k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        o.status[k] = k + 1;
        o.nis[k] = 0.5 * k;
        o.reject_run[k] = 0xFFFFFFF0u + (uint32_t)k;
        h.nav_accepted[k] = UINT64_C(0x0102030405060708) + (uint64_t)k;
        h.nav_rejected[k] = 9u + (uint64_t)k;
    }
    for (int k = 0; k < CTF_MEAS_NZ; ++k) {
        o.innov[k] = -1e-9 * k;
        o.innov_sigma[k] = 1e-6 * (k + 1);
    }
    o.resets = 3;
    o.substeps = 2;
    h.nav_unmatched_od = 4;
    h.nav_resets = UINT64_C(0xA1B2C3D4E5F60718);
    h.steps = 77;
    memset(block, 0xEE, sizeof block);
    for (uint32_t i = 0; i < CTF_LINK_NAV_CHUNKS; ++i) {
        assert_int_equal(ctf_link_pack_nav(&o, &h, i, buf, &n), CTF_OK);
        size_t want = i + 1 < CTF_LINK_NAV_CHUNKS ? CTF_LINK_NAV_CHUNK
                                                  : CTF_LINK_NAV_BYTES - i * CTF_LINK_NAV_CHUNK;
        assert_int_equal(n, 2 + want);
        assert_int_equal(buf[0], i);
        assert_int_equal(buf[1], CTF_LINK_NAV_CHUNKS);
        /* a chunk in another place, of another length or count, is refused */
        if (i + 1 < CTF_LINK_NAV_CHUNKS)
            assert_int_equal(ctf_link_unpack_nav(buf, n, i + 1, block), CTF_E_INPUT_CORRUPT);
        assert_int_equal(ctf_link_unpack_nav(buf, n - 1, i, block), CTF_E_INPUT_CORRUPT);
        buf[1]++;
        assert_int_equal(ctf_link_unpack_nav(buf, n, i, block), CTF_E_INPUT_CORRUPT);
        buf[1]--;
        assert_int_equal(ctf_link_unpack_nav(buf, n, i, block), CTF_OK);
        total += n - 2;
    }
    assert_int_equal(total, CTF_LINK_NAV_BYTES);
    assert_int_equal(ctf_link_pack_nav(&o, &h, CTF_LINK_NAV_CHUNKS, buf, &n), CTF_E_ARG);
    assert_int_equal(ctf_link_unpack_nav(buf, n, CTF_LINK_NAV_CHUNKS, block), CTF_E_ARG);
    /* the layout: tau, xhat[18], p[171], scale[18], status (i32 x3), nis[3], innov[9],
     * innov_sigma[9], reject_run (u32 x3), resets, substeps, then the u64 counters */
    const size_t off_p = 8 * (1 + 18), off_scale = off_p + 8 * 171, off_status = off_scale + 8 * 18;
    const size_t off_nis = off_status + 4 * 3, off_innov = off_nis + 8 * 3;
    const size_t off_rr = off_innov + 8 * 9 * 2, off_acc = off_rr + 4 * 5;
    assert_true(le64(block) == bits(1.25));
    assert_true(le64(block + 8 + 8 * 17) == bits(o.xhat[17]));
    assert_true(le64(block + off_p + 8 * 170) == bits(o.p[170]));
    assert_true(le64(block + off_scale) == bits(1e3));
    assert_int_equal(le32(block + off_status + 8), 3);
    assert_true(le64(block + off_nis + 16) == bits(1.0));
    assert_true(le64(block + off_innov + 8 * 9) == bits(1e-6));
    assert_int_equal(le32(block + off_rr), 0xFFFFFFF0u);
    assert_int_equal(le32(block + off_rr + 16), 2);
    assert_true(le64(block + off_acc) == UINT64_C(0x0102030405060708));
    assert_true(le64(block + CTF_LINK_NAV_BYTES - 8) == UINT64_C(0xA1B2C3D4E5F60718));
    assert_int_equal(off_acc + 8 * 8, CTF_LINK_NAV_BYTES);
    /* decoded: the same bits; h's other fields untouched */
    memset(&d, 0x5A, sizeof d);
    memset(&g, 0, sizeof g);
    g.steps = 5;
    assert_int_equal(ctf_link_decode_nav(block, &d, &g), CTF_OK);
    assert_memory_equal(&d.tau, &o.tau, sizeof o.tau);
    assert_memory_equal(d.xhat, o.xhat, sizeof o.xhat);
    assert_memory_equal(d.p, o.p, sizeof o.p); /* -0.0 too */
    assert_memory_equal(d.scale, o.scale, sizeof o.scale);
    assert_memory_equal(d.status, o.status, sizeof o.status);
    assert_memory_equal(d.nis, o.nis, sizeof o.nis);
    assert_memory_equal(d.innov, o.innov, sizeof o.innov);
    assert_memory_equal(d.innov_sigma, o.innov_sigma, sizeof o.innov_sigma);
    assert_memory_equal(d.reject_run, o.reject_run, sizeof o.reject_run);
    assert_int_equal(d.resets, 3);
    assert_int_equal(d.substeps, 2);
    assert_memory_equal(g.nav_accepted, h.nav_accepted, sizeof h.nav_accepted);
    assert_memory_equal(g.nav_rejected, h.nav_rejected, sizeof h.nav_rejected);
    assert_true(g.nav_unmatched_od == 4 && g.nav_resets == h.nav_resets);
    assert_true(g.steps == 5);
}

static void test_config_ready_round_trip_and_lengths(void **state)
{
    (void)state;
    ctf_app_config_t a, b;
    ctf_link_ready_t r, s;
    uint8_t buf[CTF_LINK_PAYLOAD_MAX];
    size_t n = 0;
    assert_int_equal(ctf_app_config_default(&a), CTF_OK);
    a.hold_steps = 3;
    assert_int_equal(ctf_link_pack_config(&a, buf, &n), CTF_OK);
    assert_int_equal(n, CTF_LINK_INIT_BYTES);
    assert_int_equal(ctf_link_unpack_config(buf, n, &b), CTF_OK);
    assert_int_equal(b.hold_steps, 3);
    assert_int_equal(b.recover_steps, a.recover_steps);
    assert_memory_equal(&b.beta_max, &a.beta_max, sizeof(double));
    assert_memory_equal(&b.x_min, &a.x_min, sizeof(double));
    assert_int_equal(ctf_link_unpack_config(buf, n - 1, &b), CTF_E_INPUT_CORRUPT);
    r.status = CTF_E_TABLE_CRC;
    r.table_addr = CTF_LINK_TABLE_ADDR;
    r.table_len = CTF_TABLE_BYTES;
    assert_int_equal(ctf_link_pack_ready(&r, buf, &n), CTF_OK);
    assert_int_equal(n, CTF_LINK_READY_BYTES);
    assert_int_equal(ctf_link_unpack_ready(buf, n, &s), CTF_OK);
    assert_int_equal(s.status, CTF_E_TABLE_CRC);
    assert_int_equal(s.table_addr, CTF_LINK_TABLE_ADDR);
    assert_int_equal(s.table_len, CTF_TABLE_BYTES);
    assert_int_equal(ctf_link_unpack_ready(buf, n + 1, &s), CTF_E_INPUT_CORRUPT);
    assert_int_equal(ctf_link_unpack_state(buf, 3, NULL), CTF_E_ARG);
    ctf_app_input_t in;
    assert_int_equal(ctf_link_unpack_state(buf, CTF_LINK_STATE_BYTES - 1, &in),
                     CTF_E_INPUT_CORRUPT);
}

static void test_encode_arguments(void **state)
{
    (void)state;
    uint8_t p[CTF_LINK_PAYLOAD_MAX + 1] = { 0 }, frame[CTF_LINK_FRAME_MAX + 8];
    size_t len = 0;
    assert_int_equal(ctf_link_encode(1, 0, p, CTF_LINK_PAYLOAD_MAX + 1, frame, sizeof frame, &len),
                     CTF_E_ARG);
    assert_int_equal(ctf_link_encode(1, 0, p, 10, frame, 12 + 10 + 3, &len), CTF_E_ARG);
    assert_int_equal(ctf_link_encode(1, 0, NULL, 1, frame, sizeof frame, &len), CTF_E_ARG);
    assert_int_equal(ctf_link_encode(1, 0, NULL, 0, frame, sizeof frame, &len), CTF_OK);
    assert_int_equal(len, 16);
    assert_int_equal(le32(frame + 12), crc32_bitwise(frame, 12));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_reference_check_value),
        cmocka_unit_test(test_frame_layout),
        cmocka_unit_test(test_receiver_hunts_rejects_and_recovers),
        cmocka_unit_test(test_command_round_trip),
        cmocka_unit_test(test_nav_block_in_chunks),
        cmocka_unit_test(test_config_ready_round_trip_and_lengths),
        cmocka_unit_test(test_encode_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
