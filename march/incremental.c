/* The incremental mesher. Dirty blocks live in a block_set; mesher_march takes them sorted,
 * re-marches each block with the extractor, and emits an update where the canonical block
 * mesh differs from the held one. Revisions are the delta
 * sequence number at which a block last changed, so they grow across removal and re-adding. */
#include "march/incremental.h"
#include "base/clock.h"
#include "grid/block_set.h"
#include "grid/task_pool.h"
#include "march/surface_split.h"
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct mesher {
    const grid_t *g;
    const extractor *ex;
    uint64_t epoch, seq;
    mesh_store *store;
    block_set dirty;
    block_set held;         /* blocks whose published mesh is a held approximation */
    int32_t hold_tol;       /* 0: publish every change */
    int flushing;           /* this march publishes exactly */
    block_id *order;        /* the dirty ids, sorted, while marching */
    size_t order_cap;
    march_scratch *sc;
    task_pool *pool;        /* not owned; NULL: one thread */
    march_scratch **wsc;    /* per pool worker */
    int nwsc;
    /* per dirty block, by index: its fresh mesh, the verdict against the published one, the
     * weld order of the fresh mesh's vertices (march_scratch_rank; NULL: its own), and for a
     * block to be held the neighbours (27-bit offset set, as NEIGH) with which it may share a
     * vertex that moved */
    struct job { mesh m, fill; march_stats st; int err, verdict, same, samef; uint32_t *rank; uint32_t moved; } *jobs;
    size_t jobs_cap;
    mesher_stats st;
};

mesher *mesher_new(const grid_t *g, const extractor *ex, uint64_t epoch)
{
    mesher *m = calloc(1, sizeof *m);
    if (!m)
        return NULL;
    m->g = g;
    m->ex = ex;
    m->epoch = epoch;
    m->store = mesh_store_new();
    m->sc = march_scratch_new();
    if (!m->store || !m->sc) {
        mesh_store_free(m->store);
        march_scratch_free(m->sc);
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
    block_set_free(&m->dirty);
    block_set_free(&m->held);
    free(m->order);
    march_scratch_free(m->sc);
    for (int i = 0; i < m->nwsc; i++)
        march_scratch_free(m->wsc[i]);
    free(m->wsc);
    free(m->jobs);
    free(m);
}

int mesher_set_pool(mesher *m, task_pool *pool)
{
    int n = task_pool_threads(pool);
    if (n > m->nwsc) {
        march_scratch **w = realloc(m->wsc, (size_t)n * sizeof *w);
        if (!w)
            return -1;
        m->wsc = w;
        for (; m->nwsc < n; m->nwsc++)
            if (!(m->wsc[m->nwsc] = march_scratch_new()))
                return -1;
    }
    m->pool = pool;
    return 0;
}

/* NEIGH[cx | cy << 2 | cz << 4]: the 27-bit set of neighbour offsets (bit (dz+1)*9 +
 * (dy+1)*3 + dx+1) a flip reaches when its axis codes are c (bit 0: within reach of the
 * block's low face, bit 1: of its high face). */
static uint32_t NEIGH[64];
static pthread_once_t neigh_once = PTHREAD_ONCE_INIT;
static void neigh_init(void)
{
    for (int c = 0; c < 64; c++) {
        uint32_t s = 0;
        for (int dz = -1; dz <= 1; dz++)
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++) {
                    const int d[3] = {dx, dy, dz};
                    int ok = 1;
                    for (int a = 0; a < 3; a++) {
                        int code = c >> (2 * a) & 3;
                        if ((d[a] < 0 && !(code & 1)) || (d[a] > 0 && !(code & 2)))
                            ok = 0;
                    }
                    if (ok)
                        s |= 1u << ((dz + 1) * 9 + (dy + 1) * 3 + dx + 1);
                }
        NEIGH[c] = s;
    }
}

/* The block at offset k of a NEIGH set (bit (dz+1)*9 + (dy+1)*3 + dx+1) from block (bx, by, bz). */
static inline block_id neighbour_id(int bx, int by, int bz, int k)
{
    return block_id_pack(bx + k % 3 - 1, by + k / 3 % 3 - 1, bz + k / 9 - 1);
}

enum { FRESH_CHANGED, FRESH_EQUAL, FRESH_NEAR, FRESH_NEAR_PAIRED };

/* The neighbours whose cells may hold a vertex at key k of the block [lo, hi): those across
 * each face within a lattice unit of which k lies (a block's cells reach one unit past its
 * low faces, and its neighbours' one unit below its high faces), as a NEIGH set. */
static uint32_t sharers(vkey k, const int lo[3], const int hi[3])
{
    const int32_t *c = &k.x;
    unsigned code = 0;
    for (int a = 0; a < 3; a++) {
        const int64_t x = c[a];
        code |= (unsigned)((x <= (int64_t)lo[a] * VKEY_DEN) | (x >= ((int64_t)hi[a] - 1) * VKEY_DEN) << 1) << (2 * a);
    }
    return NEIGH[code] & ~(UINT32_C(1) << 13);
}

/* Held mesh a (published, its weld order ra) against fresh b (order rb; either NULL: its own
 * order was canonical): the pairing of the vertices on the same lattice elements, b's
 * canonical i -> its weld id w (rb's inverse) -> a's canonical ra[w]. 1 near, 0 not through
 * this pairing (mesh_near_paired refuses anything that is not a bijection), -1 OOM. On 1
 * *moved gains the sharers of every vertex that moved, at its old key and its new one. */
static int near_by_order(const mesh *a, const uint32_t *ra, const mesh *b, const uint32_t *rb, int32_t tol,
                         const int lo[3], const int hi[3], uint32_t *moved)
{
    const uint32_t n = b->nv;
    uint32_t *pair = calloc(n ? n : 1, sizeof *pair);
    if (!pair)
        return -1;
    for (uint32_t w = 0; w < n; w++) {
        const uint32_t i = rb ? rb[w] : w;
        if (i >= n) { /* not a permutation: no pairing from it */
            free(pair);
            return 0;
        }
        pair[i] = ra ? ra[w] : w;
    }
    int r = mesh_near_paired(a, b, tol, pair);
    if (r == 1) /* the vertices that moved, at their old and new keys */
        for (uint32_t i = 0; i < n; i++)
            if (!vkey_eq(a->v[pair[i]], b->v[i]))
                *moved |= sharers(a->v[pair[i]], lo, hi) | sharers(b->v[i], lo, hi);
    free(pair);
    return r;
}

/* Re-march block i and compare it with the published mesh (the store is only read while
 * the pool runs): equal, near (held back: the same triangles, every vertex within hold_tol,
 * paired through the lattice elements first, then by mesh_near's search), or changed. */
static void march_one(void *arg, size_t i, int worker)
{
    mesher *m = arg;
    struct job *j = &m->jobs[i];
    int b[3];
    block_id_unpack(m->order[i], b);
    int lo[3] = {b[0] * GRID_B, b[1] * GRID_B, b[2] * GRID_B};
    int hi[3] = {lo[0] + GRID_B, lo[1] + GRID_B, lo[2] + GRID_B};
    memset(&j->st, 0, sizeof j->st);
    j->rank = NULL;
    j->verdict = FRESH_CHANGED;
    march_scratch *sc = m->pool ? m->wsc[worker] : m->sc;
    memset(&j->fill, 0, sizeof j->fill);
    j->err = march_box_canonical(m->ex, m->g, lo, hi, sc, &j->m, &j->st);
    if (!j->err) { /* the kinds the placement read, when the march kept them; else from the keys */
        uint32_t nk;
        const uint8_t *vk = march_scratch_measured(sc, &nk);
        if ((j->err = surface_split_kinds(m->g, &j->m, vk && nk == j->m.nv ? vk : NULL, &j->fill)))
            mesh_free(&j->m);
    }
    if (j->err) {
        memset(&j->m, 0, sizeof j->m);
        return;
    }
    const mesh *held = mesh_store_find(m->store, m->order[i], NULL);
    const mesh *heldf = mesh_store_find(m->store, block_id_fill(m->order[i]), NULL);
    mesh empty = {0};
    /* the verdicts of both parts against the published ones, for the merge to publish by */
    j->same = mesh_equal(held ? held : &empty, &j->m);
    j->samef = j->fill.nt || heldf ? mesh_equal(heldf ? heldf : &empty, &j->fill) : 1;
    if (j->same && j->samef) {
        j->verdict = FRESH_EQUAL;
        return;
    }
    if (j->fill.nt || heldf) /* fill on either side: published exactly, never held */
        return;
    if (m->hold_tol <= 0)
        return;
    uint32_t nr;
    const uint32_t *rank = march_scratch_rank(sc, &nr);
    if (rank && nr == j->m.nv && (j->rank = malloc(nr * sizeof *j->rank)))
        memcpy(j->rank, rank, nr * sizeof *rank);
    if (m->flushing || !held || held->nv != j->m.nv || held->nt != j->m.nt)
        return;
    const uint32_t *hr = mesh_store_aux(m->store, m->order[i]);
    j->moved = 0;
    int r = hr || j->rank ? near_by_order(held, hr, &j->m, j->rank, m->hold_tol, lo, hi, &j->moved) : 0;
    if (r == 1) {
        j->verdict = FRESH_NEAR_PAIRED;
        return;
    }
    if (mesh_near(held, &j->m, m->hold_tol) == 1) {
        j->verdict = FRESH_NEAR;
        j->moved = NEIGH[63] & ~(UINT32_C(1) << 13); /* the search's pairing is not kept: any */
    }
}

static int mark(mesher *m, block_id id) { return block_set_add(&m->dirty, id) < 0 ? -1 : 0; }


/* Mark block b's neighbours in the 27-bit offset set (bit (dz+1)*9 + (dy+1)*3 + dx+1) dirty. */
static int mark_set(mesher *m, const int32_t b[3], uint32_t set)
{
    for (; set; set &= set - 1) {
        const int k = __builtin_ctz(set);
        if (mark(m, neighbour_id(b[0], b[1], b[2], k)))
            return -1;
    }
    return 0;
}

int mesher_note_flips(mesher *m, const flip_list *f)
{
    pthread_once(&neigh_once, neigh_init);
    const int32_t r = m->ex->reach;
    if (r >= GRID_B) { /* beyond the adjacent blocks: every block of the range, flip by flip */
        for (size_t i = 0; i < f->n; i++)
            for (int32_t z = grid_floor_div(f->p[i].z - r); z <= grid_floor_div(f->p[i].z + r); z++)
                for (int32_t y = grid_floor_div(f->p[i].y - r); y <= grid_floor_div(f->p[i].y + r); y++)
                    for (int32_t x = grid_floor_div(f->p[i].x - r); x <= grid_floor_div(f->p[i].x + r); x++)
                        if (mark(m, block_id_pack(x, y, z)))
                            return -1;
        return 0;
    }
    int err = 0;
    uint8_t code[GRID_B]; /* local coordinate -> axis code */
    for (int l = 0; l < GRID_B; l++)
        code[l] = (uint8_t)((l < r) | (l >= GRID_B - r) << 1);
    /* the sets of the blocks seen so far, direct-mapped by the low two bits of each block
     * coordinate (so the 3x3x3 blocks a small change spans have a slot each): a block's
     * neighbours are marked when another block takes its slot, or at the end (the dirty
     * set drops repeats) */
    struct { int32_t b[3]; uint32_t set; } slot[64];
    uint64_t used = 0;
    /* A run of flips in one x row of one block (what a raster-order update gives) reaches the
     * union of its flips' neighbour sets: with y and z fixed, the union of their x codes. */
    for (size_t i = 0; i < f->n && !err;) {
        const ipt3 p = f->p[i];
        const int32_t bx = grid_floor_div(p.x);
        unsigned xc = code[p.x & (GRID_B - 1)];
        uint64_t yz, qyz; /* y and z compared as one word */
        memcpy(&yz, &f->p[i].y, sizeof yz);
        size_t j = i + 1;
        for (; j < f->n; j++) {
            memcpy(&qyz, &f->p[j].y, sizeof qyz);
            if (qyz != yz || grid_floor_div(f->p[j].x) != bx)
                break;
            xc |= code[f->p[j].x & (GRID_B - 1)];
        }
        i = j;
        const int32_t by = grid_floor_div(p.y), bz = grid_floor_div(p.z);
        const uint32_t set = NEIGH[xc | code[p.y & (GRID_B - 1)] << 2 | code[p.z & (GRID_B - 1)] << 4];
        const unsigned k = (unsigned)(bx & 3) | (unsigned)(by & 3) << 2 | (unsigned)(bz & 3) << 4;
        if (!(used >> k & 1) || slot[k].b[0] != bx || slot[k].b[1] != by || slot[k].b[2] != bz) {
            if (used >> k & 1) /* another block leaves the slot: its neighbours are marked */
                err = mark_set(m, slot[k].b, slot[k].set);
            used |= UINT64_C(1) << k;
            slot[k].b[0] = bx, slot[k].b[1] = by, slot[k].b[2] = bz;
            slot[k].set = 0;
        }
        slot[k].set |= set;
    }
    for (; used && !err; used &= used - 1) {
        const int k = __builtin_ctzll(used);
        err = mark_set(m, slot[k].b, slot[k].set);
    }
    return err ? -1 : 0;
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

size_t mesher_dirty_count(const mesher *m) { return m->dirty.n; }

/* Held blocks next to a dirty one are re-marched with it, transitively: when the neighbour
 * publishes its exact mesh, a held block that still holds the older copy of a vertex they
 * share must be published too, and unhold_seams can judge it only once it is re-marched. */
static int dirty_held_neighbours(mesher *m)
{
    if (m->hold_tol <= 0 || !m->held.n)
        return 0;
    for (int again = 1; again;) {
        again = 0;
        block_id id;
        for (size_t pos = 0; block_set_next(&m->held, &pos, &id);) {
            if (block_set_has(&m->dirty, id))
                continue;
            int b[3];
            block_id_unpack(id, b);
            for (int k = 0; k < 27; k++)
                if (k != 13 && block_set_has(&m->dirty, neighbour_id(b[0], b[1], b[2], k))) {
                    if (block_set_add(&m->dirty, id) < 0)
                        return -1;
                    again = 1;
                    break;
                }
        }
    }
    return 0;
}

/* Index of id in the sorted ids order[0, n), or n. */
static size_t order_find(const block_id *order, size_t n, block_id id)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        const size_t mid = lo + (hi - lo) / 2;
        if (order[mid] < id)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < n && order[lo] == id ? lo : n;
}

/* Holding without seams. A vertex two blocks share has one key in both published meshes as
 * long as neither publishes a move of it that the other holds back. So a block to be held
 * whose moved vertices it may share with a neighbour is published after all when that
 * neighbour publishes a changed mesh in this march; publishing it may in turn release its
 * own held neighbours, until nothing changes. Neighbours held too keep their published
 * meshes, which agreed before; a neighbour whose fresh mesh equals its published one, or
 * that was not re-marched, shares no moved vertex (a vertex moves only through its element's
 * values, which dirty every block whose cells hold it; an equal neighbour's copy agreed with
 * ours before, so it did not move). */
static void unhold_seams(mesher *m, size_t n)
{
    for (int again = 1; again;) {
        again = 0;
        for (size_t i = 0; i < n; i++) {
            struct job *j = &m->jobs[i];
            if (j->err || (j->verdict != FRESH_NEAR && j->verdict != FRESH_NEAR_PAIRED))
                continue;
            int b[3];
            block_id_unpack(m->order[i], b);
            for (uint32_t set = j->moved; set; set &= set - 1) {
                const int k = __builtin_ctz(set);
                const size_t at = order_find(m->order, n, neighbour_id(b[0], b[1], b[2], k));
                if (at == n || m->jobs[at].err || m->jobs[at].verdict != FRESH_CHANGED)
                    continue;
                j->verdict = FRESH_CHANGED;
                m->st.blocks_unheld++;
                again = 1;
                break;
            }
        }
    }
}

/* Publish fresh (taken) as id's new mesh at rev: into the store, and into the delta sharing
 * the store's arrays; the replaced mesh becomes the update's base. 0, or -1 (fresh and rank
 * freed; the delta as before). */
static int publish(mesher *m, mesh_delta *out, block_id id, uint64_t rev, mesh *fresh, uint32_t *rank)
{
    mesh copy; /* the delta's: the store's arrays, shared (neither changes them) */
    if (mesh_share(&copy, fresh)) {
        mesh_free(fresh);
        free(rank);
        return -1;
    }
    if (mesh_delta_push(out, id, rev, &copy)) {
        mesh_free(&copy);
        mesh_free(fresh);
        free(rank);
        return -1;
    }
    block_update *u = &out->u[out->n - 1];
    /* the replaced mesh goes to the update as its base (diff records), not to free() */
    if (mesh_store_swap(m->store, id, rev, fresh, rank, &u->base, &u->base_revision) <= 0) {
        mesh_free(fresh); /* rev is new: 0 cannot be */
        free(rank);
        out->n--; /* the store did not take it: neither does the delta */
        mesh_free(&out->u[out->n].m);
        return -1;
    }
    return 0;
}

static int update_cmp(const void *a, const void *b)
{
    const block_id x = ((const block_update *)a)->id, y = ((const block_update *)b)->id;
    return x < y ? -1 : x > y;
}

int mesher_march(mesher *m, mesh_delta *out)
{
    pthread_once(&neigh_once, neigh_init);
    double t0 = fcc_now_s();
    mesh_delta_clear(out);
    out->epoch = m->epoch;
    out->seq = m->seq;
    memset(&m->st.cells, 0, sizeof m->st.cells);
    if (dirty_held_neighbours(m))
        return -1; /* nothing marched yet: every block stays dirty */
    size_t n = m->dirty.n;
    if (n > m->order_cap) {
        block_id *o = realloc(m->order, n * sizeof *o);
        if (!o)
            return -1;
        m->order = o;
        m->order_cap = n;
    }
    n = block_set_take_sorted(&m->dirty, m->order, n);
    uint64_t rev = m->seq + 1;
    int err = 0, fills = 0;
    size_t done = 0; /* blocks [0, done) are re-marched, in the store and in the delta */
    if (n > m->jobs_cap) {
        struct job *j = realloc(m->jobs, n * sizeof *j);
        if (!j) {
            for (size_t i = 0; i < n; i++)
                block_set_add(&m->dirty, m->order[i]);
            return -1;
        }
        m->jobs = j;
        m->jobs_cap = n;
    }
    /* every block marched on its own (in parallel with a pool), then merged in id order: the
     * result never depends on the thread count */
    task_pool_run(m->pool, n, march_one, m);
    if (m->hold_tol > 0)
        unhold_seams(m, n);
    for (size_t i = 0; i < n; i++) {
        struct job *j = &m->jobs[i];
        if (err || j->err) {
            err = -1;
            mesh_free(&j->m);
            mesh_free(&j->fill);
            free(j->rank);
            j->rank = NULL;
            continue;
        }
        m->st.cells.cells += j->st.cells;
        m->st.cells.unmapped += j->st.unmapped;
        m->st.cells.nonmanifold += j->st.nonmanifold;
        mesh fresh = j->m; /* moved: the job keeps nothing */
        memset(&j->m, 0, sizeof j->m);
        uint32_t *rank = j->rank;
        j->rank = NULL;
        const mesh *held = mesh_store_find(m->store, m->order[i], NULL);
        if (j->verdict == FRESH_EQUAL) {
            mesh_free(&fresh);
            mesh_free(&j->fill);
            free(rank);
            block_set_remove(&m->held, m->order[i]);
            done = i + 1;
            continue;
        }
        /* a small move of the same triangles is held back (until it grows, or the flush) */
        if ((j->verdict == FRESH_NEAR || j->verdict == FRESH_NEAR_PAIRED) &&
            block_set_add(&m->held, m->order[i]) >= 0) {
            mesh_free(&fresh);
            mesh_free(&j->fill);
            free(rank);
            m->st.blocks_held++;
            m->st.blocks_held_paired += j->verdict == FRESH_NEAR_PAIRED;
            done = i + 1;
            continue;
        }
        block_set_remove(&m->held, m->order[i]);
        if (!held || held->nv != fresh.nv || held->nt != fresh.nt)
            m->st.blocks_resized++;
        mesh fill = j->fill;
        memset(&j->fill, 0, sizeof j->fill);
        /* the job's verdicts (the store is read before any publish moves its entries) */
        const int same = j->same, samef = j->samef;
        int e = 0;
        if (!same)
            e = publish(m, out, m->order[i], rev, &fresh, rank);
        else {
            mesh_free(&fresh);
            free(rank);
        }
        if (!samef) {
            e |= publish(m, out, block_id_fill(m->order[i]), rev, &fill, NULL);
            fills = 1;
        } else
            mesh_free(&fill);
        if (e) {
            err = -1;
            continue;
        }
        done = i + 1;
    }
    if (fills) /* fill ids sort apart from their blocks' */
        qsort(out->u, out->n, sizeof *out->u, update_cmp);
    m->st.marches++;
    m->st.blocks_marched += done;
    /* blocks not finished stay dirty for the next call (re-adding ids already held cannot
     * allocate, and the set had room for all of them a moment ago) */
    for (size_t i = done; i < n; i++)
        block_set_add(&m->dirty, m->order[i]);
    m->st.blocks_changed += out->n;
    if (out->n)
        out->seq = ++m->seq;
    m->st.last_ms = 1e3 * (fcc_now_s() - t0);
    return err;
}

void mesher_set_hold(mesher *m, int32_t tol) { m->hold_tol = tol > 0 ? tol : 0; }
size_t mesher_held_count(const mesher *m) { return m->held.n; }

int mesher_flush(mesher *m, mesh_delta *out)
{
    /* every held block is re-marched and published exactly, with whatever else is dirty */
    size_t n = m->held.n;
    block_id *ids = n ? malloc(n * sizeof *ids) : NULL;
    if (n && !ids)
        return -1;
    n = block_set_take_sorted(&m->held, ids, n);
    for (size_t i = 0; i < n; i++)
        if (block_set_add(&m->dirty, ids[i]) < 0) {
            for (size_t j = i; j < n; j++) /* back into the held set (it had room for them) */
                block_set_add(&m->held, ids[j]);
            free(ids);
            return -1;
        }
    free(ids);
    m->flushing = 1;
    int r = mesher_march(m, out);
    m->flushing = 0;
    return r;
}

const mesh_store *mesher_store(const mesher *m) { return m->store; }
const mesher_stats *mesher_get_stats(const mesher *m) { return &m->st; }
uint64_t mesher_epoch(const mesher *m) { return m->epoch; }
uint64_t mesher_seq(const mesher *m) { return m->seq; }
