/* mesh_near: same connectivity, every vertex within a distance (docs/depth-fusion.md,
 * "Holding small moves"). Both meshes are canonical, so their vertices are sorted by x key:
 * the candidates for a vertex of b lie in a window of a's vertices found by bisection. Each
 * vertex of b is paired with the nearest unused vertex of a within tol on every axis (ties:
 * the lower index); the pairing must be a bijection, and b's triangles, renamed through it
 * and put in canonical order again, must be a's triangles exactly. */
#include "mesh/mesh.h"
#include <stdlib.h>
#include <string.h>

static size_t lower_x(const mesh *a, int32_t x)
{
    size_t lo = 0, hi = a->nv;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (a->v[mid].x < x)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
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
    uint32_t *map = malloc((size_t)b->nv * sizeof *map);
    unsigned char *used = calloc(a->nv, 1);
    uint32_t(*t)[3] = malloc((size_t)(b->nt ? b->nt : 1) * sizeof *t);
    int r = 1;
    if (!map || !used || !t) {
        r = -1;
        goto out;
    }
    for (uint32_t i = 0; i < b->nv && r == 1; i++) {
        vkey k = b->v[i];
        int64_t best = (int64_t)tol + 1;
        uint32_t bj = 0;
        for (size_t j = lower_x(a, k.x - tol); j < a->nv && a->v[j].x <= (int64_t)k.x + tol; j++) {
            if (used[j])
                continue;
            int64_t d = dist_max(a->v[j], k);
            if (d < best)
                best = d, bj = (uint32_t)j;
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
    free(map);
    free(used);
    free(t);
    return r;
}
