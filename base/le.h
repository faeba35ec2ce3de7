/* Little-endian byte order, the one set of helpers for every file and wire format (the protocol,
 * grid files, recordings): put/get of 16/32/64-bit integers and doubles (IEEE bits), and a
 * bounds-checked reader for untrusted bytes. */
#ifndef FCCMESH_BASE_LE_H
#define FCCMESH_BASE_LE_H
#include <stddef.h>
#include <stdint.h>
#include <string.h>

static inline void le_put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void le_put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}
static inline void le_put64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}
static inline uint16_t le_get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t le_get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline uint64_t le_get64(const uint8_t *p) { return (uint64_t)le_get32(p) | ((uint64_t)le_get32(p + 4) << 32); }
static inline void le_putf64(uint8_t *p, double d)
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    le_put64(p, v);
}
static inline double le_getf64(const uint8_t *p)
{
    uint64_t v = le_get64(p);
    double d;
    memcpy(&d, &v, sizeof d);
    return d;
}

/* A cursor over untrusted bytes: every get checks the remaining length first and sets bad. */
typedef struct rd {
    const uint8_t *p;
    size_t n;     /* bytes left */
    int bad;      /* a read ran past the end */
} rd;

static inline const uint8_t *rd_take(rd *r, size_t k)
{
    if (r->bad || r->n < k) {
        r->bad = 1;
        return NULL;
    }
    const uint8_t *q = r->p;
    r->p += k;
    r->n -= k;
    return q;
}
static inline uint8_t rd_u8(rd *r) { const uint8_t *q = rd_take(r, 1); return q ? q[0] : 0; }
static inline uint16_t rd_u16(rd *r) { const uint8_t *q = rd_take(r, 2); return q ? le_get16(q) : 0; }
static inline uint32_t rd_u32(rd *r) { const uint8_t *q = rd_take(r, 4); return q ? le_get32(q) : 0; }
static inline uint64_t rd_u64(rd *r) { const uint8_t *q = rd_take(r, 8); return q ? le_get64(q) : 0; }
static inline double rd_f64(rd *r)
{
    const uint8_t *q = rd_take(r, 8);
    return q ? le_getf64(q) : 0.0;
}

#endif
