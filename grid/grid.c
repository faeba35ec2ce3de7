#include "grid/grid.h"
#include "grid/closure_hull.h"
#include "base/block_hash.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct grid {
    lattice_kind kind;
    lattice_xf xf;
    int8_t lo, hi;
    uint8_t min_weight;
    int has_volume;
    int vlo[3], vhi[3];   /* working volume, block coordinates, inclusive */
    grid_hull hull;       /* closure and closure hull (grid/closure_hull.h) */
    grid_block **blocks;  /* dense, creation order */
    size_t n, cap;
    uint32_t *slots;      /* open addressing: index+1 into blocks, 0 empty */
    size_t nslots;        /* power of two */
};

#define ID_BITS GRID_ID_BITS
#define ID_MASK ((UINT64_C(1) << ID_BITS) - 1)

static int sext21(uint64_t v)
{
    v &= ID_MASK;
    return (v & (UINT64_C(1) << (ID_BITS - 1))) ? (int)((int64_t)v - (int64_t)(UINT64_C(1) << ID_BITS)) : (int)v;
}

void block_id_unpack(block_id id, int b[3])
{
    id = block_id_base(id);
    b[0] = sext21(id);
    b[1] = sext21(id >> ID_BITS);
    b[2] = sext21(id >> (2 * ID_BITS));
}

grid_t *grid_new(lattice_kind kind, const lattice_xf *xf)
{
    grid_t *g = calloc(1, sizeof *g);
    if (!g)
        return NULL;
    g->kind = kind;
    if (xf)
        g->xf = *xf;
    else
        xf_identity(&g->xf);
    g->lo = -4 * GRID_LOGODDS_ONE;
    g->hi = 4 * GRID_LOGODDS_ONE;
    g->min_weight = 1;
    hull_init(&g->hull, kind == LATTICE_FCC ? GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME : GRID_CLOSURE_VOLUME);
    return g;
}

void grid_clear(grid_t *g)
{
    for (size_t i = 0; i < g->n; i++)
        free(g->blocks[i]);
    free(g->blocks);
    free(g->slots);
    g->blocks = NULL;
    g->slots = NULL;
    g->n = g->cap = g->nslots = 0;
    g->has_volume = 0;
    hull_init(&g->hull, g->hull.closure);
}

void grid_free(grid_t *g)
{
    if (!g)
        return;
    grid_clear(g);
    free(g);
}

grid_t *grid_clone(const grid_t *g)
{
    grid_t *c = grid_new(g->kind, &g->xf);
    if (!c)
        return NULL;
    c->lo = g->lo;
    c->hi = g->hi;
    c->min_weight = g->min_weight;
    c->has_volume = g->has_volume;
    memcpy(c->vlo, g->vlo, sizeof c->vlo);
    memcpy(c->vhi, g->vhi, sizeof c->vhi);
    c->hull = g->hull;
    for (size_t i = 0; i < g->n; i++) {
        const grid_block *s = g->blocks[i];
        grid_block *d = grid_get_block(c, s->b[0], s->b[1], s->b[2]);
        if (!d) {
            grid_free(c);
            return NULL;
        }
        memcpy(d->v, s->v, sizeof d->v);
        memcpy(d->w, s->w, sizeof d->w);
        memcpy(d->occ, s->occ, sizeof d->occ);
        d->n_occupied = s->n_occupied;
        d->in_volume = s->in_volume;
        d->settled = s->settled;
        d->occluded = s->occluded;
        d->hidden = s->hidden;
        memcpy(d->ext, s->ext, sizeof d->ext);
        d->ext_stale = s->ext_stale;
    }
    return c;
}

lattice_kind grid_lattice(const grid_t *g) { return g->kind; }
const lattice_xf *grid_xf(const grid_t *g) { return &g->xf; }
void grid_set_xf(grid_t *g, const lattice_xf *xf) { g->xf = *xf; }
void grid_set_clamp(grid_t *g, int8_t lo, int8_t hi)
{
    g->lo = lo;
    g->hi = hi;
}
void grid_get_clamp(const grid_t *g, int8_t *lo, int8_t *hi)
{
    *lo = g->lo;
    *hi = g->hi;
}

static grid_block *find(const grid_t *g, block_id id)
{
    if (!g->nslots)
        return NULL;
    size_t mask = g->nslots - 1, i = block_hash(id) & mask;
    for (;;) {
        uint32_t s = g->slots[i];
        if (!s)
            return NULL;
        if (g->blocks[s - 1]->id == id)
            return g->blocks[s - 1];
        i = (i + 1) & mask;
    }
}

static int rehash(grid_t *g, size_t nslots)
{
    uint32_t *slots = calloc(nslots, sizeof *slots);
    if (!slots)
        return -1;
    for (size_t k = 0; k < g->n; k++) {
        size_t i = block_hash(g->blocks[k]->id) & (nslots - 1);
        while (slots[i])
            i = (i + 1) & (nslots - 1);
        slots[i] = (uint32_t)(k + 1);
    }
    free(g->slots);
    g->slots = slots;
    g->nslots = nslots;
    return 0;
}

const grid_block *grid_find_block(const grid_t *g, int bx, int by, int bz)
{
    return find(g, block_id_pack(bx, by, bz));
}

grid_block *grid_get_block(grid_t *g, int bx, int by, int bz)
{
    block_id id = block_id_pack(bx, by, bz);
    grid_block *b = find(g, id);
    if (b)
        return b;
    if (2 * (g->n + 1) > g->nslots && rehash(g, g->nslots ? 2 * g->nslots : 64))
        return NULL;
    if (g->n == g->cap) {
        size_t cap = g->cap ? 2 * g->cap : 32;
        grid_block **nb = realloc(g->blocks, cap * sizeof *nb);
        if (!nb)
            return NULL;
        g->blocks = nb;
        g->cap = cap;
    }
    b = calloc(1, sizeof *b);
    if (!b)
        return NULL;
    b->b[0] = bx;
    b->b[1] = by;
    b->b[2] = bz;
    b->id = id;
    g->blocks[g->n++] = b;
    size_t i = block_hash(id) & (g->nslots - 1);
    while (g->slots[i])
        i = (i + 1) & (g->nslots - 1);
    g->slots[i] = (uint32_t)g->n;
    return b;
}

size_t grid_block_count(const grid_t *g) { return g->n; }
const grid_block *grid_block_at(const grid_t *g, size_t i) { return i < g->n ? g->blocks[i] : NULL; }
grid_block *grid_block_at_mut(grid_t *g, size_t i) { return i < g->n ? g->blocks[i] : NULL; }

grid_hull *grid_hull_mut(grid_t *g) { return &g->hull; }
const grid_hull *grid_hull_get(const grid_t *g) { return &g->hull; }

void grid_block_recount(grid_t *g, grid_block *b)
{
    hull_block_recount(g, b);
    if (!g->has_volume)
        return;
    int32_t old[GRID_HULL_K];
    memcpy(old, b->ext, sizeof old);
    hull_block_extent(b, g->min_weight, g->kind);
    if (memcmp(old, b->ext, sizeof old)) {
        hull_begin(g);
        hull_block_changed(g, b, old);
        (void)hull_end(g, NULL); /* no flips: nothing to allocate */
    }
}

int grid_check_bits(const grid_t *g)
{
    for (size_t i = 0; i < g->n; i++) {
        grid_block c = *g->blocks[i];
        hull_block_recount(g, &c);
        if (c.n_occupied != g->blocks[i]->n_occupied || memcmp(c.occ, g->blocks[i]->occ, sizeof c.occ) ||
            (c.hidden && !g->blocks[i]->hidden))
            return 0;
    }
    return !g->has_volume || hull_check(g);
}

void grid_set_min_weight(grid_t *g, uint8_t w)
{
    if (w < 1)
        w = 1;
    if (w == g->min_weight)
        return;
    g->min_weight = w;
    for (size_t i = 0; i < g->n; i++) /* under the old H; observed-occupied points are set either way */
        hull_block_recount(g, g->blocks[i]);
    if (g->has_volume) { /* then H from the bits' rows, and the blocks it moved over */
        hull_begin(g);
        hull_rebuild(g);
        (void)hull_end(g, NULL);
    }
}
uint8_t grid_min_weight(const grid_t *g) { return g->min_weight; }

int grid_set_closure(grid_t *g, unsigned closure, flip_list *flips)
{
    if (!(closure & (GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME)) || (closure & ~(GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME)) ||
        ((closure & GRID_CLOSURE_HULL) && g->kind != LATTICE_FCC))
        return -1;
    closure |= GRID_CLOSURE_VOLUME; /* hidden points exist only in the volume */
    if (closure == g->hull.closure)
        return 0;
    g->hull.closure = closure;
    return hull_recount_all(g, flips) ? -2 : 0;
}
unsigned grid_closure(const grid_t *g) { return g->hull.closure; }

int grid_volume(const grid_t *g, int blo[3], int bhi[3])
{
    if (!g->has_volume)
        return 0;
    memcpy(blo, g->vlo, sizeof g->vlo);
    memcpy(bhi, g->vhi, sizeof g->vhi);
    return 1;
}

void grid_volume_from_world(const grid_t *g, const double lo[3], const double hi[3], int blo[3], int bhi[3])
{
    double mn[3], mx[3];
    for (int c = 0; c < 8; c++) {
        double w[3] = {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]}, p[3];
        xf_to_lattice(&g->xf, w, p);
        for (int a = 0; a < 3; a++) {
            if (!c || p[a] < mn[a])
                mn[a] = p[a];
            if (!c || p[a] > mx[a])
                mx[a] = p[a];
        }
    }
    for (int a = 0; a < 3; a++) {
        double l = mn[a], h = mx[a], lim = GRID_COORD_LIMIT - 2 * GRID_B;
        l = l < -lim ? -lim : l > lim ? lim : l;
        h = h < -lim ? -lim : h > lim ? lim : h;
        blo[a] = grid_floor_div((int)floor(l));
        bhi[a] = grid_floor_div((int)ceil(h));
    }
}

int grid_set_volume(grid_t *g, const int blo[3], const int bhi[3], flip_list *flips)
{
    if (g->has_volume)
        return -1;
    uint64_t nb = 1;
    for (int a = 0; a < 3; a++) {
        if (bhi[a] < blo[a] || blo[a] * (int64_t)GRID_B <= -GRID_COORD_LIMIT + GRID_B ||
            (bhi[a] + 1) * (int64_t)GRID_B >= GRID_COORD_LIMIT - GRID_B)
            return -1;
        nb *= (uint64_t)(bhi[a] - blo[a] + 1);
    }
    if (nb > (UINT64_C(1) << 24))
        return -1;
    g->has_volume = 1;
    memcpy(g->vlo, blo, sizeof g->vlo);
    memcpy(g->vhi, bhi, sizeof g->vhi);
    for (int bz = blo[2]; bz <= bhi[2]; bz++)
        for (int by = blo[1]; by <= bhi[1]; by++)
            for (int bx = blo[0]; bx <= bhi[0]; bx++) {
                grid_block *b = grid_get_block(g, bx, by, bz);
                if (!b)
                    return -2;
                if (g->kind == LATTICE_FCC) /* non-lattice positions: observed background */
                    for (int i = 0; i < GRID_B_VOL; i++) {
                        int x = i & (GRID_B - 1), y = (i >> GRID_B_LOG2) & (GRID_B - 1), z = i >> (2 * GRID_B_LOG2);
                        if (((x + y + z + (bx + by + bz) * GRID_B) & 1) && !b->w[i]) {
                            b->w[i] = GRID_W_MAX;
                            b->v[i] = -GRID_V_MAX;
                        }
                    }
                uint32_t was = b->n_occupied;
                b->in_volume = 1;
                hull_block_recount(g, b); /* H is still empty: no hidden point counts yet */
                if (b->n_occupied != was && flips)
                    for (int c = 0; c < 8; c++)
                        if (flip_list_push(flips, bx * GRID_B + (c & 1 ? GRID_B - 1 : 0),
                                           by * GRID_B + (c & 2 ? GRID_B - 1 : 0),
                                           bz * GRID_B + (c & 4 ? GRID_B - 1 : 0)))
                            return -2;
            }
    /* the closure hull of what the blocks hold (a loaded grid), and the hidden points in it */
    hull_begin(g);
    hull_rebuild(g);
    return hull_end(g, flips) ? -2 : 0;
}

static inline int local_index(int x, int y, int z)
{
    return (((z & (GRID_B - 1)) * GRID_B) + (y & (GRID_B - 1))) * GRID_B + (x & (GRID_B - 1));
}

int8_t grid_get(const grid_t *g, int x, int y, int z)
{
    const grid_block *b = find(g, block_id_pack(grid_floor_div(x), grid_floor_div(y), grid_floor_div(z)));
    return b ? b->v[local_index(x, y, z)] : 0;
}

uint8_t grid_get_weight(const grid_t *g, int x, int y, int z)
{
    const grid_block *b = find(g, block_id_pack(grid_floor_div(x), grid_floor_div(y), grid_floor_div(z)));
    return b ? b->w[local_index(x, y, z)] : 0;
}

int grid_occupied(const grid_t *g, int x, int y, int z)
{
    if (!lattice_is_point(g->kind, x, y, z))
        return 0;
    const grid_block *b = find(g, block_id_pack(grid_floor_div(x), grid_floor_div(y), grid_floor_div(z)));
    return b ? grid_block_occ(b, local_index(x, y, z), g->min_weight) : 0;
}

static int in_range(int x, int y, int z)
{
    return x > -GRID_COORD_LIMIT && x < GRID_COORD_LIMIT && y > -GRID_COORD_LIMIT && y < GRID_COORD_LIMIT &&
           z > -GRID_COORD_LIMIT && z < GRID_COORD_LIMIT;
}

static int write_value(grid_t *g, int x, int y, int z, int v, flip_list *flips)
{
    if (!in_range(x, y, z) || !lattice_is_point(g->kind, x, y, z))
        return -1;
    if (v < g->lo)
        v = g->lo;
    if (v > g->hi)
        v = g->hi;
    grid_block *b = grid_get_block(g, grid_floor_div(x), grid_floor_div(y), grid_floor_div(z));
    if (!b)
        return -2;
    int i = local_index(x, y, z);
    int was = grid_block_occ(b, i, g->min_weight), now = v > 0;
    const int was_obs = b->w[i] >= g->min_weight && b->v[i] > 0; /* observed occupied: spans H */
    b->v[i] = (int8_t)v;
    b->w[i] = GRID_W_MAX;
    b->settled = 0;
    if (was != now) {
        b->n_occupied += now ? 1u : (uint32_t)-1;
        grid_block_flip_bit(b, i);
        if (flips && flip_list_push(flips, x, y, z))
            return -2;
    }
    if (g->has_volume && was_obs != now) {
        hull_begin(g);
        if (now) {
            hull_point_added(g, b, x, y, z);
        } else {
            int32_t old[GRID_HULL_K];
            memcpy(old, b->ext, sizeof old);
            hull_block_extent(b, g->min_weight, g->kind);
            hull_block_changed(g, b, old);
        }
        if (hull_end(g, flips))
            return -2;
    }
    return was != now;
}

int grid_set(grid_t *g, int x, int y, int z, int8_t v, flip_list *flips)
{
    return write_value(g, x, y, z, v, flips);
}

int grid_add(grid_t *g, int x, int y, int z, int delta, flip_list *flips)
{
    if (!in_range(x, y, z))
        return -1;
    return write_value(g, x, y, z, grid_get(g, x, y, z) + delta, flips);
}

void grid_gather(const grid_t *g, const int lo[3], const int dim[3], uint8_t *occ)
{
    int hi[3] = {lo[0] + dim[0], lo[1] + dim[1], lo[2] + dim[2]};
    int b0[3], b1[3];
    for (int a = 0; a < 3; a++) {
        b0[a] = grid_floor_div(lo[a]);
        b1[a] = grid_floor_div(hi[a] - 1);
    }
    size_t sx = 1, sy = (size_t)dim[0], sz = (size_t)dim[0] * (size_t)dim[1];
    for (int bz = b0[2]; bz <= b1[2]; bz++)
        for (int by = b0[1]; by <= b1[1]; by++)
            for (int bx = b0[0]; bx <= b1[0]; bx++) {
                const grid_block *b = grid_find_block(g, bx, by, bz);
                int o[3] = {bx * GRID_B, by * GRID_B, bz * GRID_B};
                hull_cut cut;
                const int cls = b && b->in_volume ? hull_classify(g->hull.closure, g->hull.h, b->b, &cut) : HULL_OUT;
                int c0[3], c1[3];
                int cb[3] = {bx, by, bz};
                for (int a = 0; a < 3; a++) {
                    c0[a] = o[a] > lo[a] ? o[a] : lo[a];
                    int e = (cb[a] + 1) * GRID_B;
                    c1[a] = e < hi[a] ? e : hi[a];
                }
                for (int z = c0[2]; z < c1[2]; z++)
                    for (int y = c0[1]; y < c1[1]; y++) {
                        uint8_t *dst = occ + (size_t)(z - lo[2]) * sz + (size_t)(y - lo[1]) * sy +
                                       (size_t)(c0[0] - lo[0]) * sx;
                        int n = c1[0] - c0[0];
                        if (!b || !b->n_occupied) {
                            memset(dst, 0, (size_t)n);
                            continue;
                        }
                        const int i0 = local_index(c0[0], y, z);
                        const int8_t *src = &b->v[i0];
                        const uint8_t *wt = &b->w[i0], mw = g->min_weight, unk = cls != HULL_OUT;
                        for (int i = 0; i < n; i++)
                            dst[i] = (uint8_t)(grid_occ_rule(src[i], wt[i], mw, unk) &&
                                               (wt[i] >= mw || cls != HULL_CUT ||
                                                hull_cut_contains(&cut, c0[0] + i, y, z)));
                    }
            }
}

static inline __attribute__((always_inline)) void gather_rows(const grid_t *g, const int lo[3], const int dim[3],
                                                              const grid_block *const *blk, uint64_t *rows)
{
    const int hi[3] = {lo[0] + dim[0], lo[1] + dim[1], lo[2] + dim[2]};
    const int bx0 = grid_floor_div(lo[0]), bx1 = grid_floor_div(hi[0] - 1);
    const int by0 = grid_floor_div(lo[1]), bz0 = grid_floor_div(lo[2]);
    const int nbx = bx1 - bx0 + 1, nby = grid_floor_div(hi[1] - 1) - by0 + 1;
    uint64_t keep = ~UINT64_C(0);
    if (dim[0] < 64)
        keep = (UINT64_C(1) << dim[0]) - 1;
    /* every row is written once: by the first block of its block row that holds points (the
     * others OR into it), or zeroed when none does; no clearing pass first */
    for (int bz = grid_floor_div(lo[2]); bz <= grid_floor_div(hi[2] - 1); bz++)
        for (int by = grid_floor_div(lo[1]); by <= grid_floor_div(hi[1] - 1); by++) {
            const int z0 = bz * GRID_B > lo[2] ? bz * GRID_B : lo[2], z1 = (bz + 1) * GRID_B < hi[2] ? (bz + 1) * GRID_B : hi[2];
            const int y0 = by * GRID_B > lo[1] ? by * GRID_B : lo[1], y1 = (by + 1) * GRID_B < hi[1] ? (by + 1) * GRID_B : hi[1];
            const int ny = y1 - y0, ly0 = y0 & (GRID_B - 1);
            int first = 1;
            for (int bx = bx0; bx <= bx1; bx++) {
                const grid_block *b = blk ? blk[((bz - bz0) * nby + by - by0) * nbx + bx - bx0] : grid_find_block(g, bx, by, bz);
                if (!b || !b->n_occupied)
                    continue;
                /* the block's x range [bx*B, bx*B+B) against [lo[0], hi[0]): shift into place */
                const int sh = bx * GRID_B - lo[0]; /* -GRID_B < sh < 64 */
                /* one shift direction per block, rows of the block in order */
                for (int z = z0; z < z1; z++) {
                    const uint16_t *src = b->occ + (z & (GRID_B - 1)) * GRID_B + ly0;
                    uint64_t *dst = rows + (size_t)(z - lo[2]) * (size_t)dim[1] + (y0 - lo[1]);
                    if (first) {
                        if (sh >= 0)
                            for (int y = 0; y < ny; y++)
                                dst[y] = ((uint64_t)src[y] << sh) & keep;
                        else
                            for (int y = 0; y < ny; y++)
                                dst[y] = ((uint64_t)src[y] >> -sh) & keep;
                    } else if (sh >= 0) {
                        for (int y = 0; y < ny; y++)
                            dst[y] |= ((uint64_t)src[y] << sh) & keep;
                    } else {
                        for (int y = 0; y < ny; y++)
                            dst[y] |= ((uint64_t)src[y] >> -sh) & keep;
                    }
                }
                first = 0;
            }
            if (first)
                for (int z = z0; z < z1; z++)
                    memset(rows + (size_t)(z - lo[2]) * (size_t)dim[1] + (y0 - lo[1]), 0, (size_t)ny * sizeof *rows);
        }
}

void grid_gather_rows(const grid_t *g, const int lo[3], const int dim[3], uint64_t *rows)
{
    gather_rows(g, lo, dim, NULL, rows);
}

void grid_gather_rows_found(const grid_t *g, const int lo[3], const int dim[3], const grid_block *const *blk,
                            uint64_t *rows)
{
    gather_rows(g, lo, dim, blk, rows);
}

int grid_occupied_bounds(const grid_t *g, int lo[3], int hi[3])
{
    int any = 0;
    for (size_t i = 0; i < g->n; i++) {
        const grid_block *b = g->blocks[i];
        if (!b->n_occupied)
            continue;
        for (int a = 0; a < 3; a++) {
            int l = b->b[a] * GRID_B, h = l + GRID_B;
            if (!any || l < lo[a])
                lo[a] = l;
            if (!any || h > hi[a])
                hi[a] = h;
        }
        any = 1;
    }
    return any;
}

uint64_t grid_count_occupied(const grid_t *g)
{
    uint64_t n = 0;
    for (size_t i = 0; i < g->n; i++)
        n += g->blocks[i]->n_occupied;
    return n;
}

size_t grid_bytes(const grid_t *g)
{
    return sizeof *g + g->n * sizeof(grid_block) + g->cap * sizeof(grid_block *) + g->nslots * sizeof(uint32_t);
}

int flip_list_push(flip_list *f, int x, int y, int z)
{
    if (f->n == f->cap) {
        size_t cap = f->cap ? 2 * f->cap : 256;
        ipt3 *p = realloc(f->p, cap * sizeof *p);
        if (!p)
            return -1;
        f->p = p;
        f->cap = cap;
    }
    f->p[f->n++] = (ipt3){x, y, z};
    return 0;
}

void flip_list_clear(flip_list *f) { f->n = 0; }
void flip_list_free(flip_list *f)
{
    free(f->p);
    f->p = NULL;
    f->n = f->cap = 0;
}
