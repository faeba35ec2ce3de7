/* The depth edge filter: flying pixels at depth discontinuities (the rule is in docs/drivers.md,
 * "Depth edge filter"). A depth pixel is *flying* when its depth lies between the near and the
 * far end of its 3x3 neighbourhood, further than a jump J from both:
 *     d - lo > J(d)  and  hi - d > J(d)
 * where lo and hi are the smallest and largest depth of the neighbourhood (the pixel itself
 * included; a pixel with no return counts as infinitely far: it makes hi infinite and never
 * lo; pixels outside the image are not part of it). J(z) = max(DEPTH_EDGE_K sigma(z),
 * DEPTH_EDGE_FLOOR, DEPTH_EDGE_SLOPE z p) for the sensor model, with the Kinect-like sigma(z)
 * = 0.0012 + 0.0019 (z - 0.4)^2 m and p = 1 / min(fx, fy) the pixel's width per metre of
 * depth (a surface seen at up to 75 degrees from its normal keeps its pixels at any
 * resolution), or a fixed J in metres. A pixel on the near side of a jump (a thin pole's) or
 * on its far side (the background beside it) is within J of lo or of hi and is kept. A flying
 * pixel carries no surface evidence (no near-surface update); the integrator keeps the free
 * space in front of it up to lo minus the truncation, and the points behind hi are occluded,
 * as behind a surface (never-seen ones are marked hidden: behind everything the pixel saw);
 * in between, no evidence. */
#ifndef FCCMESH_GRID_DEPTH_EDGES_H
#define FCCMESH_GRID_DEPTH_EDGES_H
#include <stddef.h>

#define DEPTH_EDGE_SENSOR (-1.0) /* a setting: J(z) of the sensor model below */
#define DEPTH_EDGE_K 4.0         /* the model's jump: this many sigma(z) ... */
#define DEPTH_EDGE_FLOOR 0.01    /* ... and at least this many metres ... */
#define DEPTH_EDGE_SLOPE 3.7     /* ... and this many pixel widths (tan 75 degrees) */
#define DEPTH_EDGE_MAX_JUMP 0.5  /* a fixed jump is at most this many metres */

/* The sensor model's depth noise at z-depth z (metres). */
double depth_edge_sigma(double z);
/* The jump J at depth z for a setting (DEPTH_EDGE_SENSOR, or > 0: that many metres); pixel:
 * a pixel's width per metre of depth, 1 / min(fx, fy). */
double depth_edge_jump(double setting, double z, double pixel);
/* Classifies every pixel of a W x H depth image (metres, row-major, <= 0: no return) under
 * setting (DEPTH_EDGE_SENSOR or a jump in metres; nothing is flying for 0) and pixel (as for
 * depth_edge_jump). near[i] and far[i]
 * become 0 for a kept pixel, lo and hi (> 0; hi may be +inf) for a flying one. rows: scratch
 * of 7 W floats. Returns the number of flying pixels. */
size_t depth_edges_mark(const float *depth, int W, int H, double setting, double pixel, float *near, float *far,
                        float *rows);
/* A buffer (*buf of *cap floats, grown as needed) of 2 W H + 7 W floats: far, near, rows. NULL
 * when out of memory. */
float *depth_edges_buffer(float **buf, size_t *cap, int W, int H);
/* The integrator's encoding of a flying pixel's free space: depth[i] = -(near[i] - trunc) (at
 * most -FLT_MIN), "free up to that z-depth"; what lies behind it is the integrator's business
 * (no evidence up to far[i], occluded behind). */
void depth_edges_apply(float *depth, const float *near, size_t n, float trunc);

#endif
