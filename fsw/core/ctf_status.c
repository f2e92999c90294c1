/*
 * ctf_status.c - descriptions of the core status codes (ctf_status.h).
 */
#include "ctf_status.h"

const char *ctf_status_str(ctf_status_t s)
{
    static const char *const text[CTF_STATUS_COUNT] = {
        "ok",
        "invalid argument",
        "not initialised",
        "non-finite input",
        "input outside the model domain",
        "internal numeric failure",
        "table size error",
        "table magic mismatch",
        "table version unsupported",
        "table CRC mismatch",
        "table dimensions mismatch",
        "table value invalid",
        "table matrix not symmetric",
        "table Schur factors invalid",
        "table model data inconsistent",
        "variant not supported by the flight core",
        "stale input: last command held",
        "input timeout: safe mode",
        "state sequence number not newer",
        "state time not increasing",
        "message integrity check failed",
        "Lyapunov residual check failed",
    };
    int i = (int)s;
    if (i < 0 || i >= CTF_STATUS_COUNT) {
        return "unknown status";
    }
    return text[i];
}
