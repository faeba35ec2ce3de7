/* The closure hull H (grid/closure_hull.h, docs/depth-fusion.md). */
#include "grid/closure_hull.h"
#include <string.h>

/* d and -d are both listed: H is bounded on both sides of every axis */
static const int8_t all_dirs[74][3] = {
    {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1},
    {1, 1, 0}, {-1, -1, 0}, {1, -1, 0}, {-1, 1, 0}, {1, 0, 1}, {-1, 0, -1},
    {1, 0, -1}, {-1, 0, 1}, {0, 1, 1}, {0, -1, -1}, {0, 1, -1}, {0, -1, 1},
    {1, 1, 1}, {-1, -1, -1}, {1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {-1, 1, -1}, {-1, 1, 1}, {1, -1, -1},
    {2, 1, 0}, {-2, -1, 0}, {2, -1, 0}, {-2, 1, 0}, {1, 2, 0}, {-1, -2, 0}, {1, -2, 0}, {-1, 2, 0},
    {2, 0, 1}, {-2, 0, -1}, {2, 0, -1}, {-2, 0, 1}, {1, 0, 2}, {-1, 0, -2}, {1, 0, -2}, {-1, 0, 2},
    {0, 2, 1}, {0, -2, -1}, {0, 2, -1}, {0, -2, 1}, {0, 1, 2}, {0, -1, -2}, {0, 1, -2}, {0, -1, 2},
    {2, 1, 1}, {-2, -1, -1}, {2, 1, -1}, {-2, -1, 1}, {2, -1, 1}, {-2, 1, -1}, {-2, 1, 1}, {2, -1, -1},
    {1, 2, 1}, {-1, -2, -1}, {1, 2, -1}, {-1, -2, 1}, {1, -2, 1}, {-1, 2, -1}, {-1, 2, 1}, {1, -2, -1},
    {1, 1, 2}, {-1, -1, -2}, {1, 1, -2}, {-1, -1, 2}, {1, -1, 2}, {-1, 1, -2}, {-1, 1, 2}, {1, -1, -2},
};
_Static_assert(GRID_HULL_K >= 6 && GRID_HULL_K <= 64 && GRID_HULL_K % 2 == 0, "GRID_HULL_K: 6..64, even");
const int8_t (*const hull_dir)[3] = all_dirs;

void hull_init(grid_hull *H, unsigned closure)
{
    memset(H, 0, sizeof *H);
    H->closure = closure;
    for (int k = 0; k < GRID_HULL_K; k++)
        H->h[k] = H->prev[k] = HULL_NONE;
}

/* The range [*mn, *mx] of d_k . p over block b's positions. */
static void block_range(int k, const int32_t b[3], int64_t *mn, int64_t *mx)
{
    int64_t l = 0, h = 0;
    for (int a = 0; a < 3; a++) {
        const int64_t lo = (int64_t)b[a] * GRID_B, hi = lo + GRID_B - 1, d = hull_dir[k][a];
        l += d > 0 ? d * lo : d * hi;
        h += d > 0 ? d * hi : d * lo;
    }
    *mn = l;
    *mx = h;
}

int hull_classify(unsigned closure, const int32_t h[GRID_HULL_K], const int32_t b[3], hull_cut *cut)
{
    if (!(closure & GRID_CLOSURE_HULL))
        return HULL_IN;
    if (h[0] == HULL_NONE) /* all maxima are over the same points: all HULL_NONE together */
        return HULL_OUT;
    int n = 0;
    for (int k = 0; k < GRID_HULL_K; k++) {
        int64_t mn, mx;
        block_range(k, b, &mn, &mx);
        if (mn > h[k])
            return HULL_OUT;
        if (mx > h[k]) {
            memcpy(cut->d[n], hull_dir[k], 3);
            cut->h[n++] = h[k];
        }
    }
    cut->n = n;
    return n ? HULL_CUT : HULL_IN;
}

void hull_block_extent(grid_block *b, uint8_t mw, lattice_kind kind)
{
    (void)kind; /* fcc: positions off the lattice are never observed occupied */
    int32_t e[GRID_HULL_K];
    for (int k = 0; k < GRID_HULL_K; k++)
        e[k] = HULL_NONE;
    /* |d . p| <= 6 * 2^21 (grid.h: coordinates below GRID_COORD_LIMIT): int32 throughout */
    const int32_t X0 = b->b[0] * GRID_B, Y0 = b->b[1] * GRID_B, Z0 = b->b[2] * GRID_B;
    /* an observed-occupied point is occupied: only rows with occupancy bits are looked at, and
     * per row only its first and last observed-occupied x can attain a maximum */
    for (int r = 0; r < GRID_B * GRID_B; r++) {
        unsigned m = b->occ[r];
        if (!m)
            continue;
        const int8_t *v = b->v + r * GRID_B;
        const uint8_t *w = b->w + r * GRID_B;
        unsigned obs = 0;
        for (int x = 0; x < GRID_B; x++)
            obs |= (unsigned)(w[x] >= mw && v[x] > 0) << x;
        obs &= m;
        if (!obs)
            continue;
        const int32_t lo = X0 + __builtin_ctz(obs), hi = X0 + 31 - __builtin_clz(obs);
        const int32_t Y = Y0 + (r & (GRID_B - 1)), Z = Z0 + (r >> GRID_B_LOG2);
        for (int k = 0; k < GRID_HULL_K; k++) {
            const int8_t *d = hull_dir[k];
            const int32_t s = d[1] * Y + d[2] * Z + d[0] * (d[0] > 0 ? hi : lo);
            e[k] = s > e[k] ? s : e[k];
        }
    }
    memcpy(b->ext, e, sizeof e);
    b->ext_stale = 0;
}

void hull_block_recount(const grid_t *g, grid_block *b)
{
    const grid_hull *H = grid_hull_get(g);
    const uint8_t mw = grid_min_weight(g);
    const int fcc = grid_lattice(g) == LATTICE_FCC;
    hull_cut cut;
    const int cls = b->in_volume ? hull_classify(H->closure, H->h, b->b, &cut) : HULL_OUT;
    const int X0 = b->b[0] * GRID_B, Y0 = b->b[1] * GRID_B, Z0 = b->b[2] * GRID_B;
    uint32_t n = 0;
    int hidden = 0;
    for (int z = 0; z < GRID_B; z++)
        for (int y = 0; y < GRID_B; y++) {
            unsigned bits = 0;
            /* on fcc only lattice points count (the others are never occupied) */
            const int x0 = fcc ? (y + z + X0 + Y0 + Z0) & 1 : 0;
            const int row = (z * GRID_B + y) * GRID_B;
            for (int x = x0; x < GRID_B; x += 1 + fcc) {
                const int v = b->v[row + x];
                const unsigned w = b->w[row + x];
                int o;
                if (w >= mw) {
                    o = v > 0;
                } else { /* unknown: hidden if a view put it behind, inside or near a surface */
                    const int hid = w ? v > -GRID_V_MAX : v > 0;
                    hidden |= hid;
                    o = hid && (cls == HULL_IN || (cls == HULL_CUT && hull_cut_contains(&cut, X0 + x, Y0 + y, Z0 + z)));
                }
                bits |= (unsigned)o << x;
            }
            b->occ[z * GRID_B + y] = (uint16_t)bits;
            n += (uint32_t)__builtin_popcount(bits);
        }
    b->n_occupied = n;
    b->hidden = (uint8_t)(hidden && b->in_volume);
}

void hull_rebuild(grid_t *g)
{
    grid_hull *H = grid_hull_mut(g);
    const uint8_t mw = grid_min_weight(g);
    for (int k = 0; k < GRID_HULL_K; k++)
        H->h[k] = HULL_NONE;
    for (size_t i = 0; i < grid_block_count(g); i++) {
        grid_block *b = grid_block_at_mut(g, i);
        hull_block_extent(b, mw, grid_lattice(g));
        for (int k = 0; k < GRID_HULL_K; k++)
            H->h[k] = b->ext[k] > H->h[k] ? b->ext[k] : H->h[k];
    }
}

void hull_begin(grid_t *g)
{
    grid_hull *H = grid_hull_mut(g);
    memcpy(H->prev, H->h, sizeof H->h);
    memset(H->redo, 0, sizeof H->redo);
}

void hull_block_changed(grid_t *g, const grid_block *b, const int32_t old_ext[GRID_HULL_K])
{
    grid_hull *H = grid_hull_mut(g);
    for (int k = 0; k < GRID_HULL_K; k++) {
        if (b->ext[k] > H->h[k])
            H->h[k] = b->ext[k];
        else if (b->ext[k] < old_ext[k] && old_ext[k] == H->h[k])
            H->redo[k] = 1; /* b held the maximum and lost it */
    }
}

void hull_point_added(grid_t *g, grid_block *b, int x, int y, int z)
{
    grid_hull *H = grid_hull_mut(g);
    hull_ext_add(b, x, y, z);
    for (int k = 0; k < GRID_HULL_K; k++)
        H->h[k] = b->ext[k] > H->h[k] ? b->ext[k] : H->h[k];
}

/* Recount b; if its bits changed, the 8 corners of the box of the changed ones to flips. */
static int recount_report(grid_t *g, grid_block *b, flip_list *flips)
{
    uint16_t was[GRID_B * GRID_B];
    memcpy(was, b->occ, sizeof was);
    hull_block_recount(g, b);
    int lo[3] = {GRID_B, GRID_B, GRID_B}, hi[3] = {-1, -1, -1};
    for (int r = 0; r < GRID_B * GRID_B; r++) {
        unsigned d = (unsigned)(was[r] ^ b->occ[r]);
        if (!d)
            continue;
        const int l[3][2] = {{__builtin_ctz(d), 31 - __builtin_clz(d)},
                             {r & (GRID_B - 1), r & (GRID_B - 1)},
                             {r >> GRID_B_LOG2, r >> GRID_B_LOG2}};
        for (int a = 0; a < 3; a++) {
            lo[a] = l[a][0] < lo[a] ? l[a][0] : lo[a];
            hi[a] = l[a][1] > hi[a] ? l[a][1] : hi[a];
        }
    }
    if (hi[0] < 0 || !flips)
        return 0;
    for (int c = 0; c < 8; c++)
        if (flip_list_push(flips, b->b[0] * GRID_B + (c & 1 ? hi[0] : lo[0]), b->b[1] * GRID_B + (c & 2 ? hi[1] : lo[1]),
                           b->b[2] * GRID_B + (c & 4 ? hi[2] : lo[2])))
            return -1;
    return 0;
}

/* Whether a plane that moved (old -> new) passes through block b: the points with d_k . p
 * between the two planes, (min, max], are the only ones whose side of plane k changed. */
static int slab_hits(const grid_block *b, const int32_t old[GRID_HULL_K], const int32_t now[GRID_HULL_K])
{
    for (int k = 0; k < GRID_HULL_K; k++) {
        if (old[k] == now[k])
            continue;
        int64_t lo = old[k] < now[k] ? old[k] : now[k], hi = old[k] < now[k] ? now[k] : old[k], mn, mx;
        block_range(k, b->b, &mn, &mx);
        if (mx > lo && mn <= hi)
            return 1;
    }
    return 0;
}

int hull_end(grid_t *g, flip_list *flips)
{
    grid_hull *H = grid_hull_mut(g);
    for (int k = 0; k < GRID_HULL_K; k++) {
        if (!H->redo[k])
            continue;
        int32_t m = HULL_NONE;
        for (size_t i = 0; i < grid_block_count(g); i++) {
            grid_block *b = grid_block_at_mut(g, i);
            if (b->ext[k] > m && (b->ext_stale >> k & 1)) /* a bound above the candidate: make it exact */
                hull_block_extent(b, grid_min_weight(g), grid_lattice(g));
            m = b->ext[k] > m ? b->ext[k] : m;
        }
        H->h[k] = m;
        H->redo[k] = 0;
    }
    if (!memcmp(H->prev, H->h, sizeof H->h) || !(H->closure & GRID_CLOSURE_HULL))
        return 0;
    /* only blocks holding hidden points can change, and of those only the ones the move of
     * H crosses: wholly inside (or outside) before and after keeps every point's answer */
    for (size_t i = 0; i < grid_block_count(g); i++) {
        grid_block *b = grid_block_at_mut(g, i);
        if (!b->in_volume || !b->hidden)
            continue;
        hull_cut c;
        const int co = hull_classify(H->closure, H->prev, b->b, &c), cn = hull_classify(H->closure, H->h, b->b, &c);
        if (co == cn && (co != HULL_CUT || !slab_hits(b, H->prev, H->h)))
            continue;
        if (recount_report(g, b, flips))
            return -1;
    }
    return 0;
}

int hull_recount_all(grid_t *g, flip_list *flips)
{
    for (size_t i = 0; i < grid_block_count(g); i++) {
        grid_block *b = grid_block_at_mut(g, i);
        if (b->in_volume && recount_report(g, b, flips))
            return -1;
    }
    return 0;
}

int hull_check(const grid_t *g)
{
    const grid_hull *H = grid_hull_get(g);
    int32_t h[GRID_HULL_K];
    for (int k = 0; k < GRID_HULL_K; k++)
        h[k] = HULL_NONE;
    for (size_t i = 0; i < grid_block_count(g); i++) {
        grid_block c = *grid_block_at(g, i);
        hull_block_extent(&c, grid_min_weight(g), grid_lattice(g));
        const grid_block *b = grid_block_at(g, i);
        for (int k = 0; k < GRID_HULL_K; k++) {
            if ((b->ext_stale >> k & 1) ? c.ext[k] > b->ext[k] || b->ext[k] > H->h[k] : c.ext[k] != b->ext[k])
                return 0;
            h[k] = c.ext[k] > h[k] ? c.ext[k] : h[k];
        }
    }
    return !memcmp(h, H->h, sizeof h);
}
