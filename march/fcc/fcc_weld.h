/* Welded fcc meshes straight from the march, with no sort of keys (Flying Edges' scheme).
 *
 * Every vertex of delaunay, tetra and rd lies on one lattice element (an fcc edge, an odd
 * point's split diagonal, a unit cube) whose centre is a point of the half-unit grid, and
 * fcc_place keeps keys unique per element (march/fcc/fcc_place.h). So a vertex is named by its
 * element's centre c (in half units): the march emits centre keys, pass 1 sets one bit per
 * used centre in x-row bit masks over the box's half-unit grid, pass 2 gives each row word a
 * prefix count (vertex ids in element order: z, then y, then x of the centre) and places each
 * vertex once, and pass 3 turns each triangle corner into base[word] + popcount of the bits
 * below it. Only touched rows are scanned and cleared, so the cost follows the surface.
 * Keys off the half-unit grid (rd-e2's quarter points) take the sorting path instead.
 */
#ifndef FCCMESH_MARCH_FCC_FCC_WELD_H
#define FCCMESH_MARCH_FCC_FCC_WELD_H
#include "march/fcc/fcc_march.h"

/* Scratch of one thread, reused between calls (bit masks stay cleared between calls). */
typedef struct march_scratch {
    tri_soup soup;
    uint64_t *mask;   /* row bit masks, all zero between calls */
    size_t nwords;
    uint32_t *base;   /* vertex id of each mask word's first bit */
    size_t nbase;
    uint8_t *row_used; /* all zero between calls */
    size_t nrows;
    uint32_t *lin;    /* per corner: word << 6 | bit */
    size_t nlin;
} march_scratch;

/* Indexed mesh of the fcc cells anchored in [lo, hi): unique vertex keys (placed), vertex ids
 * in element order, triangles in march order. out is overwritten. 0, or -1 on OOM. */
int fcc_march_box_mesh(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                       march_stats *st);

#endif
