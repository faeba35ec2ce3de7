/* Topological facts of a mesh: Euler characteristic, components, boundary and non-manifold
 * edges, orientation and vertex links. `manifold` means every edge lies in exactly two
 * triangles and the link of every vertex is one cycle; `oriented` means every interior edge
 * is used once in each direction. */
#ifndef FCCMESH_MESH_MESH_TOPOLOGY_H
#define FCCMESH_MESH_MESH_TOPOLOGY_H
#include <stdbool.h>
#include <stdint.h>
#include "mesh/mesh.h"

typedef struct mesh_topology {
    uint32_t vertices, triangles;
    uint64_t edges;
    int64_t euler;                /* V - E + F */
    uint32_t components;          /* connected by shared vertices */
    uint64_t boundary_edges;      /* in exactly one triangle */
    uint64_t nonmanifold_edges;   /* in three or more */
    uint64_t misoriented_edges;   /* in two triangles that use it in the same direction */
    uint32_t nonmanifold_vertices;/* link not a single cycle */
    bool manifold, oriented;
} mesh_topology;

int mesh_topology_compute(const mesh *m, mesh_topology *out); /* 0, or -1 on OOM */

#endif
