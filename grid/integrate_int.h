/* Shared by the integrator's two files (integrate.c: depth; integrate_frame.c: slices and
 * the dispatch by format). Not for other files. */
#ifndef FCCMESH_GRID_INTEGRATE_INT_H
#define FCCMESH_GRID_INTEGRATE_INT_H
#include "grid/integrate.h"

/* The pose is finite with an orthonormal rotation (to 1e-3). */
int integ_pose_ok(const frame_pose *p);
/* The buffer holds width x height pixels of bpp bytes at its stride; else 0 with a message. */
int integ_frame_size_ok(const frame *f, int bpp, char *err, size_t errlen);
/* One depth frame (Z16/F32). 0, or -1 with a message. */
int integ_depth(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st, char *err,
                size_t errlen);

#endif
