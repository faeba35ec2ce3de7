/* fccmesh-bench accuracy's peer: Open3D's ScalableTSDFVolume on the same frames
 * (bench/peer/open3d_tsdf.py, Debian python3-open3d, run with /usr/bin/python3), its mesh
 * measured like ours. */
#ifndef FCCMESH_BENCH_ACCURACY_PEER_H
#define FCCMESH_BENCH_ACCURACY_PEER_H
#include <stddef.h>
#include <stdint.h>
#include "bench/accuracy_mesh.h"
#include "bench/benchlib.h"
#include "sim/scene.h"

typedef struct peer_result {
    int ok;
    double voxel, sdf_trunc; /* m */
    accuracy acc;          /* in our spacings s, completeness_seen over the seen points */
    uint32_t components;   /* by shared vertices */
    uint64_t boundary;
    double integrate_ms;   /* per frame, Open3D's integrate() calls only, one thread */
} peer_result;

/* 1 if /usr/bin/python3 can import open3d. */
int peer_available(void);
/* Write the n frames (and the working volume) to a temporary recording, and fuse it once per
 * voxel size voxel[k] (sdf_trunc trunc voxels), k < nvox, into out[k]; each mesh is measured
 * against sc in spacings s over nsamp samples, completeness over the ntruth points truth
 * (completeness_seen over those with seen[i]). A failed run leaves out[k].ok 0 (with a
 * message on stderr). */
void peer_run(const bench_frame *fr, int n, const double volume[6], const sim_scene *sc, double s,
              const double *truth, size_t ntruth, const uint8_t *seen, size_t nsamp, const double *voxel, int nvox,
              double trunc, peer_result *out);

/* fccmesh-bench scale's peer: the recording rec (written by the caller) fused once at voxel
 * (sdf_trunc trunc voxels), its memory as the script reports it (bytes, -1 where it could not
 * be read: bench/peer/open3d_tsdf.py) and the area of its whole mesh (m^2; Open3D's mesh is
 * all zero crossings, no fill). ok 0 on failure (a message on stderr). */
typedef struct peer_scale_result {
    int ok;
    double voxel, sdf_trunc; /* m */
    double integrate_ms;     /* per frame, integrate() calls only, one thread */
    double rss_base;         /* VmRSS with Open3D loaded, before the first frame */
    double rss_integrated, hwm_integrated; /* VmRSS, VmHWM after the last frame */
    double hwm;              /* VmHWM at the end (extraction included) */
    double triangles, area_m2;
} peer_scale_result;
void peer_scale_run(const char *rec, double voxel, double trunc, peer_scale_result *out);

#endif
