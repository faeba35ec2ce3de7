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

int sim_camera_look_at(sim_camera *c, const double eye[3], const double centre[3])
{
    double fwd[3] = {centre[0] - eye[0], centre[1] - eye[1], centre[2] - eye[2]};
    double n = sqrt(fwd[0] * fwd[0] + fwd[1] * fwd[1] + fwd[2] * fwd[2]);
    if (!(n > 0) || !isfinite(n))
        return -1;
    const double up[3] = {0, 0, 1}, alt_up[3] = {0, 1, 0};
    double right[3], down[3];
    normalise(fwd);
    cross(fwd, up, right);
    /* the same operations as the original orbit code unless the view is (near) vertical */
    if (sqrt(right[0] * right[0] + right[1] * right[1] + right[2] * right[2]) < 1e-4)
        cross(fwd, alt_up, right);
    normalise(right);
    cross(fwd, right, down);
    for (int i = 0; i < 3; i++) { /* columns: right, down, forward */
        c->R[3 * i + 0] = right[i];
        c->R[3 * i + 1] = down[i];
        c->R[3 * i + 2] = fwd[i];
        c->t[i] = eye[i];
    }
    return 0;
}

void sim_camera_orbit(sim_camera *c, const sim_scene *sc, double angle, double radius, double height)
{
    if (radius <= 0)
        radius = sc->orbit_radius;
    if (height == 0)
        height = sc->orbit_height;
    double pos[3] = {sc->centre[0] + radius * cos(angle), sc->centre[1] + radius * sin(angle), sc->centre[2] + height};
    sim_camera_look_at(c, pos, sc->centre);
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

/* Distance along pixel (u, v)'s unit ray to the first surface with z-depth in [tmin, tmax], or
 * -1; *dz = the ray's z component (z-depth = distance * dz). */
static double pixel_hit(const sim_camera *c, const sim_scene *sc, double frame, uint32_t u, uint32_t v, double tmin,
                        double tmax, double *dz)
{
    double dc[3] = {(u - c->cx) / c->fx, (v - c->cy) / c->fy, 1.0};
    normalise(dc);
    double dw[3];
    for (int i = 0; i < 3; i++)
        dw[i] = c->R[3 * i] * dc[0] + c->R[3 * i + 1] * dc[1] + c->R[3 * i + 2] * dc[2];
    *dz = dc[2];
    /* tmin/tmax bound the z-depth; convert to distances along this ray */
    return trace(sc, frame, c->t, dw, tmin / dc[2], tmax / dc[2]);
}

void sim_camera_range(const sim_camera *c, double *tmin, double *tmax)
{
    *tmin = c->min_range > 0 ? c->min_range : 0.05;
    *tmax = c->max_range > 0 ? c->max_range : 10.0;
}

void sim_camera_render(const sim_camera *c, const sim_scene *scene, double frame, uint64_t frame_index, uint16_t *out)
{
    sim_scene posed = *scene; /* the scene frozen at this frame: no per-query trigonometry */
    sim_scene_pose(&posed, frame);
    const sim_scene *sc = &posed;
    sim_rng rng;
    sim_rng_seed(&rng, c->seed, frame_index);
    double tmin, tmax;
    sim_camera_range(c, &tmin, &tmax);
    for (uint32_t v = 0; v < c->height; v++)
        for (uint32_t u = 0; u < c->width; u++) {
            double n = sim_rng_normal(&rng), drop = sim_rng_uniform(&rng), dz;
            double s = pixel_hit(c, sc, frame, u, v, tmin, tmax, &dz);
            uint16_t mm = 0;
            if (s > 0 && drop >= c->dropout) {
                double z = s * dz + c->noise * n;
                double m = floor(z * 1000.0 + 0.5);
                if (z >= tmin && z <= tmax && m >= 1 && m <= 65535)
                    mm = (uint16_t)m;
            }
            out[(size_t)v * c->width + u] = mm;
        }
}

void sim_camera_render_true(const sim_camera *c, const sim_scene *scene, double frame, double *z)
{
    sim_scene posed = *scene;
    sim_scene_pose(&posed, frame);
    double tmin, tmax;
    sim_camera_range(c, &tmin, &tmax);
    for (uint32_t v = 0; v < c->height; v++)
        for (uint32_t u = 0; u < c->width; u++) {
            double dz, s = pixel_hit(c, &posed, frame, u, v, tmin, tmax, &dz), d = s * dz;
            z[(size_t)v * c->width + u] = s > 0 && d >= tmin && d <= tmax ? d : 0;
        }
}
