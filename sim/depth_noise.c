#include "sim/depth_noise.h"
#include <math.h>
#include "sim/rng.h"

double sim_kinect_sigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

/* The nearest and farthest true return of pixel (u, v)'s 3x3 neighbourhood. */
static void neighbourhood(const double *z, uint32_t w, uint32_t h, uint32_t u, uint32_t v, double *near, double *far)
{
    double lo = INFINITY, hi = -INFINITY;
    uint32_t v0 = v ? v - 1 : 0, v1 = v + 1 < h ? v + 1 : v, u0 = u ? u - 1 : 0, u1 = u + 1 < w ? u + 1 : u;
    for (uint32_t y = v0; y <= v1; y++)
        for (uint32_t x = u0; x <= u1; x++) {
            double d = z[(size_t)y * w + x];
            if (d > 0) {
                lo = d < lo ? d : lo;
                hi = d > hi ? d : hi;
            }
        }
    *near = lo, *far = hi;
}

void sim_kinect_apply(const double *z, uint32_t w, uint32_t h, double dropout, double min_range, double max_range,
                      uint64_t seed, uint64_t frame_index, uint16_t *out)
{
    sim_rng rng;
    sim_rng_seed(&rng, seed, frame_index);
    for (uint32_t v = 0; v < h; v++)
        for (uint32_t u = 0; u < w; u++) {
            double n = sim_rng_normal(&rng), fly = sim_rng_uniform(&rng), where = sim_rng_uniform(&rng);
            double drop = sim_rng_uniform(&rng);
            size_t i = (size_t)v * w + u;
            double t = z[i], near, far;
            out[i] = 0;
            if (!(t > 0))
                continue;
            neighbourhood(z, w, h, u, v, &near, &far);
            double d;
            if (far - near > SIM_KINECT_FLYING_SPAN && fly < SIM_KINECT_FLYING_SHARE)
                d = near + where * (far - near);
            else
                d = t + sim_kinect_sigma(t) * n;
            double m = floor(d * 1000.0 + 0.5);
            if (drop >= dropout && d >= min_range && d <= max_range && m >= 1 && m <= 65535)
                out[i] = (uint16_t)m;
        }
}

void sim_camera_render_kinect(const sim_camera *c, const sim_scene *sc, double frame, uint64_t frame_index,
                              double *scratch, uint16_t *out)
{
    sim_camera_render_true(c, sc, frame, scratch);
    double tmin, tmax;
    sim_camera_range(c, &tmin, &tmax);
    sim_kinect_apply(scratch, c->width, c->height, c->dropout, tmin, tmax, c->seed, frame_index, out);
}
