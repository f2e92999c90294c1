/*
 * ctf_table.c - parameter table: field list, CRC-32, little-endian encoding, load and
 * validation (ctf_table.h).
 */
#include "ctf_table.h"

#include <float.h>
#include <math.h>

#include "ctf_sdc.h"

/* The format needs IEEE-754 binary64 doubles (53-bit mantissa, 8 bytes). */
typedef char ctf_table_assert_double[(sizeof(double) == 8 && DBL_MANT_DIG == 53) ? 1 : -1];
/* The matrix structs are their arrays, without padding (the field list relies on it). */
typedef char
    ctf_table_assert_mat[(sizeof(ctf_mat_t) == sizeof(double) * (size_t)(CTF_NX * CTF_NX) &&
                          sizeof(ctf_matw_t) == sizeof(double) * (size_t)(CTF_NX * CTF_NM))
                             ? 1
                             : -1];

static const uint8_t k_magic[8] = { 0x43, 0x54, 0x46, 0x2D, 0x50, 0x54, 0x42, 0x4C };

#define FLD(name, member, n, r)                                                                    \
    {                                                                                              \
        name, offsetof(ctf_table_t, member), (n), (r)                                              \
    }

/* Payload order. Append-only within a format version; a change needs a new version. */
static const ctf_table_field_t k_fields[] = {
    /* scalars (20) */
    FLD("nu", ctl.model.nu, 1u, 1u),
    FLD("l_m", ctl.model.l, 1u, 1u),
    FLD("omega", omega, 1u, 1u),
    FLD("m1", m1, 1u, 1u),
    FLD("m2", m2, 1u, 1u),
    FLD("m", m, 1u, 1u),
    FLD("b", ctl.model.b, 1u, 1u),
    FLD("kc", charge.kc, 1u, 1u),
    FLD("debye_assumed_m", charge.debye_m, 1u, 1u),
    FLD("period_s", period_s, 1u, 1u),
    FLD("k", ctl.k, 2u, 1u),
    FLD("c", ctl.c, 2u, 1u),
    FLD("limit_thrust_N", thrust_N, 1u, 1u),
    FLD("limit_torque_Nm", torque_Nm, 1u, 1u),
    FLD("limit_charge_C", charge_C, 1u, 1u),
    FLD("x_l2", x_l2, 1u, 1u),
    FLD("riccati_residual", riccati_residual, 1u, 1u),
    FLD("acl_max_real", acl_max_real, 1u, 1u),
    /* vectors (60) */
    FLD("Xr", ctl.Xr, CTF_NX, 1u),
    FLD("X0", X0, CTF_NX, 1u),
    FLD("Rinv", ctl.Rinv, CTF_NM, 1u),
    FLD("Uff", Uff, CTF_NU, 1u),
    FLD("Q", Q, CTF_NX, 1u),
    /* matrices, row-major (1080) */
    FLD("A0", ctl.A0, CTF_NX *CTF_NX, CTF_NX),
    FLD("Bm0", ctl.Bm0, CTF_NX *CTF_NM, CTF_NX),
    FLD("G0", ctl.G0, CTF_NX *CTF_NX, CTF_NX),
    FLD("T0", ctl.T0, CTF_NX *CTF_NX, CTF_NX),
    FLD("Acl", ctl.Acl, CTF_NX *CTF_NX, CTF_NX),
    FLD("Z", ctl.Z, CTF_NX *CTF_NX, CTF_NX),
    FLD("S", ctl.S, CTF_NX *CTF_NX, CTF_NX),
    /* the navigation filter (version 3; docs/navigation.md §3.5), non-dimensional */
    FLD("nav.enabled", nav.enabled, 1u, 1u),
    FLD("nav.od_interval", nav.od_interval, 1u, 1u),
    FLD("nav.latency_max", nav.latency_max, CTF_MEAS_NGROUPS, 1u),
    FLD("nav.p0_sigma", nav.p0_sigma, CTF_NAV_NXI, 1u),
    FLD("nav.tau_a", nav.tau_a, 1u, 1u),
    FLD("nav.sigma_a", nav.sigma_a, CTF_NAV_NA, 1u),
    FLD("nav.q", nav.q, CTF_NAV_NA, 1u),
    FLD("nav.r_sigma", nav.r_sigma, CTF_MEAS_NZ, 1u),
    FLD("nav.bias_sigma", nav.bias_sigma, CTF_MEAS_NZ, 1u),
    FLD("nav.gate", nav.gate, CTF_MEAS_NGROUPS, 1u),
    FLD("nav.reject_hold", nav.reject_hold, 1u, 1u),
    FLD("nav.reject_safe", nav.reject_safe, 1u, 1u),
};

#define NFIELDS ((uint32_t)(sizeof k_fields / sizeof k_fields[0]))

uint32_t ctf_table_field_count(void)
{
    return NFIELDS;
}

const ctf_table_field_t *ctf_table_field(uint32_t i)
{
    return (i < NFIELDS) ? &k_fields[i] : 0;
}

/* ---- CRC-32 ----------------------------------------------------------------------- */

/* CRC-32 table: k_crc_table[n] = CRC of the byte n (reflected, polynomial 0xEDB88320),
 * i.e. 8 shift/xor steps of the bitwise algorithm; the CRC check value test
 * ("123456789" -> 0xCBF43926) covers it. */
static const uint32_t k_crc_table[256] = {
    0x00000000u, 0x77073096u, 0xEE0E612Cu, 0x990951BAu, 0x076DC419u, 0x706AF48Fu, 0xE963A535u,
    0x9E6495A3u, 0x0EDB8832u, 0x79DCB8A4u, 0xE0D5E91Eu, 0x97D2D988u, 0x09B64C2Bu, 0x7EB17CBDu,
    0xE7B82D07u, 0x90BF1D91u, 0x1DB71064u, 0x6AB020F2u, 0xF3B97148u, 0x84BE41DEu, 0x1ADAD47Du,
    0x6DDDE4EBu, 0xF4D4B551u, 0x83D385C7u, 0x136C9856u, 0x646BA8C0u, 0xFD62F97Au, 0x8A65C9ECu,
    0x14015C4Fu, 0x63066CD9u, 0xFA0F3D63u, 0x8D080DF5u, 0x3B6E20C8u, 0x4C69105Eu, 0xD56041E4u,
    0xA2677172u, 0x3C03E4D1u, 0x4B04D447u, 0xD20D85FDu, 0xA50AB56Bu, 0x35B5A8FAu, 0x42B2986Cu,
    0xDBBBC9D6u, 0xACBCF940u, 0x32D86CE3u, 0x45DF5C75u, 0xDCD60DCFu, 0xABD13D59u, 0x26D930ACu,
    0x51DE003Au, 0xC8D75180u, 0xBFD06116u, 0x21B4F4B5u, 0x56B3C423u, 0xCFBA9599u, 0xB8BDA50Fu,
    0x2802B89Eu, 0x5F058808u, 0xC60CD9B2u, 0xB10BE924u, 0x2F6F7C87u, 0x58684C11u, 0xC1611DABu,
    0xB6662D3Du, 0x76DC4190u, 0x01DB7106u, 0x98D220BCu, 0xEFD5102Au, 0x71B18589u, 0x06B6B51Fu,
    0x9FBFE4A5u, 0xE8B8D433u, 0x7807C9A2u, 0x0F00F934u, 0x9609A88Eu, 0xE10E9818u, 0x7F6A0DBBu,
    0x086D3D2Du, 0x91646C97u, 0xE6635C01u, 0x6B6B51F4u, 0x1C6C6162u, 0x856530D8u, 0xF262004Eu,
    0x6C0695EDu, 0x1B01A57Bu, 0x8208F4C1u, 0xF50FC457u, 0x65B0D9C6u, 0x12B7E950u, 0x8BBEB8EAu,
    0xFCB9887Cu, 0x62DD1DDFu, 0x15DA2D49u, 0x8CD37CF3u, 0xFBD44C65u, 0x4DB26158u, 0x3AB551CEu,
    0xA3BC0074u, 0xD4BB30E2u, 0x4ADFA541u, 0x3DD895D7u, 0xA4D1C46Du, 0xD3D6F4FBu, 0x4369E96Au,
    0x346ED9FCu, 0xAD678846u, 0xDA60B8D0u, 0x44042D73u, 0x33031DE5u, 0xAA0A4C5Fu, 0xDD0D7CC9u,
    0x5005713Cu, 0x270241AAu, 0xBE0B1010u, 0xC90C2086u, 0x5768B525u, 0x206F85B3u, 0xB966D409u,
    0xCE61E49Fu, 0x5EDEF90Eu, 0x29D9C998u, 0xB0D09822u, 0xC7D7A8B4u, 0x59B33D17u, 0x2EB40D81u,
    0xB7BD5C3Bu, 0xC0BA6CADu, 0xEDB88320u, 0x9ABFB3B6u, 0x03B6E20Cu, 0x74B1D29Au, 0xEAD54739u,
    0x9DD277AFu, 0x04DB2615u, 0x73DC1683u, 0xE3630B12u, 0x94643B84u, 0x0D6D6A3Eu, 0x7A6A5AA8u,
    0xE40ECF0Bu, 0x9309FF9Du, 0x0A00AE27u, 0x7D079EB1u, 0xF00F9344u, 0x8708A3D2u, 0x1E01F268u,
    0x6906C2FEu, 0xF762575Du, 0x806567CBu, 0x196C3671u, 0x6E6B06E7u, 0xFED41B76u, 0x89D32BE0u,
    0x10DA7A5Au, 0x67DD4ACCu, 0xF9B9DF6Fu, 0x8EBEEFF9u, 0x17B7BE43u, 0x60B08ED5u, 0xD6D6A3E8u,
    0xA1D1937Eu, 0x38D8C2C4u, 0x4FDFF252u, 0xD1BB67F1u, 0xA6BC5767u, 0x3FB506DDu, 0x48B2364Bu,
    0xD80D2BDAu, 0xAF0A1B4Cu, 0x36034AF6u, 0x41047A60u, 0xDF60EFC3u, 0xA867DF55u, 0x316E8EEFu,
    0x4669BE79u, 0xCB61B38Cu, 0xBC66831Au, 0x256FD2A0u, 0x5268E236u, 0xCC0C7795u, 0xBB0B4703u,
    0x220216B9u, 0x5505262Fu, 0xC5BA3BBEu, 0xB2BD0B28u, 0x2BB45A92u, 0x5CB36A04u, 0xC2D7FFA7u,
    0xB5D0CF31u, 0x2CD99E8Bu, 0x5BDEAE1Du, 0x9B64C2B0u, 0xEC63F226u, 0x756AA39Cu, 0x026D930Au,
    0x9C0906A9u, 0xEB0E363Fu, 0x72076785u, 0x05005713u, 0x95BF4A82u, 0xE2B87A14u, 0x7BB12BAEu,
    0x0CB61B38u, 0x92D28E9Bu, 0xE5D5BE0Du, 0x7CDCEFB7u, 0x0BDBDF21u, 0x86D3D2D4u, 0xF1D4E242u,
    0x68DDB3F8u, 0x1FDA836Eu, 0x81BE16CDu, 0xF6B9265Bu, 0x6FB077E1u, 0x18B74777u, 0x88085AE6u,
    0xFF0F6A70u, 0x66063BCAu, 0x11010B5Cu, 0x8F659EFFu, 0xF862AE69u, 0x616BFFD3u, 0x166CCF45u,
    0xA00AE278u, 0xD70DD2EEu, 0x4E048354u, 0x3903B3C2u, 0xA7672661u, 0xD06016F7u, 0x4969474Du,
    0x3E6E77DBu, 0xAED16A4Au, 0xD9D65ADCu, 0x40DF0B66u, 0x37D83BF0u, 0xA9BCAE53u, 0xDEBB9EC5u,
    0x47B2CF7Fu, 0x30B5FFE9u, 0xBDBDF21Cu, 0xCABAC28Au, 0x53B39330u, 0x24B4A3A6u, 0xBAD03605u,
    0xCDD70693u, 0x54DE5729u, 0x23D967BFu, 0xB3667A2Eu, 0xC4614AB8u, 0x5D681B02u, 0x2A6F2B94u,
    0xB40BBE37u, 0xC30C8EA1u, 0x5A05DF1Bu, 0x2D02EF8Du,
};

uint32_t ctf_crc32_update(uint32_t crc, const uint8_t *buf, size_t n)
{
    size_t i;
    uint32_t c = crc ^ 0xFFFFFFFFu;
    if (buf == 0) {
        return crc;
    }
    for (i = 0; i < n; ++i) {
        c = k_crc_table[(c ^ (uint32_t)buf[i]) & 0xFFu] ^ (c >> 8);
    }
    return c ^ 0xFFFFFFFFu;
}

uint32_t ctf_crc32(const uint8_t *buf, size_t n)
{
    return ctf_crc32_update(0u, buf, n);
}

/* ---- little-endian primitives ------------------------------------------------------ */

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)((v >> 24) & 0xFFu);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* The bit pattern of a double through a union (C99 6.5.2.3, footnote 82: the bytes are
 * reinterpreted); no memcpy needed. */
typedef union {
    double d;
    uint64_t u;
} dbl_bits_t;

static void put_f64(uint8_t *p, double v)
{
    dbl_bits_t b;
    int i;
    b.d = v;
    for (i = 0; i < 8; ++i) {
        p[i] = (uint8_t)((b.u >> (8 * i)) & 0xFFu);
    }
}

static double get_f64(const uint8_t *p)
{
    dbl_bits_t b;
    int i;
    b.u = 0u;
    for (i = 0; i < 8; ++i) {
        b.u |= (uint64_t)p[i] << (8 * i);
    }
    return b.d;
}

/* A double stored in the table struct at byte address p, read and written through its
 * object representation (unsigned char access is defined for any object; no alignment
 * or aliasing assumption, no flattening of 2-D arrays through a double pointer). */
static double load_native(const unsigned char *p)
{
    dbl_bits_t b;
    unsigned char *q = (unsigned char *)&b.d;
    size_t i;
    for (i = 0; i < sizeof(double); ++i) {
        q[i] = p[i];
    }
    return b.d;
}

static void store_native(unsigned char *p, double v)
{
    dbl_bits_t b;
    const unsigned char *q = (const unsigned char *)&b.d;
    size_t i;
    b.d = v;
    for (i = 0; i < sizeof(double); ++i) {
        p[i] = q[i];
    }
}

static uint32_t payload_count(void)
{
    uint32_t i, n = 0u;
    for (i = 0u; i < NFIELDS; ++i) {
        n += k_fields[i].count;
    }
    return n;
}

/* ---- encode / decode ---------------------------------------------------------------- */

ctf_status_t ctf_table_encode(const ctf_table_t *t, uint8_t *buf, size_t cap, size_t *len)
{
    const unsigned char *base;
    size_t pos;
    uint32_t f, k;
    if (t == 0 || buf == 0 || len == 0 || cap < (size_t)CTF_TABLE_BYTES) {
        return CTF_E_ARG;
    }
    if (payload_count() != CTF_TABLE_NREAL) {
        return CTF_E_ARG; /* field list and CTF_TABLE_NREAL disagree: build error */
    }
    base = (const unsigned char *)t;
    for (k = 0u; k < 8u; ++k) {
        buf[k] = k_magic[k];
    }
    put_u32(buf + 8, CTF_TABLE_VERSION);
    put_u32(buf + 12, (uint32_t)CTF_TABLE_BYTES);
    put_u32(buf + 16, (uint32_t)CTF_NX);
    put_u32(buf + 20, (uint32_t)CTF_NU);
    put_u32(buf + 24, (uint32_t)CTF_NV);
    put_u32(buf + 28, CTF_TABLE_NREAL);
    put_u32(buf + 32, t->ctl.design);
    put_u32(buf + 36, t->ctl.sdc);
    put_u32(buf + 40, t->feedforward);
    put_u32(buf + 44, 0u);
    pos = CTF_TABLE_HEADER_BYTES;
    for (f = 0u; f < NFIELDS; ++f) {
        const unsigned char *src = base + k_fields[f].offset;
        for (k = 0u; k < k_fields[f].count; ++k) {
            put_f64(buf + pos, load_native(src + (size_t)k * sizeof(double)));
            pos += 8u;
        }
    }
    put_u32(buf + pos, ctf_crc32(buf, pos));
    *len = pos + 4u;
    return CTF_OK;
}

ctf_status_t ctf_table_decode(const uint8_t *buf, size_t len, ctf_table_t *t)
{
    unsigned char *base;
    size_t pos;
    uint32_t f, k;
    if (buf == 0 || t == 0) {
        return CTF_E_ARG;
    }
    if (len < (size_t)CTF_TABLE_HEADER_BYTES + 4u) {
        return CTF_E_TABLE_SIZE;
    }
    for (k = 0u; k < 8u; ++k) {
        if (buf[k] != k_magic[k]) {
            return CTF_E_TABLE_MAGIC;
        }
    }
    if (get_u32(buf + 8) != CTF_TABLE_VERSION) {
        return CTF_E_TABLE_VERSION;
    }
    if (len != (size_t)CTF_TABLE_BYTES || get_u32(buf + 12) != (uint32_t)CTF_TABLE_BYTES) {
        return CTF_E_TABLE_SIZE;
    }
    if (get_u32(buf + len - 4u) != ctf_crc32(buf, len - 4u)) {
        return CTF_E_TABLE_CRC;
    }
    if (get_u32(buf + 16) != (uint32_t)CTF_NX || get_u32(buf + 20) != (uint32_t)CTF_NU ||
        get_u32(buf + 24) != (uint32_t)CTF_NV || get_u32(buf + 28) != CTF_TABLE_NREAL ||
        get_u32(buf + 44) != 0u || payload_count() != CTF_TABLE_NREAL) {
        return CTF_E_TABLE_DIMS;
    }
    t->version = CTF_TABLE_VERSION;
    t->ctl.design = get_u32(buf + 32);
    t->ctl.sdc = get_u32(buf + 36);
    t->feedforward = get_u32(buf + 40);
    base = (unsigned char *)t;
    pos = CTF_TABLE_HEADER_BYTES;
    for (f = 0u; f < NFIELDS; ++f) {
        unsigned char *dst = base + k_fields[f].offset;
        for (k = 0u; k < k_fields[f].count; ++k) {
            store_native(dst + (size_t)k * sizeof(double), get_f64(buf + pos));
            pos += 8u;
        }
    }
    /* the derived state scaling of the online Lyapunov solves (not stored) */
    (void)ctf_thetad_scaling(t->Q, t->ctl.D);
    return CTF_OK;
}

/* ---- validation ------------------------------------------------------------------- */

static int pos_finite(double v)
{
    return ctf_la_isfinite(v) && v > 0.0;
}

static int rel_close(double a, double b, double tol)
{
    return fabs(a - b) <= tol * fabs(b);
}

/* Per row i: max_j |A_ij - B_ij| <= tol * max_j |B_ij| (a zero reference row must be
 * matched exactly). Square and wide versions. */
static double row_scale(const double *row, int n)
{
    double s = 0.0;
    int j;
    for (j = 0; j < n; ++j) {
        if (fabs(row[j]) > s) {
            s = fabs(row[j]);
        }
    }
    return s;
}

static int row_close(const double *a, const double *b, int n, double tol)
{
    double scale = row_scale(b, n);
    int j;
    for (j = 0; j < n; ++j) {
        if (!(fabs(a[j] - b[j]) <= tol * scale)) {
            return 0;
        }
    }
    return 1;
}

static int rows_close_sq(const ctf_mat_t *A, const ctf_mat_t *B, double tol)
{
    int i;
    for (i = 0; i < CTF_NX; ++i) {
        if (!row_close(A->m[i], B->m[i], CTF_NX, tol)) {
            return 0;
        }
    }
    return 1;
}

static int rows_close_w(const ctf_matw_t *A, const ctf_matw_t *B, double tol)
{
    int i;
    for (i = 0; i < CTF_NX; ++i) {
        if (!row_close(A->m[i], B->m[i], CTF_NM, tol)) {
            return 0;
        }
    }
    return 1;
}

/* Cholesky factorisation test (T0 symmetric positive definite). */
static int is_spd(const ctf_mat_t *A, ctf_mat_t *L)
{
    int i, j, k;
    for (j = 0; j < CTF_NX; ++j) {
        double d = A->m[j][j];
        for (k = 0; k < j; ++k) {
            d -= L->m[j][k] * L->m[j][k];
        }
        if (!(d > 0.0)) {
            return 0;
        }
        L->m[j][j] = sqrt(d);
        for (i = j + 1; i < CTF_NX; ++i) {
            double s = A->m[i][j];
            for (k = 0; k < j; ++k) {
                s -= L->m[i][k] * L->m[j][k];
            }
            L->m[i][j] = s / L->m[j][j];
        }
        for (i = 0; i < j; ++i) {
            L->m[i][j] = 0.0;
        }
    }
    return 1;
}

static ctf_status_t validate_values(const ctf_table_t *t)
{
    const ctf_thetad_config_t *c = &t->ctl;
    const unsigned char *base = (const unsigned char *)t;
    uint32_t f;
    int i;

    if (c->design != CTF_FSW_DESIGN_THETA_D && c->design != CTF_FSW_DESIGN_LQR) {
        return CTF_E_UNSUPPORTED;
    }
    if (c->sdc != CTF_FSW_SDC_MOON && c->sdc != CTF_FSW_SDC_TARGET) {
        return CTF_E_UNSUPPORTED;
    }
    if (t->feedforward > 1u) {
        return CTF_E_TABLE_VALUE;
    }
    for (f = 0u; f < NFIELDS; ++f) {
        uint32_t k;
        for (k = 0u; k < k_fields[f].count; ++k) {
            double v = load_native(base + k_fields[f].offset + (size_t)k * sizeof(double));
            if (!ctf_la_isfinite(v)) {
                return CTF_E_TABLE_VALUE;
            }
        }
    }
    if (!(c->model.nu > 0.0 && c->model.nu < 0.5) || !pos_finite(c->model.l) ||
        !pos_finite(t->omega) || !pos_finite(t->m1) || !pos_finite(t->m2) ||
        !pos_finite(t->charge.kc) || !pos_finite(t->charge.debye_m) || !pos_finite(t->period_s) ||
        !pos_finite(t->thrust_N) || !pos_finite(t->torque_Nm) || !pos_finite(t->charge_C) ||
        !pos_finite(t->x_l2)) {
        return CTF_E_TABLE_VALUE;
    }
    if (!rel_close(t->m, t->m1 + t->m2, 1e-12) ||
        !rel_close(c->model.b, t->m1 * t->m2 / (t->m * t->m), 1e-12)) {
        return CTF_E_TABLE_VALUE;
    }
    for (i = 0; i < 2; ++i) {
        if (!(c->c[i] >= 0.0)) {
            return CTF_E_TABLE_VALUE;
        }
    }
    for (i = 0; i < CTF_NM; ++i) {
        if (!pos_finite(c->Rinv[i])) {
            return CTF_E_TABLE_VALUE;
        }
    }
    for (i = 0; i < CTF_NX; ++i) {
        if (!(t->Q[i] >= 0.0)) {
            return CTF_E_TABLE_VALUE;
        }
    }
    if (ctf_sdc_check_state(t->X0) != CTF_OK || ctf_sdc_check_state(c->Xr) != CTF_OK) {
        return CTF_E_TABLE_VALUE;
    }
    if (ctf_nav_table_check(&t->nav) != CTF_OK) {
        return CTF_E_TABLE_VALUE;
    }
    return CTF_OK;
}

static ctf_status_t validate_schur(const ctf_table_t *t, ctf_table_work_t *w)
{
    double D[CTF_NX];
    const ctf_thetad_config_t *c = &t->ctl;
    ctf_lyap_blocks_t blk;
    ctf_status_t st;
    double amax;
    int i, j, k;

    st = ctf_lyap_blocks(&c->S, &blk);
    if (st != CTF_OK) {
        return CTF_E_TABLE_SCHUR;
    }
    for (k = 0; k < blk.nblk; ++k) { /* every diagonal block stable */
        int i0 = blk.start[k];
        if (blk.size[k] == 1) {
            if (!(c->S.m[i0][i0] < 0.0)) {
                return CTF_E_TABLE_SCHUR;
            }
        } else {
            double tr = c->S.m[i0][i0] + c->S.m[i0 + 1][i0 + 1];
            double det =
                c->S.m[i0][i0] * c->S.m[i0 + 1][i0 + 1] - c->S.m[i0][i0 + 1] * c->S.m[i0 + 1][i0];
            if (!(tr < 0.0) || !(det > 0.0)) {
                return CTF_E_TABLE_SCHUR;
            }
        }
    }
    /* Z^T Z = I */
    (void)ctf_la_mul_tn(&c->Z, &c->Z, &w->M1);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            double target = (i == j) ? 1.0 : 0.0;
            if (!(fabs(w->M1.m[i][j] - target) <= CTF_TABLE_TOL_ORTH)) {
                return CTF_E_TABLE_SCHUR;
            }
        }
    }
    /* Z S Z^T = D^-1 Acl D (the scaled closed loop, ctf_thetad_scaling); D from Q, and
     * the step's copy of it must be that */
    if (ctf_thetad_scaling(t->Q, D) != CTF_OK) {
        return CTF_E_TABLE_SCHUR;
    }
    for (i = 0; i < CTF_NX; ++i) {
        if (D[i] < c->D[i] || D[i] > c->D[i] || !ctf_la_isfinite(c->D[i])) {
            return CTF_E_TABLE_SCHUR;
        }
    }
    (void)ctf_la_mul(&c->Z, &c->S, &w->M1);
    (void)ctf_la_mul_nt(&w->M1, &c->Z, &w->M2);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->M1.m[i][j] = c->Acl.m[i][j] * D[j] / D[i];
        }
    }
    amax = ctf_la_maxabs(&w->M1);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            if (!(fabs(w->M2.m[i][j] - w->M1.m[i][j]) <= CTF_TABLE_TOL_SCHUR * amax)) {
                return CTF_E_TABLE_SCHUR;
            }
        }
    }
    return CTF_OK;
}

static ctf_status_t validate_model(const ctf_table_t *t, ctf_table_work_t *w)
{
    const ctf_thetad_config_t *c = &t->ctl;
    double r1, r2, r3, rq, res;
    int i, j;

    /* A0 = F(X0), Bm0 = Bm(X0) (the table belongs to this design model and X0) */
    if (ctf_sdc_design(&c->model, c->sdc, t->X0, c->Xr, &w->F) != CTF_OK ||
        ctf_sdc_Bm(&c->model, t->X0, &w->Bm) != CTF_OK) {
        return CTF_E_TABLE_MODEL;
    }
    if (!rows_close_sq(&c->A0, &w->F, CTF_TABLE_TOL_MODEL) ||
        !rows_close_w(&c->Bm0, &w->Bm, CTF_TABLE_TOL_MODEL)) {
        return CTF_E_TABLE_MODEL;
    }
    /* G0 = Bm0 R^-1 Bm0^T */
    (void)ctf_la_wdwt(&c->Bm0, c->Rinv, &c->Bm0, &w->G);
    if (!rows_close_sq(&c->G0, &w->G, CTF_TABLE_TOL_MODEL)) {
        return CTF_E_TABLE_MODEL;
    }
    /* Acl = A0 - G0 T0, compared per row against |A0| + |G0 T0| */
    (void)ctf_la_mul(&c->G0, &c->T0, &w->M1);
    for (i = 0; i < CTF_NX; ++i) {
        double scale = 0.0;
        for (j = 0; j < CTF_NX; ++j) {
            double v = fabs(c->A0.m[i][j]) + fabs(w->M1.m[i][j]);
            if (v > scale) {
                scale = v;
            }
        }
        for (j = 0; j < CTF_NX; ++j) {
            double d = c->Acl.m[i][j] - (c->A0.m[i][j] - w->M1.m[i][j]);
            if (!(fabs(d) <= CTF_TABLE_TOL_MODEL * scale)) {
                return CTF_E_TABLE_MODEL;
            }
        }
    }
    /* T0 positive definite */
    if (!is_spd(&c->T0, &w->M2)) {
        return CTF_E_TABLE_MODEL;
    }
    /* Riccati residual T0 A0 + A0^T T0 - T0 G0 T0 + Q, against the size of its terms */
    (void)ctf_la_mul(&c->T0, &c->A0, &w->M1); /* T0 A0 */
    (void)ctf_la_mul(&c->T0, &c->G0, &w->G);
    (void)ctf_la_mul(&w->G, &c->T0, &w->M2); /* T0 G0 T0 */
    r1 = ctf_la_norm_fro(&w->M1);
    r2 = ctf_la_norm_fro(&w->M2);
    rq = 0.0;
    for (i = 0; i < CTF_NX; ++i) {
        rq += t->Q[i] * t->Q[i];
    }
    rq = sqrt(rq);
    for (i = 0; i < CTF_NX; ++i) {
        for (j = 0; j < CTF_NX; ++j) {
            w->F.m[i][j] =
                w->M1.m[i][j] + w->M1.m[j][i] - w->M2.m[i][j] + ((i == j) ? t->Q[i] : 0.0);
        }
    }
    res = ctf_la_norm_fro(&w->F);
    r3 = 2.0 * r1 + r2 + rq;
    if (!(r3 > 0.0) || !(res <= CTF_TABLE_TOL_RICCATI * r3)) {
        return CTF_E_TABLE_MODEL;
    }
    /* U_ff = -B^+(Xr) f(Xr): B(Xr) U_ff + f(Xr)[6..11] = 0 in acceleration units */
    if (t->feedforward != 0u) {
        double fr[CTF_NX], d[CTF_NU];
        if (ctf_sdc_f(&c->model, c->Xr, fr) != CTF_OK ||
            ctf_sdc_Bdiag(&c->model, c->Xr, d) != CTF_OK) {
            return CTF_E_TABLE_MODEL;
        }
        for (i = 0; i < CTF_NU; ++i) {
            if (!(fabs(d[i] * t->Uff[i] + fr[CTF_NU + i]) <= CTF_TABLE_TOL_FF)) {
                return CTF_E_TABLE_MODEL;
            }
        }
    }
    return CTF_OK;
}

ctf_status_t ctf_table_validate(const ctf_table_t *t, ctf_table_work_t *w)
{
    const ctf_thetad_config_t *c;
    ctf_status_t st;
    double tmax, gmax;
    if (t == 0 || w == 0) {
        return CTF_E_ARG;
    }
    c = &t->ctl;
    if (t->version != CTF_TABLE_VERSION) {
        return CTF_E_TABLE_VERSION;
    }
    st = validate_values(t);
    if (st != CTF_OK) {
        return st;
    }
    tmax = ctf_la_maxabs(&c->T0);
    gmax = ctf_la_maxabs(&c->G0);
    if (!(ctf_la_asym(&c->T0) <= CTF_TABLE_TOL_SYM * tmax) ||
        !(ctf_la_asym(&c->G0) <= CTF_TABLE_TOL_SYM * gmax)) {
        return CTF_E_TABLE_SYMMETRY;
    }
    st = validate_schur(t, w);
    if (st != CTF_OK) {
        return st;
    }
    st = validate_model(t, w);
    if (st != CTF_OK) {
        return st;
    }
    return ctf_thetad_check_structure(c); /* the exact zeros the fast step relies on */
}

ctf_status_t ctf_table_load(const uint8_t *buf, size_t len, ctf_table_t *t, ctf_table_work_t *w)
{
    ctf_status_t st = ctf_table_decode(buf, len, t);
    if (st != CTF_OK) {
        return st;
    }
    return ctf_table_validate(t, w);
}
