/* ctf_msgcheck.c - see ctf_msgcheck.h. */
#include "ctf_msgcheck.h"

#include <math.h>
#include <string.h>

/* CRC-32C (reflected polynomial 0x82F63B78, ctf_msgcheck.h), eight bytes per round
 * ("slicing by 8"). T0[i] is the register after shifting the byte i through it eight times,
 * s^8(i) with s(c) = (c >> 1) ^ (0x82F63B78 if c & 1); Tk[i] = (T(k-1)[i] >> 8) ^
 * T0[T(k-1)[i] & 0xFF] is the same followed by k zero bytes, so one round folds eight message
 * bytes with eight lookups. The tables are derived from the polynomial on the first call
 * (the nodes call it from one thread). The CRC is computed twice per message, by the sender
 * and the receiver, four times per lockstep step on the loop's path; bit by bit it took
 * several microseconds of every step. tests/unit/test_msgcheck.c checks it against the
 * bitwise definition on every length and offset and the published check value. */
#define CRC32C_POLY 0x82F63B78u
static uint32_t crc32c_t[8][256];
static int crc32c_ready;

static void crc32c_init(void)
{
    for (uint32_t i = 0; i < 256u; ++i) {
        uint32_t c = i;
        for (int b = 0; b < 8; ++b)
            c = (c >> 1) ^ (CRC32C_POLY & (0u - (c & 1u)));
        crc32c_t[0][i] = c;
    }
    for (int i = 0; i < 256; ++i) {
        for (int k = 1; k < 8; ++k) {
            const uint32_t c = crc32c_t[k - 1][i];
            crc32c_t[k][i] = (c >> 8) ^ crc32c_t[0][c & 0xFFu];
        }
    }
    crc32c_ready = 1;
}

uint32_t ctf_msg_crc32c(const uint8_t *buf, size_t n)
{
    if (!crc32c_ready)
        crc32c_init();
    uint32_t(*const t)[256] = crc32c_t;
    uint32_t c = 0xFFFFFFFFu;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        const uint8_t *q = buf + i;
        c ^= (uint32_t)q[0] | ((uint32_t)q[1] << 8) | ((uint32_t)q[2] << 16) |
             ((uint32_t)q[3] << 24);
        c = t[7][c & 0xFFu] ^ t[6][(c >> 8) & 0xFFu] ^ t[5][(c >> 16) & 0xFFu] ^ t[4][c >> 24] ^
            t[3][q[4]] ^ t[2][q[5]] ^ t[1][q[6]] ^ t[0][q[7]];
    }
    for (; i < n; ++i)
        c = (c >> 8) ^ t[0][(c ^ buf[i]) & 0xFFu];
    return c ^ 0xFFFFFFFFu;
}

int ctf_msg_seal(uint8_t *buf, size_t n)
{
    if (buf == NULL || n < 12)
        return -1;
    uint32_t c = ctf_msg_crc32c(buf, n - 4);
    for (int i = 0; i < 4; ++i)
        buf[n - 4 + (size_t)i] = (uint8_t)(c >> (24 - 8 * i));
    return 0;
}

int ctf_msg_crc_ok(const uint8_t *buf, size_t n)
{
    if (buf == NULL || n < 12)
        return 0;
    uint32_t want = 0;
    for (int i = 0; i < 4; ++i)
        want = (want << 8) | buf[n - 4 + (size_t)i];
    return ctf_msg_crc32c(buf, n - 4) == want;
}

static int all_finite(const double *v, int n)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i]))
            return 0;
    }
    return 1;
}

/* The measurements (docs/navigation.md §2): valid bits only with FLAG_MEASURED, only the
 * three groups', and the epoch and values of each valid group finite. A group without its
 * bit is not read, so its fields are not checked. */
static int state_meas_ok(const ctf_state_t *m)
{
    const int valid = (uint8_t)m->valid;
    const int all = CTF_STATE_T_VALID_OD | CTF_STATE_T_VALID_RANGE | CTF_STATE_T_VALID_ANGLES;
    if ((valid & ~all) != 0)
        return 0;
    if (valid != 0 && (m->flags & CTF_STATE_T_FLAG_MEASURED) == 0)
        return 0;
    if ((valid & CTF_STATE_T_VALID_OD) && !(isfinite(m->od_tau) && all_finite(m->od, 6)))
        return 0;
    if ((valid & CTF_STATE_T_VALID_RANGE) && !(isfinite(m->range_tau) && isfinite(m->range_eps)))
        return 0;
    if ((valid & CTF_STATE_T_VALID_ANGLES) &&
        !(isfinite(m->angles_tau) && all_finite(m->angles, 2)))
        return 0;
    return 1;
}

/* structural checks per type (ctf_msgcheck.h) */
static int state_fields_ok(const ctf_state_t *m)
{
    return m->seq >= 0 && m->resend >= 0 &&
           (m->flags & ~(CTF_STATE_T_FLAG_END_OF_RUN | CTF_STATE_T_FLAG_RESYNC |
                         CTF_STATE_T_FLAG_MEASURED | CTF_STATE_T_FLAG_START)) == 0 &&
           state_meas_ok(m);
}

static int command_fields_ok(const ctf_command_t *m)
{
    return m->seq >= 0 && m->state_seq >= 0 && m->mode >= CTF_COMMAND_T_MODE_NOMINAL &&
           m->mode <= CTF_COMMAND_T_MODE_SAFE && isfinite(m->tau) && all_finite(m->u, 6) &&
           all_finite(m->thrust_N, 3) && all_finite(m->torque_Nm, 2) && isfinite(m->coulomb_N) &&
           all_finite(m->q_C, 2);
}

static int truth_fields_ok(const ctf_truth_t *m)
{
    return m->seq >= 0;
}

static int health_fields_ok(const ctf_health_t *m)
{
    return m->seq >= 0 && (m->flags & ~CTF_HEALTH_T_FLAG_FINAL) == 0 &&
           m->mode >= CTF_COMMAND_T_MODE_NOMINAL && m->mode <= CTF_COMMAND_T_MODE_SAFE;
}

static int nav_fields_ok(const ctf_nav_t *m)
{
    int g;
    for (g = 0; g < 3; ++g) {
        if (m->status[g] < CTF_NAV_T_STATUS_NONE || m->status[g] > CTF_NAV_T_STATUS_UNMATCHED ||
            m->reject_run[g] < 0)
            return 0;
    }
    return m->seq >= 0 && m->state_seq >= 0 && m->resets >= 0 && isfinite(m->tau) &&
           all_finite(m->xhat, 18) && all_finite(m->p, 171) && all_finite(m->scale, 18) &&
           all_finite(m->nis, 3) && all_finite(m->innov, 9) && all_finite(m->innov_sigma, 9);
}

/* size, CRC, decode, fields: the same sequence for every type; *m only on success */
#define CTF_MSG_CHECKER(type)                                                                      \
    ctf_msg_status_t ctf_msg_check_##type(const void *buf, size_t len, ctf_##type##_t *m)          \
    {                                                                                              \
        ctf_##type##_t tmp;                                                                        \
        memset(&tmp, 0, sizeof tmp);                                                               \
        if (buf == NULL || m == NULL)                                                              \
            return CTF_MSG_ESIZE;                                                                  \
        if (len != (size_t)ctf_##type##_t_encoded_size(&tmp))                                      \
            return CTF_MSG_ESIZE;                                                                  \
        if (!ctf_msg_crc_ok((const uint8_t *)buf, len))                                            \
            return CTF_MSG_ECRC;                                                                   \
        if (ctf_##type##_t_decode(buf, 0, (int)len, &tmp) != (int)len)                             \
            return CTF_MSG_EDECODE;                                                                \
        if (!type##_fields_ok(&tmp))                                                               \
            return CTF_MSG_EFIELD;                                                                 \
        *m = tmp;                                                                                  \
        return CTF_MSG_OK;                                                                         \
    }

CTF_MSG_CHECKER(state)
CTF_MSG_CHECKER(command)
CTF_MSG_CHECKER(truth)
CTF_MSG_CHECKER(health)
CTF_MSG_CHECKER(nav)

const char *ctf_msg_status_str(ctf_msg_status_t s)
{
    switch (s) {
        case CTF_MSG_OK:
            return "ok";
        case CTF_MSG_ESIZE:
            return "wrong size";
        case CTF_MSG_ECRC:
            return "CRC mismatch";
        case CTF_MSG_EDECODE:
            return "decode failed";
        case CTF_MSG_EFIELD:
            return "field out of range";
        default:
            return "unknown";
    }
}
