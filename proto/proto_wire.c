/* Message header, output buffer, names of types, codings and errors. */
#include <stdlib.h>
#include <string.h>
#include "proto/proto_internal.h"

int proto_buf_reserve(proto_buf *b, size_t extra)
{
    if (extra <= b->cap - b->n)
        return 0;
    if (extra > SIZE_MAX / 2 - b->n)
        return -PROTO_E_NOMEM;
    size_t cap = b->cap ? b->cap : 256;
    while (cap - b->n < extra)
        cap *= 2;
    uint8_t *p = realloc(b->p, cap);
    if (!p)
        return -PROTO_E_NOMEM;
    b->p = p;
    b->cap = cap;
    return 0;
}

void proto_buf_free(proto_buf *b)
{
    free(b->p);
    memset(b, 0, sizeof *b);
}

void proto_header_write(uint8_t out[PROTO_HEADER_SIZE], const proto_header *h)
{
    memcpy(out, PROTO_MAGIC, 4);
    out[4] = h->version;
    out[5] = h->type;
    le_put16(out + 6, h->flags);
    le_put32(out + 8, h->length);
    le_put32(out + 12, h->seq);
}

static uint16_t allowed_flags(uint8_t type)
{
    return type == PROTO_SNAPSHOT ? (PROTO_FLAG_BEGIN | PROTO_FLAG_END) : 0;
}

int proto_header_parse(const uint8_t in[PROTO_HEADER_SIZE], proto_header *h)
{
    if (memcmp(in, PROTO_MAGIC, 4))
        return -PROTO_E_MAGIC;
    h->version = in[4];
    h->type = in[5];
    h->flags = le_get16(in + 6);
    h->length = le_get32(in + 8);
    h->seq = le_get32(in + 12);
    if (h->version < PROTO_VERSION_MIN || h->version > PROTO_VERSION_MAX)
        return -PROTO_E_VERSION;
    if (h->type < PROTO_HELLO || h->type > (h->version == 1 ? PROTO_TYPE_MAX_V1 : PROTO_TYPE_MAX))
        return -PROTO_E_TYPE;
    if (proto_type_version(h->type) != h->version)
        return -PROTO_E_VERSION;   /* a version-1 type carries version byte 1 */
    if (h->flags & ~allowed_flags(h->type))
        return -PROTO_E_FLAGS;
    return 0;
}

void proto_set_seq(uint8_t *frame, uint32_t seq) { le_put32(frame + 12, seq); }

static const char *const TYPE_NAMES[] = {NULL,    "HELLO",  "WELCOME", "SUBSCRIBE", "SNAPSHOT", "DELTA", "RESYNC",
                                         "STATS", "PING",    "PONG",      "ERROR",    "BYE",   "POSE"};

int proto_type_version(int type)
{
    if (type >= PROTO_HELLO && type <= PROTO_TYPE_MAX_V1)
        return 1;
    return type == PROTO_POSE ? 2 : 0;
}

const char *proto_type_name(int type)
{
    return type >= PROTO_HELLO && type <= PROTO_TYPE_MAX ? TYPE_NAMES[type] : NULL;
}

static const char *const CODING_NAMES[] = {"none", "meshopt", "zstd", "delta", "diff"};

const char *proto_coding_name(int c) { return c >= 0 && c < PROTO_CODING_COUNT ? CODING_NAMES[c] : "?"; }

int proto_coding_parse(const char *name, proto_coding *out)
{
    for (int c = 0; c < PROTO_CODING_COUNT; c++)
        if (!strcmp(name, CODING_NAMES[c])) {
            *out = (proto_coding)c;
            return 0;
        }
    return -PROTO_E_VALUE;
}

static const struct {
    const char *name, *text;
} ERRS[] = {
    {"OK", "no error"},
    {"E_MAGIC", "bad magic: not an fccmesh message"},
    {"E_VERSION", "protocol version not supported"},
    {"E_TYPE", "message type not defined by this version"},
    {"E_FLAGS", "flag bits not defined for this message type"},
    {"E_TOOBIG", "message length above the limit"},
    {"E_TRUNCATED", "stream ended inside a message"},
    {"E_LENGTH", "lengths inside the payload are inconsistent"},
    {"E_LIMIT", "a count is above its limit"},
    {"E_INDEX", "triangle index out of range or degenerate triangle"},
    {"E_CANON", "block mesh is not in canonical form"},
    {"E_CODEC", "block coding unknown or body does not decode"},
    {"E_VALUE", "field value out of range"},
    {"E_NOMEM", "out of memory"},
    {"E_STATE", "message not allowed in this session state"},
    {"E_AUTH", "authentication failed (bad token)"},
    {"E_SEQ", "message sequence number out of order"},
    {"E_FULL", "server full"},
    {"E_IO", "connection error or closed by peer"},
    {"E_TIMEOUT", "timed out"},
    {"E_ADDR", "bad or unreachable address"},
};

const char *proto_strerror(int err)
{
    if (err < 0)
        err = -err;
    return err <= PROTO_E_MAX ? ERRS[err].text : "unknown error";
}

const char *proto_err_name(int err)
{
    if (err < 0)
        err = -err;
    return err <= PROTO_E_MAX ? ERRS[err].name : "E_UNKNOWN";
}
