#include "march/fcc/fcc_weld.h"
#include <stdlib.h>
#include <string.h>

#include "march/fcc/fcc_popcount.h"
#include "march/fcc/fcc_place.h"

#define H (VKEY_DEN / 2) /* key units per half lattice unit */

static int grow(void **p, size_t *cap, size_t need, size_t elem, int zero)
{
    if (need <= *cap)
        return 0;
    size_t n = *cap ? *cap : 64;
    while (n < need)
        n *= 2;
    void *q;
    if (zero) { /* must stay all-zero: a fresh zeroed array (the old one is all zero too) */
        q = calloc(n, elem);
        if (!q)
            return -1;
        free(*p);
    } else {
        q = realloc(*p, n * elem);
        if (!q)
            return -1;
    }
    *p = q;
    *cap = n;
    return 0;
}

/* The sorting path: march keys, place every corner, weld by key (any key form; canonical). */
static int by_sort(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                   march_stats *st)
{
    soup_clear(&sc->soup);
    if (fcc_march_box(g, lo, hi, m, &sc->soup, st))
        return -1;
    return mesh_from_soup(out, &sc->soup);
}

/* The half-unit box of the centres of cells anchored in [lo, hi) (vertices lie within one
 * unit of an anchor): origin o, extent d, z rows of W words. 0, or -1 when its masks would
 * pass 64 MiB (the caller sorts instead). */
typedef struct half_box {
    int64_t o[3], d[3], W, nwords;
} half_box;

static int half_box_of(const int lo[3], const int hi[3], half_box *b)
{
    for (int a = 0; a < 3; a++) {
        b->o[a] = 2 * (int64_t)lo[a] - 2;
        b->d[a] = 2 * ((int64_t)hi[a] - lo[a]) + 5;
    }
    b->W = (b->d[2] + 63) >> 6;
    b->nwords = b->d[0] * b->d[1] * b->W;
    return b->nwords > (INT64_C(1) << 23) ? -1 : 0;
}

/* Dense corner-id -> vertex-id maps up to this many entries (a 16^3 block needs 87616) */
#define IDMAP_MAX (1u << 20)

/* Whether hb is small enough for the dense corner-id -> vertex-id map. */
static inline int has_idmap(const half_box *hb) { return (size_t)hb->nwords * 64 <= IDMAP_MAX; }

/* Masks and summary for hb, cleared (they stay so between calls). */
static int weld_scratch(const half_box *hb, march_scratch *sc)
{
    const size_t nsumm = (size_t)((hb->nwords + 63) >> 6);
    if (grow((void **)&sc->mask, &sc->nwords, (size_t)hb->nwords, sizeof *sc->mask, 1) ||
        grow((void **)&sc->summ, &sc->nsumm, nsumm, sizeof *sc->summ, 1) ||
        grow((void **)&sc->base, &sc->nbase, (size_t)hb->nwords, sizeof *sc->base, 0))
        return -1;
    if (has_idmap(hb) && grow((void **)&sc->idmap, &sc->nidmap, (size_t)hb->nwords * 64, sizeof *sc->idmap, 0))
        return -1;
    return 0;
}

/* The march's corner-id frame for hb: origin, strides, the bits to set. */
static void lin_frame(fcc_lin *l, const half_box *hb, march_scratch *sc)
{
    l->n = 0;
    for (int a = 0; a < 3; a++)
        l->o[a] = hb->o[a];
    l->sy = 64 * hb->W;
    l->sx = l->sy * hb->d[1];
    l->mask = sc->mask;
    l->summ = sc->summ;
}

/* Pass 2 over the touched words below word `end`, in order: each word's first vertex id
 * (from first on); returns the number of vertices. */
static uint32_t word_ids(const uint64_t *mask, const uint64_t *summ, size_t nsumm, uint64_t end, uint32_t first,
                         uint32_t *base)
{
    uint32_t n = 0;
    for (size_t s = 0; s < nsumm; s++)
        for (uint64_t bits = summ[s]; bits; bits &= bits - 1) {
            const size_t w = s << 6 | (size_t)__builtin_ctzll(bits);
            if (w >= end)
                return n;
            base[w] = first + n;
            n += (uint32_t)popc64(mask[w]);
        }
    return n;
}

/* Each vertex of the touched words below `end` placed once, in id order, into v (and its id
 * noted in idmap, if given, from first on). */
static void place_words(fcc_sampler *sm, const half_box *hb, const uint64_t *mask, const uint64_t *summ, size_t nsumm,
                        uint64_t end, vkey *v, uint8_t *meas, uint32_t *idmap, uint32_t first)
{
    uint32_t id = first;
    /* words come in increasing order: the row's (x, y) is carried from the previous word's
     * (a division only when a jump passes a whole x plane), and blocks have one word a row */
    const uint32_t W = (uint32_t)hb->W, d1 = (uint32_t)hb->d[1];
    uint32_t prow = 0, px = 0, py = 0;
    for (size_t s = 0; s < nsumm; s++)
        for (uint64_t bits = summ[s]; bits; bits &= bits - 1) {
            const uint32_t w = (uint32_t)(s << 6) | (uint32_t)__builtin_ctzll(bits); /* nwords <= 2^23 */
            if (w >= end)
                return;
            const uint32_t row = W == 1 ? w : w / W, zw = w - row * W;
            py += row - prow;
            prow = row;
            if (py >= d1) {
                if (py < 2 * d1)
                    py -= d1, px++;
                else
                    px += py / d1, py %= d1;
            }
            const int32_t x = (int32_t)(px + hb->o[0]), y = (int32_t)(py + hb->o[1]);
            const int64_t z0 = (int64_t)zw * 64 + hb->o[2];
            if (idmap) {
                const uint32_t id0 = id;
                for (uint64_t m = mask[w]; m; m &= m - 1)
                    idmap[w << 6 | (uint32_t)__builtin_ctzll(m)] = id++;
                id = id0;
            }
            if (sm->identity) { /* the keys are the centres (no distances in the grid) */
                const int32_t kx = x * (VKEY_DEN / 2), ky = y * (VKEY_DEN / 2);
                for (uint64_t m = mask[w]; m; m &= m - 1)
                    v[id++ - first] = vkey_make(kx, ky, (int32_t)(z0 + __builtin_ctzll(m)) * (VKEY_DEN / 2));
            } else {
                if (meas)
                    fcc_place_column_kinds(sm, x, y, (int32_t)z0, mask[w], v + (id - first), meas + (id - first));
                else
                    fcc_place_column(sm, x, y, (int32_t)z0, mask[w], v + (id - first));
                id += (uint32_t)popc64(mask[w]);
            }
        }
}

/* The vertex id of corner c: its word's first id and the bits below it. */
static inline uint32_t corner_id(const uint32_t *base, const uint64_t *mask, uint32_t c)
{
    return base[c >> 6] + (uint32_t)popc64(mask[c >> 6] & ((UINT64_C(1) << (c & 63)) - 1));
}

/* Clear every touched word and the summary. */
static void clear_bits(uint64_t *mask, uint64_t *summ, size_t nsumm)
{
    for (size_t s = 0; s < nsumm; s++) {
        for (uint64_t bits = summ[s]; bits; bits &= bits - 1)
            mask[s << 6 | (size_t)__builtin_ctzll(bits)] = 0;
        summ[s] = 0;
    }
}

/* Pass 2 (the march did pass 1: the bits of every corner): out gets the vertices (centre
 * order, placed); the bits stay set for pass 3 (weld_end clears them). Returns 1 instead of 0
 * when the keys are the centres themselves (no placement), which centre order sorts. */
static int weld_vertices(const grid_t *g, const half_box *hb, march_scratch *sc, mesh *out, int kinds)
{
    const size_t nsumm = (size_t)((hb->nwords + 63) >> 6);
    uint32_t *idmap = has_idmap(hb) ? sc->idmap : NULL;
    const uint32_t nv = word_ids(sc->mask, sc->summ, nsumm, (uint64_t)hb->nwords, 0, sc->base);
    out->v = malloc(nv * sizeof *out->v);
    if (!out->v)
        return -1;
    fcc_sampler sm;
    fcc_sampler_init(&sm, g);
    /* kinds: each vertex's, read with its ends (weld order; the caller re-sorts them) */
    uint8_t *meas = NULL;
    if (kinds && !sm.identity && !grow((void **)&sc->meas2, &sc->nmeas2, nv ? nv : 1, 1, 0))
        meas = sc->meas2;
    place_words(&sm, hb, sc->mask, sc->summ, nsumm, (uint64_t)hb->nwords, out->v, meas, idmap, 0);
    out->nv = nv;
    sc->meas_n = meas ? nv : 0; /* in weld order until fcc_march_box_canonical sorts them */
    return sm.identity;
}

/* Pass 3: every corner of the march as its vertex id, in march order, into t. */
static void weld_corners(const half_box *hb, const march_scratch *sc, uint32_t *t)
{
    const size_t nk = 3 * sc->lin.n;
    const uint32_t *c = sc->lin.c, *idmap = has_idmap(hb) ? sc->idmap : NULL;
    if (idmap)
        for (size_t i = 0; i < nk; i++)
            t[i] = idmap[c[i]];
    else
        for (size_t i = 0; i < nk; i++)
            t[i] = corner_id(sc->base, sc->mask, c[i]);
}

/* The touched bits cleared (after pass 3). */
static void weld_end(const half_box *hb, march_scratch *sc)
{
    clear_bits(sc->mask, sc->summ, (size_t)((hb->nwords + 63) >> 6));
}

/* Passes 2-3: out gets the vertices (centre order, placed) and the triangles (march order);
 * the touched bits are cleared. */
static int weld(const grid_t *g, const half_box *hb, march_scratch *sc, mesh *out)
{
    int r = weld_vertices(g, hb, sc, out, 0) < 0 ? -1 : 0;
    if (!r && !(out->t = malloc(sc->lin.n * sizeof *out->t)))
        r = -1;
    if (!r) {
        weld_corners(hb, sc, &out->t[0][0]);
        out->nt = (uint32_t)sc->lin.n;
    }
    weld_end(hb, sc);
    if (r)
        mesh_free(out);
    return r;
}

/* Nothing to weld (or a failure): clear the bits the march set. */
static void unmark_corners(march_scratch *sc)
{
    const fcc_lin *l = &sc->lin;
    for (size_t i = 0; i < 3 * l->n; i++) {
        sc->mask[l->c[i] >> 6] = 0;
        sc->summ[l->c[i] >> 12] = 0;
    }
}

/* Pass 1, the march into corner ids over hb (setting their bits): 1 with corners to weld
 * (sc->lin), 0 with none, -1 out of memory (no bit left set unless 1). */
static int march_corners(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, const half_box *hb,
                         march_scratch *sc, march_stats *st)
{
    fcc_lin *l = &sc->lin;
    if (weld_scratch(hb, sc))
        return -1;
    lin_frame(l, hb, sc);
    int r = fcc_march_box_lin(g, lo, hi, m, l, st);
    if (!r && l->n > UINT32_MAX / 3)
        r = -1;
    if (!r && l->n)
        return 1;
    unmark_corners(sc);
    return r;
}

/* The march into corner ids over hb, then the weld. */
static int march_weld(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, const half_box *hb,
                      march_scratch *sc, mesh *out, march_stats *st)
{
    const int r = march_corners(g, lo, hi, m, hb, sc, st);
    return r > 0 ? weld(g, hb, sc, out) : r;
}

/* ---- large boxes: slab by slab along x ---- */

#define SLAB 16 /* cells per slab along x */

typedef struct carry { size_t corner; uint32_t lin; } carry;

/* A box too large for one half-unit mask in cache is welded in slabs of SLAB cells along x
 * (the slowest axis of the vertex order), each with the mask of its own half-unit planes
 * plus the 5 planes after them: a slab owns its first 2 * SLAB planes; corners on the
 * planes after that belong to the next slab and are carried to it (their bits set in its
 * mask, their ids written when it is welded). Ids stay in centre order across slabs, and the
 * scratch stays the size of one slab whatever the box. */
static int march_slabs(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                       march_stats *st)
{
    half_box hb;
    int first_hi[3] = {lo[0] + SLAB, hi[1], hi[2]};
    if (half_box_of(lo, first_hi, &hb) || weld_scratch(&hb, sc))
        return -2; /* the caller sorts instead */
    fcc_lin *l = &sc->lin;
    size_t vcap = 0, tcap = 0, nv = 0, nt = 0, ncarry = 0, carry_cap = 0, nnext = 0;
    carry *cin = NULL, *cnext = NULL;
    int r = 0;
    fcc_sampler sm;
    fcc_sampler_init(&sm, g);
    uint64_t *mask = sc->mask, *summ = sc->summ;
    uint32_t *base = sc->base;
    for (int x0 = lo[0]; x0 < hi[0] && !r; x0 += SLAB) {
        const int x1 = hi[0] - x0 > SLAB ? x0 + SLAB : hi[0], last = x1 == hi[0];
        const int slo[3] = {x0, lo[1], lo[2]}, shi[3] = {x1, hi[1], hi[2]};
        half_box_of(slo, shi, &hb); /* no larger than the first slab's */
        lin_frame(l, &hb, sc);
        for (size_t i = 0; i < ncarry; i++) { /* the previous slab's corners on these planes */
            mask[cin[i].lin >> 6] |= UINT64_C(1) << (cin[i].lin & 63);
            summ[cin[i].lin >> 12] |= UINT64_C(1) << (cin[i].lin >> 6 & 63);
        }
        if (fcc_march_box_lin(g, slo, shi, m, l, st)) {
            r = -1;
            l->n = 0;
        }
        const size_t nsumm = (size_t)((hb.nwords + 63) >> 6);
        const uint64_t limit = last ? (uint64_t)hb.nwords * 64 : (uint64_t)(2 * (x1 - x0)) * (uint64_t)l->sx;
        /* ids of the owned planes' centres, in order, each vertex placed once */
        const uint32_t nown = r ? 0 : word_ids(mask, summ, nsumm, limit >> 6, (uint32_t)nv, base);
        if (!r && (nv + nown > UINT32_MAX || grow((void **)&out->v, &vcap, nv + nown, sizeof *out->v, 0) ||
                   grow((void **)&out->t, &tcap, nt + l->n, sizeof *out->t, 0)))
            r = -1;
        if (!r && nown) { /* (no vertex array yet while no slab had one) */
            place_words(&sm, &hb, mask, summ, nsumm, limit >> 6, out->v + nv, NULL, NULL, (uint32_t)nv);
            nv += nown;
        }
        /* corners: owned ones resolved, the rest carried to the next slab */
        uint32_t *t = out->t ? &out->t[0][0] : NULL; /* NULL while no slab had a triangle */
        for (size_t i = 0; i < ncarry && !r; i++)
            t[cin[i].corner] = corner_id(base, mask, cin[i].lin);
        nnext = 0;
        for (size_t i = 0; i < 3 * l->n && !r; i++) {
            const uint32_t c = l->c[i];
            if (c < limit) {
                t[3 * nt + i] = corner_id(base, mask, c);
                continue;
            }
            if (nnext == carry_cap) {
                size_t nc2 = carry_cap ? 2 * carry_cap : 1024;
                carry *a = realloc(cnext, nc2 * sizeof *a), *b = realloc(cin, nc2 * sizeof *b);
                if (a)
                    cnext = a;
                if (b)
                    cin = b;
                if (!a || !b) {
                    r = -1;
                    break;
                }
                carry_cap = nc2;
            }
            cnext[nnext++] = (carry){3 * nt + i, (uint32_t)(c - limit)};
        }
        nt += l->n;
        clear_bits(mask, summ, nsumm); /* the slab's bits */
        carry *tmp = cin;
        cin = cnext;
        cnext = tmp;
        ncarry = nnext;
    }
    free(cin);
    free(cnext);
    if (r || !nt) {
        mesh_free(out);
        return r;
    }
    out->nv = (uint32_t)nv;
    out->nt = (uint32_t)nt;
    return 0;
}

int fcc_march_box_mesh(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                       march_stats *st)
{
    memset(out, 0, sizeof *out);
    half_box hb;
    if (m == FCC_METHOD_RD_E2)
        return by_sort(g, lo, hi, m, sc, out, st);
    if (hi[0] - lo[0] > 2 * SLAB) {
        int r = march_slabs(g, lo, hi, m, sc, out, st);
        if (r != -2)
            return r;
    } else if (!half_box_of(lo, hi, &hb))
        return march_weld(g, lo, hi, m, &hb, sc, out, st);
    return by_sort(g, lo, hi, m, sc, out, st);
}

/* ---- canonical form ---- */

/* Re-sort the vertices by key when placement moved one past its neighbour (depth fusion):
 * rank[weld id] = canonical id, sc->rank_n = nv. 0 when the vertices are in key order (as
 * they are, or re-sorted); 1: leave it to the general path; -1 out of memory. */
static int sort_vertices(march_scratch *sc, mesh *m)
{
    uint32_t i = 1;
    while (i < m->nv && vkey_cmp(&m->v[i - 1], &m->v[i]) < 0)
        i++;
    if (i >= m->nv)
        return 0;
    if (grow((void **)&sc->perm, &sc->nperm, m->nv, sizeof *sc->perm, 0) ||
        grow((void **)&sc->rank, &sc->nrank, m->nv, sizeof *sc->rank, 0))
        return -1;
    uint32_t *perm = sc->perm, *rank = sc->rank;
    /* a counting sort by x (placed keys are multiples of VKEY_DEN / FCC_PLACE_STEPS, and a
     * block spans a few hundred of them), then an insertion sort by (y, z) among equal x */
    const int32_t step = VKEY_DEN / FCC_PLACE_STEPS;
    int32_t xmin = m->v[0].x, xmax = m->v[0].x;
    int aligned = 1;
    for (uint32_t k = 0; k < m->nv; k++) {
        const int32_t x = m->v[k].x;
        xmin = x < xmin ? x : xmin;
        xmax = x > xmax ? x : xmax;
        aligned &= (x % step) == 0;
    }
    const int64_t nb = ((int64_t)xmax - xmin) / step + 1;
    if (!aligned || nb > 8192)
        return 1; /* not the case the fast path covers */
    if (grow((void **)&sc->cnt, &sc->ncnt, (size_t)nb + 1, sizeof *sc->cnt, 0))
        return -1;
    uint32_t *cnt = sc->cnt;
    memset(cnt, 0, ((size_t)nb + 1) * sizeof *cnt);
    for (uint32_t k = 0; k < m->nv; k++)
        cnt[(m->v[k].x - xmin) / step + 1]++;
    for (int64_t b = 0; b < nb; b++)
        cnt[b + 1] += cnt[b];
    for (uint32_t k = 0; k < m->nv; k++)
        perm[cnt[(m->v[k].x - xmin) / step]++] = k;
    for (uint32_t k = 1; k < m->nv; k++) { /* equal x runs are short */
        const uint32_t x = perm[k];
        uint32_t j = k;
        while (j > 0 && vkey_cmp(&m->v[perm[j - 1]], &m->v[x]) > 0) {
            perm[j] = perm[j - 1];
            j--;
        }
        perm[j] = x;
    }
    vkey *v = malloc(m->nv * sizeof *v);
    if (!v)
        return -1;
    for (uint32_t k = 0; k < m->nv; k++) {
        v[k] = m->v[perm[k]];
        rank[perm[k]] = k;
    }
    free(m->v);
    m->v = v;
    sc->rank_n = m->nv;
    for (uint32_t k = 1; k < m->nv; k++)
        if (vkey_cmp(&m->v[k - 1], &m->v[k]) >= 0)
            return 1; /* equal keys: not element-unique after all (the general path decides) */
    return 0;
}

/* Pass 3 of the canonical path, one pass over the corners: each as its vertex id (through
 * the dense map, then rank when the vertices were re-sorted), the triangle rotated smallest
 * id first, into the scratch, counted by its first and by its second id. Returns nonzero if
 * a triangle is degenerate. */
static inline __attribute__((always_inline)) uint32_t
canon_corners(const uint32_t *c, size_t nt, const uint32_t *idmap, const uint32_t *rank, uint32_t (*s)[3],
              uint32_t *cnt_a, uint32_t *cnt_b)
{
    uint32_t bad = 0;
    for (size_t i = 0; i < nt; i++) {
        uint32_t a = idmap[c[3 * i]], b = idmap[c[3 * i + 1]], d = idmap[c[3 * i + 2]];
        if (rank)
            a = rank[a], b = rank[b], d = rank[d];
        bad |= (uint32_t)(a == b) | (uint32_t)(b == d) | (uint32_t)(a == d);
        s[i][0] = a, s[i][1] = b, s[i][2] = d;
        tri_rotate_min(s[i]);
        cnt_a[s[i][0] + 1]++;
        cnt_b[s[i][1] + 1]++;
    }
    return bad;
}

/* The first two ids of a triangle as one word: equal words, equal (a, b). */
static inline uint64_t tri_ab(const uint32_t t[3])
{
    uint64_t w;
    memcpy(&w, t, sizeof w);
    return w;
}

/* The triangles in canonical order (a, then b, then c) into m->t, straight from the march's
 * corners: pass 3 (canon_corners), then two stable counting sorts, by b and then by a, with
 * no compare on the way (which of two triangles comes first is a coin toss a branch would
 * mispredict). In an oriented mesh a directed edge (a, b) lies in one triangle, so (a, b)
 * orders them; triangles that do share one are put in c order by a final pass. 1 if a
 * triangle is degenerate (the general path decides then). */
static int canon_triangles(march_scratch *sc, mesh *m)
{
    const uint32_t *idmap = sc->idmap;
    const uint32_t nv = m->nv, nt = (uint32_t)sc->lin.n;
    const uint32_t *rank = sc->rank_n ? sc->rank : NULL;
    if (grow((void **)&sc->perm, &sc->nperm, (size_t)nv + 1, sizeof *sc->perm, 0) ||
        grow((void **)&sc->cnt, &sc->ncnt, (size_t)nv + 1, sizeof *sc->cnt, 0) ||
        grow((void **)&sc->tri, &sc->ntri, nt, sizeof *sc->tri, 0) ||
        grow((void **)&sc->tri2, &sc->ntri2, nt, sizeof *sc->tri2, 0))
        return -1;
    uint32_t *at_a = sc->perm, *at_b = sc->cnt;
    memset(at_a, 0, ((size_t)nv + 1) * sizeof *at_a);
    memset(at_b, 0, ((size_t)nv + 1) * sizeof *at_b);
    uint32_t(*s)[3] = sc->tri, (*u)[3] = sc->tri2, (*o)[3] = m->t;
    if (rank ? canon_corners(sc->lin.c, nt, idmap, rank, s, at_a, at_b)
             : canon_corners(sc->lin.c, nt, idmap, NULL, s, at_a, at_b))
        return 1;
    for (uint32_t v = 0; v < nv; v++) {
        at_a[v + 1] += at_a[v];
        at_b[v + 1] += at_b[v];
    }
    for (uint32_t i = 0; i < nt; i++)
        memcpy(u[at_b[s[i][1]]++], s[i], sizeof s[0]);
    for (uint32_t i = 0; i < nt; i++)
        memcpy(o[at_a[u[i][0]]++], u[i], sizeof u[0]);
    for (uint32_t i = 1; i < nt; i++) /* a shared (a, b): by c */
        if (tri_ab(o[i]) == tri_ab(o[i - 1]) && o[i][2] < o[i - 1][2]) {
            uint32_t t[3], j = i;
            memcpy(t, o[i], sizeof t);
            for (; j > 0 && tri_ab(o[j - 1]) == tri_ab(t) && t[2] < o[j - 1][2]; j--)
                memcpy(o[j], o[j - 1], sizeof t);
            memcpy(o[j], t, sizeof t);
        }
    m->nt = nt;
    return 0;
}

int fcc_march_box_canonical(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc,
                            mesh *out, march_stats *st)
{
    memset(out, 0, sizeof *out);
    sc->rank_n = 0;
    half_box hb;
    if (m == FCC_METHOD_RD_E2 || half_box_of(lo, hi, &hb))
        return by_sort(g, lo, hi, m, sc, out, st);
    if (!has_idmap(&hb)) { /* no dense map: welded, then the general canonicaliser */
        if (march_weld(g, lo, hi, m, &hb, sc, out, st))
            return -1;
        return out->nt ? mesh_canonicalize(out) : 0;
    }
    int r = march_corners(g, lo, hi, m, &hb, sc, st);
    if (r <= 0)
        return r;
    /* every vertex of the weld is used by a corner; ids are unique per element */
    r = weld_vertices(g, &hb, sc, out, 1);
    const int centres = r == 1; /* the keys are the centres: already in key order */
    if (r >= 0 && !(out->t = malloc(sc->lin.n * sizeof *out->t)))
        r = -1;
    else if (r >= 0)
        r = centres ? 0 : sort_vertices(sc, out);
    if (!r)
        r = canon_triangles(sc, out);
    if (!r && sc->meas_n == out->nv && out->nv) { /* the kinds in canonical order */
        if (grow((void **)&sc->meas, &sc->nmeas, out->nv, 1, 0))
            sc->meas_n = 0;
        else if (sc->rank_n == out->nv)
            for (uint32_t w = 0; w < out->nv; w++)
                sc->meas[sc->rank[w]] = sc->meas2[w];
        else
            memcpy(sc->meas, sc->meas2, out->nv);
    } else
        sc->meas_n = 0;
    weld_end(&hb, sc);
    if (r) {
        mesh_free(out);
        sc->rank_n = 0;
        sc->meas_n = 0;
    }
    /* not the case the fast path covers (placement gave two elements one key, or a triangle
     * is degenerate; neither should happen): the reference path, its cells counted once */
    return r > 0 ? by_sort(g, lo, hi, m, sc, out, NULL) : r;
}
