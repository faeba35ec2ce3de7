#include "march/mesh.h"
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

static int cmp_tri(const void *a, const void *b)
{
    const uint32_t *x = a, *y = b;
    for (int i = 0; i < 3; i++)
        if (x[i] != y[i])
            return x[i] < y[i] ? -1 : 1;
    return 0;
}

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

static int build(mesh *out, const vkey *keys, size_t ntri)
{
    memset(out, 0, sizeof *out);
    if (!ntri)
        return 0;
    size_t nk = 3 * ntri;
    vkey *v = malloc(nk * sizeof *v);
    uint32_t(*t)[3] = malloc(ntri * sizeof *t);
    if (!v || !t) {
        free(v);
        free(t);
        return -1;
    }
    memcpy(v, keys, nk * sizeof *v);
    qsort(v, nk, sizeof *v, cmp_vkey);
    uint32_t nv = 0;
    for (size_t i = 0; i < nk; i++)
        if (!nv || !vkey_eq(v[nv - 1], v[i]))
            v[nv++] = v[i];
    uint32_t nt = 0;
    for (size_t i = 0; i < ntri; i++) {
        uint32_t a = find_key(v, nv, keys[3 * i]), b = find_key(v, nv, keys[3 * i + 1]),
                 c = find_key(v, nv, keys[3 * i + 2]);
        if (a == b || b == c || a == c)
            continue;
        /* rotate so the smallest index leads; orientation kept */
        if (b < a && b < c) {
            uint32_t x = a;
            a = b;
            b = c;
            c = x;
        } else if (c < a && c < b) {
            uint32_t x = c;
            c = b;
            b = a;
            a = x;
        }
        t[nt][0] = a;
        t[nt][1] = b;
        t[nt][2] = c;
        nt++;
    }
    qsort(t, nt, sizeof *t, cmp_tri);
    /* drop vertices no triangle uses (only possible after degenerate drops) */
    uint32_t *used = calloc(nv ? nv : 1, sizeof *used);
    if (!used) {
        free(v);
        free(t);
        return -1;
    }
    for (uint32_t i = 0; i < nt; i++)
        for (int j = 0; j < 3; j++)
            used[t[i][j]] = 1;
    uint32_t m = 0;
    for (uint32_t i = 0; i < nv; i++) {
        if (used[i]) {
            v[m] = v[i];
            used[i] = m++;
        }
    }
    if (m != nv)
        for (uint32_t i = 0; i < nt; i++)
            for (int j = 0; j < 3; j++)
                t[i][j] = used[t[i][j]];
    free(used);
    if (!nt) {
        free(v);
        free(t);
        return 0;
    }
    out->v = v;
    out->nv = m;
    out->t = t;
    out->nt = nt;
    return 0;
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

void mesh_free(mesh *m)
{
    free(m->v);
    free(m->t);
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
