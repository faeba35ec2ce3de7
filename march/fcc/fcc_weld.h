/* Welded fcc meshes straight from the march, with no sort of keys (Flying Edges' scheme).
 *
 * Every vertex of delaunay, tetra and rd lies on one lattice element (an fcc edge, an odd
 * point's split diagonal, a unit cube) whose centre is a point of the half-unit grid, and
 * fcc_place keeps keys unique per element (march/fcc/fcc_place.h). So a vertex is named by its
 * element's centre c (in half units). The march emits each triangle corner as the linear index
 * of its centre in the box's half-unit grid (x slowest, z fastest, z rows padded to whole
 * 64-bit words) and (pass 1) sets one bit per used centre in those words and one bit per
 * touched word in a summary; pass 2 walks the summary in order, gives each touched word its
 * first vertex id and places each vertex once; pass 3 turns each corner into its vertex id
 * (a dense map for block-sized boxes, else base[word] + popcount of the bits below it). Only touched words are visited and cleared, so the cost follows the
 * surface. Vertex ids come out in centre order (x, then y, then z): the canonical order of
 * mesh.h whenever placement leaves the centres (or keeps their order).
 *
 * Canonical block meshes (what the mesher stores and the protocol sends) then need only the
 * triangle order: each triangle rotated smallest id first, then two stable counting sorts (by
 * the second id, then by the first: no compares, whose outcome is a coin toss), and a last
 * pass that puts triangles sharing a directed edge in third-id order; vertices are re-sorted only
 * when placement moved one past a neighbour in key order.
 * Keys off the half-unit grid (rd-e2's quarter points) take the sorting path instead.
 */
#ifndef FCCMESH_MARCH_FCC_FCC_WELD_H
#define FCCMESH_MARCH_FCC_FCC_WELD_H
#include "march/fcc/fcc_march.h"

/* Scratch of one thread, reused between calls (mask and summary stay cleared between calls). */
typedef struct march_scratch {
    tri_soup soup;
    fcc_lin lin;
    uint64_t *mask;   /* centre bits, all zero between calls */
    size_t nwords;
    uint64_t *summ;   /* one bit per mask word touched, all zero between calls */
    size_t nsumm;
    uint32_t *base;   /* vertex id of each touched mask word's first bit */
    size_t nbase;
    uint32_t *idmap;  /* small boxes: corner id -> vertex id (no popcounts) */
    size_t nidmap;
    uint32_t *perm;   /* canonical pass: vertex order, counts by first id */
    size_t nperm;
    uint32_t *cnt;    /* canonical pass: counts by x, counts by second id */
    size_t ncnt;
    uint32_t (*tri)[3];  /* canonical pass: the rotated triangles */
    size_t ntri;
    uint32_t (*tri2)[3]; /* canonical pass: those sorted by second id */
    size_t ntri2;
    uint32_t *rank;   /* the last canonical march's vertex order: rank[weld id] = canonical id */
    size_t nrank;
    uint32_t rank_n;  /* vertices rank holds (0: the weld's order was kept, or is not known) */
    uint8_t *meas;    /* the last canonical march's vertex kinds (canonical order): 1 measured */
    uint8_t *meas2;   /* their weld order, before a re-sort */
    size_t nmeas, nmeas2;
    uint32_t meas_n;  /* vertices meas holds (0: not known; surface_split computes them) */
} march_scratch;

/* Indexed mesh of the fcc cells anchored in [lo, hi): unique vertex keys (placed), vertex ids
 * in centre order, triangles in march order. out is overwritten. 0, or -1 on OOM. */
int fcc_march_box_mesh(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc, mesh *out,
                       march_stats *st);
/* The same cells as a canonical mesh (mesh.h): equal, bit for bit, to mesh_from_soup of
 * fcc_march_box's soup. */
int fcc_march_box_canonical(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, march_scratch *sc,
                            mesh *out, march_stats *st);

#endif
