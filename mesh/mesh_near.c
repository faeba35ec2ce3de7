/* mesh_near: same connectivity, every vertex within a distance (docs/depth-fusion.md,
 * "Holding small moves"). Both meshes are canonical, so their vertices are sorted by x key.
 * Each vertex of b is paired with the nearest unused vertex of a within tol on every axis
 * (ties: the lower index; the candidates are found through buckets of (y, z) cells, each
 * searched in an x window, so a block whose vertices share nearly one x is not a quadratic
 * scan); the pairing must be a bijection, and b's triangles, renamed through it
 * and put in canonical order again, must be a's triangles exactly. */
#include "mesh/mesh.h"
#include <stdlib.h>
#include <string.h>

static int32_t floor_div(int64_t a, int64_t b) { return (int32_t)(a >= 0 ? a / b : -((-a + b - 1) / b)); }

static uint32_t slot_of(int32_t cy, int32_t cz, uint32_t cap)
{
    uint32_t h = (uint32_t)cy * 0x9E3779B1u ^ (uint32_t)cz * 0x85EBCA77u;
    return (h ^ h >> 15) & (cap - 1);
}

static int cmp_tri(const void *p, const void *q)
{
    const uint32_t *a = p, *b = q;
    for (int i = 0; i < 3; i++)
        if (a[i] != b[i])
            return a[i] < b[i] ? -1 : 1;
    return 0;
}

static int64_t dist_max(vkey a, vkey b)
{
    int64_t dx = llabs((long long)a.x - b.x), dy = llabs((long long)a.y - b.y), dz = llabs((long long)a.z - b.z);
    int64_t m = dx > dy ? dx : dy;
    return m > dz ? m : dz;
}

int mesh_near(const mesh *a, const mesh *b, int32_t tol)
{
    if (a->nv != b->nv || a->nt != b->nt)
        return 0;
    if (!a->nv)
        return a->nt == 0 ? 1 : 0;
    /* a's vertices bucketed by their (y, z) cell of tol + 1 key units (a hash of it: buckets
     * may share cells, which only adds candidates), each bucket in index order, so by x: the
     * candidates within tol of a key lie in the 3 x 3 neighbouring buckets, in an x window of
     * each found by bisection */
    uint32_t n = a->nv, cap = 16;
    while (cap < n)
        cap *= 2;
    uint32_t *map = malloc((size_t)b->nv * sizeof *map), *item = malloc((size_t)n * sizeof *item);
    uint32_t *start = calloc((size_t)cap + 1, sizeof *start), *slot = malloc((size_t)n * sizeof *slot);
    unsigned char *used = calloc(a->nv, 1);
    uint32_t(*t)[3] = malloc((size_t)(b->nt ? b->nt : 1) * sizeof *t);
    int r = 1;
    if (!map || !item || !start || !slot || !used || !t) {
        r = -1;
        goto out;
    }
    const int64_t cell = (int64_t)tol + 1;
    for (uint32_t j = 0; j < n; j++) {
        slot[j] = slot_of(floor_div(a->v[j].y, cell), floor_div(a->v[j].z, cell), cap);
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
        int32_t cy = floor_div(k.y, cell), cz = floor_div(k.z, cell);
        for (int dz = -1; dz <= 1; dz++)
            for (int dy = -1; dy <= 1; dy++) {
                uint32_t sl = slot_of(cy + dy, cz + dz, cap), lo = start[sl], hi = start[sl + 1];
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
    for (uint32_t i = 0; i < b->nt && r == 1; i++) {
        uint32_t x = map[b->t[i][0]], y = map[b->t[i][1]], z = map[b->t[i][2]];
        /* rotate (orientation kept) so the smallest index comes first */
        if (y < x && y < z)
            t[i][0] = y, t[i][1] = z, t[i][2] = x;
        else if (z < x && z < y)
            t[i][0] = z, t[i][1] = x, t[i][2] = y;
        else
            t[i][0] = x, t[i][1] = y, t[i][2] = z;
    }
    if (r == 1) {
        qsort(t, b->nt, sizeof *t, cmp_tri);
        if (memcmp(t, a->t, (size_t)a->nt * sizeof *t))
            r = 0;
    }
out:
    free(item);
    free(start);
    free(slot);
    free(map);
    free(used);
    free(t);
    return r;
}
