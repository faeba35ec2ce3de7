#include "sim/depth_camera.h"
#include <math.h>
#include <string.h>
#include "sim/rng.h"

void sim_camera_default_intrinsics(sim_camera *c, uint32_t width, uint32_t height)
{
    c->width = width;
    c->height = height;
    c->fx = c->fy = 525.0 * width / 640.0;
    c->cx = (width - 1) / 2.0;
    c->cy = (height - 1) / 2.0;
}

static void normalise(double v[3])
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int a = 0; a < 3; a++)
        v[a] /= n;
}

static void cross(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

void sim_camera_orbit(sim_camera *c, const sim_scene *sc, double angle, double radius, double height)
{
    if (radius <= 0)
        radius = sc->orbit_radius;
    if (height == 0)
        height = sc->orbit_height;
    double pos[3] = {sc->centre[0] + radius * cos(angle), sc->centre[1] + radius * sin(angle), sc->centre[2] + height};
    double fwd[3] = {sc->centre[0] - pos[0], sc->centre[1] - pos[1], sc->centre[2] - pos[2]};
    const double up[3] = {0, 0, 1};
    double right[3], down[3];
    normalise(fwd);
    cross(fwd, up, right);
    normalise(right);
    cross(fwd, right, down);
    for (int i = 0; i < 3; i++) { /* columns: right, down, forward */
        c->R[3 * i + 0] = right[i];
        c->R[3 * i + 1] = down[i];
        c->R[3 * i + 2] = fwd[i];
        c->t[i] = pos[i];
    }
}

/* Distance along the unit ray (o, d) to the first surface, or -1. */
static double trace(const sim_scene *sc, double frame, const double o[3], const double d[3], double tmin, double tmax)
{
    double s = tmin;
    for (int i = 0; i < 512 && s < tmax; i++) {
        double p[3] = {o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2]};
        double f = sim_scene_sdf(sc, p, frame);
        if (f < 1e-6)
            return s;
        s += f;
    }
    return -1;
}

void sim_camera_render(const sim_camera *c, const sim_scene *scene, double frame, uint64_t frame_index, uint16_t *out)
{
    sim_scene posed = *scene; /* the scene frozen at this frame: no per-query trigonometry */
    sim_scene_pose(&posed, frame);
    const sim_scene *sc = &posed;
    sim_rng rng;
    sim_rng_seed(&rng, c->seed, frame_index);
    double tmin = c->min_range > 0 ? c->min_range : 0.05, tmax = c->max_range > 0 ? c->max_range : 10.0;
    for (uint32_t v = 0; v < c->height; v++)
        for (uint32_t u = 0; u < c->width; u++) {
            double n = sim_rng_normal(&rng), drop = sim_rng_uniform(&rng);
            double dc[3] = {(u - c->cx) / c->fx, (v - c->cy) / c->fy, 1.0};
            normalise(dc);
            double dw[3];
            for (int i = 0; i < 3; i++)
                dw[i] = c->R[3 * i] * dc[0] + c->R[3 * i + 1] * dc[1] + c->R[3 * i + 2] * dc[2];
            /* tmin/tmax bound the z-depth; convert to distances along this ray */
            double s = trace(sc, frame, c->t, dw, tmin / dc[2], tmax / dc[2]);
            uint16_t mm = 0;
            if (s > 0 && drop >= c->dropout) {
                double z = s * dc[2] + c->noise * n;
                double m = floor(z * 1000.0 + 0.5);
                if (z >= tmin && z <= tmax && m >= 1 && m <= 65535)
                    mm = (uint16_t)m;
            }
            out[(size_t)v * c->width + u] = mm;
        }
}
