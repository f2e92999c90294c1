/*
 * test_fsw_table.c - the parameter table (fsw/core/ctf_table.c): CRC-32 check value;
 * exact round trip of the paper table; explicit little-endian layout (bytes checked
 * against the IEEE-754 bit patterns computed here); every single-byte corruption at every
 * position (three patterns) is rejected by a format or CRC error; tables that are well
 * formed (CRC recomputed) but semantically wrong are rejected with the right status.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctf_table.h"
#include "ctf_test_fsw.h"

static ctf_table_t g_table;
static uint8_t g_buf[CTF_TABLE_BYTES + 16];
static size_t g_len;
static ctf_table_work_t g_work;

static int setup(void **state)
{
    (void)state;
    if (ctf_tf_paper_table(&g_table) != 0) {
        return -1;
    }
    return (ctf_table_encode(&g_table, g_buf, sizeof g_buf, &g_len) == CTF_OK) ? 0 : -1;
}

static void put_le32(uint8_t *p, uint32_t v)
{
    int i;
    for (i = 0; i < 4; ++i) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

static void fix_crc(uint8_t *buf, size_t len)
{
    put_le32(buf + len - 4, ctf_crc32(buf, len - 4));
}

static void test_crc_check_value(void **state)
{
    const uint8_t msg[] = "123456789";
    (void)state;
    assert_int_equal(ctf_crc32(msg, 9), 0xCBF43926u); /* CRC-32/ISO-HDLC check value */
    assert_int_equal(ctf_crc32(msg, 0), 0u);
    assert_int_equal(ctf_crc32_update(ctf_crc32(msg, 4), msg + 4, 5), 0xCBF43926u);
}

static void test_layout_and_round_trip(void **state)
{
    static ctf_table_t back;
    static uint8_t again[CTF_TABLE_BYTES];
    size_t len2 = 0, off = CTF_TABLE_HEADER_BYTES, total = 0;
    uint32_t i;
    (void)state;
    assert_int_equal(g_len, CTF_TABLE_BYTES);
    assert_int_equal(CTF_TABLE_BYTES, 9804);
    for (i = 0; i < ctf_table_field_count(); ++i) {
        total += ctf_table_field(i)->count;
    }
    assert_int_equal(total, CTF_TABLE_NREAL);
    assert_null(ctf_table_field(ctf_table_field_count()));
    assert_int_equal(ctf_table_load(g_buf, g_len, &back, &g_work), CTF_OK);
    /* every real bit-exact, in its place */
    for (i = 0; i < ctf_table_field_count(); ++i) {
        const ctf_table_field_t *f = ctf_table_field(i);
        uint32_t k;
        for (k = 0; k < f->count; ++k) {
            double a, b;
            uint64_t bits;
            int j;
            memcpy(&a, (const unsigned char *)&g_table + f->offset + 8 * (size_t)k, 8);
            memcpy(&b, (const unsigned char *)&back + f->offset + 8 * (size_t)k, 8);
            assert_memory_equal(&a, &b, 8);
            /* explicit little-endian: byte j of the file = bits 8j..8j+7 of the pattern */
            memcpy(&bits, &a, 8);
            for (j = 0; j < 8; ++j) {
                assert_int_equal(g_buf[off + 8 * (size_t)k + (size_t)j],
                                 (uint8_t)(bits >> (8 * j)));
            }
        }
        off += 8 * (size_t)f->count;
    }
    assert_int_equal(off + 4, CTF_TABLE_BYTES);
    assert_int_equal(back.ctl.design, g_table.ctl.design);
    assert_int_equal(back.ctl.sdc, g_table.ctl.sdc);
    assert_int_equal(back.feedforward, g_table.feedforward);
    /* header words */
    assert_memory_equal(g_buf, "CTF-PTBL", 8);
    assert_int_equal(g_buf[8], CTF_TABLE_VERSION);
    assert_int_equal(g_buf[9] | g_buf[10] | g_buf[11], 0);
    assert_int_equal(g_buf[12] | (g_buf[13] << 8), 9804);
    assert_int_equal(g_buf[16], 12);
    assert_int_equal(g_buf[20], 6);
    assert_int_equal(g_buf[24], 12);
    assert_int_equal(g_buf[28] | (g_buf[29] << 8), 1219);
    /* nu = 0.012150585 at byte 48 */
    {
        double nu = 0.012150585;
        uint64_t bits;
        int j;
        memcpy(&bits, &nu, 8);
        for (j = 0; j < 8; ++j) {
            assert_int_equal(g_buf[48 + j], (uint8_t)(bits >> (8 * j)));
        }
    }
    /* re-encoding gives the same bytes */
    assert_int_equal(ctf_table_encode(&back, again, sizeof again, &len2), CTF_OK);
    assert_int_equal(len2, g_len);
    assert_memory_equal(again, g_buf, g_len);
}

static int format_error(ctf_status_t st)
{
    return st == CTF_E_TABLE_SIZE || st == CTF_E_TABLE_MAGIC || st == CTF_E_TABLE_VERSION ||
           st == CTF_E_TABLE_CRC || st == CTF_E_TABLE_DIMS;
}

static void test_every_byte_flip_rejected(void **state)
{
    static uint8_t b[CTF_TABLE_BYTES];
    static ctf_table_t t;
    const uint8_t pats[] = { 0x01, 0x80, 0xFF };
    size_t pos, p, n = 0, crc = 0;
    (void)state;
    memcpy(b, g_buf, g_len);
    for (pos = 0; pos < g_len; ++pos) {
        for (p = 0; p < sizeof pats; ++p) {
            ctf_status_t st;
            b[pos] ^= pats[p];
            st = ctf_table_load(b, g_len, &t, &g_work);
            b[pos] ^= pats[p];
            if (!format_error(st)) {
                print_error("byte %zu ^ 0x%02x: load gives %d (%s)\n", pos, pats[p], (int)st,
                            ctf_status_str(st));
                fail();
            }
            crc += (st == CTF_E_TABLE_CRC);
            ++n;
        }
    }
    assert_int_equal(ctf_table_load(b, g_len, &t, &g_work), CTF_OK); /* restored */
    print_message("[ figure ] %zu single-byte corruptions of the %zu-byte table: all rejected "
                  "(%zu by the CRC)\n",
                  n, g_len, crc);
}

static void test_header_and_size_errors(void **state)
{
    static uint8_t b[CTF_TABLE_BYTES + 1];
    static ctf_table_t t;
    (void)state;
    memcpy(b, g_buf, g_len);
    assert_int_equal(ctf_table_load(b, g_len - 1, &t, &g_work), CTF_E_TABLE_SIZE);
    b[g_len] = 0;
    assert_int_equal(ctf_table_load(b, g_len + 1, &t, &g_work), CTF_E_TABLE_SIZE);
    assert_int_equal(ctf_table_load(b, 10, &t, &g_work), CTF_E_TABLE_SIZE);
    assert_int_equal(ctf_table_load(b, 0, &t, &g_work), CTF_E_TABLE_SIZE);
    put_le32(b + 8, CTF_TABLE_VERSION + 1u); /* a later version, CRC valid */
    fix_crc(b, g_len);
    assert_int_equal(ctf_table_load(b, g_len, &t, &g_work), CTF_E_TABLE_VERSION);
    memcpy(b, g_buf, g_len);
    put_le32(b + 16, 13); /* nx = 13, CRC valid */
    fix_crc(b, g_len);
    assert_int_equal(ctf_table_load(b, g_len, &t, &g_work), CTF_E_TABLE_DIMS);
    memcpy(b, g_buf, g_len);
    put_le32(b + 44, 1); /* reserved word */
    fix_crc(b, g_len);
    assert_int_equal(ctf_table_load(b, g_len, &t, &g_work), CTF_E_TABLE_DIMS);
    memcpy(b, g_buf, g_len);
    put_le32(b + 12, 9000); /* size field */
    fix_crc(b, g_len);
    assert_int_equal(ctf_table_load(b, g_len, &t, &g_work), CTF_E_TABLE_SIZE);
    assert_int_equal(ctf_table_load(NULL, g_len, &t, &g_work), CTF_E_ARG);
}

/* Encodes a mutated copy (valid CRC) and loads it. */
static ctf_status_t load_mutated(const ctf_table_t *t)
{
    static uint8_t b[CTF_TABLE_BYTES];
    static ctf_table_t back;
    size_t len = 0;
    assert_int_equal(ctf_table_encode(t, b, sizeof b, &len), CTF_OK);
    return ctf_table_load(b, len, &back, &g_work);
}

static void test_semantic_errors(void **state)
{
    static ctf_table_t t;
    double tmax = ctf_la_maxabs(&g_table.ctl.T0);
    int i;
    (void)state;
#define MUT(stmt, want)                                                                            \
    do {                                                                                           \
        t = g_table;                                                                               \
        stmt;                                                                                      \
        assert_int_equal(load_mutated(&t), (want));                                                \
    } while (0)
    MUT((void)0, CTF_OK);
    MUT(t.ctl.design = 2u, CTF_E_UNSUPPORTED);
    MUT(t.ctl.sdc = 2u, CTF_E_UNSUPPORTED);
    MUT(t.feedforward = 2u, CTF_E_TABLE_VALUE);
    MUT(t.Q[3] = NAN, CTF_E_TABLE_VALUE);
    MUT(t.ctl.S.m[0][0] = INFINITY, CTF_E_TABLE_VALUE);
    MUT(t.m = 301.0, CTF_E_TABLE_VALUE);
    MUT(t.ctl.model.b = 0.24, CTF_E_TABLE_VALUE);
    MUT(t.charge.debye_m = 0.0, CTF_E_TABLE_VALUE);
    MUT(t.thrust_N = -1.0, CTF_E_TABLE_VALUE);
    MUT(t.ctl.Rinv[7] = 0.0, CTF_E_TABLE_VALUE);
    MUT(t.X0[CTF_IX_EPS] = -1e-8, CTF_E_TABLE_VALUE);
    MUT(t.ctl.Xr[CTF_IX_BETA] = 1.5707963267948966, CTF_E_TABLE_VALUE);
    MUT(t.ctl.T0.m[0][1] += 1e-9 * tmax, CTF_E_TABLE_SYMMETRY);
    MUT(t.ctl.G0.m[6][7] = 1e-3, CTF_E_TABLE_SYMMETRY);
    MUT(t.ctl.S.m[5][2] = 1e-3, CTF_E_TABLE_SCHUR);
    MUT(for (i = 0; i < CTF_NX; ++i) t.ctl.Z.m[i][3] *= 1.0 + 1e-9, CTF_E_TABLE_SCHUR);
    MUT(t.ctl.Acl.m[9][11] *= 1.0 + 1e-6, CTF_E_TABLE_SCHUR);
    MUT(t.ctl.Acl.m[6][1] *= 1.0 + 1e-6,
        CTF_E_TABLE_MODEL); /* below the (scaled) Schur tolerance */
    MUT(t.ctl.A0.m[9][11] *= 1.0 + 1e-6, CTF_E_TABLE_MODEL);
    MUT(t.ctl.Bm0.m[9][3] *= 1.0 + 1e-6, CTF_E_TABLE_MODEL);
    MUT(t.X0[CTF_IX_X] += 1e-6, CTF_E_TABLE_MODEL);
    MUT(for (i = 0; i < CTF_NX; ++i) t.ctl.T0.m[i][i] *= 1.001, CTF_E_TABLE_MODEL);
    MUT((t.feedforward = 1u, t.Uff[5] *= 1.01), CTF_E_TABLE_MODEL);
    MUT(t.feedforward = 1u, CTF_OK);
#undef MUT
    /* an unstable 1x1 block in S (and the matching Acl) is rejected */
    t = g_table;
    for (i = 0; i + 1 < CTF_NX; ++i) {
        if (!(fabs(t.ctl.S.m[i + 1][i]) > 0.0) && (i == 0 || !(fabs(t.ctl.S.m[i][i - 1]) > 0.0))) {
            break;
        }
    }
    t.ctl.S.m[i][i] = -t.ctl.S.m[i][i];
    assert_int_equal(load_mutated(&t), CTF_E_TABLE_SCHUR);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_layout_and_round_trip),
        cmocka_unit_test(test_every_byte_flip_rejected),
        cmocka_unit_test(test_header_and_size_errors),
        cmocka_unit_test(test_semantic_errors),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
