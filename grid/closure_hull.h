/* The closure hull H (docs/depth-fusion.md, "Closure: hidden space inside the hull of what
 * was measured"): the k-DOP of the observed-occupied lattice points (w >= min_weight, v > 0)
 * for the GRID_HULL_K integer directions hull_dir, h_k = max of d_k . p over those points,
 * H = { p : d_k . p <= h_k for every k }, empty while no point is observed occupied. Under
 * GRID_CLOSURE_HULL a hidden unknown point counts as occupied only inside H (and the working
 * volume).
 *
 * H is a pure function of the values and weights: each block caches the maxima of its own
 * observed-occupied points (grid_block.ext), the grid the maxima over its blocks. A block's
 * maximum that no longer holds a maximum of the grid may be an upper bound (ext_stale); h_k
 * is always attained by an exact one, and bounds above a candidate are made exact whenever
 * h_k is recomputed. Both are
 * kept only while the grid has a working volume (grid_set_volume computes them from scratch);
 * without one no hidden point counts and nothing is kept. For grid.c and the integrator.
 */
#ifndef FCCMESH_GRID_CLOSURE_HULL_H
#define FCCMESH_GRID_CLOSURE_HULL_H
#include <string.h>
#include "grid/grid.h"

#define HULL_NONE INT32_MIN /* a maximum over no point */

enum { HULL_OUT = 0, HULL_IN = 1, HULL_CUT = 2 }; /* a block against H */

/* The directions d_k: the first GRID_HULL_K of the cube's 6 faces, 12 edges and 8 corners,
 * then the 24 (2,1,0)-type and 24 (2,1,1)-type directions. */
extern const int8_t (*const hull_dir)[3];

typedef struct grid_hull {
    unsigned closure;           /* GRID_CLOSURE_* */
    int32_t h[GRID_HULL_K];     /* maxima over the blocks' ext (HULL_NONE: H is empty) */
    int32_t prev[GRID_HULL_K];  /* h at hull_begin */
    uint8_t redo[GRID_HULL_K];  /* a block that held h_k lost it: recompute h_k over all blocks */
} grid_hull;

/* The planes of H that cut a block (the others hold for all its points). */
typedef struct hull_cut {
    int n;
    int32_t h[GRID_HULL_K];
    int8_t d[GRID_HULL_K][3];
} hull_cut;

grid_hull *grid_hull_mut(grid_t *g);            /* grid.c */
const grid_hull *grid_hull_get(const grid_t *g);

void hull_init(grid_hull *H, unsigned closure);
/* Block b (block coordinates) against the hull with maxima h under closure: HULL_IN (hidden
 * points count: closure volume, or b wholly inside), HULL_OUT (wholly outside, or H empty) or
 * HULL_CUT (then *cut holds the planes to test per point). */
int hull_classify(unsigned closure, const int32_t h[GRID_HULL_K], const int32_t b[3], hull_cut *cut);
static inline int hull_cut_contains(const hull_cut *c, int x, int y, int z)
{
    for (int j = 0; j < c->n; j++)
        if ((int64_t)c->d[j][0] * x + (int64_t)c->d[j][1] * y + (int64_t)c->d[j][2] * z > c->h[j])
            return 0;
    return 1;
}
/* Point p of block b became observed occupied: raise b's maxima (a raised one is exact). */
static inline void hull_ext_add(grid_block *b, int x, int y, int z)
{
    for (int k = 0; k < GRID_HULL_K; k++) {
        const int32_t s = (int32_t)(hull_dir[k][0] * (int64_t)x + hull_dir[k][1] * (int64_t)y + hull_dir[k][2] * (int64_t)z);
        if (s > b->ext[k]) {
            b->ext[k] = s;
            b->ext_stale &= ~(UINT64_C(1) << k);
        }
    }
}
/* Point p of block b stopped being observed occupied. The maxima it attained stay as upper
 * bounds (ext_stale), unless one is the grid's maximum h_k: then 1, rescan the block. */
static inline int hull_ext_removed(grid_block *b, const int32_t h[GRID_HULL_K], int x, int y, int z)
{
    uint64_t m = 0;
    for (int k = 0; k < GRID_HULL_K; k++)
        if (hull_dir[k][0] * (int64_t)x + hull_dir[k][1] * (int64_t)y + hull_dir[k][2] * (int64_t)z >= b->ext[k]) {
            if (b->ext[k] >= h[k] && !(b->ext_stale >> k & 1))
                return 1;
            m |= UINT64_C(1) << k;
        }
    b->ext_stale |= m;
    return 0;
}
/* Point p of block b became (added) or stopped being observed occupied (the integrator's
 * per-point loop): b's maxima, saved first to old (*saved), rise, or become bounds, or need a
 * rescan (*rescan: hull_block_extent) if p held a maximum of the grid. */
static inline void hull_ext_change(grid_block *b, const int32_t h[GRID_HULL_K], int32_t old[GRID_HULL_K], int *saved,
                                   int *rescan, int x, int y, int z, int added)
{
    if (!*saved)
        memcpy(old, b->ext, sizeof b->ext);
    *saved = 1;
    if (added)
        hull_ext_add(b, x, y, z);
    else if (!*rescan)
        *rescan = hull_ext_removed(b, h, x, y, z);
}
/* b->ext from b's values: the maxima of its observed-occupied points (HULL_NONE if none),
 * all exact (ext_stale 0).
 * Reads only rows whose occupancy bits are set: the bits must be current for the values
 * (an observed-occupied point is occupied whatever H is). */
void hull_block_extent(grid_block *b, uint8_t min_weight, lattice_kind kind);
/* b's occupancy bits, count and hidden flag from its values under g's rule and hull. */
void hull_block_recount(const grid_t *g, grid_block *b);
/* Every block's ext and the grid's maxima from scratch (no recount). */
void hull_rebuild(grid_t *g);
/* Changes to the hull: hull_begin; then for each block whose ext changed hull_block_changed
 * (with its ext before), or hull_point_added for one point that became observed occupied;
 * then hull_end recounts every block whose bits the change of H can flip and appends the 8
 * corners of the box of its flipped points to flips (may be NULL). 0, or -1 out of memory. */
void hull_begin(grid_t *g);
void hull_block_changed(grid_t *g, const grid_block *b, const int32_t old_ext[GRID_HULL_K]);
void hull_point_added(grid_t *g, grid_block *b, int x, int y, int z);
int hull_end(grid_t *g, flip_list *flips);
/* Recount every volume block (after the closure changed), reporting as hull_end. */
int hull_recount_all(grid_t *g, flip_list *flips);
/* Whether every block's ext and the grid's maxima match the values (grid_check_bits). */
int hull_check(const grid_t *g);

#endif
