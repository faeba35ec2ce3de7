#include "mesh/mesh_surface.h"
#include <errno.h>
#include <stdlib.h>
#include <string.h>

int mesh_surface_parse(const char *name, mesh_surface_kind *out)
{
    if (!strcmp(name, "measured"))
        *out = MESH_SURFACE_MEASURED;
    else if (!strcmp(name, "closed"))
        *out = MESH_SURFACE_CLOSED;
    else
        return -1;
    return 0;
}

int mesh_surface_parse_min_component(const char *s, uint32_t *out)
{
    char *end;
    errno = 0;
    unsigned long long n = strtoull(s, &end, 10);
    if (end == s || *end || errno || n > UINT32_MAX || *s == '-')
        return -1;
    *out = (uint32_t)n;
    return 0;
}

static int tri_key_cmp(const mesh *a, uint32_t i, const mesh *b, uint32_t j)
{
    for (int c = 0; c < 3; c++) {
        int r = vkey_cmp(&a->v[a->t[i][c]], &b->v[b->t[j][c]]);
        if (r)
            return r;
    }
    return 0;
}

int mesh_store_union_kinds(const mesh_store *s, mesh *out, uint8_t **measured)
{
    *measured = NULL;
    size_t n = mesh_store_count(s), nf = 0;
    const mesh **all = malloc((n ? n : 1) * sizeof *all), **fills = malloc((n ? n : 1) * sizeof *fills);
    if (!all || !fills) {
        free(all);
        free(fills);
        return -1;
    }
    for (size_t i = 0; i < n; i++) {
        block_id id;
        all[i] = mesh_store_at(s, i, &id, NULL);
        if (block_id_is_fill(id))
            fills[nf++] = all[i];
    }
    mesh f = {0};
    int r = mesh_merge(out, all, n);
    if (!r && nf)
        r = mesh_merge(&f, fills, nf);
    free(all);
    free(fills);
    if (!r && out->nt && !(*measured = malloc(out->nt)))
        r = -1;
    if (r) {
        mesh_free(out);
        mesh_free(&f);
        return -1;
    }
    /* both canonical over the same keys: the fill triangles are a subsequence of the union's
     * in the same (key-lexicographic) order */
    uint32_t j = 0;
    for (uint32_t i = 0; i < out->nt; i++) {
        int is_fill = j < f.nt && tri_key_cmp(out, i, &f, j) == 0;
        (*measured)[i] = (uint8_t)!is_fill;
        j += (uint32_t)is_fill;
    }
    mesh_free(&f);
    return 0;
}

uint64_t mesh_store_fill_triangles(const mesh_store *s)
{
    uint64_t n = 0;
    for (size_t i = 0; i < mesh_store_count(s); i++) {
        block_id id;
        const mesh *m = mesh_store_at(s, i, &id, NULL);
        if (block_id_is_fill(id))
            n += m->nt;
    }
    return n;
}

/* ---- tidying ----------------------------------------------------------------------------- */

static uint32_t uf_find(uint32_t *p, uint32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

static void uf_union(uint32_t *p, uint32_t a, uint32_t b)
{
    a = uf_find(p, a), b = uf_find(p, b);
    if (a != b)
        p[a < b ? b : a] = a < b ? a : b; /* the smaller index leads: deterministic */
}

/* Vertex -> incident triangles (CSR over all triangles). */
typedef struct incidence { uint32_t *start, *tri; } incidence;

static int incidence_make(const mesh *m, incidence *in)
{
    in->start = calloc((size_t)m->nv + 1, sizeof *in->start);
    in->tri = malloc(((size_t)m->nt * 3 + 1) * sizeof *in->tri);
    if (!in->start || !in->tri)
        return -1;
    for (uint32_t i = 0; i < m->nt; i++)
        for (int c = 0; c < 3; c++)
            in->start[m->t[i][c] + 1]++;
    for (uint32_t v = 0; v < m->nv; v++)
        in->start[v + 1] += in->start[v];
    uint32_t *fillp = malloc(((size_t)m->nv + 1) * sizeof *fillp);
    if (!fillp)
        return -1;
    memcpy(fillp, in->start, ((size_t)m->nv + 1) * sizeof *fillp);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int c = 0; c < 3; c++)
            in->tri[fillp[m->t[i][c]]++] = i;
    free(fillp);
    return 0;
}

/* The other two vertices of triangle t around v. */
static void others(const mesh *m, uint32_t t, uint32_t v, uint32_t o[2])
{
    int k = 0;
    for (int c = 0; c < 3; c++)
        if (m->t[t][c] != v && k < 2)
            o[k++] = m->t[t][c];
}

/* At vertex v: the measured fans (union-find over its measured triangles, joined when they
 * share an edge v-x); all but the largest become fill. Returns the triangles changed. */
static uint32_t split_fans(const mesh *m, const incidence *in, uint32_t v, uint8_t *measured, uint32_t *lab,
                           uint32_t *cnt)
{
    const uint32_t s = in->start[v], e = in->start[v + 1], d = e - s;
    for (uint32_t a = 0; a < d; a++)
        lab[a] = a;
    for (uint32_t a = 0; a < d; a++) {
        const uint32_t ta = in->tri[s + a];
        if (!measured[ta])
            continue;
        uint32_t oa[2];
        others(m, ta, v, oa);
        for (uint32_t b = a + 1; b < d; b++) {
            const uint32_t tb = in->tri[s + b];
            if (!measured[tb])
                continue;
            uint32_t ob[2];
            others(m, tb, v, ob);
            if (oa[0] == ob[0] || oa[0] == ob[1] || oa[1] == ob[0] || oa[1] == ob[1])
                uf_union(lab, a, b);
        }
    }
    uint32_t best = UINT32_MAX, nfans = 0;
    for (uint32_t a = 0; a < d; a++)
        cnt[a] = 0;
    for (uint32_t a = 0; a < d; a++)
        if (measured[in->tri[s + a]]) {
            const uint32_t r = uf_find(lab, a);
            nfans += cnt[r]++ == 0;
        }
    if (nfans <= 1)
        return 0;
    for (uint32_t a = 0; a < d; a++) /* roots in increasing order: the first largest wins */
        if (measured[in->tri[s + a]] && uf_find(lab, a) == a && (best == UINT32_MAX || cnt[a] > cnt[best]))
            best = a;
    uint32_t changed = 0;
    for (uint32_t a = 0; a < d; a++)
        if (measured[in->tri[s + a]] && uf_find(lab, a) != best) {
            measured[in->tri[s + a]] = 0;
            changed++;
        }
    return changed;
}

int mesh_surface_tidy(const mesh *m, uint8_t *measured, uint32_t min_component, mesh_surface_stats *st)
{
    mesh_surface_stats z = {0, 0, 0};
    if (!st)
        st = &z;
    memset(st, 0, sizeof *st);
    if (!m->nt)
        return 0;
    incidence in = {0};
    uint32_t maxd = 0, *lab = NULL, *cnt = NULL, *p = NULL;
    int r = incidence_make(m, &in);
    for (uint32_t v = 0; !r && v < m->nv; v++)
        if (in.start[v + 1] - in.start[v] > maxd)
            maxd = in.start[v + 1] - in.start[v];
    if (!r && (!(lab = malloc((maxd + 1) * sizeof *lab)) || !(cnt = malloc((maxd + 1) * sizeof *cnt))))
        r = -1;
    /* fans: a change at v can split a fan of one of the changed triangles' vertices, so sweep
     * until nothing changes (measured only shrinks: it ends) */
    for (uint32_t changed = 1; !r && changed;) {
        changed = 0;
        for (uint32_t v = 0; v < m->nv; v++)
            changed += split_fans(m, &in, v, measured, lab, cnt);
        st->fans_split += changed;
    }
    if (!r && min_component > 1) { /* components through shared vertices (one fan each: edges) */
        if (!(p = malloc((size_t)m->nv * sizeof *p)) || !(cnt = realloc(cnt, (size_t)m->nv * sizeof *cnt)))
            r = -1;
        for (uint32_t v = 0; !r && v < m->nv; v++)
            p[v] = v, cnt[v] = 0;
        for (uint32_t i = 0; !r && i < m->nt; i++)
            if (measured[i]) {
                uf_union(p, m->t[i][0], m->t[i][1]);
                uf_union(p, m->t[i][0], m->t[i][2]);
            }
        for (uint32_t i = 0; !r && i < m->nt; i++)
            if (measured[i])
                cnt[uf_find(p, m->t[i][0])]++;
        for (uint32_t v = 0; !r && v < m->nv; v++)
            if (cnt[v] && uf_find(p, v) == v && cnt[v] < min_component) {
                st->components_dropped++;
                st->triangles_dropped += cnt[v];
            }
        for (uint32_t i = 0; !r && i < m->nt; i++)
            if (measured[i] && cnt[uf_find(p, m->t[i][0])] < min_component)
                measured[i] = 0;
    }
    free(in.start);
    free(in.tri);
    free(lab);
    free(cnt);
    free(p);
    return r;
}

int mesh_surface_pick(mesh *m, uint8_t **measured, mesh_surface_kind kind)
{
    if (kind == MESH_SURFACE_CLOSED || !m->nt)
        return 0;
    mesh sel;
    if (mesh_select(m, *measured, 1, &sel))
        return -1;
    mesh_free(m);
    *m = sel;
    if (m->nt)
        memset(*measured, 1, m->nt);
    else {
        free(*measured);
        *measured = NULL;
    }
    return 0;
}
