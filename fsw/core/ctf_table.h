/*
 * ctf_table.h - the flight parameter table: layout, CRC-32, encoding, load and validation
 * (docs/control.md §5).
 *
 * The ground tool (fsw/ground, ctf-gen) computes the table from a scenario; the flight
 * software loads and validates it once at start-up and then only reads it.
 *
 * Binary format, version 3. Every integer is an unsigned 32-bit little-endian word; every
 * real is an IEEE-754 binary64 stored little-endian (byte 0 = least significant byte of
 * the 64-bit pattern). The bytes are assembled explicitly, so a table written on any host
 * loads on a big- or little-endian target (whose double and uint64 byte orders agree).
 *
 *   offset  size  field
 *   0       8     magic "CTF-PTBL" (ASCII, 43 54 46 2D 50 54 42 4C)
 *   8       4     format version (CTF_TABLE_VERSION)
 *   12      4     total size in bytes, including the CRC (CTF_TABLE_BYTES)
 *   16      4     nx (12)
 *   20      4     nu (6)
 *   24      4     nv (12)
 *   28      4     number of reals in the payload (CTF_TABLE_NREAL)
 *   32      4     design (0 theta-D, 1 LQR)
 *   36      4     sdc (0 moon, 1 target) = ctl.sdc
 *   40      4     feedforward (0 or 1)
 *   44      4     reserved, 0
 *   48      8*N   the reals, in the order of ctf_table_field() (see ctf_table.c: scalars,
 *                 then vectors, then the matrices row-major)
 *   48+8N   4     CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, initial value and
 *                 final XOR 0xFFFFFFFF) of bytes [0, 48 + 8N)
 *
 * Version 3 appends the navigation filter's block (ctf_nav_table_t, CTF_NAV_TABLE_NREAL reals,
 * docs/navigation.md §3.5, docs/control.md §11): all zeros when the scenario has no
 * `sensors` (the filter does not fly), else its non-dimensional constants; a version-2
 * table is refused (CTF_E_TABLE_VERSION).
 *
 * Since version 2 the matrices Z, S are the real Schur factors of the scaled closed loop,
 * Z S Z^T = D^-1 Acl D with D = diag(Q)^-1/2 (1 where Q_ii is not positive,
 * ctf_thetad_scaling): the coordinates in which the step solves its Lyapunov equations
 * (ctf_thetad.h). D is not stored; decode derives it from Q. A version-1 table (Z, S the
 * Schur factors of Acl itself) has the same size and layout, so only the version word tells
 * them apart: decode refuses every version but CTF_TABLE_VERSION (CTF_E_TABLE_VERSION).
 *
 * Load order of checks: size >= header, magic, version, size field == buffer length, CRC,
 * dimensions, then the values (ctf_table_validate).
 */
#ifndef CTF_TABLE_H
#define CTF_TABLE_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_charge.h"
#include "ctf_dims.h"
#include "ctf_linalg.h"
#include "ctf_nav.h"
#include "ctf_status.h"
#include "ctf_thetad.h"

#define CTF_TABLE_VERSION 3u /* 2: Z, S are the Schur factors of D^-1 Acl D; 3: the nav block */
#define CTF_TABLE_HEADER_BYTES 48u
/* 20 scalars + 60 vector entries + 1080 matrix entries + the nav block */
#define CTF_TABLE_NREAL (1160u + CTF_NAV_TABLE_NREAL)
#define CTF_TABLE_BYTES (CTF_TABLE_HEADER_BYTES + 8u * CTF_TABLE_NREAL + 4u) /* 9804 */
CTF_STATIC_ASSERT(CTF_TABLE_BYTES == 9804u, table_bytes);

/* Validation tolerances (relative; see ctf_table_validate). */
#define CTF_TABLE_TOL_SYM 1e-12     /* |T0 - T0^T|, |G0 - G0^T| vs max |entry| */
#define CTF_TABLE_TOL_MODEL 1e-9    /* A0, Bm0, G0, Acl vs recomputed, per row */
#define CTF_TABLE_TOL_ORTH 1e-12    /* |Z^T Z - I| */
#define CTF_TABLE_TOL_SCHUR 1e-10   /* |Z S Z^T - D^-1 Acl D| vs max |D^-1 Acl D| */
#define CTF_TABLE_TOL_RICCATI 1e-10 /* Riccati residual vs the size of its terms */
#define CTF_TABLE_TOL_FF 1e-12      /* B(Xr) U_ff + (f(Xr))_6..11, absolute */

/* Everything the flight software needs, decoded. Read-only after a successful load. */
typedef struct {
    uint32_t version;           /* format version the table was read with */
    uint32_t feedforward;       /* 1: add U_ff to U (docs/control.md §7) */
    double omega;               /* rate of the primaries [rad/s] */
    double m1, m2, m;           /* masses [kg], m = m1 + m2 */
    double period_s;            /* control period [s] */
    double thrust_N;            /* limit per thrust axis [N] */
    double torque_Nm;           /* limit per libration torque [N m] */
    double charge_C;            /* limit per charge magnitude [C] */
    double x_l2;                /* CRTBP L2 of nu (non-dimensional, from the Moon) */
    double riccati_residual;    /* ground tool: ||T0 A0 + A0^T T0 - T0 G0 T0 + Q|| / ||Q|| */
    double acl_max_real;        /* ground tool: largest real part of eig(Acl) */
    double X0[CTF_NX];          /* the maneuver's initial state (where A0, Bm0 were taken) */
    double Q[CTF_NX];           /* diagonal of the state weight (reference, diagnostics) */
    double Uff[CTF_NU];         /* -B^+(Xr) f(Xr) (non-dimensional) */
    ctf_charge_config_t charge; /* kc and the ASSUMED Debye length */
    ctf_thetad_config_t ctl;    /* controller: model constants, design, T0, Schur, ... */
    ctf_nav_table_t nav;        /* navigation filter (zeros, enabled = 0: not flown) */
} ctf_table_t;

/* Scratch of the validation (part of the application's workspace; no statics). */
typedef struct {
    ctf_mat_t F, G, M1, M2;
    ctf_matw_t Bm;
} ctf_table_work_t;

/* Description of one run of reals in the payload, in payload order. */
typedef struct {
    const char *name; /* e.g. "ctl.T0" */
    size_t offset;    /* byte offset of the first real inside ctf_table_t */
    uint32_t count;   /* number of reals (row-major for matrices) */
    uint32_t rows;    /* 1 for scalars and vectors, else the matrix rows */
} ctf_table_field_t;

/* Number of fields, and field i (NULL if out of range). The payload is the fields' reals
 * back to back; field i starts at CTF_TABLE_HEADER_BYTES + 8 * (sum of earlier counts). */
uint32_t ctf_table_field_count(void);
const ctf_table_field_t *ctf_table_field(uint32_t i);

/* CRC-32 (IEEE 802.3) of n bytes; ctf_crc32_update continues a running CRC (start with
 * 0, as ctf_crc32 does). */
uint32_t ctf_crc32_update(uint32_t crc, const uint8_t *buf, size_t n);
uint32_t ctf_crc32(const uint8_t *buf, size_t n);

/* Encodes t (its version field is ignored: CTF_TABLE_VERSION is written) into buf, which
 * must hold CTF_TABLE_BYTES; *len receives CTF_TABLE_BYTES. No validation of the values. */
ctf_status_t ctf_table_encode(const ctf_table_t *t, uint8_t *buf, size_t cap, size_t *len);

/* Checks the format (size, magic, version, CRC, dimensions) and decodes; no value checks. */
ctf_status_t ctf_table_decode(const uint8_t *buf, size_t len, ctf_table_t *t);

/* Value checks of a decoded table:
 *  - design THETA_D or LQR, sdc MOON or TARGET (else CTF_E_UNSUPPORTED); feedforward 0/1;
 *  - every real finite; positive constants (l, omega, masses, kc, Debye length, period,
 *    limits, R^-1), m = m1 + m2 and b = m1 m2 / m^2, 0 < nu < 1/2, Q >= 0, c_i >= 0,
 *    X0 and Xr inside the model domain (CTF_E_TABLE_VALUE);
 *  - T0, G0 symmetric (CTF_E_TABLE_SYMMETRY);
 *  - S quasi-triangular with stable blocks, Z orthogonal, Z S Z^T = D^-1 Acl D, the
 *    config's D the one derived from Q (CTF_E_TABLE_SCHUR);
 *  - A0 = F(X0), Bm0 = Bm(X0), G0 = Bm0 R^-1 Bm0^T, Acl = A0 - G0 T0, T0 positive
 *    definite, small Riccati residual, U_ff = -B^+(Xr) f(Xr) when used
 *    (CTF_E_TABLE_MODEL);
 *  - the nav block (ctf_nav_table_check: zeros when disabled; positive sigmas and gates,
 *    integer reject_hold < reject_safe, ...; CTF_E_TABLE_VALUE);
 *  - Bm0 with exactly the pattern of Bm(X), G0 exactly diagonal (ctf_thetad_check_structure,
 *    CTF_E_TABLE_MODEL). */
ctf_status_t ctf_table_validate(const ctf_table_t *t, ctf_table_work_t *w);

/* decode + validate. */
ctf_status_t ctf_table_load(const uint8_t *buf, size_t len, ctf_table_t *t, ctf_table_work_t *w);

#endif /* CTF_TABLE_H */
