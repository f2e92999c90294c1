/*
 * ctf_link.c - frames and payload codecs of the PIL link (ctf_link.h, docs/pil.md §3).
 */
#include "ctf_link.h"

#include <string.h>

#include "ctf_table.h"

/* A writer at logical offset n; it stores only bytes lo <= n < hi, at p[n - lo], so that one
 * packer can write any chunk of a payload larger than its buffer (the NAV block). */
typedef struct {
    uint8_t *p;
    size_t n;
    size_t lo, hi;
} wr_t;

typedef struct {
    const uint8_t *p;
    size_t n;
} rd_t;

static void wr_init(wr_t *w, uint8_t *p)
{
    w->p = p;
    w->n = 0u;
    w->lo = 0u;
    w->hi = SIZE_MAX;
}

static void put_u8(wr_t *w, uint8_t v)
{
    if (w->n >= w->lo && w->n < w->hi) {
        w->p[w->n - w->lo] = v;
    }
    w->n++;
}

static void put_u32(wr_t *w, uint32_t v)
{
    uint32_t k;
    for (k = 0u; k < 4u; ++k) {
        put_u8(w, (uint8_t)(v >> (8u * k)));
    }
}

static void put_u64(wr_t *w, uint64_t v)
{
    uint32_t k;
    for (k = 0u; k < 8u; ++k) {
        put_u8(w, (uint8_t)(v >> (8u * k)));
    }
}

static void put_f64(wr_t *w, double v)
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    put_u64(w, b);
}

static void put_i32(wr_t *w, int32_t v)
{
    put_u32(w, (uint32_t)v);
}

static uint32_t get_u32(rd_t *r)
{
    uint32_t v = 0u, k;
    for (k = 0u; k < 4u; ++k) {
        v |= (uint32_t)r->p[r->n++] << (8u * k);
    }
    return v;
}

static uint64_t get_u64(rd_t *r)
{
    uint64_t v = 0u;
    uint32_t k;
    for (k = 0u; k < 8u; ++k) {
        v |= (uint64_t)r->p[r->n++] << (8u * k);
    }
    return v;
}

static double get_f64(rd_t *r)
{
    uint64_t b = get_u64(r);
    double v;
    memcpy(&v, &b, sizeof v);
    return v;
}

static int32_t get_i32(rd_t *r)
{
    uint32_t u = get_u32(r);
    int32_t v;
    memcpy(&v, &u, sizeof v); /* two's complement bit pattern */
    return v;
}

/* a status code from the wire: out-of-range values become CTF_E_INPUT_CORRUPT */
static ctf_status_t to_status(int32_t v)
{
    return (v >= 0 && v < CTF_STATUS_COUNT) ? (ctf_status_t)v : CTF_E_INPUT_CORRUPT;
}

ctf_status_t ctf_link_seal(uint16_t type, uint32_t seq, size_t n, uint8_t *frame, size_t cap,
                           size_t *len)
{
    wr_t w;
    if (frame == NULL || len == NULL || n > CTF_LINK_PAYLOAD_MAX ||
        cap < CTF_LINK_HEADER_BYTES + n + CTF_LINK_CRC_BYTES) {
        return CTF_E_ARG;
    }
    wr_init(&w, frame);
    put_u32(&w, CTF_LINK_MAGIC);
    put_u8(&w, (uint8_t)(type & 0xFFu));
    put_u8(&w, (uint8_t)(type >> 8u));
    put_u8(&w, (uint8_t)(n & 0xFFu));
    put_u8(&w, (uint8_t)(n >> 8u));
    put_u32(&w, seq);
    w.n += n;
    put_u32(&w, ctf_crc32(frame, w.n));
    *len = w.n;
    return CTF_OK;
}

ctf_status_t ctf_link_encode(uint16_t type, uint32_t seq, const uint8_t *payload, size_t n,
                             uint8_t *frame, size_t cap, size_t *len)
{
    if (frame == NULL || len == NULL || (payload == NULL && n > 0u) || n > CTF_LINK_PAYLOAD_MAX ||
        cap < CTF_LINK_HEADER_BYTES + n + CTF_LINK_CRC_BYTES) {
        return CTF_E_ARG;
    }
    if (n > 0u) {
        memmove(frame + CTF_LINK_HEADER_BYTES, payload, n);
    }
    return ctf_link_seal(type, seq, n, frame, cap, len);
}

ctf_status_t ctf_link_rx_reset(ctf_link_rx_t *rx)
{
    if (rx == NULL) {
        return CTF_E_ARG;
    }
    rx->n = 0u;
    rx->need = 0u;
    return CTF_OK;
}

static uint8_t magic_byte(size_t i)
{
    return (uint8_t)(CTF_LINK_MAGIC >> (8u * (uint32_t)i));
}

ctf_status_t ctf_link_rx_push(ctf_link_rx_t *rx, uint8_t byte, int *got, ctf_link_frame_t *f)
{
    rd_t r;
    if (rx == NULL || got == NULL || f == NULL || rx->n >= CTF_LINK_FRAME_MAX) {
        return CTF_E_ARG;
    }
    *got = 0;
    if (rx->n < 4u) { /* hunting for the magic */
        if (byte == magic_byte(rx->n)) {
            rx->buf[rx->n++] = byte;
        } else {
            rx->n = (byte == magic_byte(0u)) ? 1u : 0u;
            rx->buf[0] = byte;
        }
        return CTF_OK;
    }
    rx->buf[rx->n++] = byte;
    if (rx->n == CTF_LINK_HEADER_BYTES) {
        size_t plen = (size_t)rx->buf[6] | ((size_t)rx->buf[7] << 8u);
        if (plen > CTF_LINK_PAYLOAD_MAX) {
            rx->n = 0u;
            return CTF_E_INPUT_CORRUPT;
        }
        rx->need = CTF_LINK_HEADER_BYTES + plen + CTF_LINK_CRC_BYTES;
    }
    if (rx->n < CTF_LINK_HEADER_BYTES || rx->n < rx->need) {
        return CTF_OK;
    }
    r.p = rx->buf;
    r.n = rx->need - CTF_LINK_CRC_BYTES;
    rx->n = 0u;
    if (get_u32(&r) != ctf_crc32(rx->buf, rx->need - CTF_LINK_CRC_BYTES)) {
        rx->need = 0u;
        return CTF_E_INPUT_CORRUPT;
    }
    f->type = (uint16_t)((uint32_t)rx->buf[4] | ((uint32_t)rx->buf[5] << 8u));
    r.n = 8u;
    f->seq = get_u32(&r);
    f->payload = rx->buf + CTF_LINK_HEADER_BYTES;
    f->len = rx->need - CTF_LINK_HEADER_BYTES - CTF_LINK_CRC_BYTES;
    rx->need = 0u;
    *got = 1;
    return CTF_OK;
}

ctf_status_t ctf_link_pack_config(const ctf_app_config_t *c, uint8_t *buf, size_t *n)
{
    wr_t w;
    if (c == NULL || buf == NULL || n == NULL) {
        return CTF_E_ARG;
    }
    wr_init(&w, buf);
    put_u32(&w, c->hold_steps);
    put_u32(&w, c->recover_steps);
    put_f64(&w, c->beta_max);
    put_f64(&w, c->eps_min);
    put_f64(&w, c->x_min);
    *n = w.n;
    return CTF_OK;
}

ctf_status_t ctf_link_unpack_config(const uint8_t *buf, size_t n, ctf_app_config_t *c)
{
    rd_t r;
    if (buf == NULL || c == NULL) {
        return CTF_E_ARG;
    }
    if (n != CTF_LINK_INIT_BYTES) {
        return CTF_E_INPUT_CORRUPT;
    }
    r.p = buf;
    r.n = 0u;
    c->hold_steps = get_u32(&r);
    c->recover_steps = get_u32(&r);
    c->beta_max = get_f64(&r);
    c->eps_min = get_f64(&r);
    c->x_min = get_f64(&r);
    return CTF_OK;
}

ctf_status_t ctf_link_pack_ready(const ctf_link_ready_t *rd, uint8_t *buf, size_t *n)
{
    wr_t w;
    if (rd == NULL || buf == NULL || n == NULL) {
        return CTF_E_ARG;
    }
    wr_init(&w, buf);
    put_i32(&w, (int32_t)rd->status);
    put_u32(&w, rd->table_addr);
    put_u32(&w, rd->table_len);
    *n = w.n;
    return CTF_OK;
}

ctf_status_t ctf_link_unpack_ready(const uint8_t *buf, size_t n, ctf_link_ready_t *rd)
{
    rd_t r;
    if (buf == NULL || rd == NULL) {
        return CTF_E_ARG;
    }
    if (n != CTF_LINK_READY_BYTES) {
        return CTF_E_INPUT_CORRUPT;
    }
    r.p = buf;
    r.n = 0u;
    rd->status = to_status(get_i32(&r));
    rd->table_addr = get_u32(&r);
    rd->table_len = get_u32(&r);
    return CTF_OK;
}

ctf_status_t ctf_link_pack_state(const ctf_app_input_t *in, uint8_t *buf, size_t *n)
{
    wr_t w;
    int k;
    if (in == NULL || buf == NULL || n == NULL) {
        return CTF_E_ARG;
    }
    wr_init(&w, buf);
    put_u8(&w, (uint8_t)(in->has_state != 0));
    put_u8(&w, (uint8_t)(in->resync != 0));
    put_u64(&w, (uint64_t)in->seq);
    put_f64(&w, in->tau);
    for (k = 0; k < CTF_NX; ++k) {
        put_f64(&w, in->X[k]);
    }
    put_u8(&w, (uint8_t)(in->measured != 0));
    put_u32(&w, in->meas.valid);
    put_f64(&w, in->meas.od_tau);
    for (k = 0; k < CTF_MEAS_OD_M; ++k) {
        put_f64(&w, in->meas.od[k]);
    }
    put_f64(&w, in->meas.range_tau);
    put_f64(&w, in->meas.eps);
    put_f64(&w, in->meas.angles_tau);
    for (k = 0; k < CTF_MEAS_ANGLES_M; ++k) {
        put_f64(&w, in->meas.angles[k]);
    }
    *n = w.n;
    return CTF_OK;
}

ctf_status_t ctf_link_unpack_state(const uint8_t *buf, size_t n, ctf_app_input_t *in)
{
    rd_t r;
    uint64_t s;
    int k;
    if (buf == NULL || in == NULL) {
        return CTF_E_ARG;
    }
    if (n != CTF_LINK_STATE_BYTES) {
        return CTF_E_INPUT_CORRUPT;
    }
    r.p = buf;
    r.n = 2u;
    in->has_state = buf[0] != 0u;
    in->resync = buf[1] != 0u;
    s = get_u64(&r);
    memcpy(&in->seq, &s, sizeof in->seq);
    in->tau = get_f64(&r);
    for (k = 0; k < CTF_NX; ++k) {
        in->X[k] = get_f64(&r);
    }
    in->measured = r.p[r.n++] != 0u;
    in->meas.valid = get_u32(&r);
    in->meas.od_tau = get_f64(&r);
    for (k = 0; k < CTF_MEAS_OD_M; ++k) {
        in->meas.od[k] = get_f64(&r);
    }
    in->meas.range_tau = get_f64(&r);
    in->meas.eps = get_f64(&r);
    in->meas.angles_tau = get_f64(&r);
    for (k = 0; k < CTF_MEAS_ANGLES_M; ++k) {
        in->meas.angles[k] = get_f64(&r);
    }
    return CTF_OK;
}

ctf_status_t ctf_link_pack_command(const ctf_link_command_t *c, uint8_t *buf, size_t *n)
{
    wr_t w;
    const ctf_fsw_output_t *o;
    const ctf_app_health_t *h;
    int k;
    if (c == NULL || buf == NULL || n == NULL) {
        return CTF_E_ARG;
    }
    o = &c->out.cmd;
    h = &c->health;
    wr_init(&w, buf);
    for (k = 0; k < CTF_NU; ++k) {
        put_f64(&w, o->u[k]);
    }
    for (k = 0; k < 3; ++k) {
        put_f64(&w, o->thrust_N[k]);
    }
    put_f64(&w, o->torque_Nm[0]);
    put_f64(&w, o->torque_Nm[1]);
    put_f64(&w, o->coulomb_cmd_N);
    put_f64(&w, o->coulomb_N);
    put_f64(&w, o->q_C[0]);
    put_f64(&w, o->q_C[1]);
    put_i32(&w, o->flags);
    put_i32(&w, (int32_t)o->status);
    put_i32(&w, c->out.mode);
    put_i32(&w, (int32_t)c->out.reason);
    put_i32(&w, (int32_t)c->ret);
    put_u64(&w, h->steps);
    put_u64(&w, h->limited);
    put_u64(&w, h->rejected_sequence);
    put_u64(&w, h->rejected_time);
    put_u64(&w, h->rejected_state);
    put_u64(&w, h->numeric_errors);
    put_u64(&w, h->hold_steps);
    put_u64(&w, h->safe_steps);
    put_u64(&w, h->transitions);
    put_i32(&w, (int32_t)h->last_error);
    put_u32(&w, c->ticks);
    put_u8(&w, (uint8_t)(c->out.has_nav != 0 && c->out.nav != NULL));
    *n = w.n;
    return CTF_OK;
}

ctf_status_t ctf_link_unpack_command(const uint8_t *buf, size_t n, ctf_link_command_t *c)
{
    rd_t r;
    ctf_fsw_output_t *o;
    ctf_app_health_t *h;
    int k;
    if (buf == NULL || c == NULL) {
        return CTF_E_ARG;
    }
    if (n != CTF_LINK_COMMAND_BYTES) {
        return CTF_E_INPUT_CORRUPT;
    }
    o = &c->out.cmd;
    h = &c->health;
    r.p = buf;
    r.n = 0u;
    for (k = 0; k < CTF_NU; ++k) {
        o->u[k] = get_f64(&r);
    }
    for (k = 0; k < 3; ++k) {
        o->thrust_N[k] = get_f64(&r);
    }
    o->torque_Nm[0] = get_f64(&r);
    o->torque_Nm[1] = get_f64(&r);
    o->coulomb_cmd_N = get_f64(&r);
    o->coulomb_N = get_f64(&r);
    o->q_C[0] = get_f64(&r);
    o->q_C[1] = get_f64(&r);
    o->flags = get_i32(&r);
    o->status = to_status(get_i32(&r));
    c->out.mode = get_i32(&r);
    c->out.reason = to_status(get_i32(&r));
    c->ret = to_status(get_i32(&r));
    h->steps = get_u64(&r);
    h->limited = get_u64(&r);
    h->rejected_sequence = get_u64(&r);
    h->rejected_time = get_u64(&r);
    h->rejected_state = get_u64(&r);
    h->numeric_errors = get_u64(&r);
    h->hold_steps = get_u64(&r);
    h->safe_steps = get_u64(&r);
    h->transitions = get_u64(&r);
    h->last_error = to_status(get_i32(&r));
    c->ticks = get_u32(&r);
    c->out.has_nav = r.p[r.n++] != 0u;
    c->out.nav = NULL; /* the NAV frames carry it */
    return CTF_OK;
}

/* The NAV block (ctf_link.h, CTF_LINK_NAV_BYTES) through w: the same walk packs any chunk. */
static void put_nav_block(wr_t *w, const ctf_nav_output_t *o, const ctf_app_health_t *h)
{
    int k;
    put_f64(w, o->tau);
    for (k = 0; k < CTF_NAV_NXI; ++k) {
        put_f64(w, o->xhat[k]);
    }
    for (k = 0; k < CTF_NAV_NP; ++k) {
        put_f64(w, o->p[k]);
    }
    for (k = 0; k < CTF_NAV_NXI; ++k) {
        put_f64(w, o->scale[k]);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        put_i32(w, o->status[k]);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        put_f64(w, o->nis[k]);
    }
    for (k = 0; k < CTF_MEAS_NZ; ++k) {
        put_f64(w, o->innov[k]);
    }
    for (k = 0; k < CTF_MEAS_NZ; ++k) {
        put_f64(w, o->innov_sigma[k]);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        put_u32(w, o->reject_run[k]);
    }
    put_u32(w, o->resets);
    put_u32(w, o->substeps);
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        put_u64(w, h->nav_accepted[k]);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        put_u64(w, h->nav_rejected[k]);
    }
    put_u64(w, h->nav_unmatched_od);
    put_u64(w, h->nav_resets);
}

static size_t nav_chunk_len(uint32_t index)
{
    size_t lo = (size_t)index * CTF_LINK_NAV_CHUNK;
    size_t left = CTF_LINK_NAV_BYTES - lo;
    return left < CTF_LINK_NAV_CHUNK ? left : CTF_LINK_NAV_CHUNK;
}

ctf_status_t ctf_link_pack_nav(const ctf_nav_output_t *o, const ctf_app_health_t *h, uint32_t index,
                               uint8_t *buf, size_t *n)
{
    wr_t w;
    if (o == NULL || h == NULL || buf == NULL || n == NULL || index >= CTF_LINK_NAV_CHUNKS) {
        return CTF_E_ARG;
    }
    buf[0] = (uint8_t)index;
    buf[1] = (uint8_t)CTF_LINK_NAV_CHUNKS;
    wr_init(&w, buf + 2);
    w.lo = (size_t)index * CTF_LINK_NAV_CHUNK;
    w.hi = w.lo + nav_chunk_len(index);
    put_nav_block(&w, o, h);
    *n = 2u + (w.hi - w.lo);
    return w.n == CTF_LINK_NAV_BYTES ? CTF_OK : CTF_E_ARG;
}

ctf_status_t ctf_link_unpack_nav(const uint8_t *buf, size_t n, uint32_t index,
                                 uint8_t block[CTF_LINK_NAV_BYTES])
{
    if (buf == NULL || block == NULL || index >= CTF_LINK_NAV_CHUNKS) {
        return CTF_E_ARG;
    }
    if (n != 2u + nav_chunk_len(index) || buf[0] != index || buf[1] != CTF_LINK_NAV_CHUNKS) {
        return CTF_E_INPUT_CORRUPT;
    }
    memcpy(block + (size_t)index * CTF_LINK_NAV_CHUNK, buf + 2, n - 2u);
    return CTF_OK;
}

ctf_status_t ctf_link_decode_nav(const uint8_t block[CTF_LINK_NAV_BYTES], ctf_nav_output_t *o,
                                 ctf_app_health_t *h)
{
    rd_t r;
    int k;
    if (block == NULL || o == NULL || h == NULL) {
        return CTF_E_ARG;
    }
    r.p = block;
    r.n = 0u;
    o->tau = get_f64(&r);
    for (k = 0; k < CTF_NAV_NXI; ++k) {
        o->xhat[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_NAV_NP; ++k) {
        o->p[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_NAV_NXI; ++k) {
        o->scale[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        o->status[k] = get_i32(&r);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        o->nis[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_MEAS_NZ; ++k) {
        o->innov[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_MEAS_NZ; ++k) {
        o->innov_sigma[k] = get_f64(&r);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        o->reject_run[k] = get_u32(&r);
    }
    o->resets = get_u32(&r);
    o->substeps = get_u32(&r);
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        h->nav_accepted[k] = get_u64(&r);
    }
    for (k = 0; k < CTF_MEAS_NGROUPS; ++k) {
        h->nav_rejected[k] = get_u64(&r);
    }
    h->nav_unmatched_od = get_u64(&r);
    h->nav_resets = get_u64(&r);
    return r.n == CTF_LINK_NAV_BYTES ? CTF_OK : CTF_E_ARG;
}
