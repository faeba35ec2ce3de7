/* The streaming decoder: bytes in any chunking -> whole messages. The header is checked as it
 * arrives (magic byte by byte), the payload buffer is sized only after the length passed the
 * limit, and the payload is decoded once complete. */
#include <stdlib.h>
#include <string.h>
#include "proto/proto_internal.h"

struct proto_decoder {
    uint8_t *buf;         /* current frame: header + payload */
    size_t cap;
    size_t have;          /* bytes of the current frame received */
    size_t done_len;      /* length of the frame last returned (still in buf), 0 if none */
    proto_header h;
    uint32_t max_len;
    int err;              /* sticky error, 0 if none */
    int check_seq;
    uint32_t next_seq;
    proto_base_src bases;
};

proto_decoder *proto_decoder_new(uint32_t max_length)
{
    proto_decoder *d = calloc(1, sizeof *d);
    if (!d)
        return NULL;
    d->max_len = max_length && max_length < PROTO_MAX_MESSAGE ? max_length : PROTO_MAX_MESSAGE;
    d->cap = 4096;
    d->buf = malloc(d->cap);
    if (!d->buf) {
        free(d);
        return NULL;
    }
    return d;
}

void proto_decoder_free(proto_decoder *d)
{
    if (!d)
        return;
    free(d->buf);
    free(d);
}

void proto_decoder_set_bases(proto_decoder *d, const proto_base_src *bases)
{
    d->bases = bases ? *bases : (proto_base_src){NULL, NULL};
}

void proto_decoder_check_seq(proto_decoder *d, uint32_t next)
{
    d->check_seq = 1;
    d->next_seq = next;
}

static int fail(proto_decoder *d, int e)
{
    d->err = e;
    return e;
}

int proto_decoder_next(proto_decoder *d, const uint8_t **buf, size_t *len, proto_msg *out)
{
    memset(out, 0, sizeof *out);
    if (d->err)
        return d->err;
    if (d->done_len) {
        d->done_len = 0;
        d->have = 0;
    }
    const uint8_t *p = *buf;
    size_t n = *len;
    while (d->have < PROTO_HEADER_SIZE && n) {
        d->buf[d->have] = *p++;
        n--;
        if (d->have < 4 && d->buf[d->have] != (uint8_t)PROTO_MAGIC[d->have]) {
            *buf = p;
            *len = n;
            return fail(d, -PROTO_E_MAGIC);
        }
        if (++d->have == PROTO_HEADER_SIZE) {
            int e = proto_header_parse(d->buf, &d->h);
            if (!e && d->h.length > d->max_len)
                e = -PROTO_E_TOOBIG;
            if (!e && d->check_seq && d->h.seq != d->next_seq)
                e = -PROTO_E_SEQ;
            if (!e && PROTO_HEADER_SIZE + (size_t)d->h.length > d->cap) {
                size_t cap = d->cap;
                while (cap < PROTO_HEADER_SIZE + (size_t)d->h.length)
                    cap *= 2;
                uint8_t *nb = realloc(d->buf, cap);
                if (!nb)
                    e = -PROTO_E_NOMEM;
                else {
                    d->buf = nb;
                    d->cap = cap;
                }
            }
            if (e) {
                *buf = p;
                *len = n;
                return fail(d, e);
            }
        }
    }
    if (d->have >= PROTO_HEADER_SIZE) {
        size_t want = PROTO_HEADER_SIZE + (size_t)d->h.length - d->have;
        size_t k = want < n ? want : n;
        memcpy(d->buf + d->have, p, k);
        d->have += k;
        p += k;
        n -= k;
    }
    *buf = p;
    *len = n;
    if (d->have < PROTO_HEADER_SIZE || d->have < PROTO_HEADER_SIZE + (size_t)d->h.length)
        return 0;
    int e = proto_decode_payload_on(&d->h, d->buf + PROTO_HEADER_SIZE, out, &d->bases);
    if (e)
        return fail(d, e);
    d->done_len = d->have;
    d->next_seq++;
    return 1;
}

const uint8_t *proto_decoder_frame(const proto_decoder *d, size_t *len)
{
    *len = d->done_len;
    return d->done_len ? d->buf : NULL;
}

size_t proto_decoder_pending(const proto_decoder *d) { return d->done_len ? 0 : d->have; }
