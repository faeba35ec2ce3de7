/* A model of a real consumer depth sensor (Kinect / RealSense class), applied to true depths
 * (sim_camera_render_true) to give the Z16 frame such a sensor would give. Per pixel with a
 * true return z (z-depth along the optical axis, metres):
 *   1. flying pixels: when the true depths of the pixel's 3x3 neighbourhood (clipped at the
 *      image border; neighbours with no return left out) span more than SIM_KINECT_FLYING_SPAN
 *      (5 cm), the pixel straddles a depth edge; it then flies with probability
 *      SIM_KINECT_FLYING_SHARE (1/2: on average one of the two pixels either side of an edge,
 *      the one-pixel fringe of mixed depths real sensors show) and its depth becomes uniform
 *      between the neighbourhood's nearest and farthest true depth, with no further noise;
 *   2. otherwise Gaussian noise of sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 metres (the axial
 *      noise fit of Nguyen, Izadi and Lovell 2012 for the Kinect);
 *   3. 1 mm quantisation (rounding to the nearest millimetre);
 *   4. a dropout (0, "no return") with probability `dropout`, and 0 when the result leaves
 *      [min_range, max_range] or the 16-bit range.
 * A pixel with no true return stays 0. Every pixel draws the same five numbers in row order
 * from a generator seeded by (seed, frame_index), so a frame depends only on its inputs. */
#ifndef FCCMESH_SIM_DEPTH_NOISE_H
#define FCCMESH_SIM_DEPTH_NOISE_H
#include <stdint.h>
#include "sim/depth_camera.h"

#define SIM_KINECT_FLYING_SPAN 0.05 /* m */
#define SIM_KINECT_FLYING_SHARE 0.5
#define SIM_KINECT_DROPOUT 0.01 /* the default dropout of noise=kinect */

/* sigma(z) in metres */
double sim_kinect_sigma(double z);
/* The sensor's frame out (w*h millimetres) from the true depths z (w*h metres, 0 = none). */
void sim_kinect_apply(const double *z, uint32_t w, uint32_t h, double dropout, double min_range, double max_range,
                      uint64_t seed, uint64_t frame_index, uint16_t *out);
/* sim_camera_render_true into scratch (width*height doubles), then sim_kinect_apply with the
 * camera's dropout, range (sim_camera_range) and seed; the camera's `noise` is not used. */
void sim_camera_render_kinect(const sim_camera *c, const sim_scene *sc, double frame, uint64_t frame_index,
                              double *scratch, uint16_t *out);

#endif
