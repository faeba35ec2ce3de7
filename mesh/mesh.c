#include "mesh/mesh.h"
#include "mesh/radix_sort.h"
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

void vkey_to_lattice(vkey k, double p[3])
{
    p[0] = (double)k.x / VKEY_DEN;
    p[1] = (double)k.y / VKEY_DEN;
    p[2] = (double)k.z / VKEY_DEN;
}

int soup_push(tri_soup *s, vkey a, vkey b, vkey c)
{
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 256;
        vkey *k = realloc(s->k, cap * 3 * sizeof *k);
        if (!k)
            return -1;
        s->k = k;
        s->cap = cap;
    }
    vkey *d = s->k + 3 * s->n++;
    d[0] = a;
    d[1] = b;
    d[2] = c;
    return 0;
}

void soup_clear(tri_soup *s) { s->n = 0; }
void soup_free(tri_soup *s)
{
    free(s->k);
    s->k = NULL;
    s->n = s->cap = 0;
}

static int cmp_vkey(const void *a, const void *b) { return vkey_cmp(a, b); }

static uint32_t find_key(const vkey *v, uint32_t n, vkey k)
{
    uint32_t lo = 0, hi = n;
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (vkey_cmp(&v[mid], &k) < 0)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* Exact division by a fixed g without a divide: g = 2^t * q with q odd; d is a multiple of g
 * iff its low t bits are clear and (d >> t) * q^-1 (mod 2^32) <= UINT32_MAX / q, and then that
 * product is d / g. */
typedef struct exact_div { int t; uint32_t mask, inv, lim; } exact_div;

static void exact_div_init(exact_div *e, uint32_t g)
{
    e->t = 0;
    while (!(g & 1)) {
        g >>= 1;
        e->t++;
    }
    e->mask = (1u << e->t) - 1;
    uint32_t x = g; /* Newton: each step doubles the correct low bits (3 -> 48) */
    for (int i = 0; i < 4; i++)
        x *= 2 - g * x;
    e->inv = x;
    e->lim = UINT32_MAX / g;
}

static inline int exact_div_divides(const exact_div *e, uint32_t d)
{
    return !(d & e->mask) && (d >> e->t) * e->inv <= e->lim;
}

static inline uint32_t exact_div_quot(const exact_div *e, uint32_t d) { return (d >> e->t) * e->inv; }

static int bits_for(uint64_t range)
{
    int b = 0;
    while (b < 64 && (range >> b))
        b++;
    return b;
}

/* Per-axis minimum and maximum of nk >= 1 keys. */
static void key_bounds(const vkey *keys, size_t nk, int32_t lo[3], int32_t hi[3])
{
    lo[0] = hi[0] = keys[0].x;
    lo[1] = hi[1] = keys[0].y;
    lo[2] = hi[2] = keys[0].z;
    for (size_t i = 1; i < nk; i++) {
        const int32_t c[3] = {keys[i].x, keys[i].y, keys[i].z};
        for (int a = 0; a < 3; a++) {
            if (c[a] < lo[a])
                lo[a] = c[a];
            if (c[a] > hi[a])
                hi[a] = c[a];
        }
    }
}

/* Common step g >= 1 of all coordinate offsets from lo (fcc keys are multiples of 21), with
 * ed set to divide by it: dividing by it shrinks the packed keys and so the number of radix
 * passes. */
static uint32_t key_step(const vkey *keys, size_t nk, const int32_t lo[3], exact_div *ed)
{
    uint32_t g = 0;
    *ed = (exact_div){0};
    for (size_t i = 0; i < nk && g != 1; i++) {
        uint32_t d[3] = {(uint32_t)((int64_t)keys[i].x - lo[0]), (uint32_t)((int64_t)keys[i].y - lo[1]),
                         (uint32_t)((int64_t)keys[i].z - lo[2])};
        for (int a = 0; a < 3; a++) {
            if (g && exact_div_divides(ed, d[a]))
                continue; /* the common case: a multiply and a compare */
            uint32_t x = g, y = d[a];
            while (y) {
                uint32_t r = x % y;
                x = y;
                y = r;
            }
            g = x;
            if (g)
                exact_div_init(ed, g);
        }
    }
    if (!g) {
        g = 1;
        exact_div_init(ed, 1);
    }
    return g;
}

/* Ranks of the keys by a comparison sort (ranges too wide to pack), radix-sorted with their
 * indices (vs: nk keys of scratch). */
static radix_pair *rank_keys(const vkey *keys, size_t nk, radix_pair *p, radix_pair *tmp, vkey *vs)
{
    memcpy(vs, keys, nk * sizeof *vs);
    qsort(vs, nk, sizeof *vs, cmp_vkey);
    uint32_t m = 0;
    for (size_t i = 0; i < nk; i++)
        if (!m || !vkey_eq(vs[m - 1], vs[i]))
            vs[m++] = vs[i];
    for (size_t i = 0; i < nk; i++)
        p[i] = (radix_pair){find_key(vs, m, keys[i]), (uint32_t)i};
    return radix_sort_pairs(p, tmp, nk, bits_for(m));
}

/* Sort nk keys: returns the pairs (key rank or packed key, index) in key order (x, then y,
 * then z), equal keys adjacent. Keys are packed into 64 bits relative to their minimum and
 * divided by their common step for a radix sort, with a comparison-sort fallback when the
 * coordinate ranges need more than 64 bits (vs: nk keys of scratch). */
static radix_pair *sort_keys(const vkey *keys, size_t nk, radix_pair *p, radix_pair *tmp, vkey *vs)
{
    int32_t lo[3], hi[3];
    key_bounds(keys, nk, lo, hi);
    exact_div ed;
    uint32_t g = key_step(keys, nk, lo, &ed);
    int bx = bits_for((uint64_t)((int64_t)hi[0] - lo[0]) / g), by = bits_for((uint64_t)((int64_t)hi[1] - lo[1]) / g),
        bz = bits_for((uint64_t)((int64_t)hi[2] - lo[2]) / g);
    if (bx + by + bz > 64)
        return rank_keys(keys, nk, p, tmp, vs);
    for (size_t i = 0; i < nk; i++) {
        uint64_t k = ((uint64_t)exact_div_quot(&ed, (uint32_t)((int64_t)keys[i].x - lo[0])) << (by + bz)) |
                     ((uint64_t)exact_div_quot(&ed, (uint32_t)((int64_t)keys[i].y - lo[1])) << bz) |
                     (uint64_t)exact_div_quot(&ed, (uint32_t)((int64_t)keys[i].z - lo[2]));
        p[i] = (radix_pair){k, (uint32_t)i};
    }
    return radix_sort_pairs(p, tmp, nk, bx + by + bz);
}

typedef uint32_t tri3[3];

/* The triangles of cid (3 corner ids each) without degenerate ones, each rotated so that its
 * smallest id leads (orientation kept), into t. Returns their number. */
static uint32_t rotated_triangles(const uint32_t *cid, size_t ntri, tri3 *t)
{
    uint32_t nt = 0;
    for (size_t i = 0; i < ntri; i++) {
        uint32_t a = cid[3 * i], b = cid[3 * i + 1], c = cid[3 * i + 2];
        if (a == b || b == c || a == c)
            continue;
        t[nt][0] = a;
        t[nt][1] = b;
        t[nt][2] = c;
        tri_rotate_min(t[nt]);
        nt++;
    }
    return nt;
}

/* The nt triangles of t (ids below nv) in lexicographic order: a stable sort by c, then by
 * (a, b). Returns a new array and frees t; NULL on OOM (t freed too). p, tmp: nt pairs of
 * scratch. */
static tri3 *sort_triangles(tri3 *t, uint32_t nt, uint32_t nv, radix_pair *p, radix_pair *tmp)
{
    int bv = bits_for(nv);
    for (uint32_t i = 0; i < nt; i++)
        p[i] = (radix_pair){t[i][2], i};
    radix_pair *sorted = radix_sort_pairs(p, tmp, nt, bv);
    radix_pair *other = sorted == p ? tmp : p;
    for (uint32_t i = 0; i < nt; i++) {
        uint32_t j = sorted[i].val;
        other[i] = (radix_pair){((uint64_t)t[j][0] << bv) | t[j][1], j};
    }
    sorted = radix_sort_pairs(other, sorted, nt, 2 * bv);
    tri3 *t2 = malloc((nt ? nt : 1) * sizeof *t2);
    if (t2)
        for (uint32_t i = 0; i < nt; i++)
            memcpy(t2[i], t[sorted[i].val], sizeof t2[i]);
    free(t);
    return t2;
}

/* Drop the vertices of v (nv) that no triangle uses (only possible after degenerate drops),
 * renumbering the triangles. Returns the vertices kept. vid: nv ids of scratch. */
static uint32_t drop_unused_vertices(vkey *v, uint32_t nv, tri3 *t, uint32_t nt, uint32_t *vid)
{
    memset(vid, 0, nv * sizeof *vid);
    for (uint32_t i = 0; i < nt; i++)
        for (int j = 0; j < 3; j++)
            vid[t[i][j]] = 1;
    uint32_t m = 0;
    for (uint32_t i = 0; i < nv; i++)
        if (vid[i]) {
            v[m] = v[i];
            vid[i] = m++;
        }
    if (m != nv)
        for (uint32_t i = 0; i < nt; i++)
            for (int j = 0; j < 3; j++)
                t[i][j] = vid[t[i][j]];
    return m;
}

/* The triangle half of canonicalisation: v (nv sorted unique keys, taken over) and ntri
 * triangles as corner ids into v -> out. Drops degenerate triangles and unused vertices,
 * rotates each triangle's smallest id first, sorts the triangles. p, tmp: ntri pairs of
 * scratch; vid: nv ids of scratch. */
static int finish(mesh *out, vkey *v, uint32_t nv, const uint32_t *cid, size_t ntri, radix_pair *p, radix_pair *tmp,
                  uint32_t *vid)
{
    tri3 *t = malloc((ntri ? ntri : 1) * sizeof *t);
    if (!t) {
        free(v);
        return -1;
    }
    uint32_t nt = rotated_triangles(cid, ntri, t);
    t = sort_triangles(t, nt, nv, p, tmp);
    if (!t) {
        free(v);
        return -1;
    }
    uint32_t m = drop_unused_vertices(v, nv, t, nt, vid);
    if (!nt) {
        free(v);
        free(t);
        return 0;
    }
    vkey *vs = m == nv ? v : realloc(v, m * sizeof *vs);
    out->v = vs ? vs : v;
    out->nv = m;
    out->t = t;
    out->nt = nt;
    return 0;
}

/* Canonical mesh of ntri triangles given as 3 keys each: vertex ids from a sort of all keys. */
static int build(mesh *out, const vkey *keys, size_t ntri)
{
    memset(out, 0, sizeof *out);
    if (!ntri)
        return 0;
    size_t nk = 3 * ntri;
    if (nk > UINT32_MAX)
        return -1;
    radix_pair *p = malloc(nk * sizeof *p), *tmp = malloc(nk * sizeof *tmp);
    uint32_t *vid = malloc(nk * sizeof *vid);
    vkey *v = malloc(nk * sizeof *v);
    if (!p || !tmp || !vid || !v) {
        free(p);
        free(tmp);
        free(vid);
        free(v);
        return -1;
    }
    radix_pair *sorted = sort_keys(keys, nk, p, tmp, v);
    uint32_t nv = 0;
    for (size_t i = 0; i < nk; i++) {
        if (!i || sorted[i].key != sorted[i - 1].key)
            v[nv++] = keys[sorted[i].val];
        vid[sorted[i].val] = nv - 1;
    }
    /* vid is read as the corner ids before finish reuses it as scratch */
    int r = finish(out, v, nv, vid, ntri, p, tmp, vid);
    free(p);
    free(tmp);
    free(vid);
    return r;
}

int mesh_canonicalize(mesh *m)
{
    if (!m->nt) {
        mesh_free(m);
        return 0;
    }
    if (m->share) { /* its arrays are others' too: work on an own copy */
        mesh own;
        const int r = mesh_copy(&own, m);
        mesh_free(m);
        if (r)
            return -1;
        *m = own;
    }
    size_t n = m->nv > m->nt ? m->nv : m->nt;
    radix_pair *p = malloc(n * sizeof *p), *tmp = malloc(n * sizeof *tmp);
    uint32_t *vid = malloc(m->nv * sizeof *vid);
    vkey *v = malloc(m->nv * sizeof *v);
    if (!p || !tmp || !vid || !v) {
        free(p);
        free(tmp);
        free(vid);
        free(v);
        mesh_free(m); /* as the header says: freed on -1 */
        return -1;
    }
    radix_pair *sorted = sort_keys(m->v, m->nv, p, tmp, v);
    for (uint32_t i = 0; i < m->nv; i++) {
        v[i] = m->v[sorted[i].val];
        vid[sorted[i].val] = i;
    }
    uint32_t *cid = &m->t[0][0];
    for (size_t i = 0; i < 3 * (size_t)m->nt; i++)
        cid[i] = vid[cid[i]];
    mesh in = *m;
    memset(m, 0, sizeof *m);
    int r = finish(m, v, in.nv, cid, in.nt, p, tmp, vid);
    free(in.v);
    free(in.t);
    free(p);
    free(tmp);
    free(vid);
    return r;
}

int mesh_from_soup(mesh *out, const tri_soup *s) { return build(out, s->k, s->n); }

int mesh_to_soup(const mesh *m, tri_soup *s)
{
    for (uint32_t i = 0; i < m->nt; i++)
        if (soup_push(s, m->v[m->t[i][0]], m->v[m->t[i][1]], m->v[m->t[i][2]]))
            return -1;
    return 0;
}

int mesh_merge(mesh *out, const mesh *const *parts, size_t n)
{
    tri_soup s = {0};
    for (size_t i = 0; i < n; i++)
        if (parts[i] && mesh_to_soup(parts[i], &s)) {
            soup_free(&s);
            return -1;
        }
    int r = mesh_from_soup(out, &s);
    soup_free(&s);
    return r;
}

int mesh_copy(mesh *out, const mesh *in)
{
    memset(out, 0, sizeof *out);
    if (!in->nt)
        return 0;
    out->v = malloc(in->nv * sizeof *out->v);
    out->t = malloc(in->nt * sizeof *out->t);
    if (!out->v || !out->t) {
        mesh_free(out);
        return -1;
    }
    memcpy(out->v, in->v, in->nv * sizeof *out->v);
    memcpy(out->t, in->t, in->nt * sizeof *out->t);
    out->nv = in->nv;
    out->nt = in->nt;
    return 0;
}

struct mesh_share {
    atomic_uint holders;
};

int mesh_share(mesh *out, mesh *in)
{
    if (out == in)
        return -1;
    memset(out, 0, sizeof *out);
    if (!in->v && !in->t) /* an empty mesh: nothing to share */
        return 0;
    if (!in->share) {
        struct mesh_share *sh = malloc(sizeof *sh);
        if (!sh)
            return -1;
        atomic_init(&sh->holders, 1);
        in->share = sh;
    }
    atomic_fetch_add_explicit(&in->share->holders, 1, memory_order_relaxed);
    *out = *in;
    return 0;
}

void mesh_free(mesh *m)
{
    /* the last holder frees (acq_rel: every holder's reads come before the free) */
    if (!m->share || atomic_fetch_sub_explicit(&m->share->holders, 1, memory_order_acq_rel) == 1) {
        free(m->v);
        free(m->t);
        free(m->share);
    }
    memset(m, 0, sizeof *m);
}

bool mesh_equal(const mesh *a, const mesh *b)
{
    if (a->nv != b->nv || a->nt != b->nt)
        return false;
    if (a->nv && memcmp(a->v, b->v, a->nv * sizeof *a->v))
        return false;
    if (a->nt && memcmp(a->t, b->t, a->nt * sizeof *a->t))
        return false;
    return true;
}

size_t mesh_bytes(const mesh *m) { return m->nv * sizeof *m->v + m->nt * sizeof *m->t; }
