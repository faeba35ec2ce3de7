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
    double completeness_seen;  /* completeness over the seen true-surface points only */
    double completeness_seen2; /* over those seen by two views or more */
} accuracy;

/* n points on the scene's surface (not where two solids touch), about uniform by area (*got
 * of them; malloc'd), and in *area (if not NULL) an estimate of that surface's area in m^2:
 * the share of uniform points of the scene's box that fall in the band |sdf| < band, times
 * the box's volume, over 2 band. */
double *surface_samples(const sim_scene *sc, size_t n, double band, uint64_t seed, size_t *got, double *area);
/* m against the scene's exact distance in spacings s: nsamp area-weighted samples of m, and
 * completeness over the ntruth true-surface points; completeness_seen over those with
 * seen[i] >= 1, completeness_seen2 over those with seen[i] >= 2 (seen NULL: all of them). 0,
 * or -1 on OOM. */
int measure(const sim_scene *sc, const wmesh *m, double s, const double *truth, size_t ntruth, const uint8_t *seen,
            size_t nsamp, accuracy *acc);
/* Total area (m^2) of m's triangles i with flag[i] == want (flag NULL: all of them). */
double wmesh_area(const wmesh *m, const uint8_t *flag, uint8_t want);
void world_topology(const wmesh *m, uint32_t *components, uint64_t *boundary);
int read_ply(const char *path, wmesh *m);
void wmesh_free(wmesh *m);
int to_world(const grid_t *g, const mesh *in, wmesh *out);   /* vertex keys to world positions */

#endif
