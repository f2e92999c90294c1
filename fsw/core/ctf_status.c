/*
 * ctf_status.c - names and descriptions of the core status codes (ctf_status.h).
 */
#include "ctf_status.h"

/* One row per code, in the order of ctf_status_t: the enumerator's name without CTF_, and
 * a short description. */
static const struct {
    const char *name;
    const char *text;
} k_status[CTF_STATUS_COUNT] = {
    { "OK", "ok" },
    { "E_ARG", "invalid argument" },
    { "E_NOT_INIT", "not initialised" },
    { "E_INPUT_NONFINITE", "non-finite input" },
    { "E_INPUT_DOMAIN", "input outside the model domain" },
    { "E_NUMERIC", "internal numeric failure" },
    { "E_TABLE_SIZE", "table size error" },
    { "E_TABLE_MAGIC", "table magic mismatch" },
    { "E_TABLE_VERSION", "table version unsupported" },
    { "E_TABLE_CRC", "table CRC mismatch" },
    { "E_TABLE_DIMS", "table dimensions mismatch" },
    { "E_TABLE_VALUE", "table value invalid" },
    { "E_TABLE_SYMMETRY", "table matrix not symmetric" },
    { "E_TABLE_SCHUR", "table Schur factors invalid" },
    { "E_TABLE_MODEL", "table model data inconsistent" },
    { "E_UNSUPPORTED", "variant not supported by the flight core" },
    { "E_INPUT_STALE", "stale input: last command held" },
    { "E_INPUT_TIMEOUT", "input timeout: safe mode" },
    { "E_INPUT_SEQUENCE", "state sequence number not newer" },
    { "E_INPUT_TIME", "state time not increasing" },
    { "E_INPUT_CORRUPT", "message integrity check failed" },
    { "E_RESIDUAL", "Lyapunov residual check failed" },
    { "E_NAV_REJECT", "navigation updates rejected persistently: last command held" },
    { "E_NAV_LOST", "navigation updates rejected too long: safe mode" },
    { "E_NAV_CONFIG", "measured input and table navigation setting disagree" },
};

const char *ctf_status_str(ctf_status_t s)
{
    int i = (int)s;
    if (i < 0 || i >= CTF_STATUS_COUNT) {
        return "unknown status";
    }
    return k_status[i].text;
}

const char *ctf_status_name(ctf_status_t s)
{
    int i = (int)s;
    if (i < 0 || i >= CTF_STATUS_COUNT) {
        return "UNKNOWN";
    }
    return k_status[i].name;
}
