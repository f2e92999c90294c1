/*
 * ctf_link.h - the processor-in-the-loop link: binary frames between the PIL node (host) and
 * the flight target (docs/pil.md §3). Shared by both ends; no heap, no I/O: bytes in, bytes
 * out. Every multi-byte field is little-endian, a double is its IEEE 754 bit pattern, so the
 * two ends need not share a byte order or a struct layout.
 *
 * Frame:
 *   offset  bytes  field
 *   0       4      magic CTF_LINK_MAGIC ("CTFL")
 *   4       2      type (CTF_LINK_T_*)
 *   6       2      payload length n (<= CTF_LINK_PAYLOAD_MAX)
 *   8       4      seq: the host's frame number; an answer carries the seq it answers
 *   12      n      payload
 *   12+n    4      CRC-32 of bytes 0 .. 12+n-1 (ctf_crc32, the parameter table's CRC)
 *
 * Exchange: host INIT (the application configuration) -> target READY (ctf_app_init's
 * status on the table in its flash); then host STATE (one ctf_app_input_t) -> target
 * COMMAND (ctf_app_output_t, ctf_app_update's return, the health counters and the timer
 * ticks the update took), and when the update ran the navigation filter (has_nav) the
 * filter's output and its health counters after it, in CTF_LINK_NAV_CHUNKS NAV frames
 * answering the same seq (the block is larger than a frame; docs/pil.md §3).
 */
#ifndef CTF_LINK_H
#define CTF_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_app.h"

#define CTF_LINK_MAGIC 0x4C465443u /* bytes 'C' 'T' 'F' 'L' */
#define CTF_LINK_HEADER_BYTES 12u
#define CTF_LINK_CRC_BYTES 4u
#define CTF_LINK_PAYLOAD_MAX 224u /* the largest payload, COMMAND (221 B), rounded up */
#define CTF_LINK_FRAME_MAX (CTF_LINK_HEADER_BYTES + CTF_LINK_PAYLOAD_MAX + CTF_LINK_CRC_BYTES)

/* Where the target reads its parameter table: a flash region of its own (fsw/target/
 * mps2_an500.ld, region TABLE) that the loader fills from the table file (docs/pil.md §2). */
#define CTF_LINK_TABLE_ADDR 0x000F0000u

#define CTF_LINK_T_INIT 1u    /* host -> target: ctf_app_config_t */
#define CTF_LINK_T_READY 2u   /* target -> host: init status, table address */
#define CTF_LINK_T_STATE 3u   /* host -> target: ctf_app_input_t */
#define CTF_LINK_T_COMMAND 4u /* target -> host: ctf_link_command_t */
#define CTF_LINK_T_NAV 5u     /* target -> host: one chunk of the navigation block */

/* payload sizes */
#define CTF_LINK_INIT_BYTES (4u + 4u + 3u * 8u)
#define CTF_LINK_READY_BYTES (4u + 4u + 4u)
/* STATE: has_state, resync, seq, tau, X; then measured (u8), valid (u32) and the
 * measurement record (docs/navigation.md §2): od_tau, od[6], range_tau, eps, angles_tau,
 * angles[2] */
#define CTF_LINK_STATE_BYTES                                                                       \
    (1u + 1u + 8u + 8u + 8u * CTF_NX + 1u + 4u +                                                   \
     8u * (1u + CTF_MEAS_OD_M + 2u + 1u + CTF_MEAS_ANGLES_M))
#define CTF_LINK_COMMAND_BYTES (8u * 15u + 4u * 5u + 8u * 9u + 4u + 4u + 1u)
/* The navigation block (ctf_link_pack_nav): the filter's output (ctf_nav_output_t in field
 * order: tau, xhat, p, scale, status (i32), nis, innov, innov_sigma, reject_run, resets,
 * substeps) and the application's filter counters (nav_accepted, nav_rejected,
 * nav_unmatched_od, nav_resets; u64), sent as chunks of at most CTF_LINK_NAV_CHUNK bytes,
 * each NAV payload = chunk index (u8), chunk count (u8), the chunk's bytes. */
#define CTF_LINK_NAV_BYTES                                                                         \
    (8u * (1u + 2u * CTF_NAV_NXI + CTF_NAV_NP + CTF_MEAS_NGROUPS + 2u * CTF_MEAS_NZ) +             \
     4u * (2u * CTF_MEAS_NGROUPS + 2u) + 8u * (2u * CTF_MEAS_NGROUPS + 2u))
#define CTF_LINK_NAV_CHUNK 216u
#define CTF_LINK_NAV_CHUNKS ((CTF_LINK_NAV_BYTES + CTF_LINK_NAV_CHUNK - 1u) / CTF_LINK_NAV_CHUNK)
/* the sizes docs/pil.md §3 states, and every payload fits a frame */
CTF_STATIC_ASSERT(CTF_LINK_INIT_BYTES == 32u, link_init_bytes);
CTF_STATIC_ASSERT(CTF_LINK_READY_BYTES == 12u, link_ready_bytes);
CTF_STATIC_ASSERT(CTF_LINK_STATE_BYTES == 215u, link_state_bytes);
CTF_STATIC_ASSERT(CTF_LINK_STATE_BYTES <= CTF_LINK_PAYLOAD_MAX, link_state_fits);
CTF_STATIC_ASSERT(CTF_LINK_COMMAND_BYTES == 221u, link_command_bytes);
CTF_STATIC_ASSERT(CTF_LINK_NAV_BYTES == 1928u, link_nav_bytes);
CTF_STATIC_ASSERT(CTF_LINK_NAV_CHUNKS == 9u, link_nav_chunks);
CTF_STATIC_ASSERT(2u + CTF_LINK_NAV_CHUNK <= CTF_LINK_PAYLOAD_MAX, link_nav_chunk_fits);
CTF_STATIC_ASSERT(CTF_LINK_COMMAND_BYTES <= CTF_LINK_PAYLOAD_MAX, link_payload_max);
CTF_STATIC_ASSERT(CTF_LINK_PAYLOAD_MAX <= 0xFFFFu, link_length_field);

/* The target's answer to one state. */
typedef struct {
    ctf_app_output_t out;    /* the command, mode and reason */
    ctf_status_t ret;        /* ctf_app_update's return value */
    ctf_app_health_t health; /* the application's counters after the update */
    uint32_t ticks;          /* target timer ticks around ctf_app_update (docs/pil.md §4) */
} ctf_link_command_t;        /* out.has_nav is sent (NAV frames follow), out.nav is not */

/* The target's answer to INIT. */
typedef struct {
    ctf_status_t status; /* ctf_app_init's status */
    uint32_t table_addr; /* where the target read its table */
    uint32_t table_len;
} ctf_link_ready_t;

/* Byte-wise receiver: hunts for the magic, then reads header, payload and CRC. */
typedef struct {
    uint8_t buf[CTF_LINK_FRAME_MAX];
    size_t n;    /* bytes held */
    size_t need; /* total frame bytes once the header is in, else 0 */
} ctf_link_rx_t;

/* A received frame (payload points into the receiver's buffer). */
typedef struct {
    uint16_t type;
    uint32_t seq;
    const uint8_t *payload;
    size_t len;
} ctf_link_frame_t;

/* Builds a frame of type/seq around payload[0..n) into frame (cap bytes); *len = its size.
 * CTF_E_ARG for NULL pointers, n > CTF_LINK_PAYLOAD_MAX or cap too small. */
ctf_status_t ctf_link_encode(uint16_t type, uint32_t seq, const uint8_t *payload, size_t n,
                             uint8_t *frame, size_t cap, size_t *len);

/* The same for a payload already in place at frame + CTF_LINK_HEADER_BYTES (no copy: a
 * small target builds its answer in the frame buffer). */
ctf_status_t ctf_link_seal(uint16_t type, uint32_t seq, size_t n, uint8_t *frame, size_t cap,
                           size_t *len);

/* Resets the receiver (drops a partial frame). */
ctf_status_t ctf_link_rx_reset(ctf_link_rx_t *rx);

/* Feeds one byte. *got = 1 and f filled when it completed a frame whose CRC is right; the
 * next byte starts a new frame. CTF_E_INPUT_CORRUPT when a complete frame failed its CRC or
 * a header gave a length above CTF_LINK_PAYLOAD_MAX (the receiver hunts for the next magic). */
ctf_status_t ctf_link_rx_push(ctf_link_rx_t *rx, uint8_t byte, int *got, ctf_link_frame_t *f);

/* Payload codecs: pack into buf (CTF_LINK_*_BYTES), unpack from exactly that many bytes
 * (CTF_E_INPUT_CORRUPT on a wrong length). */
ctf_status_t ctf_link_pack_config(const ctf_app_config_t *c, uint8_t *buf, size_t *n);
ctf_status_t ctf_link_unpack_config(const uint8_t *buf, size_t n, ctf_app_config_t *c);
ctf_status_t ctf_link_pack_ready(const ctf_link_ready_t *r, uint8_t *buf, size_t *n);
ctf_status_t ctf_link_unpack_ready(const uint8_t *buf, size_t n, ctf_link_ready_t *r);
ctf_status_t ctf_link_pack_state(const ctf_app_input_t *in, uint8_t *buf, size_t *n);
ctf_status_t ctf_link_unpack_state(const uint8_t *buf, size_t n, ctf_app_input_t *in);
ctf_status_t ctf_link_pack_command(const ctf_link_command_t *c, uint8_t *buf, size_t *n);
ctf_status_t ctf_link_unpack_command(const uint8_t *buf, size_t n, ctf_link_command_t *c);

/* NAV chunk `index` (< CTF_LINK_NAV_CHUNKS) of the block of (o, the nav counters of h) into
 * buf (2 + at most CTF_LINK_NAV_CHUNK bytes). Each chunk is packed straight from o and h, so
 * the sender needs no buffer of the whole block. */
ctf_status_t ctf_link_pack_nav(const ctf_nav_output_t *o, const ctf_app_health_t *h, uint32_t index,
                               uint8_t *buf, size_t *n);
/* Puts the NAV payload buf[0..n) into block at its place, if it is chunk `index`, of
 * CTF_LINK_NAV_CHUNKS, and of that chunk's length (else CTF_E_INPUT_CORRUPT). */
ctf_status_t ctf_link_unpack_nav(const uint8_t *buf, size_t n, uint32_t index,
                                 uint8_t block[CTF_LINK_NAV_BYTES]);
/* The filter's output and h's nav counters (h's other fields untouched) of a whole block. */
ctf_status_t ctf_link_decode_nav(const uint8_t block[CTF_LINK_NAV_BYTES], ctf_nav_output_t *o,
                                 ctf_app_health_t *h);

#endif /* CTF_LINK_H */
