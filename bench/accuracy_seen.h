/* fccmesh-bench accuracy: which points of the true surface a scan saw.
 *
 * A point p of the true surface is seen when at least one of the scan's camera poses sees it:
 *   - p is in front of the camera with its z-depth in [zmin, zmax] (the range the integrator
 *     trusts) and projects to a pixel of the image (nearest pixel inside, as the integrator
 *     rounds);
 *   - the surface faces the eye there (the scene distance's gradient at p has a positive dot
 *     product with eye - p: a back face is never seen);
 *   - nothing is in between: a sphere trace with the scene's exact distance from the eye
 *     towards p reaches within SEEN_END_GAP of p without coming closer than SEEN_HIT to any
 *     surface (SEEN_MAX_STEPS steps at most; a ray that runs out of steps, a grazing one, is
 *     not a sight).
 * Poses and intrinsics come from the frames themselves (what the integrator was given), not
 * from the simulator's path, so the test follows whatever frames were fused. Time-varying
 * scenes are tested at time 0, like the distances of accuracy_mesh.c. */
#ifndef FCCMESH_BENCH_ACCURACY_SEEN_H
#define FCCMESH_BENCH_ACCURACY_SEEN_H
#include <stddef.h>
#include <stdint.h>
#include "bench/benchlib.h"
#include "sim/scene.h"

#define SEEN_END_GAP 1e-3  /* m: the trace ends this short of p */
#define SEEN_HIT 1e-5      /* m: closer than this to a surface on the way is a hit */
#define SEEN_MAX_STEPS 512

/* Per point of pts (3 doubles each, np of them) the number of the n depth frames of fr that
 * see it, capped at 2 (0, 1, 2: seen by none, one, two or more), into seen (np bytes), and the
 * number seen at all in *nseen. Frames that are not depth (Z16/F32) are skipped. 0, or -1 out
 * of memory. */
int samples_seen(const sim_scene *sc, const bench_frame *fr, int n, double zmin, double zmax, const double *pts,
                 size_t np, uint8_t *seen, size_t *nseen);

#endif
