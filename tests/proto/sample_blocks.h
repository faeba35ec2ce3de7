/* Deterministic block meshes for the protocol tests and the fixture writer: a parametric
 * surface (sphere or torus) triangulated on vertex keys snapped to the 1/den sub-lattice, cut
 * into blocks of edge `block` lattice units by triangle centroid, each block canonical. No
 * marching involved, so the codec is tested independently of the extractors. */
#ifndef FCCMESH_TESTS_PROTO_SAMPLE_BLOCKS_H
#define FCCMESH_TESTS_PROTO_SAMPLE_BLOCKS_H
#include "mesh/delta.h"

typedef struct sample_spec {
    int torus;            /* 0 sphere (radius R), 1 torus (R, r; axis z) */
    double c[3], R, r;    /* lattice units */
    int nu, nv;           /* parameter grid */
    int den;              /* snap denominator, divides VKEY_DEN */
    int block;            /* block edge in lattice units (16 = GRID_B) */
} sample_spec;

/* Fill d (cleared first) with one update per non-empty block, sorted by id, revision rev. */
int sample_blocks(const sample_spec *s, uint64_t rev, mesh_delta *d);
/* One canonical mesh of all triangles (no blocks). */
int sample_mesh(const sample_spec *s, mesh *out);

#endif
