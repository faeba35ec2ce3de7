/* A simulated pinhole depth camera: sphere tracing against a scene's signed distance.
 *
 * Camera frame: x right, y down, z forward; pose maps camera to world (w = R*c + t).
 * Pixel (u, v) looks along ((u - cx)/fx, (v - cy)/fy, 1). Output: Z16, the z-depth of the
 * first hit in millimetres (0 = no return), plus Gaussian noise of sigma `noise` metres on the
 * depth and dropouts with probability `dropout` (each pixel draws both, in row order, from a
 * generator seeded by (seed, frame), so a frame depends only on its inputs). A real sensor's
 * behaviour (depth-dependent noise, flying pixels) is sim/depth_noise.h's, over the true depths
 * of sim_camera_render_true.
 */
#ifndef FCCMESH_SIM_DEPTH_CAMERA_H
#define FCCMESH_SIM_DEPTH_CAMERA_H
#include <stdint.h>
#include "sim/scene.h"

typedef struct sim_camera {
    uint32_t width, height;
    double fx, fy, cx, cy;
    double R[9], t[3];       /* camera to world */
    double min_range, max_range; /* metres: no return outside */
    double noise, dropout;
    uint64_t seed;
} sim_camera;

/* Intrinsics of a 525 px focal length at 640 wide, scaled to width; principal point centred. */
void sim_camera_default_intrinsics(sim_camera *c, uint32_t width, uint32_t height);
/* Place the camera at `eye` looking at `centre`: forward = centre - eye, right = forward x
 * world up (+z), down = forward x right, so image rows run downwards in the world. When the
 * view is within 1e-4 rad of vertical (|forward x z| < 1e-4: at or near a pole) the up vector
 * is +y instead, so the pose stays a proper rotation with no NaN. -1 (camera unchanged) if
 * eye == centre or either is not finite. */
int sim_camera_look_at(sim_camera *c, const double eye[3], const double centre[3]);
/* Place the camera on the scene's orbit at `angle` radians (radius and height above the
 * scene centre; 0 = the scene's suggestion), looking at the scene centre. */
void sim_camera_orbit(sim_camera *c, const sim_scene *sc, double angle, double radius, double height);
/* The z-depth range of a return: [min_range, max_range], 0s meaning 0.05 and 10 m. */
void sim_camera_range(const sim_camera *c, double *tmin, double *tmax);
/* Render one frame into out (width*height values, row-major). */
void sim_camera_render(const sim_camera *c, const sim_scene *sc, double frame, uint64_t frame_index, uint16_t *out);
/* The true z-depth (metres, no noise, no rounding) of every pixel into z (width*height values,
 * row-major), 0 where no surface lies within [min_range, max_range]: the input of a sensor
 * model such as sim/depth_noise.h's. */
void sim_camera_render_true(const sim_camera *c, const sim_scene *sc, double frame, double *z);

#endif
