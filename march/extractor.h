/* The extractor interface: every surface method (fcc: delaunay, tetra, rd, rd-e2; cubic:
 * sharp, dmc) marches the cells whose anchor lies in a box and emits oriented triangles.
 *
 * A cell belongs to the block holding its anchor (fcc octahedron / rhombic dodecahedron: its
 * odd centre; fcc tetrahedron: its cube's minimum corner; cubic cuberille: its minimum
 * corner). `reach` bounds the dependency: a change of the occupancy at point p can change
 * only the output of cells whose anchor a has |a_i - p_i| <= reach on every axis. Marching a
 * box must give exactly the triangles of its cells, whatever box it is part of, so that the
 * union over blocks equals a march of the whole grid.
 */
#ifndef FCCMESH_MARCH_EXTRACTOR_H
#define FCCMESH_MARCH_EXTRACTOR_H
#include <stdint.h>
#include "grid/grid.h"
#include "mesh/mesh.h"

typedef struct march_stats {
    uint64_t cells;          /* cells visited that were neither all object nor all background */
    uint64_t unmapped;       /* configurations the method leaves unmapped (sharp: Fig. 11) */
    uint64_t nonmanifold;    /* patches emitted that are non-manifold by design (sharp: P9) */
} march_stats;

typedef struct march_scratch march_scratch; /* per-thread scratch (march/fcc/fcc_weld.h) */

typedef struct extractor {
    const char *name;       /* as on the command line: "delaunay", "rd", "sharp", ... */
    lattice_kind lattice;
    int reach;
    const char *summary;    /* one line for --help */
    /* Emit the triangles of every cell anchored in [lo, hi) into out (appending). st may be
     * NULL; counts are added to it. Returns 0, or -1 on allocation failure. Large boxes are
     * processed in tiles of bounded memory. */
    int (*march_box)(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st);
    /* Optional: the same cells as an indexed mesh welded as it is marched (unique keys, not
     * canonical; march/fcc/fcc_weld.h). NULL: march_box_mesh welds march_box's soup by sorting. */
    int (*march_mesh)(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st);
    /* Optional: the same cells as a canonical mesh (mesh.h), bit for bit what mesh_from_soup
     * of march_box's soup gives, built without a sort of all keys. NULL: march_box_canonical
     * canonicalises march_mesh's (or sorts march_box's). */
    int (*march_canonical)(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out,
                           march_stats *st);
} extractor;

march_scratch *march_scratch_new(void);
void march_scratch_free(march_scratch *sc);
/* Welded, indexed mesh of the cells anchored in [lo, hi): unique vertex keys, the triangles of
 * march_box without degenerate ones, in no canonical order (what a caller of a whole-box
 * extraction wants). 0, or -1 on OOM. out is overwritten. */
int march_box_mesh(const extractor *ex, const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out,
                   march_stats *st);
/* Canonical mesh of the cells anchored in [lo, hi): mesh_from_soup of march_box's soup, bit
 * for bit (a block's mesh in the mesher and on the wire). */
int march_box_canonical(const extractor *ex, const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc,
                        mesh *out, march_stats *st);

/* The vertex order of the last march_box_canonical on sc: rank[i] = the canonical index of
 * the i-th vertex in the method's own order (the order of the lattice elements the vertices
 * lie on, which a small move of every vertex keeps), *n of them; NULL when the method's order
 * was already canonical or is not known. Valid until the next march on sc. */
const uint32_t *march_scratch_rank(const march_scratch *sc, uint32_t *n);
/* The vertex kinds of the last march_box_canonical on sc, in canonical order: 1 where every
 * end of the vertex's lattice element is observed (fcc_key_measured, read while placing), *n
 * of them; NULL when not known (surface_split then reads them from the keys). Valid until the
 * next march on sc. */
const uint8_t *march_scratch_measured(const march_scratch *sc, uint32_t *n);
const extractor *extractor_find(const char *name);      /* NULL if unknown */
size_t extractor_count(void);
const extractor *extractor_at(size_t i);

/* Block coordinates whose cells can hold triangles: every block with an occupied point,
 * dilated by the extractor's reach. Sorted by block id, unique. Caller frees *ids. */
int march_candidate_blocks(const grid_t *g, const extractor *ex, block_id **ids, size_t *n);

/* Full march of the grid block by block: canonical mesh of all triangles. */
int march_full(const grid_t *g, const extractor *ex, mesh *out, march_stats *st);
/* The welded, indexed mesh of the whole grid (march_box_mesh over the bounding box of the
 * candidate blocks): the same triangles as march_full, in no canonical order. */
int march_welded(const grid_t *g, const extractor *ex, mesh *out, march_stats *st);
/* Full march in one call over the bounding box of all candidate blocks (an independent
 * reference for tests; memory grows with the box). */
int march_full_box(const grid_t *g, const extractor *ex, mesh *out, march_stats *st);

#endif
