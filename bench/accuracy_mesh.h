/* fccmesh-bench accuracy's measuring half: world meshes, distances to the true surface,
 * topology, PLY input (the peer's meshes). */
#ifndef FCCMESH_BENCH_ACCURACY_MESH_H
#define FCCMESH_BENCH_ACCURACY_MESH_H
#include <stddef.h>
#include <stdint.h>
#include "grid/grid.h"
#include "mesh/mesh.h"
#include "sim/scene.h"

typedef struct wmesh { /* a world-space triangle mesh */
    double *v;          /* 3 per vertex */
    uint32_t (*t)[3];
    size_t nv, nt;
} wmesh;

typedef struct accuracy {
    double mean, rms, p95, max, completeness, bias; /* bias: mean signed distance, + outside */
} accuracy;


/* n points on the scene's surface, about uniform by area (*got of them; malloc'd). */
double *surface_samples(const sim_scene *sc, size_t n, double band, uint64_t seed, size_t *got);
/* m against the scene's exact distance in spacings s: nsamp area-weighted samples of m, and
 * completeness over the ntruth true-surface points. 0, or -1 on OOM. */
int measure(const sim_scene *sc, const wmesh *m, double s, const double *truth, size_t ntruth, size_t nsamp,
            accuracy *acc);
void world_topology(const wmesh *m, uint32_t *components, uint64_t *boundary);
int read_ply(const char *path, wmesh *m);
void wmesh_free(wmesh *m);
int to_world(const grid_t *g, const mesh *in, wmesh *out);   /* vertex keys to world positions */

#endif
