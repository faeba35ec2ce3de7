/* Integration of frames into the grid: the one integrator, with options.
 * The rule is worked out in docs/depth-fusion.md.
 *
 * Depth (Z16 millimetres or F32 metres, pinhole intrinsics K, pose camera->world): a
 * truncated signed distance fusion with free-space carving inside the grid's working volume.
 *   1. The working volume (grid_set_volume) must exist; if the grid has none, one is made from
 *      the first depth frame (integrate_auto_volume) and the flips of its creation reported.
 *   2. Every volume block that may hold a point seen by the view is visited (frustum test;
 *      blocks wholly behind the measured depth plus the truncation, and blocks already
 *      settled as free space wholly in front of it, are skipped: their update would change
 *      nothing). Each lattice point p is mapped to the camera (c = A p + b), projected to
 *      the nearest pixel, and its projective distance sdf = d - c_z to that pixel's depth d
 *      computed. sdf < -truncation: occluded, unchanged (unknown stays unknown). Otherwise
 *      q = -clamp(sdf / truncation, -1, 1) * GRID_V_MAX (positive inside) enters a running
 *      mean: v <- round((w v + q) / (w + 1)), w <- min(w + 1, max_weight). A pixel with no
 *      return is no evidence, unless no_return_free > 0: then points up to that z-depth on its
 *      ray are free (q = -GRID_V_MAX). With edge_filter, a flying pixel (grid/depth_edges.h)
 *      is no surface evidence: points on its ray up to its neighbourhood's nearest depth minus
 *      the truncation are free, those behind its farthest depth occluded, the rest unchanged.
 *   Points outside the volume are never written.
 * Slices (Y16/GREY, layer k, pose R,t with integer entries): pixel (u,v) is lattice point
 *   R (u, v, k) + t; object (pixel >= threshold) -> +slice_value, else -slice_value (set, not
 *   added, weight GRID_W_MAX), so the slices of a digitised object rebuild shape_digitise's
 *   grid exactly. Pixels with no lattice point (fcc: x+y+z odd) are skipped.
 * Both append to a flip_list the points whose occupancy flipped and, for depth, for every block
 * whose values changed (vertex positions depend on them), the 8 corners of the box of its
 * changed points: what a mesher needs to dirty exactly the blocks whose mesh may change. A
 * depth frame that moves the grid's closure hull (grid/closure_hull.h: hidden points count
 * only inside it) also appends, per block whose bits the move flipped, the 8 corners of the
 * box of those bits.
 * Not thread-safe; one integrator per grid writer.
 */
#ifndef FCCMESH_GRID_INTEGRATE_H
#define FCCMESH_GRID_INTEGRATE_H
#include <stdint.h>
#include "base/frame.h"
#include "grid/depth_edges.h"
#include "grid/grid.h"

typedef struct integrate_opts {
    double truncation;      /* metres: distances are clamped to +-truncation; further behind = occluded */
    int max_weight;         /* running-mean weight cap, 1..254 */
    double min_range, max_range; /* metres of z-depth trusted */
    double no_return_free;  /* metres: a pixel with no return sees free space up to this z-depth
                               (0 = off: no return is no evidence). Only for sources whose zero
                               means "nothing there" (sim without dropout, a set-up with no
                               background); a dark or specular surface would be carved. */
    double edge_filter;     /* depth edge filter (grid/depth_edges.h, docs/drivers.md): 0 off,
                               DEPTH_EDGE_SENSOR (-1) the sensor model's jump, > 0 a jump in
                               metres. A flying pixel is no surface evidence; the space in front
                               of it up to its neighbourhood's nearest depth minus the truncation
                               is free, behind the farthest depth occluded. Default
                               0; a source says what its frames need. */
    double auto_margin;     /* metres added around the first frame's points for an automatic volume */
    uint64_t auto_max_blocks; /* refuse an automatic volume larger than this */
    int slice_value;        /* slices: value magnitude written */
} integrate_opts;

typedef struct integrate_stats {
    uint64_t frames;
    uint64_t pixels;        /* valid depth pixels */
    uint64_t blocks;        /* blocks visited */
    uint64_t blocks_new;    /* blocks created */
    uint64_t points;        /* lattice points whose value received an update */
    uint64_t flips;         /* occupancy flips */
    uint64_t blocks_skipped; /* volume blocks not updated: outside the view, occluded, settled */
    uint64_t blocks_free;    /* updated blocks wholly in free space (no projection per point) */
    uint64_t edge_pixels;    /* depth pixels the edge filter found flying */
} integrate_stats;

typedef struct integrator integrator;

/* Defaults for a grid of spacing s: truncation 3 s, max_weight 64, range 0.1 .. 10 m, auto
 * volume margin 0.25 m and at most 65536 blocks, slice_value GRID_LOGODDS_ONE. */
void integrate_default_opts(integrate_opts *o, double spacing);
/* Give g a working volume from a depth frame: the world box of its valid points, grown by
 * half its largest extent (at most auto_margin) and by 2 truncations on every side. 0, or -1
 * with a message (no valid pixel, too many blocks, out of memory). */
int integrate_auto_volume(integrator *it, grid_t *g, const frame *f, flip_list *flips, char *err, size_t errlen);
integrator *integrator_new(const integrate_opts *o);
void integrator_free(integrator *it);
const integrate_opts *integrator_opts(const integrator *it);
/* Set the edge filter (integrate_opts.edge_filter) for the frames that follow: a daemon fusing
 * several sources sets each frame's source's. */
void integrator_set_edge_filter(integrator *it, double edge_filter);
/* Update a depth frame's blocks on the pool's threads (NULL: the caller's only); the grid and
 * the flips are identical whatever the pool. The pool must outlive its use here. */
struct task_pool;
void integrator_set_pool(integrator *it, struct task_pool *pool);
/* Integrate one frame (depth or slice by its format). 0, or -1 with a message in err on a
 * frame it cannot use (bad size, format, pose, intrinsics) or out of memory. Stats are
 * added to *st if not NULL. */
int integrate_frame(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st, char *err,
                    size_t errlen);

#endif
