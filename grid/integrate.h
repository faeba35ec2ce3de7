/* Integration of frames into the grid: the one integrator, with options.
 *
 * Depth (Z16 millimetres or F32 metres, pinhole intrinsics K, pose camera->world):
 *   1. Block collection: every valid pixel's ray is sampled over the depth interval
 *      [d - band, d + thickness] at steps of at most half a block; the blocks holding the
 *      samples are collected (created if new) - blocks are allocated along rays only near
 *      the surface. With update_occupied, existing blocks holding occupied points whose
 *      bounding box lies in the view frustum are added too (so objects that moved away are
 *      carved).
 *   2. Projective update: every lattice point p of those blocks is mapped to the camera
 *      (c = A p + b, A = s Rc^T R, b = Rc^T (t - tc), precomputed per frame and stepped
 *      incrementally along rows), projected to the nearest pixel, and compared with that
 *      pixel's depth d (z-depth): d - c_z > band -> free (log-odds - miss); -thickness <=
 *      d - c_z <= band -> occupied (+ hit); further behind, no pixel, no return or out of
 *      [min_range, max_range] -> unknown (unchanged). Log-odds clamp to the grid's range.
 * Slices (Y16/GREY, layer k, pose R,t with integer entries): pixel (u,v) is lattice point
 *   R (u, v, k) + t; object (pixel >= threshold) -> +slice_value, else -slice_value (set, not
 *   added), so the slices of a digitised object rebuild shape_digitise's grid exactly.
 *   Pixels with no lattice point (fcc: x+y+z odd) are skipped.
 * Both append the points whose occupied bit flipped to a flip_list.
 * Not thread-safe; one integrator per grid writer.
 */
#ifndef FCCMESH_GRID_INTEGRATE_H
#define FCCMESH_GRID_INTEGRATE_H
#include <stdint.h>
#include "drivers/frame.h"
#include "grid/grid.h"

typedef struct integrate_opts {
    double band;            /* metres in front of the surface still counted occupied */
    double thickness;       /* metres behind the surface counted occupied */
    int hit, miss;          /* log-odds increments (GRID_LOGODDS_ONE units per nat), > 0 */
    double min_range, max_range; /* metres of z-depth trusted */
    int update_occupied;    /* also update existing occupied blocks in the frustum */
    int slice_value;        /* slices: log-odds magnitude written */
} integrate_opts;

typedef struct integrate_stats {
    uint64_t frames;
    uint64_t pixels;        /* valid depth pixels */
    uint64_t blocks;        /* blocks visited */
    uint64_t blocks_new;    /* blocks created */
    uint64_t points;        /* lattice points whose log-odds received an update */
    uint64_t flips;
} integrate_stats;

typedef struct integrator integrator;

/* Defaults for a grid of spacing s: band = thickness = 2 s, hit 8, miss 4 (1/2 and 1/4 nat),
 * range 0.1 .. 10 m, update_occupied on, slice_value GRID_LOGODDS_ONE. */
void integrate_default_opts(integrate_opts *o, double spacing);
integrator *integrator_new(const integrate_opts *o);
void integrator_free(integrator *it);
const integrate_opts *integrator_opts(const integrator *it);
/* Integrate one frame (depth or slice by its format). 0, or -1 with a message in err on a
 * frame it cannot use (bad size, format, pose, intrinsics) or out of memory. Stats are
 * added to *st if not NULL. */
int integrate_frame(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st, char *err,
                    size_t errlen);

#endif
