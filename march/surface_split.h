/* Measured and fill triangles (docs/depth-fusion.md, "Measured and fill").
 *
 * A vertex is measured when every end of the lattice element it lies on is observed
 * (fcc_key_measured); a triangle is measured when its three vertices are, else it is fill.
 * Grids without distances (slices, digitised shapes: no working volume) and the cubic
 * lattice are measured everywhere.
 */
#ifndef FCCMESH_MARCH_SURFACE_SPLIT_H
#define FCCMESH_MARCH_SURFACE_SPLIT_H
#include <stdint.h>
#include "grid/grid.h"
#include "mesh/mesh.h"

/* Per-triangle kind of canonical mesh m on grid g: measured[i] = 1 or 0. 0, -1 OOM. */
int surface_classify(const grid_t *g, const mesh *m, uint8_t *measured);
/* Split m in place: m keeps its measured triangles, fill receives the others (both canonical;
 * fill empty when there are none, m then untouched). 0, or -1 out of memory (m unchanged,
 * fill empty). */
int surface_split(const grid_t *g, mesh *m, mesh *fill);
/* The same with the vertex kinds given (vm[i] for m's vertex i, as march_scratch_measured
 * hands them out; NULL: read from the keys, as surface_split). */
int surface_split_kinds(const grid_t *g, mesh *m, const uint8_t *vm, mesh *fill);

#endif
