/* The box marcher shared by the fcc methods (delaunay, tetra, rd, rd-e2).
 *
 * Passes, per tile of at most 62 x 62 x 30 cells (bounded memory whatever the box):
 *   1. skip: a tile whose padded box lies in blocks that are all empty or all full has no
 *      mixed cell;
 *   2. gather: grid_gather_rows() of the padded box [tile_lo - 1, tile_hi + 1) (reach 1), each
 *   3. x row (at most 64 positions) one 64-bit word, straight from the blocks' occupancy bits;
 *   4. classify: for a whole row at once, the six corners of the octahedra / rd (odd
 *      centres) and the four corners of the tetrahedra are shifted words; AND / OR give the
 *      mixed cells (non-lattice positions read 0, so even centres never look mixed);
 *   5. emit: for each mixed cell, its case index (6 or 4 bits) selects a generated table
 *      entry (march/fcc/fcc_cases.h) whose vertices are added to the anchor's key.
 * A cell's output depends only on its own corners (and R, for rd), so marching a box gives
 * exactly the triangles of the cells anchored in it, whatever box it is part of.
 */
#ifndef FCCMESH_MARCH_FCC_FCC_MARCH_H
#define FCCMESH_MARCH_FCC_FCC_MARCH_H
#include "march/extractor.h"

typedef enum { FCC_METHOD_DELAUNAY, FCC_METHOD_TETRA, FCC_METHOD_RD, FCC_METHOD_RD_E2 } fcc_method;

/* Cells anchored in [lo, hi): octahedra / rd at odd points, tetrahedra at every cube corner
 * (delaunay, tetra). Returns 0, or -1 on allocation failure or a non-fcc grid. */
int fcc_march_box(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, tri_soup *out, march_stats *st);

/* The same march with every vertex left at its lattice element's centre (no fcc_place): the
 * element-welding path (march/fcc/fcc_weld.h) places each distinct vertex once instead. */
int fcc_march_box_centres(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, tri_soup *out, march_stats *st);

/* Corner ids instead of keys: each triangle corner as the linear index of its element's centre
 * h (half units) in a box of the half-unit grid, (h_x - o[0]) * sx + (h_y - o[1]) * sy +
 * (h_z - o[2]) (the caller sets o, sx, sy so that every centre of the cells lands inside).
 * Appends 3 ids per triangle to c (n triangles, cap allocated). */
typedef struct fcc_lin {
    uint32_t *c;
    size_t n, cap;
    int64_t o[3], sx, sy;
    uint64_t *mask, *summ; /* if set: bit id of mask and bit id >> 6 of summ set per corner */
    /* cache of the corner offsets of every case for (sx, sy) and the tables in use */
    struct fcc_lin_cache {
        int valid;
        int64_t sx, sy;
        const void *six[64], *tet;
        int32_t six_off[64][24], tet_off[2][16][6];
        /* each case's distinct corners (the bits to set: a corner is in about two triangles) */
        int32_t six_uoff[64][24], tet_uoff[2][16][6];
        uint8_t six_nu[64], tet_nu[2][16];
    } cache;
} fcc_lin;
int fcc_march_box_lin(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, fcc_lin *out, march_stats *st);

#endif
