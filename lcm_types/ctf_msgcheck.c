/* ctf_msgcheck.c - see ctf_msgcheck.h. */
#include "ctf_msgcheck.h"

#include <math.h>
#include <string.h>

#define CRC32C_POLY 0x82F63B78u

uint32_t ctf_msg_crc32c(const uint8_t *buf, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        c ^= buf[i];
        for (int b = 0; b < 8; ++b)
            c = (c >> 1) ^ (CRC32C_POLY & (0u - (c & 1u)));
    }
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
                         CTF_STATE_T_FLAG_MEASURED)) == 0 &&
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
