/* The incremental mesher. Dirty blocks live in an open-addressing set of block ids plus a
 * list; march_dirty sorts the list, re-marches each block with the extractor, and emits an
 * update where the canonical block mesh differs from the held one. Revisions are the delta
 * sequence number at which a block last changed, so they grow across removal and re-adding. */
#include "march/incremental.h"
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct mesher {
    const grid_t *g;
    const extractor *ex;
    uint64_t epoch, seq;
    mesh_store *store;
    block_id *dirty;        /* list of dirty ids */
    size_t ndirty, capdirty;
    uint64_t *set;          /* open addressing; 0 = empty, else id + 1 */
    size_t nset;
    tri_soup soup;
    mesher_stats st;
};

static inline uint64_t mix(uint64_t k)
{
    k ^= k >> 33;
    k *= UINT64_C(0xff51afd7ed558ccd);
    k ^= k >> 33;
    return k;
}

mesher *mesher_new(const grid_t *g, const extractor *ex, uint64_t epoch)
{
    mesher *m = calloc(1, sizeof *m);
    if (!m)
        return NULL;
    m->g = g;
    m->ex = ex;
    m->epoch = epoch;
    m->store = mesh_store_new();
    if (!m->store) {
        free(m);
        return NULL;
    }
    return m;
}

void mesher_free(mesher *m)
{
    if (!m)
        return;
    mesh_store_free(m->store);
    free(m->dirty);
    free(m->set);
    soup_free(&m->soup);
    free(m);
}

static int set_grow(mesher *m)
{
    size_t ns = m->nset ? 2 * m->nset : 1024;
    uint64_t *s = calloc(ns, sizeof *s);
    if (!s)
        return -1;
    for (size_t i = 0; i < m->ndirty; i++) {
        size_t j = mix(m->dirty[i]) & (ns - 1);
        while (s[j])
            j = (j + 1) & (ns - 1);
        s[j] = m->dirty[i] + 1;
    }
    free(m->set);
    m->set = s;
    m->nset = ns;
    return 0;
}

static int mark(mesher *m, block_id id)
{
    if (2 * (m->ndirty + 1) > m->nset && set_grow(m))
        return -1;
    size_t mask = m->nset - 1, j = mix(id) & mask;
    while (m->set[j]) {
        if (m->set[j] == id + 1)
            return 0;
        j = (j + 1) & mask;
    }
    if (m->ndirty == m->capdirty) {
        size_t cap = m->capdirty ? 2 * m->capdirty : 256;
        block_id *d = realloc(m->dirty, cap * sizeof *d);
        if (!d)
            return -1;
        m->dirty = d;
        m->capdirty = cap;
    }
    m->set[j] = id + 1;
    m->dirty[m->ndirty++] = id;
    return 0;
}

int mesher_note_flips(mesher *m, const flip_list *f)
{
    int r = m->ex->reach;
    /* consecutive flips often fall in the same block range: skip repeats cheaply */
    int last[6] = {0}, have = 0;
    for (size_t i = 0; i < f->n; i++) {
        int p[3] = {f->p[i].x, f->p[i].y, f->p[i].z}, lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            lo[a] = grid_floor_div(p[a] - r);
            hi[a] = grid_floor_div(p[a] + r);
        }
        if (have && !memcmp(last, lo, sizeof lo) && !memcmp(last + 3, hi, sizeof hi))
            continue;
        memcpy(last, lo, sizeof lo);
        memcpy(last + 3, hi, sizeof hi);
        have = 1;
        for (int z = lo[2]; z <= hi[2]; z++)
            for (int y = lo[1]; y <= hi[1]; y++)
                for (int x = lo[0]; x <= hi[0]; x++)
                    if (mark(m, block_id_pack(x, y, z)))
                        return -1;
    }
    return 0;
}

int mesher_mark_all(mesher *m)
{
    block_id *ids;
    size_t n;
    if (march_candidate_blocks(m->g, m->ex, &ids, &n))
        return -1;
    int r = 0;
    for (size_t i = 0; i < n && !r; i++)
        r = mark(m, ids[i]);
    free(ids);
    /* blocks held now but no longer candidates must be re-marched too (to be removed) */
    for (size_t i = 0; i < mesh_store_count(m->store) && !r; i++) {
        block_id id;
        mesh_store_at(m->store, i, &id, NULL);
        r = mark(m, id);
    }
    return r;
}

size_t mesher_dirty_count(const mesher *m) { return m->ndirty; }

static int cmp_id(const void *a, const void *b)
{
    block_id x = *(const block_id *)a, y = *(const block_id *)b;
    return x < y ? -1 : x > y;
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

int march_dirty(mesher *m, mesh_delta *out)
{
    double t0 = now_ms();
    mesh_delta_clear(out);
    out->epoch = m->epoch;
    out->seq = m->seq;
    memset(&m->st.cells, 0, sizeof m->st.cells);
    if (m->ndirty)
        qsort(m->dirty, m->ndirty, sizeof *m->dirty, cmp_id);
    uint64_t rev = m->seq + 1;
    int err = 0;
    for (size_t i = 0; i < m->ndirty && !err; i++) {
        int b[3];
        block_id_unpack(m->dirty[i], b);
        int lo[3] = {b[0] * GRID_B, b[1] * GRID_B, b[2] * GRID_B};
        int hi[3] = {lo[0] + GRID_B, lo[1] + GRID_B, lo[2] + GRID_B};
        soup_clear(&m->soup);
        mesh fresh;
        if (m->ex->march_box(m->g, lo, hi, &m->soup, &m->st.cells) || mesh_from_soup(&fresh, &m->soup)) {
            err = -1;
            break;
        }
        const mesh *held = mesh_store_find(m->store, m->dirty[i], NULL);
        mesh empty = {0};
        if (mesh_equal(held ? held : &empty, &fresh)) {
            mesh_free(&fresh);
            continue;
        }
        mesh copy;
        if (mesh_copy(&copy, &fresh) || mesh_delta_push(out, m->dirty[i], rev, &copy)) {
            mesh_free(&fresh);
            err = -1;
            break;
        }
        if (mesh_store_put(m->store, m->dirty[i], rev, &fresh) < 0) {
            mesh_free(&fresh);
            err = -1;
        }
    }
    m->st.marches++;
    m->st.blocks_marched += m->ndirty;
    if (err)
        return -1; /* the dirty set is kept: a later call retries */
    m->st.blocks_changed += out->n;
    m->ndirty = 0;
    if (m->nset)
        memset(m->set, 0, m->nset * sizeof *m->set);
    if (out->n)
        out->seq = ++m->seq;
    m->st.last_ms = now_ms() - t0;
    return 0;
}

const mesh_store *mesher_store(const mesher *m) { return m->store; }
const mesher_stats *mesher_get_stats(const mesher *m) { return &m->st; }
uint64_t mesher_epoch(const mesher *m) { return m->epoch; }
uint64_t mesher_seq(const mesher *m) { return m->seq; }
