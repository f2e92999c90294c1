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
        for (int b = 0; b < 8; ++b) c = (c >> 1) ^ (CRC32C_POLY & (0u - (c & 1u)));
    }
    return c ^ 0xFFFFFFFFu;
}

int ctf_msg_seal(uint8_t *buf, size_t n)
{
    if (buf == NULL || n < 12) return -1;
    uint32_t c = ctf_msg_crc32c(buf, n - 4);
    for (int i = 0; i < 4; ++i) buf[n - 4 + (size_t)i] = (uint8_t)(c >> (24 - 8 * i));
    return 0;
}

int ctf_msg_crc_ok(const uint8_t *buf, size_t n)
{
    if (buf == NULL || n < 12) return 0;
    uint32_t want = 0;
    for (int i = 0; i < 4; ++i) want = (want << 8) | buf[n - 4 + (size_t)i];
    return ctf_msg_crc32c(buf, n - 4) == want;
}

static int all_finite(const double *v, int n)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

/* size, CRC and decode, the same for every type */
#define CTF_MSG_FRAME(type, buf, len, m)                                                   \
    do {                                                                                   \
        type tmp_;                                                                         \
        memset(&tmp_, 0, sizeof tmp_);                                                     \
        if ((buf) == NULL || (m) == NULL) return CTF_MSG_ESIZE;                            \
        if ((len) != (size_t)type##_encoded_size(&tmp_)) return CTF_MSG_ESIZE;             \
        if (!ctf_msg_crc_ok((const uint8_t *)(buf), (len))) return CTF_MSG_ECRC;           \
        if (type##_decode((buf), 0, (int)(len), &tmp_) != (int)(len)) return CTF_MSG_EDECODE; \
        probe = tmp_;                                                                      \
    } while (0)

ctf_msg_status_t ctf_msg_check_state(const void *buf, size_t len, ctf_state_t *m)
{
    ctf_state_t probe;
    CTF_MSG_FRAME(ctf_state_t, buf, len, m);
    if (probe.seq < 0 || probe.resend < 0 ||
        (probe.flags & ~(CTF_STATE_T_FLAG_END_OF_RUN | CTF_STATE_T_FLAG_RESYNC)) != 0) {
        return CTF_MSG_EFIELD;
    }
    *m = probe;
    return CTF_MSG_OK;
}

ctf_msg_status_t ctf_msg_check_command(const void *buf, size_t len, ctf_command_t *m)
{
    ctf_command_t probe;
    CTF_MSG_FRAME(ctf_command_t, buf, len, m);
    if (probe.seq < 0 || probe.state_seq < 0 || probe.mode < CTF_COMMAND_T_MODE_NOMINAL ||
        probe.mode > CTF_COMMAND_T_MODE_SAFE || !isfinite(probe.tau) ||
        !all_finite(probe.u, 6) || !all_finite(probe.thrust_N, 3) ||
        !all_finite(probe.torque_Nm, 2) || !isfinite(probe.coulomb_N) ||
        !all_finite(probe.q_C, 2)) {
        return CTF_MSG_EFIELD;
    }
    *m = probe;
    return CTF_MSG_OK;
}

ctf_msg_status_t ctf_msg_check_truth(const void *buf, size_t len, ctf_truth_t *m)
{
    ctf_truth_t probe;
    CTF_MSG_FRAME(ctf_truth_t, buf, len, m);
    if (probe.seq < 0) return CTF_MSG_EFIELD;
    *m = probe;
    return CTF_MSG_OK;
}

ctf_msg_status_t ctf_msg_check_health(const void *buf, size_t len, ctf_health_t *m)
{
    ctf_health_t probe;
    CTF_MSG_FRAME(ctf_health_t, buf, len, m);
    if (probe.seq < 0 || (probe.flags & ~CTF_HEALTH_T_FLAG_FINAL) != 0 ||
        probe.mode < CTF_COMMAND_T_MODE_NOMINAL || probe.mode > CTF_COMMAND_T_MODE_SAFE) {
        return CTF_MSG_EFIELD;
    }
    *m = probe;
    return CTF_MSG_OK;
}

const char *ctf_msg_status_str(ctf_msg_status_t s)
{
    switch (s) {
    case CTF_MSG_OK: return "ok";
    case CTF_MSG_ESIZE: return "wrong size";
    case CTF_MSG_ECRC: return "CRC mismatch";
    case CTF_MSG_EDECODE: return "decode failed";
    case CTF_MSG_EFIELD: return "field out of range";
    default: return "unknown";
    }
}
