#include "tests/proto/sample_blocks.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static vkey snap(const sample_spec *s, double x, double y, double z)
{
    int q = VKEY_DEN / s->den;
    return vkey_make((int32_t)lround(x * s->den) * q, (int32_t)lround(y * s->den) * q, (int32_t)lround(z * s->den) * q);
}

static vkey point(const sample_spec *s, int i, int j)
{
    const double pi = 3.14159265358979323846;
    double u = 2 * pi * i / s->nu, v = pi * j / s->nv;
    if (!s->torus)
        return snap(s, s->c[0] + s->R * sin(v) * cos(u), s->c[1] + s->R * sin(v) * sin(u), s->c[2] + s->R * cos(v));
    v = 2 * v; /* full turn around the tube */
    double w = s->R + s->r * cos(v);
    return snap(s, s->c[0] + w * cos(u), s->c[1] + w * sin(u), s->c[2] + s->r * sin(v));
}

/* Triangles of the parameter grid, outward oriented (index wrap in u; in v for the torus). */
static int soup_of(const sample_spec *s, tri_soup *out)
{
    for (int i = 0; i < s->nu; i++)
        for (int j = 0; j < s->nv; j++) {
            int i1 = (i + 1) % s->nu, j1 = s->torus ? (j + 1) % s->nv : j + 1;
            vkey a = point(s, i, j), b = point(s, i1, j), c = point(s, i1, j1), d = point(s, i, j1);
            if (s->torus) {
                if (soup_push(out, a, b, c) || soup_push(out, a, c, d))
                    return -1;
            } else if (soup_push(out, a, d, c) || soup_push(out, a, c, b)) {
                return -1;
            }
        }
    return 0;
}

int sample_mesh(const sample_spec *s, mesh *out)
{
    tri_soup soup = {0};
    int r = soup_of(s, &soup);
    if (!r)
        r = mesh_from_soup(out, &soup);
    soup_free(&soup);
    return r;
}

static int floor_div(double x, int b) { return (int)floor(x / b); }

typedef struct tagged { block_id id; vkey k[3]; } tagged;

static int cmp_tagged(const void *a, const void *b)
{
    const tagged *x = a, *y = b;
    return x->id < y->id ? -1 : x->id > y->id;
}

int sample_blocks(const sample_spec *s, uint64_t rev, mesh_delta *d)
{
    mesh_delta_clear(d);
    tri_soup soup = {0};
    if (soup_of(s, &soup)) {
        soup_free(&soup);
        return -1;
    }
    tagged *t = malloc((soup.n ? soup.n : 1) * sizeof *t);
    if (!t) {
        soup_free(&soup);
        return -1;
    }
    for (size_t i = 0; i < soup.n; i++) {
        double c[3] = {0, 0, 0};
        for (int j = 0; j < 3; j++) {
            c[0] += soup.k[3 * i + j].x;
            c[1] += soup.k[3 * i + j].y;
            c[2] += soup.k[3 * i + j].z;
        }
        for (int a = 0; a < 3; a++)
            c[a] /= 3.0 * VKEY_DEN;
        t[i].id = block_id_pack(floor_div(c[0], s->block), floor_div(c[1], s->block), floor_div(c[2], s->block));
        memcpy(t[i].k, &soup.k[3 * i], sizeof t[i].k);
    }
    qsort(t, soup.n, sizeof *t, cmp_tagged);
    int r = 0;
    tri_soup part = {0};
    for (size_t i = 0; i < soup.n && !r;) {
        size_t j = i;
        soup_clear(&part);
        while (j < soup.n && t[j].id == t[i].id) {
            if (soup_push(&part, t[j].k[0], t[j].k[1], t[j].k[2]))
                r = -1;
            j++;
        }
        mesh m;
        if (!r && !(r = mesh_from_soup(&m, &part))) {
            if (m.nt)
                r = mesh_delta_push(d, t[i].id, rev, &m);
            else
                mesh_free(&m);
        }
        i = j;
    }
    soup_free(&part);
    soup_free(&soup);
    free(t);
    return r;
}
