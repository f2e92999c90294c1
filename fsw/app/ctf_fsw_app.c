/*
 * ctf_fsw_app.c - the program's flight application and its table file (ctf_fsw_app.h).
 */
#include "ctf_fsw_app.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

ctf_app_t g_ctf_fsw_app;
/* The table file's bytes (one more than a valid table, to detect an oversize file). */
static uint8_t g_table_buf[CTF_TABLE_BYTES + 1u];

int ctf_fsw_app_load(const char *path, const ctf_app_config_t *cfg)
{
    FILE *f;
    size_t len;
    ctf_status_t st;

    f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "ctf-fsw: table %s: cannot open: %s\n", path, strerror(errno));
        return -1;
    }
    len = fread(g_table_buf, 1, sizeof g_table_buf, f);
    if (ferror(f)) {
        fprintf(stderr, "ctf-fsw: table %s: read error\n", path);
        (void)fclose(f);
        return -1;
    }
    (void)fclose(f);
    st = ctf_app_init(&g_ctf_fsw_app, cfg, g_table_buf, len);
    if (st != CTF_OK) {
        fprintf(stderr, "ctf-fsw: table %s: %s (status %d, %zu bytes read, %u expected)\n", path,
                ctf_status_str(st), (int)st, len, (unsigned)CTF_TABLE_BYTES);
        return -1;
    }
    return 0;
}
