/* Case tables of the fcc marching methods, generated once (thread-safe) from the cell
 * geometry of docs/fcc-geometry.md: no triangle is typed by hand.
 *
 * Cells and corner bits (bit i of a case index = corner i is object):
 *   octahedron / rd at odd c:  corners c+e_x, c-e_x, c+e_y, c-e_y, c+e_z, c-e_z (FCC_OCTA_CORNERS)
 *   tetrahedron at cube corner m, parity (m_x+m_y+m_z)&1: FCC_TETRA_CORNERS[parity]
 * Triangle vertices are offsets from the cell's anchor in half lattice units (key:
 * vkey_frac(anchor, v, 2)), oriented counter-clockwise seen from the background.
 *
 * Tables: octa (delaunay octahedra), tetra (regular tetrahedra, both parities), split
 * (octahedron cut into 4 tetrahedra around its z diagonal, Fig. 5), rd[cfg][choice] (rhombic
 * dodecahedra; choice matters only in case (e): which object rhombus carries the surface,
 * candidate normals in rd_normal), rd_e2 (case (e) replaced by Fig. 13 (e2)).
 */
#ifndef FCCMESH_MARCH_FCC_FCC_CASES_H
#define FCCMESH_MARCH_FCC_FCC_CASES_H
#include <stdint.h>
#include "grid/lattice.h"

#define FCC_MAX_TRI 8

typedef struct fcc_case {
    uint8_t n;                      /* triangles */
    int8_t v[FCC_MAX_TRI][3][3];    /* vertex offsets from the anchor, half units */
} fcc_case;

typedef struct fcc_tables {
    fcc_case octa[64];
    fcc_case tetra[2][16];
    fcc_case split[64];
    fcc_case rd[64][2];
    fcc_case rd_e2[64];
    uint8_t rd_is_e[64];            /* 1 for the 12 case (e) configurations */
    int8_t rd_normal[64][2][3];     /* case (e): outward normals of the two candidate rhombi */
} fcc_tables;

extern const int8_t FCC_OCTA_CORNERS[6][3];      /* unit offsets from c */
extern const int8_t FCC_TETRA_CORNERS[2][4][3];  /* unit offsets from m, by parity of m */

/* The tables, generated on first call; NULL if generation failed (a bug: every loop must
 * have a triangulation). */
const fcc_tables *fcc_tables_get(void);

/* For each rd configuration, which candidate (0/1) the case (e) rule picks for rotation R:
 * the rhombus whose normal R n makes the smaller angle with R (1,1,1). 0 for others. */
void fcc_rd_choices(const lattice_xf *xf, uint8_t choice[64]);

#endif
