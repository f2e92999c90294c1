/* ctf_msgcheck.c - see ctf_msgcheck.h. */
#include "ctf_msgcheck.h"

#include <math.h>
#include <string.h>

/* CRC-32C (reflected polynomial 0x82F63B78, ctf_msgcheck.h), eight bytes per round
 * ("slicing by 8"). The byte table T0: entry i is the register after shifting the byte i
 * through it eight times, T0[i] = s^8(i) with s(c) = (c >> 1) ^ (0x82F63B78 if c & 1);
 * Tk[i] = (T(k-1)[i] >> 8) ^ T0[T(k-1)[i] & 0xFF] is the same followed by k zero bytes, so
 * one round folds eight message bytes with eight lookups. T1..T7 are derived from T0 on the
 * first call (the nodes call it from one thread). The CRC is computed twice per message,
 * by the sender and the receiver, four times per lockstep step on the loop's path; bit by
 * bit it took several microseconds of every step. tests/unit/test_msgcheck.c checks it
 * against the bitwise definition on every length and offset and the published check value. */
static const uint32_t crc32c_table[256] = {
    0x00000000u, 0xF26B8303u, 0xE13B70F7u, 0x1350F3F4u, 0xC79A971Fu, 0x35F1141Cu, 0x26A1E7E8u,
    0xD4CA64EBu, 0x8AD958CFu, 0x78B2DBCCu, 0x6BE22838u, 0x9989AB3Bu, 0x4D43CFD0u, 0xBF284CD3u,
    0xAC78BF27u, 0x5E133C24u, 0x105EC76Fu, 0xE235446Cu, 0xF165B798u, 0x030E349Bu, 0xD7C45070u,
    0x25AFD373u, 0x36FF2087u, 0xC494A384u, 0x9A879FA0u, 0x68EC1CA3u, 0x7BBCEF57u, 0x89D76C54u,
    0x5D1D08BFu, 0xAF768BBCu, 0xBC267848u, 0x4E4DFB4Bu, 0x20BD8EDEu, 0xD2D60DDDu, 0xC186FE29u,
    0x33ED7D2Au, 0xE72719C1u, 0x154C9AC2u, 0x061C6936u, 0xF477EA35u, 0xAA64D611u, 0x580F5512u,
    0x4B5FA6E6u, 0xB93425E5u, 0x6DFE410Eu, 0x9F95C20Du, 0x8CC531F9u, 0x7EAEB2FAu, 0x30E349B1u,
    0xC288CAB2u, 0xD1D83946u, 0x23B3BA45u, 0xF779DEAEu, 0x05125DADu, 0x1642AE59u, 0xE4292D5Au,
    0xBA3A117Eu, 0x4851927Du, 0x5B016189u, 0xA96AE28Au, 0x7DA08661u, 0x8FCB0562u, 0x9C9BF696u,
    0x6EF07595u, 0x417B1DBCu, 0xB3109EBFu, 0xA0406D4Bu, 0x522BEE48u, 0x86E18AA3u, 0x748A09A0u,
    0x67DAFA54u, 0x95B17957u, 0xCBA24573u, 0x39C9C670u, 0x2A993584u, 0xD8F2B687u, 0x0C38D26Cu,
    0xFE53516Fu, 0xED03A29Bu, 0x1F682198u, 0x5125DAD3u, 0xA34E59D0u, 0xB01EAA24u, 0x42752927u,
    0x96BF4DCCu, 0x64D4CECFu, 0x77843D3Bu, 0x85EFBE38u, 0xDBFC821Cu, 0x2997011Fu, 0x3AC7F2EBu,
    0xC8AC71E8u, 0x1C661503u, 0xEE0D9600u, 0xFD5D65F4u, 0x0F36E6F7u, 0x61C69362u, 0x93AD1061u,
    0x80FDE395u, 0x72966096u, 0xA65C047Du, 0x5437877Eu, 0x4767748Au, 0xB50CF789u, 0xEB1FCBADu,
    0x197448AEu, 0x0A24BB5Au, 0xF84F3859u, 0x2C855CB2u, 0xDEEEDFB1u, 0xCDBE2C45u, 0x3FD5AF46u,
    0x7198540Du, 0x83F3D70Eu, 0x90A324FAu, 0x62C8A7F9u, 0xB602C312u, 0x44694011u, 0x5739B3E5u,
    0xA55230E6u, 0xFB410CC2u, 0x092A8FC1u, 0x1A7A7C35u, 0xE811FF36u, 0x3CDB9BDDu, 0xCEB018DEu,
    0xDDE0EB2Au, 0x2F8B6829u, 0x82F63B78u, 0x709DB87Bu, 0x63CD4B8Fu, 0x91A6C88Cu, 0x456CAC67u,
    0xB7072F64u, 0xA457DC90u, 0x563C5F93u, 0x082F63B7u, 0xFA44E0B4u, 0xE9141340u, 0x1B7F9043u,
    0xCFB5F4A8u, 0x3DDE77ABu, 0x2E8E845Fu, 0xDCE5075Cu, 0x92A8FC17u, 0x60C37F14u, 0x73938CE0u,
    0x81F80FE3u, 0x55326B08u, 0xA759E80Bu, 0xB4091BFFu, 0x466298FCu, 0x1871A4D8u, 0xEA1A27DBu,
    0xF94AD42Fu, 0x0B21572Cu, 0xDFEB33C7u, 0x2D80B0C4u, 0x3ED04330u, 0xCCBBC033u, 0xA24BB5A6u,
    0x502036A5u, 0x4370C551u, 0xB11B4652u, 0x65D122B9u, 0x97BAA1BAu, 0x84EA524Eu, 0x7681D14Du,
    0x2892ED69u, 0xDAF96E6Au, 0xC9A99D9Eu, 0x3BC21E9Du, 0xEF087A76u, 0x1D63F975u, 0x0E330A81u,
    0xFC588982u, 0xB21572C9u, 0x407EF1CAu, 0x532E023Eu, 0xA145813Du, 0x758FE5D6u, 0x87E466D5u,
    0x94B49521u, 0x66DF1622u, 0x38CC2A06u, 0xCAA7A905u, 0xD9F75AF1u, 0x2B9CD9F2u, 0xFF56BD19u,
    0x0D3D3E1Au, 0x1E6DCDEEu, 0xEC064EEDu, 0xC38D26C4u, 0x31E6A5C7u, 0x22B65633u, 0xD0DDD530u,
    0x0417B1DBu, 0xF67C32D8u, 0xE52CC12Cu, 0x1747422Fu, 0x49547E0Bu, 0xBB3FFD08u, 0xA86F0EFCu,
    0x5A048DFFu, 0x8ECEE914u, 0x7CA56A17u, 0x6FF599E3u, 0x9D9E1AE0u, 0xD3D3E1ABu, 0x21B862A8u,
    0x32E8915Cu, 0xC083125Fu, 0x144976B4u, 0xE622F5B7u, 0xF5720643u, 0x07198540u, 0x590AB964u,
    0xAB613A67u, 0xB831C993u, 0x4A5A4A90u, 0x9E902E7Bu, 0x6CFBAD78u, 0x7FAB5E8Cu, 0x8DC0DD8Fu,
    0xE330A81Au, 0x115B2B19u, 0x020BD8EDu, 0xF0605BEEu, 0x24AA3F05u, 0xD6C1BC06u, 0xC5914FF2u,
    0x37FACCF1u, 0x69E9F0D5u, 0x9B8273D6u, 0x88D28022u, 0x7AB90321u, 0xAE7367CAu, 0x5C18E4C9u,
    0x4F48173Du, 0xBD23943Eu, 0xF36E6F75u, 0x0105EC76u, 0x12551F82u, 0xE03E9C81u, 0x34F4F86Au,
    0xC69F7B69u, 0xD5CF889Du, 0x27A40B9Eu, 0x79B737BAu, 0x8BDCB4B9u, 0x988C474Du, 0x6AE7C44Eu,
    0xBE2DA0A5u, 0x4C4623A6u, 0x5F16D052u, 0xAD7D5351u,
};

static uint32_t crc32c_slice[7][256]; /* T1..T7 */
static int crc32c_slice_ready;

static void crc32c_slice_init(void)
{
    for (int i = 0; i < 256; ++i) {
        uint32_t c = crc32c_table[i];
        for (int k = 0; k < 7; ++k) {
            c = (c >> 8) ^ crc32c_table[c & 0xFFu];
            crc32c_slice[k][i] = c;
        }
    }
    crc32c_slice_ready = 1;
}

uint32_t ctf_msg_crc32c(const uint8_t *buf, size_t n)
{
    if (!crc32c_slice_ready)
        crc32c_slice_init();
    uint32_t(*const t)[256] = crc32c_slice; /* t[k] = T(k+1) */
    uint32_t c = 0xFFFFFFFFu;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        const uint8_t *q = buf + i;
        c ^= (uint32_t)q[0] | ((uint32_t)q[1] << 8) | ((uint32_t)q[2] << 16) |
             ((uint32_t)q[3] << 24);
        c = t[6][c & 0xFFu] ^ t[5][(c >> 8) & 0xFFu] ^ t[4][(c >> 16) & 0xFFu] ^ t[3][c >> 24] ^
            t[2][q[4]] ^ t[1][q[5]] ^ t[0][q[6]] ^ crc32c_table[q[7]];
    }
    for (; i < n; ++i)
        c = (c >> 8) ^ crc32c_table[(c ^ buf[i]) & 0xFFu];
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
