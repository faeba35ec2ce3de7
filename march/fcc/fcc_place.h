/* Vertex placement for the fcc methods: each vertex moves from the centre of the lattice
 * element it belongs to onto the surface estimated from the grid's values (docs/depth-fusion.md).
 *
 * The march emits every vertex at its element's centre (an fcc edge's midpoint, the centre
 * of a split octahedron, a unit cube's centre for rd). Placement replaces that key by
 *   - an edge vertex: the zero crossing of the values along the edge, t = v_in / (v_in - v_out)
 *     from the occupied end, in steps of 1/40 of a lattice unit per axis and clamped to
 *     t in [1/20, 19/20]; the midpoint when either end is unknown (no observed value);
 *   - an rd cube-centre vertex: the mean of the crossings of the crossed edges of the
 *     regular tetrahedron on the cube's even corners, quantised the same way and clamped
 *     inside the cube.
 * Distinct elements keep distinct keys (edges meet only at lattice points, which no clamped
 * crossing reaches; cube interiors are disjoint), so welding by key stays exact; the key
 * depends only on the element's corner values, so every block that holds the vertex agrees.
 * Values +-v of equal size (slices, digitised shapes) give the midpoint: the key of before.
 * Keys of other forms (rd-e2's quarter points) are left as they are.
 * Only grids with a working volume hold distances (depth fusion); on others (slices,
 * digitised shapes, whose values are +-v of equal size and would give the midpoints anyway)
 * placement does nothing, so they cost nothing.
 */
#ifndef FCCMESH_MARCH_FCC_FCC_PLACE_H
#define FCCMESH_MARCH_FCC_FCC_PLACE_H
#include <stddef.h>
#include "grid/grid.h"
#include "mesh/mesh.h"

#define FCC_PLACE_STEPS 40 /* positions per lattice unit per axis */

/* Placement state: the grid and a small cache of block lookups. One per thread. */
#define FCC_SAMPLER_WAYS 8
typedef struct fcc_sampler {
    const grid_t *g;
    uint8_t mw;
    int identity;  /* the grid holds no distances (no working volume): keys stay at the centres */
    struct fcc_sampler_way { const grid_block *b; int bx, by, bz, valid; } c[FCC_SAMPLER_WAYS];
} fcc_sampler;
void fcc_sampler_init(fcc_sampler *s, const grid_t *g);
/* The placed keys of the centres at half-unit coordinates (hx, hy, hz0 + i) (centre key
 * h * VKEY_DEN / 2) for every set bit i of m, in increasing i, into out (popcount(m) keys):
 * one call a column word of the weld's masks. */
void fcc_place_column(fcc_sampler *s, int32_t hx, int32_t hy, int32_t hz0, uint64_t m, vkey *out);

/* The same (on a grid with distances) with each vertex's kind into meas (fcc_key_measured's
 * answer, from the ends placement reads anyway). */
void fcc_place_column_kinds(fcc_sampler *s, int32_t hx, int32_t hy, int32_t hz0, uint64_t m, vkey *out, uint8_t *meas);

/* Place the vertices of triangles [from, s->n) of s. */
void fcc_place(const grid_t *g, tri_soup *s, size_t from);
/* The placed key of one centre key (exposed for tests). */
vkey fcc_place_key(const grid_t *g, vkey k);
/* 1 if every end of the lattice element that key k (placed or not) lies on is observed
 * (w >= min weight): a measured vertex (docs/depth-fusion.md, "Measured and fill"); always 1
 * on grids without distances. */
int fcc_key_measured(fcc_sampler *s, vkey k);

#endif
