/* Message payloads: encoders and decoders for every type (docs/protocol.md, "Messages"). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "proto/proto_internal.h"

/* ---- encoding ---- */

static int put_str(proto_buf *b, const char *s, size_t max)
{
    size_t n = strnlen(s, max + 1);
    if (n > max)
        return -PROTO_E_LIMIT;
    int r = wb_u16(b, (uint16_t)n);
    return r ? r : wb_bytes(b, s, n);
}

static int begin(proto_buf *b, const proto_header *h, uint8_t type, size_t *start)
{
    *start = b->n;
    proto_header hh = *h;
    hh.version = (uint8_t)proto_type_version(type);
    hh.type = type;
    hh.length = 0;
    if (proto_buf_reserve(b, PROTO_HEADER_SIZE))
        return -PROTO_E_NOMEM;
    proto_header_write(b->p + b->n, &hh);
    b->n += PROTO_HEADER_SIZE;
    return 0;
}

static int end(proto_buf *b, size_t start, int r)
{
    if (!r && b->n - start - PROTO_HEADER_SIZE > PROTO_MAX_MESSAGE)
        r = -PROTO_E_TOOBIG;
    if (r) {
        b->n = start;
        return r;
    }
    le_put32(b->p + start + 8, (uint32_t)(b->n - start - PROTO_HEADER_SIZE));
    return 0;
}

static int begin_blocks(proto_buf *b, proto_mark *mk, uint8_t type, uint16_t flags, uint32_t hseq)
{
    memset(mk, 0, sizeof *mk);
    mk->type = type;
    proto_header h = {.flags = flags, .seq = hseq};
    return begin(b, &h, type, &mk->start);
}

int proto_begin_delta(proto_buf *b, proto_mark *mk, uint32_t hseq, uint64_t epoch, uint64_t base_seq, uint64_t seq)
{
    int r = begin_blocks(b, mk, PROTO_DELTA, 0, hseq);
    if (!r)
        r = wb_u64(b, epoch);
    if (!r)
        r = wb_u64(b, base_seq);
    if (!r)
        r = wb_u64(b, seq);
    mk->count_at = b->n;
    if (!r)
        r = wb_u32(b, 0);
    if (r)
        b->n = mk->start;
    return r;
}

int proto_begin_snapshot(proto_buf *b, proto_mark *mk, uint32_t hseq, uint16_t flags, uint64_t epoch, uint64_t seq,
                         uint32_t part)
{
    if (flags & ~(PROTO_FLAG_BEGIN | PROTO_FLAG_END))
        return -PROTO_E_FLAGS;
    int r = begin_blocks(b, mk, PROTO_SNAPSHOT, flags, hseq);
    if (!r)
        r = wb_u64(b, epoch);
    if (!r)
        r = wb_u64(b, seq);
    if (!r)
        r = wb_u32(b, part);
    mk->count_at = b->n;
    if (!r)
        r = wb_u32(b, 0);
    if (r)
        b->n = mk->start;
    return r;
}

static int account(proto_mark *mk, block_id id, uint32_t nv, uint32_t nt)
{
    if (mk->nblocks && id <= mk->last)
        return -PROTO_E_CANON;
    if (mk->type == PROTO_SNAPSHOT && !nt)
        return -PROTO_E_VALUE;   /* a snapshot lists non-empty blocks only */
    if (mk->nblocks + 1 > PROTO_MAX_BLOCKS || mk->nv + nv > PROTO_MAX_MSG_VERTICES ||
        mk->nt + nt > PROTO_MAX_MSG_TRIANGLES)
        return -PROTO_E_LIMIT;
    mk->nblocks++;
    mk->nv += nv;
    mk->nt += nt;
    mk->last = id;
    return 0;
}

int proto_append_block(proto_buf *b, proto_mark *mk, block_id id, uint64_t revision, const mesh *m, proto_coding coding)
{
    uint32_t nv = m && m->nt ? m->nv : 0, nt = m ? m->nt : 0;
    proto_mark save = *mk;
    int r = account(mk, id, nv, nt);
    if (r)
        return r;
    size_t at = b->n;
    if ((r = proto_block_encode(b, id, revision, m, coding))) {
        *mk = save;
        b->n = at;
    }
    return r;
}

int proto_append_record(proto_buf *b, proto_mark *mk, const uint8_t *rec, size_t len)
{
    uint32_t nv, nt;
    size_t used;
    int r = proto_block_peek(rec, len, &nv, &nt, &used);
    if (r)
        return r;
    if (used != len)
        return -PROTO_E_LENGTH;
    proto_mark save = *mk;
    if ((r = account(mk, le_get64(rec), nv, nt)))
        return r;
    if ((r = wb_bytes(b, rec, len)))
        *mk = save;
    return r;
}

int proto_finish(proto_buf *b, proto_mark *mk)
{
    le_put32(b->p + mk->count_at, mk->nblocks);
    return end(b, mk->start, 0);
}

static int enc_blocks(proto_buf *b, const proto_msg *m, proto_coding coding)
{
    const proto_blocks *x = &m->u.blocks;
    proto_mark mk;
    int r = m->h.type == PROTO_DELTA
                ? proto_begin_delta(b, &mk, m->h.seq, x->d.epoch, x->base_seq, x->d.seq)
                : proto_begin_snapshot(b, &mk, m->h.seq, m->h.flags, x->d.epoch, x->d.seq, x->part);
    for (size_t i = 0; !r && i < x->d.n; i++)
        r = proto_append_block(b, &mk, x->d.u[i].id, x->d.u[i].revision, &x->d.u[i].m, coding);
    if (r) {
        b->n = mk.start;
        return r;
    }
    return proto_finish(b, &mk);
}

static int enc_payload(proto_buf *b, const proto_msg *m)
{
    int r = 0;
    switch (m->h.type) {
    case PROTO_HELLO: {
        const proto_hello *x = &m->u.hello;
        r = wb_u16(b, x->version_min);
        r = r ? r : wb_u16(b, x->version_max);
        r = r ? r : wb_u32(b, x->codings);
        r = r ? r : wb_u32(b, 0);
        r = r ? r : put_str(b, x->token, PROTO_MAX_TOKEN);
        r = r ? r : put_str(b, x->name, PROTO_MAX_NAME);
        break;
    }
    case PROTO_WELCOME: {
        const proto_welcome *x = &m->u.welcome;
        r = wb_u16(b, x->version);
        r = r ? r : wb_u8(b, x->lattice);
        r = r ? r : wb_u8(b, x->coding);
        r = r ? r : wb_u8(b, x->block_log2);
        r = r ? r : wb_u8(b, 0);
        r = r ? r : wb_u16(b, 0);
        r = r ? r : wb_u32(b, x->vkey_den);
        r = r ? r : wb_u32(b, 0);
        r = r ? r : wb_u64(b, x->epoch);
        r = r ? r : wb_u64(b, x->seq);
        r = r ? r : wb_f64(b, x->xf.s);
        for (int i = 0; i < 9; i++)
            r = r ? r : wb_f64(b, x->xf.R[i]);
        for (int i = 0; i < 3; i++)
            r = r ? r : wb_f64(b, x->xf.t[i]);
        r = r ? r : put_str(b, x->method, PROTO_MAX_NAME);
        r = r ? r : put_str(b, x->units, PROTO_MAX_UNITS);
        r = r ? r : put_str(b, x->name, PROTO_MAX_NAME);
        break;
    }
    case PROTO_SUBSCRIBE: {
        const proto_subscribe *x = &m->u.subscribe;
        static const uint8_t zero[7];
        r = wb_u8(b, x->frame);
        r = r ? r : wb_bytes(b, zero, 7);
        for (int i = 0; i < 3; i++)
            r = r ? r : wb_f64(b, x->lo[i]);
        for (int i = 0; i < 3; i++)
            r = r ? r : wb_f64(b, x->hi[i]);
        break;
    }
    case PROTO_RESYNC:
        r = wb_u64(b, m->u.resync.epoch);
        r = r ? r : wb_u64(b, m->u.resync.seq);
        break;
    case PROTO_STATS: {
        const proto_stats *x = &m->u.stats;
        if (x->n > PROTO_MAX_STATS)
            return -PROTO_E_LIMIT;
        r = wb_u16(b, x->n);
        for (unsigned i = 0; !r && i < x->n; i++) {
            size_t k = strnlen(x->e[i].key, PROTO_MAX_STAT_KEY + 1);
            if (!k || k > PROTO_MAX_STAT_KEY)
                return -PROTO_E_LIMIT;
            r = wb_u8(b, (uint8_t)k);
            r = r ? r : wb_bytes(b, x->e[i].key, k);
            r = r ? r : wb_u8(b, x->e[i].kind);
            r = r ? r : wb_u64(b, x->e[i].v.u);
        }
        break;
    }
    case PROTO_PING:
    case PROTO_PONG:
        r = wb_u64(b, m->u.ping.nonce);
        r = r ? r : wb_u64(b, m->u.ping.time_ns);
        break;
    case PROTO_ERROR:
    case PROTO_BYE:
        r = wb_u16(b, m->u.error.code);
        r = r ? r : put_str(b, m->u.error.text, PROTO_MAX_TEXT);
        break;
    case PROTO_POSE: {
        const proto_pose *x = &m->u.pose;
        r = wb_u64(b, x->timestamp_ns);
        for (int i = 0; i < 3; i++)
            r = r ? r : wb_f64(b, x->p[i]);
        for (int i = 0; i < 4; i++)
            r = r ? r : wb_f64(b, x->q[i]);
        r = r ? r : put_str(b, x->source, PROTO_MAX_NAME);
        break;
    }
    default:
        return -PROTO_E_TYPE;
    }
    return r;
}

int proto_encode(proto_buf *b, const proto_msg *m, proto_coding coding)
{
    if (m->h.type == PROTO_SNAPSHOT || m->h.type == PROTO_DELTA)
        return enc_blocks(b, m, coding);
    if (m->h.flags)
        return -PROTO_E_FLAGS;
    size_t start;
    int r = begin(b, &m->h, m->h.type, &start);
    if (r)
        return r;
    return end(b, start, enc_payload(b, m));
}

/* ---- decoding ---- */

static int get_str(rd *r, char *out, size_t max)
{
    uint16_t n = rd_u16(r);
    if (r->bad)
        return -PROTO_E_LENGTH;
    if (n > max)
        return -PROTO_E_LIMIT;
    const uint8_t *p = rd_take(r, n);
    if (!p)
        return -PROTO_E_LENGTH;
    if (memchr(p, 0, n))
        return -PROTO_E_VALUE;
    memcpy(out, p, n);
    out[n] = 0;
    return 0;
}

static int finite_all(const double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

static int dec_blocks(const proto_header *h, rd *r, proto_msg *out, const proto_base_src *bases)
{
    proto_blocks *x = &out->u.blocks;
    x->d.epoch = rd_u64(r);
    if (h->type == PROTO_DELTA) {
        x->base_seq = rd_u64(r);
        x->d.seq = rd_u64(r);
    } else {
        x->d.seq = rd_u64(r);
        x->part = rd_u32(r);
    }
    uint32_t n = rd_u32(r);
    if (r->bad)
        return -PROTO_E_LENGTH;
    if (h->type == PROTO_DELTA && x->base_seq >= x->d.seq)
        return -PROTO_E_VALUE;
    if (h->type == PROTO_SNAPSHOT && ((h->flags & PROTO_FLAG_BEGIN) != 0) != (x->part == 0))
        return -PROTO_E_VALUE;
    if (n > PROTO_MAX_BLOCKS)
        return -PROTO_E_LIMIT;
    if ((size_t)n * PROTO_BLOCK_HEADER_SIZE > r->n)
        return -PROTO_E_LENGTH;
    /* first pass: the fixed parts, ids, totals; nothing is allocated yet */
    size_t off = 0;
    uint64_t snv = 0, snt = 0;
    block_id prev = 0;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t nv, nt;
        size_t used;
        int e = proto_block_peek(r->p + off, r->n - off, &nv, &nt, &used);
        if (e)
            return e;
        block_id id = le_get64(r->p + off);
        if (i && id <= prev)
            return -PROTO_E_CANON;   /* ids strictly increasing */
        prev = id;
        if (h->type == PROTO_SNAPSHOT && !nt)
            return -PROTO_E_VALUE;
        snv += nv;
        snt += nt;
        if (snv > PROTO_MAX_MSG_VERTICES || snt > PROTO_MAX_MSG_TRIANGLES)
            return -PROTO_E_LIMIT;
        off += used;
    }
    if (off != r->n)
        return -PROTO_E_LENGTH;
    if (!n)
        return 0;
    x->d.u = calloc(n, sizeof *x->d.u);
    if (!x->d.u)
        return -PROTO_E_NOMEM;
    x->d.cap = n;
    off = 0;
    for (uint32_t i = 0; i < n; i++) {
        block_update *u = &x->d.u[i];
        size_t used;
        uint64_t want = 0;
        const mesh *base = NULL;
        uint64_t have = 0;
        int e = proto_block_base(r->p + off, r->n - off, &want);
        if (!e && want && h->type == PROTO_DELTA && bases && bases->fn) {
            int k = bases->fn(bases->user, x->d.epoch, x->base_seq, le_get64(r->p + off), want, &base, &have);
            if (k == 1) { /* the receiver will not apply this DELTA: leave the record undecoded */
                uint32_t nv, nt;
                e = proto_block_peek(r->p + off, r->n - off, &nv, &nt, &used);
                if (e)
                    return e;
                u->id = le_get64(r->p + off);
                x->d.n = i + 1;
                off += used;
                continue;
            }
        }
        if (!e)
            e = proto_block_decode_on(r->p + off, r->n - off, base, have, &u->id, &u->revision, &u->m, &used);
        if (e)
            return e;
        x->d.n = i + 1;
        off += used;
    }
    return 0;
}

static int dec_payload(const proto_header *h, rd *r, proto_msg *out, const proto_base_src *bases)
{
    int e = 0;
    switch (h->type) {
    case PROTO_HELLO: {
        proto_hello *x = &out->u.hello;
        x->version_min = rd_u16(r);
        x->version_max = rd_u16(r);
        x->codings = rd_u32(r);
        uint32_t reserved = rd_u32(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        if (reserved || !x->version_min || x->version_min > x->version_max)
            return -PROTO_E_VALUE;
        if ((e = get_str(r, x->token, PROTO_MAX_TOKEN)) || (e = get_str(r, x->name, PROTO_MAX_NAME)))
            return e;
        break;
    }
    case PROTO_WELCOME: {
        proto_welcome *x = &out->u.welcome;
        x->version = rd_u16(r);
        x->lattice = rd_u8(r);
        x->coding = rd_u8(r);
        x->block_log2 = rd_u8(r);
        uint32_t z = rd_u8(r);
        z |= rd_u16(r);
        x->vkey_den = rd_u32(r);
        z |= rd_u32(r);
        x->epoch = rd_u64(r);
        x->seq = rd_u64(r);
        x->xf.s = rd_f64(r);
        for (int i = 0; i < 9; i++)
            x->xf.R[i] = rd_f64(r);
        for (int i = 0; i < 3; i++)
            x->xf.t[i] = rd_f64(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        if (z || x->version < 1 || x->version > PROTO_VERSION_MAX || x->lattice > LATTICE_CUBIC ||
            x->coding >= PROTO_CODING_COUNT || x->block_log2 < 1 || x->block_log2 > 12 || x->vkey_den != VKEY_DEN ||
            !(x->xf.s > 0) || !finite_all(&x->xf.s, 1) || !finite_all(x->xf.R, 9) || !finite_all(x->xf.t, 3))
            return -PROTO_E_VALUE;
        if ((e = get_str(r, x->method, PROTO_MAX_NAME)) || (e = get_str(r, x->units, PROTO_MAX_UNITS)) ||
            (e = get_str(r, x->name, PROTO_MAX_NAME)))
            return e;
        break;
    }
    case PROTO_SUBSCRIBE: {
        proto_subscribe *x = &out->u.subscribe;
        x->frame = rd_u8(r);
        const uint8_t *pad = rd_take(r, 7);
        for (int i = 0; i < 3; i++)
            x->lo[i] = rd_f64(r);
        for (int i = 0; i < 3; i++)
            x->hi[i] = rd_f64(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        static const uint8_t zero[7];
        if (x->frame > PROTO_REGION_WORLD || memcmp(pad, zero, 7) || !finite_all(x->lo, 3) || !finite_all(x->hi, 3))
            return -PROTO_E_VALUE;
        for (int i = 0; i < 3; i++)
            if (x->lo[i] > x->hi[i] || (x->frame == PROTO_REGION_ALL && (x->lo[i] != 0 || x->hi[i] != 0)))
                return -PROTO_E_VALUE;
        break;
    }
    case PROTO_SNAPSHOT:
    case PROTO_DELTA:
        return dec_blocks(h, r, out, bases);
    case PROTO_RESYNC:
        out->u.resync.epoch = rd_u64(r);
        out->u.resync.seq = rd_u64(r);
        break;
    case PROTO_STATS: {
        proto_stats *x = &out->u.stats;
        uint16_t n = rd_u16(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        if (n > PROTO_MAX_STATS)
            return -PROTO_E_LIMIT;
        for (unsigned i = 0; i < n; i++) {
            uint8_t k = rd_u8(r);
            if (r->bad)
                return -PROTO_E_LENGTH;
            if (!k || k > PROTO_MAX_STAT_KEY)
                return -PROTO_E_LIMIT;
            const uint8_t *key = rd_take(r, k);
            x->e[i].kind = rd_u8(r);
            x->e[i].v.u = rd_u64(r);
            if (r->bad)
                return -PROTO_E_LENGTH;
            for (unsigned j = 0; j < k; j++)
                if (!((key[j] >= 'a' && key[j] <= 'z') || (key[j] >= '0' && key[j] <= '9') || key[j] == '_'))
                    return -PROTO_E_VALUE;
            if (x->e[i].kind > PROTO_STAT_F64)
                return -PROTO_E_VALUE;
            memcpy(x->e[i].key, key, k);
            x->e[i].key[k] = 0;
        }
        x->n = n;
        break;
    }
    case PROTO_PING:
    case PROTO_PONG:
        out->u.ping.nonce = rd_u64(r);
        out->u.ping.time_ns = rd_u64(r);
        break;
    case PROTO_ERROR:
    case PROTO_BYE:
        out->u.error.code = rd_u16(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        if ((e = get_str(r, out->u.error.text, PROTO_MAX_TEXT)))
            return e;
        break;
    case PROTO_POSE: {
        proto_pose *x = &out->u.pose;
        x->timestamp_ns = rd_u64(r);
        for (int i = 0; i < 3; i++)
            x->p[i] = rd_f64(r);
        for (int i = 0; i < 4; i++)
            x->q[i] = rd_f64(r);
        if (r->bad)
            return -PROTO_E_LENGTH;
        if ((e = get_str(r, x->source, PROTO_MAX_NAME)))
            return e;
        if (!finite_all(x->p, 3) || !finite_all(x->q, 4) || !x->source[0])
            return -PROTO_E_VALUE;
        double n = sqrt(x->q[0] * x->q[0] + x->q[1] * x->q[1] + x->q[2] * x->q[2] + x->q[3] * x->q[3]);
        if (!(fabs(n - 1.0) <= PROTO_POSE_QUAT_TOL))
            return -PROTO_E_VALUE;
        break;
    }
    default:
        return -PROTO_E_TYPE;
    }
    if (r->bad || r->n)
        return -PROTO_E_LENGTH;   /* short, or trailing bytes */
    return 0;
}

int proto_decode_payload(const proto_header *h, const uint8_t *payload, proto_msg *out)
{
    return proto_decode_payload_on(h, payload, out, NULL);
}

int proto_decode_payload_on(const proto_header *h, const uint8_t *payload, proto_msg *out, const proto_base_src *bases)
{
    memset(out, 0, sizeof *out);
    out->h = *h;
    if (h->length > PROTO_MAX_MESSAGE)
        return -PROTO_E_TOOBIG;
    rd r = {payload, h->length, 0};
    int e = dec_payload(h, &r, out, bases);
    if (e)
        proto_msg_free(out);
    return e;
}

int proto_decode(const uint8_t *frame, size_t len, proto_msg *out)
{
    memset(out, 0, sizeof *out);
    if (len < PROTO_HEADER_SIZE) {
        size_t k = len < 4 ? len : 4;
        return memcmp(frame, PROTO_MAGIC, k) ? -PROTO_E_MAGIC : -PROTO_E_TRUNCATED;
    }
    proto_header h;
    int e = proto_header_parse(frame, &h);
    if (e)
        return e;
    if (h.length > PROTO_MAX_MESSAGE)
        return -PROTO_E_TOOBIG;
    if (len - PROTO_HEADER_SIZE < h.length)
        return -PROTO_E_TRUNCATED;
    if (len - PROTO_HEADER_SIZE > h.length)
        return -PROTO_E_LENGTH;
    return proto_decode_payload(&h, frame + PROTO_HEADER_SIZE, out);
}

void proto_msg_free(proto_msg *m)
{
    if (m->h.type == PROTO_SNAPSHOT || m->h.type == PROTO_DELTA) {
        proto_blocks *x = &m->u.blocks;
        for (size_t i = 0; i < x->d.n; i++) {
            mesh_free(&x->d.u[i].m);
            mesh_free(&x->d.u[i].base);
        }
        free(x->d.u);
        x->d.u = NULL;
        x->d.n = x->d.cap = 0;
    }
}
