#include <stdlib.h>
#include <string.h>
#include "march/extractor.h"
#include "march/fcc/fcc_weld.h"

march_scratch *march_scratch_new(void) { return calloc(1, sizeof(march_scratch)); }

void march_scratch_free(march_scratch *sc)
{
    if (!sc)
        return;
    soup_free(&sc->soup);
    free(sc->lin.c);
    free(sc->mask);
    free(sc->summ);
    free(sc->base);
    free(sc->idmap);
    free(sc->perm);
    free(sc->cnt);
    free(sc->tri);
    free(sc->tri2);
    free(sc->rank);
    free(sc->meas);
    free(sc->meas2);
    free(sc);
}

int march_box_mesh(const extractor *ex, const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out,
                   march_stats *st)
{
    if (ex->march_mesh)
        return ex->march_mesh(g, lo, hi, sc, out, st);
    soup_clear(&sc->soup);
    memset(out, 0, sizeof *out);
    if (ex->march_box(g, lo, hi, &sc->soup, st))
        return -1;
    return mesh_from_soup(out, &sc->soup);
}

int march_box_canonical(const extractor *ex, const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc,
                        mesh *out, march_stats *st)
{
    sc->rank_n = 0;
    sc->meas_n = 0;
    if (ex->march_canonical)
        return ex->march_canonical(g, lo, hi, sc, out, st);
    if (!ex->march_mesh)
        return march_box_mesh(ex, g, lo, hi, sc, out, st); /* already canonical */
    if (ex->march_mesh(g, lo, hi, sc, out, st))
        return -1;
    return mesh_canonicalize(out);
}

const uint32_t *march_scratch_rank(const march_scratch *sc, uint32_t *n)
{
    *n = sc->rank_n;
    return sc->rank_n ? sc->rank : NULL;
}

const uint8_t *march_scratch_measured(const march_scratch *sc, uint32_t *n)
{
    *n = sc->meas_n;
    return sc->meas_n ? sc->meas : NULL;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

int march_candidate_blocks(const grid_t *g, const extractor *ex, block_id **ids, size_t *n)
{
    size_t nb = grid_block_count(g), cap = 64, k = 0;
    block_id *out = malloc(cap * sizeof *out);
    if (!out)
        return -1;
    for (size_t i = 0; i < nb; i++) {
        const grid_block *b = grid_block_at(g, i);
        if (!b->n_occupied)
            continue;
        int lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            lo[a] = grid_floor_div(b->b[a] * GRID_B - ex->reach);
            hi[a] = grid_floor_div(b->b[a] * GRID_B + GRID_B - 1 + ex->reach);
        }
        for (int z = lo[2]; z <= hi[2]; z++)
            for (int y = lo[1]; y <= hi[1]; y++)
                for (int x = lo[0]; x <= hi[0]; x++) {
                    if (k == cap) {
                        block_id *o = realloc(out, 2 * cap * sizeof *o);
                        if (!o) {
                            free(out);
                            return -1;
                        }
                        out = o;
                        cap *= 2;
                    }
                    out[k++] = block_id_pack(x, y, z);
                }
    }
    qsort(out, k, sizeof *out, cmp_u64);
    size_t m = 0;
    for (size_t i = 0; i < k; i++)
        if (!m || out[m - 1] != out[i])
            out[m++] = out[i];
    *ids = out;
    *n = m;
    return 0;
}

int march_full(const grid_t *g, const extractor *ex, mesh *out, march_stats *st)
{
    block_id *ids;
    size_t n;
    memset(out, 0, sizeof *out);
    if (march_candidate_blocks(g, ex, &ids, &n))
        return -1;
    tri_soup s = {0};
    int r = 0;
    for (size_t i = 0; i < n && !r; i++) {
        int b[3];
        block_id_unpack(ids[i], b);
        int lo[3] = {b[0] * GRID_B, b[1] * GRID_B, b[2] * GRID_B};
        int hi[3] = {lo[0] + GRID_B, lo[1] + GRID_B, lo[2] + GRID_B};
        r = ex->march_box(g, lo, hi, &s, st);
    }
    free(ids);
    if (!r)
        r = mesh_from_soup(out, &s);
    soup_free(&s);
    return r;
}

/* The box [lo, hi) of the candidate blocks: their count, 0 if none, -1 on OOM. */
static long candidate_box(const grid_t *g, const extractor *ex, int lo[3], int hi[3])
{
    block_id *ids;
    size_t n;
    if (march_candidate_blocks(g, ex, &ids, &n))
        return -1;
    for (size_t i = 0; i < n; i++) {
        int b[3];
        block_id_unpack(ids[i], b);
        for (int a = 0; a < 3; a++) {
            if (!i || b[a] * GRID_B < lo[a])
                lo[a] = b[a] * GRID_B;
            if (!i || b[a] * GRID_B + GRID_B > hi[a])
                hi[a] = b[a] * GRID_B + GRID_B;
        }
    }
    free(ids);
    return (long)n;
}

int march_welded(const grid_t *g, const extractor *ex, mesh *out, march_stats *st)
{
    int lo[3] = {0}, hi[3] = {0};
    memset(out, 0, sizeof *out);
    long n = candidate_box(g, ex, lo, hi);
    if (n <= 0)
        return (int)n;
    march_scratch *sc = march_scratch_new();
    if (!sc)
        return -1;
    int r = march_box_mesh(ex, g, lo, hi, sc, out, st);
    march_scratch_free(sc);
    return r;
}

int march_full_box(const grid_t *g, const extractor *ex, mesh *out, march_stats *st)
{
    int lo[3] = {0}, hi[3] = {0};
    memset(out, 0, sizeof *out);
    long n = candidate_box(g, ex, lo, hi);
    if (n <= 0)
        return (int)n;
    tri_soup s = {0};
    int r = ex->march_box(g, lo, hi, &s, st);
    if (!r)
        r = mesh_from_soup(out, &s);
    soup_free(&s);
    return r;
}
