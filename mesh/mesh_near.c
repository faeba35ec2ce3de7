/* mesh_near: same connectivity, every vertex within a distance (docs/depth-fusion.md,
 * "Holding small moves"). Both meshes are canonical, so their vertices are sorted by x key.
 * Each vertex of b is paired with the nearest unused vertex of a within tol on every axis
 * (ties: the lower index; the candidates are found through buckets of (y, z) cells, each
 * searched in an x window, so a block whose vertices share nearly one x is not a quadratic
 * scan); the pairing must be a bijection, and b's triangles, renamed through it
 * must be a's triangles exactly (as a multiset: each found in the run of a's triangles that
 * share its first index). Before that search: the identity pairing (no reordering: the
 * usual case of a small move), and a necessary condition on the sorted x keys.
 * mesh_near_paired checks a pairing the caller has (the mesher's: through the order of the
 * lattice elements the vertices lie on, which a small move keeps though it may reorder the
 * keys) with the same rules, without the search. */
#include "mesh/mesh.h"
#include <stdlib.h>
#include <string.h>

/* the cell of a key: keys in order, by a shift (cells of 2^shift >= tol + 1 key units) */
static inline uint32_t cell_of(int32_t k, int shift) { return ((uint32_t)k ^ 0x80000000u) >> shift; }

static uint32_t slot_of(uint32_t cy, uint32_t cz, uint32_t cap)
{
    uint32_t h = cy * 0x9E3779B1u ^ cz * 0x85EBCA77u;
    return (h ^ h >> 15) & (cap - 1);
}

static int64_t dist_max(vkey a, vkey b)
{
    int64_t dx = llabs((long long)a.x - b.x), dy = llabs((long long)a.y - b.y), dz = llabs((long long)a.z - b.z);
    int64_t m = dx > dy ? dx : dy;
    return m > dz ? m : dz;
}

/* b's triangles renamed through map (b's vertex -> a's) are a's as a multiset: a's are
 * sorted by first index, so each renamed triangle (rotated smallest-first) is looked for,
 * unmatched, in the short run of a's triangles that start at its first index. 1, 0, -1 OOM. */
static int same_triangles(const mesh *a, const mesh *b, const uint32_t *map)
{
    uint32_t *lead = calloc((size_t)a->nv + 1, sizeof *lead);
    unsigned char *matched = calloc(a->nt ? a->nt : 1, 1);
    int r = 1;
    if (!lead || !matched) {
        free(lead);
        free(matched);
        return -1;
    }
    for (uint32_t i = 0; i < a->nt; i++)
        lead[a->t[i][0] + 1]++;
    for (uint32_t i = 0; i < a->nv; i++)
        lead[i + 1] += lead[i];
    for (uint32_t i = 0; i < b->nt && r == 1; i++) {
        uint32_t f[3] = {map[b->t[i][0]], map[b->t[i][1]], map[b->t[i][2]]};
        tri_rotate_min(f);
        uint32_t q = lead[f[0]], e = lead[f[0] + 1];
        while (q < e && (matched[q] || a->t[q][1] != f[1] || a->t[q][2] != f[2]))
            q++;
        if (q == e)
            r = 0;
        else
            matched[q] = 1;
    }
    free(lead);
    free(matched);
    return r;
}

int mesh_near_paired(const mesh *a, const mesh *b, int32_t tol, const uint32_t *pair)
{
    if (a->nv != b->nv || a->nt != b->nt)
        return 0;
    unsigned char *used = calloc(a->nv ? a->nv : 1, 1);
    if (!used)
        return -1;
    int r = 1;
    for (uint32_t i = 0; i < b->nv && r == 1; i++) {
        const uint32_t j = pair[i];
        if (j >= a->nv || used[j] || dist_max(a->v[j], b->v[i]) > tol)
            r = 0; /* not a bijection, or a vertex moved too far */
        else
            used[j] = 1;
    }
    free(used);
    return r == 1 ? same_triangles(a, b, pair) : r;
}

int mesh_near(const mesh *a, const mesh *b, int32_t tol)
{
    if (a->nv != b->nv || a->nt != b->nt)
        return 0;
    if (!a->nv)
        return a->nt == 0 ? 1 : 0;
    /* the identity pairing first: nothing reordered, every vertex within tol of its namesake
     * and the triangle lists equal as they stand (no search) */
    uint32_t i0 = 0;
    while (i0 < b->nv && dist_max(a->v[i0], b->v[i0]) <= tol)
        i0++;
    if (i0 == b->nv && !memcmp(a->t, b->t, (size_t)a->nt * sizeof *a->t))
        return 1;
    /* necessary, and exact: a pairing within tol exists only if the i-th smallest x keys of
     * the two meshes are within tol for every i (the canonical order sorts by x first) */
    for (uint32_t i = i0; i < b->nv; i++)
        if (llabs((long long)a->v[i].x - b->v[i].x) > tol)
            return 0;
    /* a's vertices bucketed by their (y, z) cell of 2^shift >= tol + 1 key units (a hash of it:
     * buckets may share cells, which only adds candidates), each bucket in index order, so by x: the
     * candidates within tol of a key lie in the 3 x 3 neighbouring buckets, in an x window of
     * each found by bisection */
    uint32_t n = a->nv, cap = 16;
    while (cap < n)
        cap *= 2;
    uint32_t *map = malloc((size_t)b->nv * sizeof *map), *item = malloc((size_t)n * sizeof *item);
    uint32_t *start = calloc((size_t)cap + 1, sizeof *start), *slot = malloc((size_t)n * sizeof *slot);
    unsigned char *used = calloc(a->nv, 1);
    int r = 1;
    if (!map || !item || !start || !slot || !used) {
        r = -1;
        goto out;
    }
    int shift = 0;
    while (shift < 31 && ((int64_t)1 << shift) < (int64_t)tol + 1)
        shift++;
    for (uint32_t j = 0; j < n; j++) {
        slot[j] = slot_of(cell_of(a->v[j].y, shift), cell_of(a->v[j].z, shift), cap);
        start[slot[j] + 1]++;
    }
    for (uint32_t i = 0; i < cap; i++)
        start[i + 1] += start[i];
    for (uint32_t j = 0; j < n; j++)
        item[start[slot[j]]++] = j;           /* start[s] ends as the end of bucket s */
    for (uint32_t i = cap; i > 0; i--)
        start[i] = start[i - 1];
    start[0] = 0;
    for (uint32_t i = 0; i < b->nv && r == 1; i++) {
        vkey k = b->v[i];
        int64_t best = (int64_t)tol + 1;
        uint32_t bj = UINT32_MAX;
        uint32_t cy = cell_of(k.y, shift), cz = cell_of(k.z, shift);
        for (int dz = -1; dz <= 1; dz++)
            for (int dy = -1; dy <= 1; dy++) {
                uint32_t sl = slot_of(cy + (uint32_t)dy, cz + (uint32_t)dz, cap), lo = start[sl], hi = start[sl + 1];
                while (lo < hi) { /* first item with x >= k.x - tol */
                    uint32_t mid = lo + (hi - lo) / 2;
                    if ((int64_t)a->v[item[mid]].x < (int64_t)k.x - tol)
                        lo = mid + 1;
                    else
                        hi = mid;
                }
                for (uint32_t q = lo; q < start[sl + 1] && a->v[item[q]].x <= (int64_t)k.x + tol; q++) {
                    uint32_t j = item[q];
                    if (used[j])
                        continue;
                    int64_t d = dist_max(a->v[j], k);
                    if (d < best || (d == best && j < bj))   /* nearest; ties: the lower index */
                        best = d, bj = j;
                }
            }
        if (best > tol)
            r = 0;
        else
            map[i] = bj, used[bj] = 1;
    }
    if (r == 1)
        r = same_triangles(a, b, map);
out:
    free(item);
    free(start);
    free(slot);
    free(map);
    free(used);
    return r;
}
