/*
 * ctf_msgcheck.h - integrity checks of received ctf messages, shared by the nodes, the
 * fault-injection proxy and the fuzz targets (docs/robustness.md).
 *
 * Every ctf message ends with an int32 field `crc`: the CRC-32C (Castagnoli, reflected
 * polynomial 0x82F63B78, initial value and final XOR 0xFFFFFFFF) of all encoded bytes
 * before it (the LCM fingerprint included), stored big-endian like every LCM integer. UDP's
 * own checksum already catches most bit errors; the CRC catches what a proxy, a buffer
 * overrun or a test corrupts, so a corrupted message is rejected and counted instead of
 * being flown.
 *
 * A message is accepted when: its length is exactly the fixed encoded size of its type,
 * the CRC matches, lcm-gen's decoder accepts it (fingerprint), and its structural fields
 * are sane (sequence numbers >= 0, known flag bits, mode in range; for commands every real
 * finite; for states the measurement valid bits known and only with FLAG_MEASURED, and the
 * epoch and values of every valid measurement finite, docs/navigation.md §2: a measurement
 * is not a state the mode logic can judge, so a corrupt one is dropped with its message). The physical plausibility of a state (finite, inside the model's range,
 * sequence and time monotonic) is the flight core's check (fsw/core/ctf_mode.h), so that a
 * bad state drives the mode logic rather than vanishing.
 */
#ifndef CTF_MSGCHECK_H
#define CTF_MSGCHECK_H

#include <stddef.h>
#include <stdint.h>

#include "ctf_command_t.h"
#include "ctf_health_t.h"
#include "ctf_nav_t.h"
#include "ctf_state_t.h"
#include "ctf_truth_t.h"

typedef enum {
    CTF_MSG_OK = 0,
    CTF_MSG_ESIZE = 1,   /* length differs from the type's encoded size */
    CTF_MSG_ECRC = 2,    /* CRC mismatch */
    CTF_MSG_EDECODE = 3, /* lcm-gen decoder refused it (fingerprint) */
    CTF_MSG_EFIELD = 4   /* a structural field is out of range or a real is not finite */
} ctf_msg_status_t;

/* CRC-32C of n bytes. */
uint32_t ctf_msg_crc32c(const uint8_t *buf, size_t n);

/* Writes the CRC of buf[0, n-4) into buf[n-4, n) (big-endian); n is the encoded length.
 * -1 if n < 12. */
int ctf_msg_seal(uint8_t *buf, size_t n);

/* 1 if buf[n-4, n) holds the CRC of buf[0, n-4). */
int ctf_msg_crc_ok(const uint8_t *buf, size_t n);

/* Size, CRC, decode, structural checks; *m is filled only on CTF_MSG_OK. */
ctf_msg_status_t ctf_msg_check_state(const void *buf, size_t len, ctf_state_t *m);
ctf_msg_status_t ctf_msg_check_command(const void *buf, size_t len, ctf_command_t *m);
ctf_msg_status_t ctf_msg_check_truth(const void *buf, size_t len, ctf_truth_t *m);
ctf_msg_status_t ctf_msg_check_health(const void *buf, size_t len, ctf_health_t *m);
ctf_msg_status_t ctf_msg_check_nav(const void *buf, size_t len, ctf_nav_t *m);

/* A short constant description of s. */
const char *ctf_msg_status_str(ctf_msg_status_t s);

#endif /* CTF_MSGCHECK_H */
