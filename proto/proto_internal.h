/* Internals shared by the files of proto/: output helpers that append little-endian fields to
 * a proto_buf. Each returns 0 or -PROTO_E_NOMEM. */
#ifndef FCCMESH_PROTO_INTERNAL_H
#define FCCMESH_PROTO_INTERNAL_H
#include "proto/proto.h"
#include "base/le.h"

static inline int wb_bytes(proto_buf *b, const void *p, size_t n)
{
    if (proto_buf_reserve(b, n))
        return -PROTO_E_NOMEM;
    if (n)
        memcpy(b->p + b->n, p, n);
    b->n += n;
    return 0;
}
static inline int wb_u8(proto_buf *b, uint8_t v) { return wb_bytes(b, &v, 1); }
static inline int wb_u16(proto_buf *b, uint16_t v) { uint8_t q[2]; le_put16(q, v); return wb_bytes(b, q, 2); }
static inline int wb_u32(proto_buf *b, uint32_t v) { uint8_t q[4]; le_put32(q, v); return wb_bytes(b, q, 4); }
static inline int wb_u64(proto_buf *b, uint64_t v) { uint8_t q[8]; le_put64(q, v); return wb_bytes(b, q, 8); }
static inline int wb_f64(proto_buf *b, double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    return wb_u64(b, u);
}


/* Check a block record's fixed part; *used = its whole size (header + body). */
int proto_block_peek(const uint8_t *p, size_t len, uint32_t *nv, uint32_t *nt, size_t *used);

#endif
