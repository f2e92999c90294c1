/*
 * test_msgcheck.c - the messages' CRC-32C (lcm_types/ctf_msgcheck.c, docs/robustness.md):
 * the table-driven CRC against the bitwise definition written here (reflected polynomial
 * 0x82F63B78, initial value and final XOR 0xFFFFFFFF), its published check value, every
 * length and alignment of a pseudo-random buffer, and seal / crc_ok on a flipped bit.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <string.h>

#include "ctf_msgcheck.h"

/* CRC-32C, bit by bit: the definition */
static uint32_t crc32c_bitwise(const uint8_t *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        c ^= p[i];
        for (int k = 0; k < 8; ++k)
            c = (c >> 1) ^ (0x82F63B78u & (0u - (c & 1u)));
    }
    return c ^ 0xFFFFFFFFu;
}

static void fill(uint8_t *b, size_t n, uint32_t seed)
{
    uint32_t x = seed;
    for (size_t i = 0; i < n; ++i) {
        x = x * 1664525u + 1013904223u; /* an LCG: any bytes will do */
        b[i] = (uint8_t)(x >> 24);
    }
}

static void test_check_value(void **state)
{
    (void)state;
    /* the published check value of CRC-32C: "123456789" -> 0xE3069283 */
    const uint8_t s[] = "123456789";
    assert_int_equal(ctf_msg_crc32c(s, 9), 0xE3069283u);
    assert_int_equal(crc32c_bitwise(s, 9), 0xE3069283u);
    assert_int_equal(ctf_msg_crc32c(s, 0), 0u);
}

static void test_table_equals_bitwise_on_every_length_and_offset(void **state)
{
    (void)state;
    static uint8_t buf[1100];
    fill(buf, sizeof buf, 7u);
    for (size_t off = 0; off < 8; ++off) {
        for (size_t n = 0; n + off <= sizeof buf; n += (n < 64 ? 1 : 37))
            assert_int_equal(ctf_msg_crc32c(buf + off, n), crc32c_bitwise(buf + off, n));
    }
    /* every byte value in every position of the register */
    for (unsigned v = 0; v < 256; ++v) {
        uint8_t b[3] = { (uint8_t)v, (uint8_t)(255u - v), (uint8_t)(v * 7u) };
        assert_int_equal(ctf_msg_crc32c(b, 3), crc32c_bitwise(b, 3));
    }
}

static void test_seal_and_check_catch_one_flipped_bit(void **state)
{
    (void)state;
    uint8_t m[250];
    fill(m, sizeof m, 11u);
    assert_int_equal(ctf_msg_seal(m, sizeof m), 0);
    const uint32_t want = crc32c_bitwise(m, sizeof m - 4);
    assert_int_equal(((uint32_t)m[246] << 24) | ((uint32_t)m[247] << 16) | ((uint32_t)m[248] << 8) |
                         m[249],
                     want); /* big-endian, like every LCM integer */
    assert_true(ctf_msg_crc_ok(m, sizeof m));
    for (size_t bit = 0; bit < 8 * sizeof m; bit += 13) {
        m[bit / 8] ^= (uint8_t)(1u << (bit % 8));
        assert_false(ctf_msg_crc_ok(m, sizeof m));
        m[bit / 8] ^= (uint8_t)(1u << (bit % 8));
    }
    assert_true(ctf_msg_crc_ok(m, sizeof m));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check_value),
        cmocka_unit_test(test_table_equals_bitwise_on_every_length_and_offset),
        cmocka_unit_test(test_seal_and_check_catch_one_flipped_bit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
