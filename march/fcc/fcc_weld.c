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

static inline int32_t half_of(int32_t k, int *ok)
{
    /* k / H exactly, or *ok = 0 */
    int32_t q = k >= 0 ? k / H : -((-k + H - 1) / H);
    if (q * H != k)
        *ok = 0;
    return q;
}

/* The sorting path: place every corner, weld by key (any key form). */
static int by_sort(const grid_t *g, tri_soup *s, mesh *out)
{
    fcc_place(g, s, 0);
    return mesh_from_soup(out, s);
}

int fcc_march_box_mesh(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                       march_stats *st)
{
    memset(out, 0, sizeof *out);
    tri_soup *s = &sc->soup;
    soup_clear(s);
    if (fcc_march_box_centres(g, lo, hi, m, s, st))
        return -1;
    if (!s->n)
        return 0;
    size_t nk = 3 * s->n;
    if (nk > UINT32_MAX)
        return -1;
    /* the half-unit box of every centre: anchors in [lo, hi), vertices within one unit */
    int64_t o[3], d[3];
    for (int a = 0; a < 3; a++) {
        o[a] = 2 * (int64_t)lo[a] - 2;
        d[a] = 2 * ((int64_t)hi[a] - lo[a]) + 5;
    }
    const int64_t W = (d[0] + 63) >> 6, nrows = d[1] * d[2], nwords = nrows * W;
    if (nwords > (INT64_C(1) << 23) || m == FCC_METHOD_RD_E2) /* > 64 MiB of masks: sort instead */
        return by_sort(g, s, out);
    if (grow((void **)&sc->mask, &sc->nwords, (size_t)nwords, sizeof *sc->mask, 1) ||
        grow((void **)&sc->row_used, &sc->nrows, (size_t)nrows, 1, 1) ||
        grow((void **)&sc->base, &sc->nbase, (size_t)nwords, sizeof *sc->base, 0) ||
        grow((void **)&sc->lin, &sc->nlin, nk, sizeof *sc->lin, 0))
        return -1;
    uint64_t *mask = sc->mask;
    uint8_t *used = sc->row_used;
    uint32_t *lin = sc->lin;
    /* pass 1: one bit per used element */
    int ok = 1;
    for (size_t i = 0; i < nk && ok; i++) {
        const vkey k = s->k[i];
        int64_t x = half_of(k.x, &ok) - o[0], y = half_of(k.y, &ok) - o[1], z = half_of(k.z, &ok) - o[2];
        if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2])
            ok = 0;
        if (!ok)
            break;
        int64_t row = z * d[1] + y, w = row * W + (x >> 6);
        mask[w] |= UINT64_C(1) << (x & 63);
        used[row] = 1;
        lin[i] = (uint32_t)(w << 6 | (x & 63));
    }
    int r = 0;
    uint32_t nv = 0;
    if (ok) {
        /* pass 2: prefix counts over the touched rows, and each vertex placed once */
        for (int64_t row = 0; row < nrows; row++) {
            if (!used[row])
                continue;
            for (int64_t j = row * W; j < row * W + W; j++) {
                sc->base[j] = nv;
                nv += (uint32_t)popc64(mask[j]);
            }
        }
        out->v = malloc(nv * sizeof *out->v);
        out->t = malloc(s->n * sizeof *out->t);
        if (!out->v || !out->t)
            r = -1;
    }
    if (ok && !r) {
        fcc_sampler sm;
        fcc_sampler_init(&sm, g);
        uint32_t id = 0;
        for (int64_t row = 0; row < nrows; row++) {
            if (!used[row])
                continue;
            int32_t y = (int32_t)(row % d[1] + o[1]), z = (int32_t)(row / d[1] + o[2]);
            for (int64_t j = 0; j < W; j++)
                for (uint64_t bits = mask[row * W + j]; bits; bits &= bits - 1) {
                    int32_t x = (int32_t)(j * 64 + __builtin_ctzll(bits) + o[0]);
                    out->v[id++] = fcc_place_one(&sm, vkey_make(x * H, y * H, z * H));
                }
        }
        /* pass 3: corner ids */
        uint32_t *t = &out->t[0][0];
        for (size_t i = 0; i < nk; i++) {
            uint32_t w = lin[i] >> 6, b = lin[i] & 63;
            t[i] = sc->base[w] + (uint32_t)popc64(mask[w] & ((UINT64_C(1) << b) - 1));
        }
        out->nv = nv;
        out->nt = (uint32_t)s->n;
    }
    /* clear what was touched (pass 1 may have stopped early: clear by corners then) */
    if (ok) {
        for (int64_t row = 0; row < nrows; row++)
            if (used[row]) {
                memset(mask + row * W, 0, (size_t)W * sizeof *mask);
                used[row] = 0;
            }
    } else {
        memset(mask, 0, (size_t)nwords * sizeof *mask);
        memset(used, 0, (size_t)nrows);
    }
    if (r) {
        mesh_free(out);
        return -1;
    }
    if (!ok)
        return by_sort(g, s, out);
    return 0;
}
