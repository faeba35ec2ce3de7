#include "mesh/delta.h"
#include "base/block_hash.h"
#include <stdlib.h>
#include <string.h>

void mesh_delta_clear(mesh_delta *d)
{
    for (size_t i = 0; i < d->n; i++) {
        mesh_free(&d->u[i].m);
        mesh_free(&d->u[i].base);
    }
    d->n = 0;
}

void mesh_delta_free(mesh_delta *d)
{
    mesh_delta_clear(d);
    free(d->u);
    d->u = NULL;
    d->cap = 0;
}

int mesh_delta_push(mesh_delta *d, block_id id, uint64_t revision, mesh *m)
{
    if (d->n == d->cap) {
        size_t cap = d->cap ? 2 * d->cap : 16;
        block_update *u = realloc(d->u, cap * sizeof *u);
        if (!u)
            return -1;
        d->u = u;
        d->cap = cap;
    }
    d->u[d->n].id = id;
    d->u[d->n].revision = revision;
    d->u[d->n].m = *m;
    memset(m, 0, sizeof *m);
    memset(&d->u[d->n].base, 0, sizeof d->u[d->n].base);
    d->u[d->n].base_revision = 0;
    d->n++;
    return 0;
}

/* ---- the store: entries in a dense array, an open-addressing index, and a lazily sorted
 * view for id-ordered iteration. Removed blocks stay as tombstones holding their revision,
 * so an old update can never resurrect them. */
typedef struct entry {
    block_id id;
    uint64_t revision;
    mesh m;
    void *aux;         /* mesh_store_put_aux's, freed with the mesh */
} entry;

struct mesh_store {
    entry *e;
    size_t n, cap;
    uint32_t *slots;   /* index+1 into e, 0 empty */
    size_t nslots;
    size_t live;       /* entries with triangles */
    uint64_t triangles;
    struct ord { block_id id; uint32_t idx; } *order; /* live entries by id; valid when !order_dirty */
    size_t norder;
    int order_dirty;
};

mesh_store *mesh_store_new(void)
{
    mesh_store *s = calloc(1, sizeof *s);
    if (s)
        s->order_dirty = 1;
    return s;
}

void mesh_store_clear(mesh_store *s)
{
    for (size_t i = 0; i < s->n; i++) {
        mesh_free(&s->e[i].m);
        free(s->e[i].aux);
    }
    free(s->e);
    free(s->slots);
    free(s->order);
    memset(s, 0, sizeof *s);
    s->order_dirty = 1;
}

void mesh_store_free(mesh_store *s)
{
    if (!s)
        return;
    mesh_store_clear(s);
    free(s);
}

static entry *lookup(const mesh_store *s, block_id id)
{
    if (!s->nslots)
        return NULL;
    size_t mask = s->nslots - 1;
    for (size_t i = block_hash(id) & mask;; i = (i + 1) & mask) {
        uint32_t k = s->slots[i];
        if (!k)
            return NULL;
        if (s->e[k - 1].id == id)
            return &s->e[k - 1];
    }
}

static int grow_index(mesh_store *s)
{
    size_t ns = s->nslots ? 2 * s->nslots : 64;
    uint32_t *sl = calloc(ns, sizeof *sl);
    if (!sl)
        return -1;
    for (size_t k = 0; k < s->n; k++) {
        size_t i = block_hash(s->e[k].id) & (ns - 1);
        while (sl[i])
            i = (i + 1) & (ns - 1);
        sl[i] = (uint32_t)(k + 1);
    }
    free(s->slots);
    s->slots = sl;
    s->nslots = ns;
    return 0;
}

static entry *insert(mesh_store *s, block_id id)
{
    if (2 * (s->n + 1) > s->nslots && grow_index(s))
        return NULL;
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 64;
        entry *e = realloc(s->e, cap * sizeof *e);
        if (!e)
            return NULL;
        s->e = e;
        s->cap = cap;
    }
    entry *e = &s->e[s->n++];
    memset(e, 0, sizeof *e);
    e->id = id;
    size_t i = block_hash(id) & (s->nslots - 1);
    while (s->slots[i])
        i = (i + 1) & (s->nslots - 1);
    s->slots[i] = (uint32_t)s->n;
    return e;
}

int mesh_store_put(mesh_store *s, block_id id, uint64_t revision, mesh *m)
{
    return mesh_store_put_aux(s, id, revision, m, NULL);
}

void *mesh_store_aux(const mesh_store *s, block_id id)
{
    const entry *e = lookup(s, id);
    return e ? e->aux : NULL;
}

int mesh_store_put_aux(mesh_store *s, block_id id, uint64_t revision, mesh *m, void *aux)
{
    mesh old;
    uint64_t rev;
    int r = mesh_store_swap(s, id, revision, m, aux, &old, &rev);
    if (r == 1)
        mesh_free(&old);
    return r;
}

int mesh_store_swap(mesh_store *s, block_id id, uint64_t revision, mesh *m, void *aux, mesh *old, uint64_t *old_rev)
{
    entry *e = lookup(s, id);
    if (e && revision <= e->revision)
        return 0;
    if (!e && !m->nt && !revision)
        return 0;
    if (!e && !(e = insert(s, id)))
        return -1;
    if (e->m.nt) {
        s->live--;
        s->triangles -= e->m.nt;
    }
    *old = e->m;
    *old_rev = e->m.nt ? e->revision : 0;
    if (!e->m.nt) {
        mesh_free(&e->m);
        memset(old, 0, sizeof *old);
    }
    free(e->aux);
    e->m = *m;
    e->aux = aux;
    memset(m, 0, sizeof *m);
    e->revision = revision;
    if (e->m.nt) {
        s->live++;
        s->triangles += e->m.nt;
    }
    s->order_dirty = 1;
    return 1;
}

int mesh_store_apply(mesh_store *s, const mesh_delta *d)
{
    int changed = 0;
    for (size_t i = 0; i < d->n; i++) {
        const block_update *u = &d->u[i];
        const entry *e = lookup(s, u->id);
        if (e && u->revision <= e->revision)
            continue;
        mesh c;
        if (mesh_copy(&c, &u->m))
            return -1;
        int r = mesh_store_put(s, u->id, u->revision, &c);
        if (r < 0) {
            mesh_free(&c);
            return -1;
        }
        changed += r;
    }
    return changed;
}

const mesh *mesh_store_find(const mesh_store *s, block_id id, uint64_t *revision)
{
    const entry *e = lookup(s, id);
    if (revision)
        *revision = e ? e->revision : 0;
    return e && e->m.nt ? &e->m : NULL;
}

size_t mesh_store_ids(const mesh_store *s) { return s->n; }

size_t mesh_store_count(const mesh_store *s) { return s->live; }
uint64_t mesh_store_triangles(const mesh_store *s) { return s->triangles; }

static int cmp_order(const void *a, const void *b)
{
    block_id x = ((const struct ord *)a)->id, y = ((const struct ord *)b)->id;
    return x < y ? -1 : x > y;
}

static int build_order(mesh_store *s)
{
    if (!s->order_dirty)
        return 0;
    struct ord *o = realloc(s->order, (s->live ? s->live : 1) * sizeof *o);
    if (!o)
        return -1;
    s->order = o;
    size_t k = 0;
    for (size_t i = 0; i < s->n; i++)
        if (s->e[i].m.nt)
            o[k++] = (struct ord){s->e[i].id, (uint32_t)i};
    qsort(o, k, sizeof *o, cmp_order);
    s->norder = k;
    s->order_dirty = 0;
    return 0;
}

const mesh *mesh_store_at(const mesh_store *s, size_t i, block_id *id, uint64_t *revision)
{
    mesh_store *w = (mesh_store *)s; /* the sorted view is a cache */
    if (build_order(w) || i >= w->norder)
        return NULL;
    const entry *e = &w->e[w->order[i].idx];
    if (id)
        *id = e->id;
    if (revision)
        *revision = e->revision;
    return &e->m;
}

size_t mesh_store_bytes(const mesh_store *s)
{
    size_t b = sizeof *s + s->cap * sizeof *s->e + s->nslots * sizeof *s->slots + s->live * sizeof *s->order;
    for (size_t i = 0; i < s->n; i++)
        b += mesh_bytes(&s->e[i].m);
    return b;
}

int mesh_store_union(const mesh_store *s, mesh *out)
{
    size_t n = mesh_store_count(s);
    const mesh **parts = malloc((n ? n : 1) * sizeof *parts);
    if (!parts)
        return -1;
    for (size_t i = 0; i < n; i++)
        parts[i] = mesh_store_at(s, i, NULL, NULL);
    int r = mesh_merge(out, parts, n);
    free(parts);
    return r;
}

int mesh_store_snapshot(const mesh_store *s, mesh_delta *out)
{
    size_t n = mesh_store_count(s);
    for (size_t i = 0; i < n; i++) {
        block_id id;
        uint64_t rev;
        const mesh *m = mesh_store_at(s, i, &id, &rev);
        mesh c;
        if (!m || mesh_copy(&c, m))
            return -1;
        if (mesh_delta_push(out, id, rev, &c)) {
            mesh_free(&c);
            return -1;
        }
    }
    return 0;
}
