/* Block records: a canonical block mesh in block-local integer coordinates (docs/protocol.md,
 * "Block records").
 *
 * Encoding: origin = floor(min key / VKEY_DEN) per axis (lattice units); q = gcd of VKEY_DEN and
 * every key offset from origin * VKEY_DEN, so den = VKEY_DEN / q is the smallest denominator
 * the block needs; local = (key - origin * VKEY_DEN) / q, each coordinate 1 byte if all are
 * < 256 else 2 bytes. Triangles are (a - a_prev, b - a, c - a), 1 byte each if all those steps
 * are < 256 else 2.
 * Decoding checks every one of those choices, so a raw record is the only encoding of its mesh.
 */
#include <meshoptimizer.h>
#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <zstd.h>
#include "proto/proto_internal.h"

#define ZSTD_LEVEL 3        /* coding zstd */
#define DELTA_ZSTD_LEVEL 1  /* coding delta: level 3 saves 2 % of the bytes for more time; --fast levels cost 28-38 % more bytes for 15-25 % less encoding time */

static uint32_t gcd_u32(uint32_t a, uint32_t b)
{
    while (b) {
        uint32_t t = a % b;
        a = b;
        b = t;
    }
    return a;
}

static int64_t floor_div64(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/* The mesh is canonical (sorted unique vertices, all used; triangles rotated smallest-first,
 * non-degenerate, in range, sorted). 0 or a negative proto_err. */
static int check_canonical(const vkey *v, uint32_t nv, const uint32_t (*t)[3], uint32_t nt, uint8_t *used)
{
    for (uint32_t i = 1; i < nv; i++)
        if (vkey_cmp(&v[i - 1], &v[i]) >= 0)
            return -PROTO_E_CANON;
    memset(used, 0, nv);
    for (uint32_t i = 0; i < nt; i++) {
        uint32_t a = t[i][0], b = t[i][1], c = t[i][2];
        if (a >= nv || b >= nv || c >= nv || a == b || b == c || a == c)
            return -PROTO_E_INDEX;
        if (b < a || c < a)
            return -PROTO_E_CANON;
        if (i) {
            const uint32_t *p = t[i - 1];
            if (p[0] > a || (p[0] == a && (p[1] > b || (p[1] == b && p[2] > c))))
                return -PROTO_E_CANON;
        }
        used[a] = used[b] = used[c] = 1;
    }
    for (uint32_t i = 0; i < nv; i++)
        if (!used[i])
            return -PROTO_E_CANON;
    return 0;
}

typedef struct layout {
    int32_t origin[3];
    uint32_t q;        /* key units per local unit */
    uint16_t den;
    uint8_t cw;        /* coordinate width */
    uint8_t iw;        /* index-step width */
    uint8_t qshift;    /* q = (odd part) << qshift */
    uint32_t qinv;     /* inverse of q's odd part mod 2^32 */
} layout;

/* Largest of a - a_prev, b - a, c - a over a canonical triangle list. */
static uint32_t max_index_step(const uint32_t (*t)[3], uint32_t nt)
{
    uint32_t mx = 0, prev = 0;
    for (uint32_t i = 0; i < nt; i++) {
        uint32_t a = t[i][0], s[3] = {a - prev, t[i][1] - a, t[i][2] - a};
        for (int j = 0; j < 3; j++)
            if (s[j] > mx)
                mx = s[j];
        prev = a;
    }
    return mx;
}

/* gcd(n, x for every x added) for n dividing VKEY_DEN = 2^3 * 3 * 5 * 7, with no division by a
 * variable: the power of two from the OR of the values, the odd primes by divisibility tests
 * with constant divisors (multiplications). */
typedef struct divs { uint32_t any; uint8_t not3, not5, not7; } divs;

static inline void divs_add(divs *d, int32_t x)
{
    d->any |= (uint32_t)x;
    d->not3 |= x % 3 != 0;
    d->not5 |= x % 5 != 0;
    d->not7 |= x % 7 != 0;
}

static uint32_t divs_gcd(const divs *d, uint32_t n)
{
    uint32_t g = 1;
    for (uint32_t two = 1; two < 8 && n % (2 * two) == 0 && (d->any & (2 * two - 1)) == 0; two *= 2)
        g = 2 * two;
    if (n % 3 == 0 && !d->not3)
        g *= 3;
    if (n % 5 == 0 && !d->not5)
        g *= 5;
    if (n % 7 == 0 && !d->not7)
        g *= 7;
    return g;
}

/* The smallest layout of n keys (origin, den, cw; iw left alone); n == 0: origin 0, den 1,
 * cw 1 (the diff coding's layout when it adds no vertex). */
static int plan_keys(const vkey *v, uint32_t n, layout *L)
{
    uint32_t g = VKEY_DEN;
    int64_t top = 0;
    if (n) {
        int32_t lo[3] = {v[0].x, v[0].y, v[0].z}, hi[3] = {lo[0], lo[1], lo[2]};
        divs d = {0, 0, 0, 0};
        for (uint32_t i = 0; i < n; i++) {
            const int32_t k[3] = {v[i].x, v[i].y, v[i].z};
            for (int a = 0; a < 3; a++) {
                lo[a] = k[a] < lo[a] ? k[a] : lo[a];
                hi[a] = k[a] > hi[a] ? k[a] : hi[a];
                divs_add(&d, k[a]); /* gcd(840, k - o*840) = gcd(840, k) */
            }
        }
        g = divs_gcd(&d, VKEY_DEN);
        for (int a = 0; a < 3; a++) {
            L->origin[a] = (int32_t)floor_div64(lo[a], VKEY_DEN);
            int64_t l = (hi[a] - (int64_t)L->origin[a] * VKEY_DEN) / g;
            top = l > top ? l : top;
        }
    } else {
        L->origin[0] = L->origin[1] = L->origin[2] = 0;
    }
    if (top > 65535)
        return -PROTO_E_VALUE;   /* vertex spread too large for 16-bit local coordinates */
    L->q = g;
    L->den = (uint16_t)(VKEY_DEN / g);
    L->cw = top < 256 ? 1 : 2;
    /* exact division by q: shift out its power of two, multiply by the inverse of its odd part */
    L->qshift = (uint8_t)__builtin_ctz(g);
    uint32_t u = g >> L->qshift, inv = u;          /* u * inv == 1 mod 2^3 for odd u */
    for (int i = 0; i < 4; i++)
        inv *= 2 - u * inv;                        /* Newton: doubles the correct bits */
    L->qinv = inv;
    return 0;
}

static int plan(const mesh *m, layout *L)
{
    int r = plan_keys(m->v, m->nv, L);
    L->iw = max_index_step((const uint32_t(*)[3])m->t, m->nt) < 256 ? 1 : 2;
    return r;
}

/* (key - origin * 840) / q, exact: q divides it and the quotient is < 2^16 */
static inline uint32_t local_of(const layout *L, int32_t k, int a)
{
    uint32_t x = (uint32_t)k - (uint32_t)L->origin[a] * VKEY_DEN;
    return (x >> L->qshift) * L->qinv;
}

static size_t raw_size(uint32_t nv, uint32_t nt, unsigned cw, unsigned iw)
{
    return (size_t)nv * 3 * cw + (size_t)nt * 3 * iw;
}

static void put_w(uint8_t *p, uint32_t v, unsigned w)
{
    p[0] = (uint8_t)v;
    if (w == 2)
        p[1] = (uint8_t)(v >> 8);
}

static void write_raw(uint8_t *p, const mesh *m, const layout *L)
{
    for (uint32_t i = 0; i < m->nv; i++) {
        put_w(p, local_of(L, m->v[i].x, 0), L->cw);
        put_w(p + L->cw, local_of(L, m->v[i].y, 1), L->cw);
        put_w(p + 2 * L->cw, local_of(L, m->v[i].z, 2), L->cw);
        p += 3 * L->cw;
    }
    unsigned iw = L->iw;
    uint32_t prev = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        uint32_t a = m->t[i][0];
        put_w(p, a - prev, iw);
        put_w(p + iw, m->t[i][1] - a, iw);
        put_w(p + 2 * iw, m->t[i][2] - a, iw);
        p += 3 * iw;
        prev = a;
    }
}

static void write_header(uint8_t *h, block_id id, uint64_t rev, uint32_t nv, uint32_t nt, const layout *L,
                         uint8_t coding, uint32_t body_len)
{
    le_put64(h, id);
    le_put64(h + 8, rev);
    le_put32(h + 16, nv);
    le_put32(h + 20, nt);
    for (int a = 0; a < 3; a++)
        le_put32(h + 24 + 4 * a, L ? (uint32_t)L->origin[a] : 0);
    le_put16(h + 36, L ? L->den : 0);
    h[38] = coding;
    h[39] = L ? (uint8_t)(L->cw | L->iw << 4) : 0;
    le_put32(h + 40, body_len);
}

static int encode_meshopt(proto_buf *b, const mesh *m, const layout *L)
{
    size_t stride = L->cw == 1 ? 4 : 8;
    size_t vb = meshopt_encodeVertexBufferBound(m->nv, stride);
    size_t ib = meshopt_encodeIndexBufferBound((size_t)m->nt * 3, m->nv);
    uint8_t *verts = calloc(m->nv, stride);
    unsigned int *idx = malloc((size_t)m->nt * 3 * sizeof *idx);
    int r = -PROTO_E_NOMEM;
    if (!verts || !idx || proto_buf_reserve(b, 4 + vb + ib))
        goto out;
    for (uint32_t i = 0; i < m->nv; i++) {
        uint32_t c[3] = {local_of(L, m->v[i].x, 0), local_of(L, m->v[i].y, 1), local_of(L, m->v[i].z, 2)};
        for (int a = 0; a < 3; a++) {
            if (L->cw == 1)
                verts[i * stride + a] = (uint8_t)c[a];
            else
                le_put16(verts + i * stride + 2 * a, (uint16_t)c[a]);
        }
    }
    for (uint32_t i = 0; i < m->nt; i++)
        for (int j = 0; j < 3; j++)
            idx[3 * i + j] = m->t[i][j];
    uint8_t *base = b->p + b->n;
    size_t vlen = meshopt_encodeVertexBuffer(base + 4, vb, verts, m->nv, stride);
    size_t ilen = vlen ? meshopt_encodeIndexBuffer(base + 4 + vlen, ib, idx, (size_t)m->nt * 3) : 0;
    if (!vlen || !ilen) {
        r = -PROTO_E_CODEC;
        goto out;
    }
    le_put32(base, (uint32_t)vlen);
    b->n += 4 + vlen + ilen;
    r = 0;
out:
    free(verts);
    free(idx);
    return r;
}

static uint8_t *put_varint(uint8_t *p, uint32_t v)
{
    while (v >= 128) {
        *p++ = (uint8_t)(v | 128);
        v >>= 7;
    }
    *p++ = (uint8_t)v;
    return p;
}

static uint32_t zigzag(int32_t d) { return ((uint32_t)d << 1) ^ (uint32_t)(d >> 31); }

/* One compression and one decompression context per thread, kept between records (making a
 * context per record costs more than compressing a block's few kilobytes); freed at thread exit. */
typedef struct zctx { ZSTD_CCtx *c; ZSTD_DCtx *d; } zctx;
static pthread_key_t zkey;
static pthread_once_t zonce = PTHREAD_ONCE_INIT;

static void zctx_free(void *p)
{
    zctx *z = p;
    ZSTD_freeCCtx(z->c);
    ZSTD_freeDCtx(z->d);
    free(z);
}

static void zkey_make(void) { (void)pthread_key_create(&zkey, zctx_free); }

static zctx *zctx_get(void)
{
    pthread_once(&zonce, zkey_make);
    zctx *z = pthread_getspecific(zkey);
    if (!z && (z = calloc(1, sizeof *z)) && pthread_setspecific(zkey, z)) {
        free(z);
        z = NULL;
    }
    return z;
}

static ZSTD_CCtx *zctx_c(void)
{
    zctx *z = zctx_get();
    if (z && !z->c)
        z->c = ZSTD_createCCtx();
    return z ? z->c : NULL;
}

static ZSTD_DCtx *zctx_d(void)
{
    zctx *z = zctx_get();
    if (z && !z->d)
        z->d = ZSTD_createDCtx();
    return z ? z->d : NULL;
}

/* raw body bytes (rs of them) -> one zstd frame appended to b */
static int zstd_append(proto_buf *b, const uint8_t *raw, size_t rs, int level)
{
    ZSTD_CCtx *c = zctx_c();
    size_t bound = ZSTD_compressBound(rs);
    if (!c || proto_buf_reserve(b, bound))
        return -PROTO_E_NOMEM;
    size_t z = ZSTD_compressCCtx(c, b->p + b->n, bound, raw, rs, level);
    if (ZSTD_isError(z))
        return -PROTO_E_CODEC;
    b->n += z;
    return 0;
}

/* The delta body before compression: each vertex's zigzag coordinate steps from the previous
 * vertex, then raw's index steps, all as shortest LEB128 varints. At most 9 bytes a vertex
 * (steps < 2^17 after zigzag) and 9 a triangle (steps < 2^17). */
static size_t delta_bound(uint32_t nv, uint32_t nt) { return (size_t)nv * 9 + (size_t)nt * 9; }

static size_t write_delta(uint8_t *out, const mesh *m, const layout *L)
{
    uint8_t *p = out;
    uint32_t px = 0, py = 0, pz = 0;
    for (uint32_t i = 0; i < m->nv; i++) {
        uint32_t x = local_of(L, m->v[i].x, 0), y = local_of(L, m->v[i].y, 1), z = local_of(L, m->v[i].z, 2);
        p = put_varint(p, zigzag((int32_t)(x - px)));
        p = put_varint(p, zigzag((int32_t)(y - py)));
        p = put_varint(p, zigzag((int32_t)(z - pz)));
        px = x;
        py = y;
        pz = z;
    }
    uint32_t prev = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        uint32_t a = m->t[i][0];
        p = put_varint(p, a - prev);
        p = put_varint(p, m->t[i][1] - a);
        p = put_varint(p, m->t[i][2] - a);
        prev = a;
    }
    return (size_t)(p - out);
}


/* ---- diff (coding 4): a block's mesh as edits of a base revision of it ---- */

#define DIFF_NONE UINT32_MAX

/* Content bound of a diff from a base of nvb vertices and ntb triangles: a run count and at
 * most min(base, result) + 1 runs of three varints per list, 3 varints per added item. */
static size_t diff_bound(uint32_t nvb, uint32_t ntb, uint32_t nv, uint32_t nt)
{
    size_t rv = (size_t)(nvb < nv ? nvb : nv) + 1, rt = (size_t)(ntb < nt ? ntb : nt) + 1;
    return 3 + 9 * rv + 9 * (size_t)nv + 3 + 9 * rt + 9 * (size_t)nt;
}

/* A run's three counts, before the items it adds. */
static uint8_t *put_run(uint8_t *p, uint32_t c, uint32_t s, uint32_t a)
{
    p = put_varint(p, c);
    p = put_varint(p, s);
    return put_varint(p, a);
}

/* A script's runs were written from out + 3 to end: put their count nr in front (as a varint of
 * at most 3 bytes, the runs moved up against it). The end of the script. */
static uint8_t *put_run_count(uint8_t *out, uint8_t *end, uint32_t nr)
{
    uint8_t cnt[3], *e = put_varint(cnt, nr);
    size_t k = (size_t)(e - cnt), body = (size_t)(end - (out + 3));
    memmove(out + k, out + 3, body);
    memcpy(out, cnt, k);
    return out + k + body;
}

/* The vertex script of m over base, written after a reserved run count, from map (diff_map:
 * each base vertex's index in m, or DIFF_NONE): the result vertices between two kept ones are
 * the added ones. Returns the end. */
static uint8_t *diff_vertices(uint8_t *out, const mesh *base, const mesh *m, const layout *L, const uint32_t *map)
{
    uint8_t *p = out + 3; /* the run count goes in front, moved up once known */
    uint32_t nr = 0, c = 0, sk = 0, j = 0; /* j: the result's next vertex not yet in the script */
    uint32_t px = 0, py = 0, pz = 0;
    const uint32_t nvb = base ? base->nv : 0;
    for (uint32_t i = 0;; i++) {
        const uint32_t to = i < nvb ? map[i] : m->nv; /* the next kept vertex (or the end) */
        if (to == DIFF_NONE) {
            sk++;
            continue;
        }
        if (sk || to > j || i == nvb) { /* the run so far ends here, adding j .. to - 1 */
            p = put_run(p, c, sk, to - j);
            for (; j < to; j++) {
                uint32_t x = local_of(L, m->v[j].x, 0), y = local_of(L, m->v[j].y, 1), z = local_of(L, m->v[j].z, 2);
                p = put_varint(p, zigzag((int32_t)(x - px)));
                p = put_varint(p, zigzag((int32_t)(y - py)));
                p = put_varint(p, zigzag((int32_t)(z - pz)));
                px = x, py = y, pz = z;
            }
            nr++;
            c = sk = 0;
        }
        if (i == nvb)
            break;
        c++;
        j = to + 1;
    }
    return put_run_count(out, p, nr);
}

/* -1, 0, 1: triangle x against y, lexicographically */
static inline int tri_cmp(const uint32_t *x, const uint32_t *y)
{
    for (int k = 0; k < 3; k++)
        if (x[k] != y[k])
            return x[k] < y[k] ? -1 : 1;
    return 0;
}

/* The triangle script (after the vertex script): base's triangles renumbered by map; *mstep
 * the largest step of an added triangle (0 if none). */
static uint8_t *diff_triangles(uint8_t *out, const mesh *base, const mesh *m, const uint32_t *map, uint32_t *mstep)
{
    uint32_t ms = 0;
    uint8_t *runs = out + 3, *p = runs;
    uint32_t nr = 0, c = 0, sk = 0, i = 0, j = 0, j_add = 0, prev_a = 0;
    const uint32_t ntb = base ? base->nt : 0;
    for (;;) {
        uint32_t r[3] = {0, 0, 0};
        int live = 0;
        if (i < ntb) {
            const uint32_t *bt = base->t[i];
            r[0] = map[bt[0]], r[1] = map[bt[1]], r[2] = map[bt[2]];
            live = r[0] != DIFF_NONE && r[1] != DIFF_NONE && r[2] != DIFF_NONE;
        }
        int cmp = i < ntb && j < m->nt ? (live ? tri_cmp(r, m->t[j]) : -1) : i < ntb ? -1 : j < m->nt ? 1 : 2;
        if (cmp == 0 || cmp == 2) {
            uint32_t a = j - j_add;
            if (sk || a || cmp == 2) {
                p = put_run(p, c, sk, a);
                for (uint32_t k = j_add; k < j; k++) {
                    uint32_t ta = m->t[k][0], st[3] = {ta - prev_a, m->t[k][1] - ta, m->t[k][2] - ta};
                    for (int q = 0; q < 3; q++) {
                        p = put_varint(p, st[q]);
                        ms = st[q] > ms ? st[q] : ms;
                    }
                    prev_a = ta;
                }
                nr++;
                c = sk = 0;
            }
            if (cmp == 2)
                break;
            prev_a = m->t[j][0];
            i++, j++, c++;
            j_add = j;
        } else if (cmp < 0) {
            i++;
            sk++;
        } else {
            j++;
        }
    }
    *mstep = ms;
    return put_run_count(out, p, nr);
}

/* base vertex i's index in m (DIFF_NONE: not in m) by a merge of the sorted lists; the
 * number kept. */
static uint32_t diff_map(const mesh *base, const mesh *m, uint32_t *map)
{
    uint32_t i = 0, j = 0, kept = 0;
    const uint32_t nvb = base ? base->nv : 0;
    while (i < nvb) {
        int c = j < m->nv ? vkey_cmp(&base->v[i], &m->v[j]) : -1;
        if (c < 0)
            map[i++] = DIFF_NONE;
        else if (c > 0)
            j++;
        else
            map[i++] = j++, kept++;
    }
    return kept;
}

/* Diff content of m over base (NULL: the empty mesh) into out (diff_bound bytes), from map
 * (diff_map), and its layout in L: that of the added vertices and triangles. Its length, or a
 * negative proto_err. added: scratch for m->nv keys. */
static long write_diff(uint8_t *out, const mesh *base, const mesh *m, layout *L, const uint32_t *map, vkey *added)
{
    uint32_t na = 0, j = 0;
    for (uint32_t i = 0; base && i < base->nv; i++) /* the result vertices between kept ones */
        if (map[i] != DIFF_NONE) {
            for (; j < map[i]; j++)
                added[na++] = m->v[j];
            j++;
        }
    for (; j < m->nv; j++)
        added[na++] = m->v[j];
    int r = plan_keys(added, na, L);
    if (r)
        return r;
    uint8_t *p = diff_vertices(out, base, m, L, map);
    uint32_t ms;
    p = diff_triangles(p, base, m, map, &ms);
    L->iw = ms < 256 ? 1 : 2;
    return (long)(p - out);
}

/* Whether sorted keys v fit a raw record whatever their denominator: on every axis the
 * largest key at most 65535 key units above the lattice point at or below the smallest (a
 * block's mesh spans about 15 000). */
static int diff_spread_ok(const vkey *v, uint32_t n)
{
    if (!n)
        return 1;
    int32_t lo[3] = {v[0].x, v[0].y, v[0].z}, hi[3] = {v[n - 1].x, v[0].y, v[0].z};
    for (uint32_t i = 1; i < n; i++) {
        lo[1] = v[i].y < lo[1] ? v[i].y : lo[1];
        hi[1] = v[i].y > hi[1] ? v[i].y : hi[1];
        lo[2] = v[i].z < lo[2] ? v[i].z : lo[2];
        hi[2] = v[i].z > hi[2] ? v[i].z : hi[2];
    }
    for (int a = 0; a < 3; a++)
        if ((int64_t)hi[a] - floor_div64(lo[a], VKEY_DEN) * VKEY_DEN > 65535)
            return 0;
    return 1;
}

/* Below this share of the result's vertices kept, a diff names no base: the edits would cost
 * about what the whole mesh does. */
#define DIFF_MIN_KEPT_PERCENT 25

/* Body of a diff record: u64 base revision, one zstd frame of write_diff's content; L becomes
 * the record's layout. */
static int encode_diff(proto_buf *b, const mesh *m, layout *L, uint64_t base_rev, const mesh *base)
{
    if (!base || !base->nt)
        base = NULL, base_rev = 0;
    uint32_t nvb = base ? base->nv : 0, ntb = base ? base->nt : 0;
    uint8_t *raw = malloc(diff_bound(nvb, ntb, m->nv, m->nt));
    uint32_t *map = malloc(((size_t)nvb + 1) * sizeof *map);
    vkey *added = malloc((size_t)m->nv * sizeof *added);
    int r = -PROTO_E_NOMEM;
    if (!raw || !map || !added)
        goto out;
    if (base && ((uint64_t)diff_map(base, m, map) * 100 < (uint64_t)m->nv * DIFF_MIN_KEPT_PERCENT ||
                 !diff_spread_ok(m->v, m->nv)))
        base = NULL, base_rev = 0; /* little kept (or a vast mesh): the whole mesh */
    long rs = write_diff(raw, base, m, L, map, added);
    if (rs < 0) {
        r = (int)rs;
        goto out;
    }
    if (proto_buf_reserve(b, 8))
        goto out;
    le_put64(b->p + b->n, base_rev);
    b->n += 8;
    r = zstd_append(b, raw, (size_t)rs, DELTA_ZSTD_LEVEL);
out:
    free(raw);
    free(map);
    free(added);
    return r;
}

/* The shared part of the encoders: base is used by the diff coding only (NULL: none). */
static int block_encode(proto_buf *b, block_id id, uint64_t revision, const mesh *m, proto_coding coding,
                        uint64_t base_rev, const mesh *base)
{
    if (id >> 63)
        return -PROTO_E_VALUE;
    if ((unsigned)coding >= PROTO_CODING_COUNT)
        return -PROTO_E_CODEC;
    size_t start = b->n;
    if (proto_buf_reserve(b, PROTO_BLOCK_HEADER_SIZE))
        return -PROTO_E_NOMEM;
    if (!m || !m->nt) {
        write_header(b->p + b->n, id, revision, 0, 0, NULL, 0, 0);
        b->n += PROTO_BLOCK_HEADER_SIZE;
        return 0;
    }
    if (m->nv > PROTO_MAX_BLOCK_VERTICES || m->nt > PROTO_MAX_BLOCK_TRIANGLES)
        return -PROTO_E_LIMIT;
    uint8_t *used = malloc(m->nv);
    if (!used)
        return -PROTO_E_NOMEM;
    int r = check_canonical(m->v, m->nv, (const uint32_t(*)[3])m->t, m->nt, used);
    free(used);
    if (r)
        return r;
    layout L = {.q = 0};
    if (coding != PROTO_CODING_DIFF && (r = plan(m, &L))) /* (diff: the layout of what it adds) */
        return r;
    b->n += PROTO_BLOCK_HEADER_SIZE;
    size_t rs = raw_size(m->nv, m->nt, L.cw, L.iw);
    if (coding == PROTO_CODING_RAW) {
        if (proto_buf_reserve(b, rs)) {
            b->n = start;
            return -PROTO_E_NOMEM;
        }
        write_raw(b->p + b->n, m, &L);
        b->n += rs;
    } else if (coding == PROTO_CODING_MESHOPT) {
        if ((r = encode_meshopt(b, m, &L))) {
            b->n = start;
            return r;
        }
    } else if (coding == PROTO_CODING_DIFF) {
        if ((r = encode_diff(b, m, &L, base_rev, base))) {
            b->n = start;
            return r;
        }
    } else {
        int delta = coding == PROTO_CODING_DELTA;
        uint8_t *raw = malloc(delta ? delta_bound(m->nv, m->nt) : rs);
        if (!raw) {
            b->n = start;
            return -PROTO_E_NOMEM;
        }
        if (delta)
            rs = write_delta(raw, m, &L);
        else
            write_raw(raw, m, &L);
        r = zstd_append(b, raw, rs, delta ? DELTA_ZSTD_LEVEL : ZSTD_LEVEL);
        free(raw);
        if (r) {
            b->n = start;
            return r;
        }
    }
    size_t body = b->n - start - PROTO_BLOCK_HEADER_SIZE;
    write_header(b->p + start, id, revision, m->nv, m->nt, &L, (uint8_t)coding, (uint32_t)body);
    return 0;
}

int proto_block_encode(proto_buf *b, block_id id, uint64_t revision, const mesh *m, proto_coding coding)
{
    return block_encode(b, id, revision, m, coding, 0, NULL);
}

int proto_block_encode_diff(proto_buf *b, block_id id, uint64_t revision, const mesh *m, uint64_t base_revision,
                            const mesh *base)
{
    if (base && base->nt && (base_revision >= revision || !base_revision))
        return -PROTO_E_VALUE; /* a base is named by its revision, older than the record's */
    return block_encode(b, id, revision, m, PROTO_CODING_DIFF, base_revision, base);
}

/* ---- decoding ---- */

typedef struct rec_head {
    block_id id;
    uint64_t rev;
    uint32_t nv, nt;
    int32_t origin[3];
    uint16_t den;
    uint8_t coding, cw, iw;
    uint32_t body_len;
} rec_head;

/* Parse and check the fixed part of a record (not the body). */
static int parse_head(const uint8_t *p, size_t len, rec_head *h)
{
    if (len < PROTO_BLOCK_HEADER_SIZE)
        return -PROTO_E_LENGTH;
    h->id = le_get64(p);
    h->rev = le_get64(p + 8);
    h->nv = le_get32(p + 16);
    h->nt = le_get32(p + 20);
    for (int a = 0; a < 3; a++)
        h->origin[a] = (int32_t)le_get32(p + 24 + 4 * a);
    h->den = le_get16(p + 36);
    h->coding = p[38];
    h->cw = p[39] & 15;
    h->iw = p[39] >> 4;
    h->body_len = le_get32(p + 40);
    if (h->id >> 63)
        return -PROTO_E_VALUE;
    if (h->nv > PROTO_MAX_BLOCK_VERTICES || h->nt > PROTO_MAX_BLOCK_TRIANGLES)
        return -PROTO_E_LIMIT;
    if (h->body_len > len - PROTO_BLOCK_HEADER_SIZE)
        return -PROTO_E_LENGTH;
    if (h->nt == 0) { /* a removal: every other field zero */
        if (h->nv || h->origin[0] || h->origin[1] || h->origin[2] || h->den || h->coding || h->cw || h->iw || h->body_len)
            return -PROTO_E_CANON;
        return 0;
    }
    if (h->nv < 3)
        return -PROTO_E_INDEX;
    if (h->coding >= PROTO_CODING_COUNT)
        return -PROTO_E_CODEC;
    if (h->den == 0 || VKEY_DEN % h->den)
        return -PROTO_E_VALUE;
    if ((h->cw != 1 && h->cw != 2) || (h->iw != 1 && h->iw != 2))
        return -PROTO_E_VALUE;
    if (h->coding == PROTO_CODING_RAW && h->body_len != raw_size(h->nv, h->nt, h->cw, h->iw))
        return -PROTO_E_LENGTH;
    return 0;
}

static uint32_t get_w(const uint8_t *p, unsigned w) { return w == 1 ? p[0] : le_get16(p); }

/* What the raw and delta readers learn of the triangles as they rebuild them from index
 * steps (a step form cannot express an index out of range, a repeated index or a triangle
 * not smallest-first, so those checks are done by then): the used marks, the largest step,
 * and whether the order is not lexicographic (reported by finish in its place among the
 * checks). done == 0: the reader gave no such account (meshopt); check_triangles runs. */
typedef struct tri_seen {
    uint8_t *used;
    uint32_t max_step;
    int order_bad, done;
    uint32_t a, db, dc; /* the previous triangle's first index and steps */
} tri_seen;

static inline void tri_seen_start(tri_seen *ts, uint32_t nv)
{
    memset(ts->used, 0, nv);
    ts->a = ts->db = ts->dc = 0;
}

/* Triangle i from its steps (da from the previous triangle's first index, db and dc from its
 * own): range-checked (E_INDEX), written to t and accounted for in ts. */
static inline int tri_step(tri_seen *ts, uint32_t nv, uint32_t (*t)[3], uint32_t i, uint32_t da, uint32_t db,
                           uint32_t dc)
{
    if (!db || !dc || db == dc)
        return -PROTO_E_INDEX;
    if (da >= nv - ts->a || db >= nv - ts->a - da || dc >= nv - ts->a - da)
        return -PROTO_E_INDEX;
    const uint32_t a = ts->a + da;
    t[i][0] = a;
    t[i][1] = a + db;
    t[i][2] = a + dc;
    uint32_t mx = ts->max_step;
    mx = da > mx ? da : mx;
    mx = db > mx ? db : mx;
    mx = dc > mx ? dc : mx;
    ts->max_step = mx;
    /* same first index as the previous triangle: (b, c) must not go down */
    ts->order_bad |= !da && (ts->db > db || (ts->db == db && ts->dc > dc));
    ts->a = a;
    ts->db = db;
    ts->dc = dc;
    ts->used[a] = ts->used[a + db] = ts->used[a + dc] = 1;
    return 0;
}

/* The triangle checks of check_canonical (vertices already checked sorted), fused with the
 * smallest-index-width check and, for codecs that may rotate a triangle (rotate != 0), with
 * turning each back to smallest-index-first (a rotation keeps the orientation). */
static int check_triangles(uint32_t nv, uint32_t (*t)[3], uint32_t nt, uint8_t *used, int rotate,
                           uint32_t *max_step)
{
    memset(used, 0, nv);
    uint32_t pa = 0, pb = 0, pc = 0, mx = 0;
    for (uint32_t i = 0; i < nt; i++) {
        uint32_t a = t[i][0], b = t[i][1], c = t[i][2];
        if (rotate) {
            tri_rotate_min(t[i]);
            a = t[i][0], b = t[i][1], c = t[i][2];
        }
        if (a >= nv || b >= nv || c >= nv || a == b || b == c || a == c)
            return -PROTO_E_INDEX;
        if (b < a || c < a)
            return -PROTO_E_CANON;
        if (i && (pa > a || (pa == a && (pb > b || (pb == b && pc > c)))))
            return -PROTO_E_CANON;
        uint32_t s0 = a - pa, s1 = b - a, s2 = c - a;
        mx = s0 > mx ? s0 : mx;
        mx = s1 > mx ? s1 : mx;
        mx = s2 > mx ? s2 : mx;
        used[a] = used[b] = used[c] = 1;
        pa = a;
        pb = b;
        pc = c;
    }
    if (memchr(used, 0, nv))
        return -PROTO_E_CANON;
    *max_step = mx;
    return 0;
}

/* What a reader learnt of the vertices while it made their keys (the delta reader does):
 * the extremes of the local coordinates, gcd(den, all of them), whether they are not strictly
 * increasing; v: the keys (wrapped when out of int32). done == 0: finish makes them. */
typedef struct vert_seen {
    vkey *v;
    uint32_t mn[3], mx[3], g;
    int unsorted, done;
} vert_seen;

/* Local coordinates (3 per vertex) and triangles -> checked canonical mesh with global keys.
 * used: nv bytes of scratch. The checks are those of check_canonical and the smallest-form
 * rules, in the same order of precedence, done in as few passes as possible. With vs->done
 * the keys and their account come from the reader (loc unused); finish owns vs->v either way. */
static int finish(const rec_head *h, const uint32_t *loc, vert_seen *vs, uint32_t (*t)[3], mesh *m, const tri_seen *ts)
{
    uint8_t *used = ts->used;
    uint32_t q = VKEY_DEN / h->den;
    uint32_t mx = 0, mn[3] = {UINT32_MAX, UINT32_MAX, UINT32_MAX}, mxa[3] = {0, 0, 0};
    vkey *v = vs->v ? vs->v : malloc((size_t)h->nv * sizeof *v);
    vs->v = NULL;
    if (!v)
        return -PROTO_E_NOMEM;
    int overflow = 0, unsorted = 0;
    int64_t base[3];
    for (int a = 0; a < 3; a++)
        base[a] = (int64_t)h->origin[a] * VKEY_DEN;
    uint32_t g = h->den;
    if (vs->done) {
        for (int a = 0; a < 3; a++)
            mn[a] = vs->mn[a], mxa[a] = vs->mx[a];
        g = vs->g;
        unsorted = vs->unsorted;
    } else {
        /* gcd(den, every local coordinate): Euclid until it reaches 1, which takes a few values */
        for (size_t i = 0; i < (size_t)h->nv * 3 && g > 1; i++)
            g = gcd_u32(g, loc[i]);
        for (uint32_t i = 0; i < h->nv; i++) {
            const uint32_t *l = loc + 3 * (size_t)i;
            for (int a = 0; a < 3; a++) {
                mn[a] = l[a] < mn[a] ? l[a] : mn[a];
                mxa[a] = l[a] > mxa[a] ? l[a] : mxa[a];
            }
            /* wrapped when out of int32: reported below from the extremes */
            v[i] = vkey_make((int32_t)(uint32_t)(base[0] + (int64_t)l[0] * q),
                             (int32_t)(uint32_t)(base[1] + (int64_t)l[1] * q),
                             (int32_t)(uint32_t)(base[2] + (int64_t)l[2] * q));
            if (i)
                unsorted |= vkey_cmp(&v[i - 1], &v[i]) >= 0;
        }
    }
    for (int a = 0; a < 3; a++) {
        mx = mxa[a] > mx ? mxa[a] : mx;
        overflow |= base[a] + (int64_t)mn[a] * q < INT32_MIN || base[a] + (int64_t)mxa[a] * q > INT32_MAX;
    }
    int r = 0;
    if (g != 1)
        r = -PROTO_E_CANON;                  /* den is not the smallest */
    else if ((h->cw == 2) != (mx >= 256))
        r = -PROTO_E_CANON;                  /* width is not the smallest */
    for (int a = 0; a < 3 && !r; a++)
        if ((uint64_t)mn[a] * q >= VKEY_DEN)
            r = -PROTO_E_CANON;              /* origin is not floor(min key) */
    if (!r && overflow)
        r = -PROTO_E_VALUE;
    if (!r && unsorted)
        r = -PROTO_E_CANON;                  /* vertices not sorted unique */
    uint32_t step = 0;
    if (!r && !ts->done)
        r = check_triangles(h->nv, t, h->nt, used, h->coding == PROTO_CODING_MESHOPT, &step);
    else if (!r) {
        step = ts->max_step;
        r = ts->order_bad || memchr(used, 0, h->nv) ? -PROTO_E_CANON : 0;
    }
    if (!r && (h->iw == 2) != (step >= 256))
        r = -PROTO_E_CANON;                  /* index width is not the smallest */
    if (r) {
        free(v);
        return r;
    }
    m->v = v;
    m->nv = h->nv;
    m->t = t;
    m->nt = h->nt;
    return 0;
}

/* Raw body -> local coords and triangles (indices range-checked as they are rebuilt). */
static int read_raw(const rec_head *h, const uint8_t *p, uint32_t *loc, uint32_t (*t)[3], tri_seen *ts)
{
    for (size_t i = 0; i < (size_t)h->nv * 3; i++, p += h->cw)
        loc[i] = get_w(p, h->cw);
    unsigned iw = h->iw;
    tri_seen_start(ts, h->nv);
    for (uint32_t i = 0; i < h->nt; i++, p += 3 * iw) {
        int r = tri_step(ts, h->nv, t, i, get_w(p, iw), get_w(p + iw, iw), get_w(p + 2 * iw, iw));
        if (r)
            return r;
    }
    ts->done = 1;
    return 0;
}

static int read_meshopt(const rec_head *h, const uint8_t *p, uint32_t *loc, uint32_t (*t)[3], uint8_t *verts)
{
    if (h->body_len < 4)
        return -PROTO_E_LENGTH;
    uint32_t vlen = le_get32(p);
    if (vlen > h->body_len - 4)
        return -PROTO_E_LENGTH;
    size_t stride = h->cw == 1 ? 4 : 8;
    if (meshopt_decodeVertexBuffer(verts, h->nv, stride, p + 4, vlen))
        return -PROTO_E_CODEC;
    uint32_t pad = 0;
    if (h->cw == 1)
        for (uint32_t i = 0; i < h->nv; i++) {
            const uint8_t *q = verts + 4 * (size_t)i;
            pad |= q[3];
            loc[3 * i] = q[0];
            loc[3 * i + 1] = q[1];
            loc[3 * i + 2] = q[2];
        }
    else
        for (uint32_t i = 0; i < h->nv; i++) {
            const uint8_t *q = verts + 8 * (size_t)i;
            pad |= le_get16(q + 6);
            loc[3 * i] = le_get16(q);
            loc[3 * i + 1] = le_get16(q + 2);
            loc[3 * i + 2] = le_get16(q + 4);
        }
    if (pad)
        return -PROTO_E_CANON;
    if (meshopt_decodeIndexBuffer(t, (size_t)h->nt * 3, 4, p + 4 + vlen, h->body_len - 4 - vlen))
        return -PROTO_E_CODEC;
    /* the codec may rotate triangles: check_triangles turns them smallest-first again */
    return 0;
}

/* One shortest LEB128 varint of at most 3 bytes from [*p, end) into *v; 0, or -1 when it runs
 * past end, is longer than 3 bytes or is not the shortest form. */
static inline int get_varint(const uint8_t **p, const uint8_t *end, uint32_t *v)
{
    const uint8_t *q = *p;
    uint32_t x = 0;
    for (int i = 0; i < 3; i++) {
        if (q == end)
            return -1;
        uint8_t c = *q++;
        x |= (uint32_t)(c & 127) << (7 * i);
        if (!(c & 128)) {
            if (i && !c)
                return -1;   /* a zero last byte after the first: not the shortest form */
            *v = x;
            *p = q;
            return 0;
        }
    }
    return -1;
}

/* get_varint with the common case unrolled: 3 bytes left, so no bound check per byte */
static inline int get_varint_fast(const uint8_t **pp, const uint8_t *end, uint32_t *v)
{
    const uint8_t *p = *pp;
    if (end - p < 3)
        return get_varint(pp, end, v);
    uint32_t c0 = p[0];
    if (c0 < 128) {
        *v = c0;
        *pp = p + 1;
        return 0;
    }
    uint32_t c1 = p[1];
    if (c1 < 128) {
        *v = (c0 & 127) | c1 << 7;
        *pp = p + 2;
        return c1 ? 0 : -1;
    }
    uint32_t c2 = p[2];
    *v = (c0 & 127) | (c1 & 127) << 7 | c2 << 14;
    *pp = p + 3;
    return c2 && c2 < 128 ? 0 : -1;
}

static inline int32_t unzigzag(uint32_t z) { return (int32_t)(z >> 1) ^ -(int32_t)(z & 1); }

/* Three varints (get_varint_fast each): 0, or -1 as it does. */
static inline int get_varints3(const uint8_t **p, const uint8_t *end, uint32_t *a, uint32_t *b, uint32_t *c)
{
    return get_varint_fast(p, end, a) || get_varint_fast(p, end, b) || get_varint_fast(p, end, c) ? -1 : 0;
}

/* A triangle's three index steps; the common case, three one-byte steps (no continuation bit
 * in any), read at once. 0, or -1 as get_varint_fast. */
static inline int get_tri_steps(const uint8_t **pp, const uint8_t *end, uint32_t *da, uint32_t *db, uint32_t *dc)
{
    const uint8_t *p = *pp;
    const uint32_t w3 = end - p >= 4 ? le_get32(p) : 0x80u;
    if (!(w3 & 0x808080u)) {
        *da = w3 & 127, *db = w3 >> 8 & 127, *dc = w3 >> 16 & 127;
        *pp = p + 3;
        return 0;
    }
    return get_varints3(pp, end, da, db, dc);
}

/* Delta content -> keys (with finish's account of them, in vs) and triangles; the content
 * must end with the last triangle. The keys are made as the coordinates are read, so finish
 * makes no second pass over them: a key is the local coordinate times VKEY_DEN / den plus the
 * origin's, so keys increase exactly when the local coordinates do (lexicographically), which
 * is what the steps' signs tell. */
static int read_delta(const rec_head *h, const uint8_t *p, size_t n, vert_seen *vs, uint32_t (*t)[3], tri_seen *ts)
{
    const uint8_t *end = p + n;
    int64_t x = 0, y = 0, z = 0;
    const int64_t q = VKEY_DEN / h->den, bx = (int64_t)h->origin[0] * VKEY_DEN, by = (int64_t)h->origin[1] * VKEY_DEN,
                  bz = (int64_t)h->origin[2] * VKEY_DEN;
    uint32_t g = h->den, mny = UINT32_MAX, mnz = UINT32_MAX, mxy = 0, mxz = 0, mnx = UINT32_MAX, mxx = 0;
    int unsorted = 0;
    vkey *v = vs->v;
    for (uint32_t i = 0; i < h->nv; i++) {
        uint32_t a, b, c;
        if (get_varints3(&p, end, &a, &b, &c))
            return -PROTO_E_CODEC;
        const int32_t dx = unzigzag(a), dy = unzigzag(b), dz = unzigzag(c);
        x += dx;
        y += dy;
        z += dz;
        if ((uint64_t)x > 65535 || (uint64_t)y > 65535 || (uint64_t)z > 65535)
            return -PROTO_E_VALUE;
        /* not after the previous vertex (the first has none) */
        unsorted |= i && (dx < 0 || (!dx && (dy < 0 || (!dy && dz <= 0))));
        const uint32_t ux = (uint32_t)x, uy = (uint32_t)y, uz = (uint32_t)z;
        mnx = ux < mnx ? ux : mnx;
        mxx = ux > mxx ? ux : mxx;
        mny = uy < mny ? uy : mny;
        mxy = uy > mxy ? uy : mxy;
        mnz = uz < mnz ? uz : mnz;
        mxz = uz > mxz ? uz : mxz;
        if (g > 1) /* gcd(den, every local coordinate): 1 after a few values */
            g = gcd_u32(gcd_u32(gcd_u32(g, ux), uy), uz);
        v[i] = vkey_make((int32_t)(uint32_t)(bx + x * q), (int32_t)(uint32_t)(by + y * q), (int32_t)(uint32_t)(bz + z * q));
    }
    vs->mn[0] = mnx, vs->mn[1] = mny, vs->mn[2] = mnz;
    vs->mx[0] = mxx, vs->mx[1] = mxy, vs->mx[2] = mxz;
    vs->g = g;
    vs->unsorted = unsorted;
    vs->done = 1;
    tri_seen_start(ts, h->nv);
    for (uint32_t i = 0; i < h->nt; i++) {
        uint32_t da, db, dc;
        if (get_tri_steps(&p, end, &da, &db, &dc))
            return -PROTO_E_CODEC;
        int r = tri_step(ts, h->nv, t, i, da, db, dc);
        if (r)
            return r;
    }
    ts->done = 1;
    return p == end ? 0 : -PROTO_E_CODEC;
}

/* zstd (raw content) and delta bodies: one zstd frame filling the body, whose declared content
 * size is the raw size (zstd) or within the delta bounds (delta), decoded in this thread's
 * context. */
static int read_zstd(const rec_head *h, const uint8_t *p, uint32_t *loc, vert_seen *vs, uint32_t (*t)[3], tri_seen *ts)
{
    int delta = h->coding == PROTO_CODING_DELTA;
    size_t rs = raw_size(h->nv, h->nt, h->cw, h->iw);
    unsigned long long cs = ZSTD_getFrameContentSize(p, h->body_len);
    if (cs == ZSTD_CONTENTSIZE_UNKNOWN || cs == ZSTD_CONTENTSIZE_ERROR)
        return -PROTO_E_CODEC;
    if (delta ? (cs < 3 * ((size_t)h->nv + h->nt) || cs > delta_bound(h->nv, h->nt)) : cs != rs)
        return -PROTO_E_CODEC;
    size_t fl = ZSTD_findFrameCompressedSize(p, h->body_len);
    if (ZSTD_isError(fl) || fl != h->body_len)
        return -PROTO_E_CODEC;
    ZSTD_DCtx *dc = zctx_d();
    uint8_t *raw = malloc((size_t)cs);
    if (!raw || !dc) {
        free(raw);
        return -PROTO_E_NOMEM;
    }
    size_t got = ZSTD_decompressDCtx(dc, raw, (size_t)cs, p, h->body_len);
    int r;
    if (ZSTD_isError(got) || got != cs)
        r = -PROTO_E_CODEC;
    else
        r = delta ? read_delta(h, raw, got, vs, t, ts) : read_raw(h, raw, loc, t, ts);
    free(raw);
    return r;
}


/* Run k of nr of a script: its counts c, s, a, each run but the first copying, each but the last
 * changing something, within the base items left (bl) and the result's (rl). 0, E_CODEC (a
 * varint) or E_CANON. */
static inline int get_run(const uint8_t **p, const uint8_t *end, uint32_t k, uint32_t nr, uint32_t bl, uint32_t rl,
                          uint32_t *c, uint32_t *sk, uint32_t *a)
{
    if (get_varints3(p, end, c, sk, a))
        return -PROTO_E_CODEC;
    if ((k && !*c) || (k + 1 < nr && !*sk && !*a) || *c > bl || *sk > bl - *c || *c > rl || *a > rl - *c)
        return -PROTO_E_CANON;
    return 0;
}

/* Diff body -> the result mesh, over base (NULL: none held; the body names the revision it
 * needs). The script's rules, the layout of what it adds, and the result's canonical order where
 * copied and added items meet (docs/protocol.md §5.3, diff); the base is canonical (a store's
 * mesh), so inside a run of copies its order carries over. */
static int read_diff(const rec_head *h, const uint8_t *body, const mesh *base, mesh *out)
{
    if (h->body_len < 8)
        return -PROTO_E_LENGTH;
    uint64_t base_rev = le_get64(body);
    static const mesh empty = {0};
    if (!base_rev)
        base = &empty;
    else if (base_rev >= h->rev)
        return -PROTO_E_VALUE;
    else if (!base)
        return -PROTO_E_STATE;
    const uint8_t *zp = body + 8;
    size_t zl = h->body_len - 8;
    const uint32_t nvb = base->nv, ntb = base->nt, nv = h->nv, nt = h->nt;
    unsigned long long cs = ZSTD_getFrameContentSize(zp, zl);
    if (cs == ZSTD_CONTENTSIZE_UNKNOWN || cs == ZSTD_CONTENTSIZE_ERROR || cs > diff_bound(nvb, ntb, nv, nt))
        return -PROTO_E_CODEC;
    size_t fl = ZSTD_findFrameCompressedSize(zp, zl);
    if (ZSTD_isError(fl) || fl != zl)
        return -PROTO_E_CODEC;
    ZSTD_DCtx *dc = zctx_d();
    /* one scratch block: the content, the used marks, the base's renumbering */
    size_t mo = ((size_t)cs + nv + 3) & ~(size_t)3;
    uint8_t *scratch = malloc(mo + ((size_t)nvb + 1) * sizeof(uint32_t));
    vkey *v = malloc((size_t)nv * sizeof *v);
    uint32_t(*t)[3] = malloc((size_t)nt * sizeof *t);
    int r = -PROTO_E_NOMEM;
    if (!dc || !scratch || !v || !t)
        goto out;
    uint8_t *raw = scratch, *used = scratch + cs;
    uint32_t *map = (uint32_t *)(void *)(scratch + mo);
    size_t got = ZSTD_decompressDCtx(dc, raw, (size_t)cs, zp, zl);
    r = -PROTO_E_CODEC;
    if (ZSTD_isError(got) || got != cs)
        goto out;
    const uint8_t *p = raw, *end = raw + got;
    const int64_t q = VKEY_DEN / h->den;
    const int64_t o[3] = {(int64_t)h->origin[0] * VKEY_DEN, (int64_t)h->origin[1] * VKEY_DEN,
                          (int64_t)h->origin[2] * VKEY_DEN};
    /* the vertex script, with the account of the added vertices' local coordinates */
    uint32_t nr, i = 0, j = 0, nadd = 0, kept = 0, g = h->den, mn[3] = {UINT32_MAX, UINT32_MAX, UINT32_MAX}, mx = 0;
    int64_t loc[3] = {0, 0, 0};
    int unsorted = 0;
    if (get_varint(&p, end, &nr) || !nr)
        goto out;
    for (uint32_t k = 0; k < nr; k++) {
        uint32_t c, sk, a;
        if ((r = get_run(&p, end, k, nr, nvb - i, nv - j, &c, &sk, &a)))
            goto out;
        r = -PROTO_E_CANON;
        kept += c;
        if (c) {
            memcpy(v + j, base->v + i, (size_t)c * sizeof *v);
            unsorted |= j && vkey_cmp(&v[j - 1], &v[j]) >= 0; /* where the copies join the result */
            for (uint32_t e = 0; e < c; e++)
                map[i + e] = j + e;
            i += c, j += c;
        }
        for (uint32_t e = 0; e < sk; e++)
            map[i + e] = DIFF_NONE;
        for (uint32_t e = 0; e < a; e++) {
            uint32_t z[3];
            r = -PROTO_E_CODEC;
            if (get_varints3(&p, end, &z[0], &z[1], &z[2]))
                goto out;
            int64_t key[3];
            uint32_t l[3];
            r = -PROTO_E_VALUE;
            for (int ax = 0; ax < 3; ax++) {
                loc[ax] += unzigzag(z[ax]);
                if (loc[ax] < 0 || loc[ax] > 65535)
                    goto out;
                key[ax] = o[ax] + loc[ax] * q;
                if (key[ax] < INT32_MIN || key[ax] > INT32_MAX)
                    goto out;
                l[ax] = (uint32_t)loc[ax];
                mn[ax] = l[ax] < mn[ax] ? l[ax] : mn[ax];
                mx = l[ax] > mx ? l[ax] : mx;
            }
            if (g > 1) /* gcd(den, every added local coordinate): 1 after a few values */
                g = gcd_u32(gcd_u32(gcd_u32(g, l[0]), l[1]), l[2]);
            v[j + e] = vkey_make((int32_t)key[0], (int32_t)key[1], (int32_t)key[2]);
            unsorted |= (j + e) && vkey_cmp(&v[j + e - 1], &v[j + e]) >= 0;
        }
        nadd += a;
        /* a skipped vertex equal to an added one should have been copied */
        r = -PROTO_E_CANON;
        for (uint32_t x = 0, y = 0; x < sk && y < a;) {
            int cmp = vkey_cmp(&base->v[i + x], &v[j + y]);
            if (!cmp)
                goto out;
            cmp < 0 ? x++ : y++;
        }
        i += sk, j += a;
    }
    r = -PROTO_E_CANON;
    if (i != nvb || j != nv || unsorted)
        goto out;
    /* a record naming a base keeps at least a quarter of the vertices, and its whole result
     * fits a raw record too (else the encoder names none) */
    if (base_rev && (uint64_t)kept * 100 < (uint64_t)nv * DIFF_MIN_KEPT_PERCENT)
        goto out;
    r = -PROTO_E_VALUE;
    if (base_rev && !diff_spread_ok(v, nv))
        goto out;
    r = -PROTO_E_CANON;
    /* the layout: the smallest the added vertices need (none: origin 0, den 1, cw 1) */
    if (!nadd) {
        if (h->origin[0] || h->origin[1] || h->origin[2] || h->den != 1 || h->cw != 1)
            goto out;
    } else {
        if (g != 1 || (h->cw == 2) != (mx >= 256))
            goto out;
        for (int ax = 0; ax < 3; ax++)
            if ((uint64_t)mn[ax] * (uint64_t)q >= VKEY_DEN)
                goto out; /* origin is not floor(min key) */
    }
    /* the triangle script; the order is checked where copies and added triangles join, the
     * steps of added ones accounted for (iw), every result triangle marks its vertices used */
    memset(used, 0, nv);
    i = j = 0;
    uint32_t pa = 0, pb = 0, pc = 0, mstep = 0, prev_sk = 0;
    int order_bad = 0, last_added = 0;
    r = -PROTO_E_CODEC;
    if (get_varint(&p, end, &nr) || !nr)
        goto out;
    for (uint32_t k = 0; k < nr; k++) {
        uint32_t c, sk, a;
        if ((r = get_run(&p, end, k, nr, ntb - i, nt - j, &c, &sk, &a)))
            goto out;
        r = -PROTO_E_CANON; /* (the copies' error) */
        const uint32_t i_copy = i;
        for (uint32_t e = 0; e < c; e++, i++, j++) {
            const uint32_t *bt = base->t[i];
            const uint32_t ra = map[bt[0]], rb = map[bt[1]], rc = map[bt[2]];
            if (ra == DIFF_NONE || rb == DIFF_NONE || rc == DIFF_NONE)
                goto out; /* a copied triangle on a skipped vertex */
            t[j][0] = ra, t[j][1] = rb, t[j][2] = rc;
            used[ra] = used[rb] = used[rc] = 1;
        }
        if (c) {
            const uint32_t *f = t[j - c], prev[3] = {pa, pb, pc};
            /* after an added triangle the copies go strictly up (an equal one would have been
             * the copy: the shortest script copies first) */
            if (j > c) {
                int cmp = tri_cmp(prev, f);
                order_bad |= last_added ? cmp >= 0 : cmp > 0;
            }
            /* a skipped triangle just before equal to the first copy: the copy should have
             * been the earlier one */
            if (prev_sk) {
                const uint32_t *bt = base->t[i_copy - 1];
                const uint32_t rt[3] = {map[bt[0]], map[bt[1]], map[bt[2]]};
                order_bad |= rt[0] != DIFF_NONE && rt[1] != DIFF_NONE && rt[2] != DIFF_NONE && !tri_cmp(rt, f);
            }
            pa = t[j - 1][0], pb = t[j - 1][1], pc = t[j - 1][2];
            last_added = 0;
        }
        const uint32_t j_add = j;
        for (uint32_t e = 0; e < a; e++, j++) {
            uint32_t da, db, dcc;
            r = -PROTO_E_CODEC;
            if (get_tri_steps(&p, end, &da, &db, &dcc))
                goto out;
            r = -PROTO_E_INDEX;
            if (!db || !dcc || db == dcc || da >= nv - pa || db >= nv - pa - da || dcc >= nv - pa - da)
                goto out;
            const uint32_t ta = pa + da, tb = ta + db, tc = ta + dcc;
            order_bad |= j && !da && (pb > tb || (pb == tb && pc > tc));
            mstep = da > mstep ? da : mstep;
            mstep = db > mstep ? db : mstep;
            mstep = dcc > mstep ? dcc : mstep;
            t[j][0] = ta, t[j][1] = tb, t[j][2] = tc;
            used[ta] = used[tb] = used[tc] = 1;
            pa = ta, pb = tb, pc = tc;
            last_added = 1;
        }
        /* a skipped triangle equal (renumbered) to an added one should have been copied */
        r = -PROTO_E_CANON;
        for (uint32_t x = 0, y = 0; x < sk && y < a;) {
            const uint32_t *bt = base->t[i + x];
            uint32_t rt[3] = {map[bt[0]], map[bt[1]], map[bt[2]]};
            if (rt[0] == DIFF_NONE || rt[1] == DIFF_NONE || rt[2] == DIFF_NONE) {
                x++;
                continue;
            }
            int cmp = tri_cmp(rt, t[j_add + y]);
            if (!cmp)
                goto out;
            cmp < 0 ? x++ : y++;
        }
        i += sk;
        prev_sk = sk;
    }
    r = -PROTO_E_CANON;
    if (i != ntb || j != nt)
        goto out;
    r = -PROTO_E_CODEC;
    if (p != end)
        goto out;
    r = -PROTO_E_CANON;
    if (order_bad || memchr(used, 0, nv) || (h->iw == 2) != (mstep >= 256))
        goto out;
    *out = (mesh){.v = v, .nv = nv, .t = t, .nt = nt};
    v = NULL;
    t = NULL;
    r = 0;
out:
    free(scratch);
    free(v);
    free(t);
    return r;
}

/* Check a record's fixed part and return its total size (header + body), for the first pass
 * over a message. */
int proto_block_peek(const uint8_t *p, size_t len, uint32_t *nv, uint32_t *nt, size_t *used)
{
    rec_head h;
    int r = parse_head(p, len, &h);
    if (r)
        return r;
    *nv = h.nv;
    *nt = h.nt;
    *used = PROTO_BLOCK_HEADER_SIZE + (size_t)h.body_len;
    return 0;
}

int proto_block_base(const uint8_t *p, size_t len, uint64_t *base_revision)
{
    rec_head h;
    int r = parse_head(p, len, &h);
    if (r)
        return r;
    *base_revision = 0;
    if (h.nt && h.coding == PROTO_CODING_DIFF) {
        if (h.body_len < 8)
            return -PROTO_E_LENGTH;
        *base_revision = le_get64(p + PROTO_BLOCK_HEADER_SIZE);
    }
    return 0;
}

int proto_block_decode(const uint8_t *p, size_t len, block_id *id, uint64_t *revision, mesh *m, size_t *used)
{
    return proto_block_decode_on(p, len, NULL, 0, id, revision, m, used);
}

int proto_block_decode_on(const uint8_t *p, size_t len, const mesh *base, uint64_t base_revision, block_id *id,
                          uint64_t *revision, mesh *m, size_t *used)
{
    rec_head h;
    memset(m, 0, sizeof *m);
    int r = parse_head(p, len, &h);
    if (r)
        return r;
    *id = h.id;
    *revision = h.rev;
    *used = PROTO_BLOCK_HEADER_SIZE + (size_t)h.body_len;
    if (!h.nt)
        return 0;
    if (h.coding == PROTO_CODING_DIFF) {
        uint64_t want = h.body_len >= 8 ? le_get64(p + PROTO_BLOCK_HEADER_SIZE) : 0;
        return read_diff(&h, p + PROTO_BLOCK_HEADER_SIZE, base && want && base_revision == want ? base : NULL, m);
    }
    /* one scratch allocation: meshopt's vertex stream, local coordinates (not for delta, whose
     * reader makes the keys), the used marks */
    const int delta = h.coding == PROTO_CODING_DELTA;
    size_t nloc = delta ? 0 : (size_t)h.nv * 3 * sizeof(uint32_t),
           nver = h.coding == PROTO_CODING_MESHOPT ? (size_t)h.nv * 8 : 0;
    uint8_t *scratch = malloc(nloc + h.nv + nver);
    uint32_t(*t)[3] = malloc((size_t)h.nt * sizeof *t);
    vert_seen vs = {.v = delta ? malloc((size_t)h.nv * sizeof *vs.v) : NULL};
    if (!scratch || !t || (delta && !vs.v)) {
        free(scratch);
        free(t);
        free(vs.v);
        return -PROTO_E_NOMEM;
    }
    uint8_t *verts = scratch;
    tri_seen ts = {.used = scratch + nver + nloc};
    uint32_t *loc = (uint32_t *)(void *)(scratch + nver);
    const uint8_t *body = p + PROTO_BLOCK_HEADER_SIZE;
    if (h.coding == PROTO_CODING_RAW)
        r = read_raw(&h, body, loc, t, &ts);
    else if (h.coding == PROTO_CODING_MESHOPT)
        r = read_meshopt(&h, body, loc, t, verts);
    else
        r = read_zstd(&h, body, loc, &vs, t, &ts);
    if (!r)
        r = finish(&h, loc, &vs, t, m, &ts);
    free(vs.v); /* (finish took it unless it did not run) */
    free(scratch);
    if (r)
        free(t);
    return r;
}
