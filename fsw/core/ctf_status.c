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

const char *ctf_status_name(ctf_status_t s)
{
    static const char *const name[CTF_STATUS_COUNT] = {
        "OK",
        "E_ARG",
        "E_NOT_INIT",
        "E_INPUT_NONFINITE",
        "E_INPUT_DOMAIN",
        "E_NUMERIC",
        "E_TABLE_SIZE",
        "E_TABLE_MAGIC",
        "E_TABLE_VERSION",
        "E_TABLE_CRC",
        "E_TABLE_DIMS",
        "E_TABLE_VALUE",
        "E_TABLE_SYMMETRY",
        "E_TABLE_SCHUR",
        "E_TABLE_MODEL",
        "E_UNSUPPORTED",
        "E_INPUT_STALE",
        "E_INPUT_TIMEOUT",
        "E_INPUT_SEQUENCE",
        "E_INPUT_TIME",
        "E_INPUT_CORRUPT",
        "E_RESIDUAL",
    };
    int i = (int)s;
    if (i < 0 || i >= CTF_STATUS_COUNT) {
        return "UNKNOWN";
    }
    return name[i];
}
