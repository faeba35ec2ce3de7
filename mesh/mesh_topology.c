#include "mesh/mesh_topology.h"
#include <stdlib.h>
#include <string.h>

typedef struct { uint32_t a, b; int dir; } uedge; /* a < b; dir +1 if a->b in the triangle */

static int cmp_uedge(const void *x, const void *y)
{
    const uedge *p = x, *q = y;
    if (p->a != q->a)
        return p->a < q->a ? -1 : 1;
    if (p->b != q->b)
        return p->b < q->b ? -1 : 1;
    return p->dir - q->dir;
}

static uint32_t uf_find(uint32_t *p, uint32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

int mesh_topology_compute(const mesh *m, mesh_topology *o)
{
    memset(o, 0, sizeof *o);
    o->vertices = m->nv;
    o->triangles = m->nt;
    if (!m->nt) {
        o->manifold = o->oriented = true;
        return 0;
    }
    size_t ne = 3 * (size_t)m->nt;
    uedge *e = malloc(ne * sizeof *e);
    uint32_t *par = malloc(m->nv * sizeof *par);
    uint32_t *start = calloc((size_t)m->nv + 1, sizeof *start);
    uint32_t *inc = malloc(ne * sizeof *inc);
    if (!e || !par || !start || !inc)
        goto oom;
    for (uint32_t i = 0; i < m->nv; i++)
        par[i] = i;
    for (uint32_t t = 0; t < m->nt; t++)
        for (int j = 0; j < 3; j++) {
            uint32_t a = m->t[t][j], b = m->t[t][(j + 1) % 3];
            e[3 * t + j] = a < b ? (uedge){a, b, 1} : (uedge){b, a, -1};
            start[a + 1]++;
            uint32_t ra = uf_find(par, a), rb = uf_find(par, b);
            if (ra != rb)
                par[ra] = rb;
        }
    qsort(e, ne, sizeof *e, cmp_uedge);
    for (size_t i = 0; i < ne;) {
        size_t j = i;
        int sum = 0;
        while (j < ne && e[j].a == e[i].a && e[j].b == e[i].b)
            sum += e[j++].dir;
        size_t c = j - i;
        o->edges++;
        if (c == 1)
            o->boundary_edges++;
        else if (c > 2)
            o->nonmanifold_edges++;
        else if (sum != 0)
            o->misoriented_edges++;
        i = j;
    }
    for (uint32_t i = 0; i < m->nv; i++)
        if (uf_find(par, i) == i)
            o->components++;
    o->euler = (int64_t)m->nv - (int64_t)o->edges + (int64_t)m->nt;

    /* vertex links: triangles around each vertex, CSR */
    for (uint32_t i = 0; i < m->nv; i++)
        start[i + 1] += start[i];
    {
        uint32_t *fill = malloc(m->nv * sizeof *fill);
        if (!fill)
            goto oom;
        memcpy(fill, start, m->nv * sizeof *fill);
        for (uint32_t t = 0; t < m->nt; t++)
            for (int j = 0; j < 3; j++)
                inc[fill[m->t[t][j]]++] = t * 3 + (uint32_t)j;
        free(fill);
    }
    for (uint32_t v = 0; v < m->nv; v++) {
        uint32_t n = start[v + 1] - start[v];
        /* link edges (b,c) of each triangle (v,b,c); one cycle iff following b->c from any
         * edge visits all n edges and returns, with every link vertex used once as a start */
        const uint32_t *s = inc + start[v];
        int ok = n >= 3;
        for (uint32_t i = 0; ok && i < n; i++) {
            uint32_t bi = m->t[s[i] / 3][(s[i] % 3 + 1) % 3];
            for (uint32_t k = i + 1; k < n; k++)
                if (m->t[s[k] / 3][(s[k] % 3 + 1) % 3] == bi) {
                    ok = 0;
                    break;
                }
        }
        if (ok) {
            uint32_t cur = 0, steps = 0;
            do {
                uint32_t c = m->t[s[cur] / 3][(s[cur] % 3 + 2) % 3], nxt = n;
                for (uint32_t k = 0; k < n; k++)
                    if (m->t[s[k] / 3][(s[k] % 3 + 1) % 3] == c) {
                        nxt = k;
                        break;
                    }
                if (nxt == n) {
                    ok = 0;
                    break;
                }
                cur = nxt;
                steps++;
            } while (cur != 0 && steps <= n);
            if (ok && steps != n)
                ok = 0;
        }
        if (!ok)
            o->nonmanifold_vertices++;
    }
    o->manifold = !o->boundary_edges && !o->nonmanifold_edges && !o->nonmanifold_vertices;
    o->oriented = !o->misoriented_edges && !o->nonmanifold_edges;
    free(e);
    free(par);
    free(start);
    free(inc);
    return 0;
oom:
    free(e);
    free(par);
    free(start);
    free(inc);
    return -1;
}
