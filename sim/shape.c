#include "sim/shape.h"
#include <math.h>
#include <string.h>

static const char *const NAMES[] = {"ball", "torus", "box", "lshape", "genus2"};

int shape_parse(const char *name, shape_kind *out)
{
    for (int i = 0; i < 5; i++)
        if (!strcmp(name, NAMES[i])) {
            *out = (shape_kind)i;
            return 0;
        }
    return -1;
}

const char *shape_name(shape_kind k) { return (unsigned)k < 5 ? NAMES[k] : "?"; }

int shape_euler(shape_kind k)
{
    switch (k) {
    case SHAPE_TORUS: return 0;
    case SHAPE_GENUS2: return -2;
    default: return 2;
    }
}

static double torus_sdf(double x, double y, double z, double R, double r)
{
    double q = sqrt(x * x + y * y) - R;
    return sqrt(q * q + z * z) - r;
}

static double box_sdf(double x, double y, double z, double h)
{
    double qx = fabs(x) - h, qy = fabs(y) - h, qz = fabs(z) - h;
    double mx = fmax(qx, 0), my = fmax(qy, 0), mz = fmax(qz, 0);
    return sqrt(mx * mx + my * my + mz * mz) + fmin(fmax(qx, fmax(qy, qz)), 0.0);
}

double shape_sdf(const shape *s, const double w[3])
{
    double x = w[0] - s->c[0], y = w[1] - s->c[1], z = w[2] - s->c[2];
    switch (s->kind) {
    case SHAPE_BALL:
        return sqrt(x * x + y * y + z * z) - s->R;
    case SHAPE_TORUS:
        return torus_sdf(x, y, z, s->R, s->r);
    case SHAPE_BOX:
        return box_sdf(x, y, z, s->R);
    case SHAPE_LSHAPE: {
        double b = box_sdf(x, y, z, s->R);
        /* remove the quarter x > 0, y > 0 (with z unbounded) */
        double cut = fmin(x, y);          /* > 0 inside the removed quarter */
        return fmax(b, -cut);
    }
    case SHAPE_GENUS2: {
        double a = torus_sdf(x + s->R, y, z, s->R, s->r), b = torus_sdf(x - s->R, y, z, s->R, s->r);
        double k = 0.5 * s->r, h = fmax(k - fabs(a - b), 0.0) / k;
        return fmin(a, b) - h * h * k * 0.25;
    }
    }
    return 1.0;
}

long long shape_digitise(grid_t *g, const shape *s, const int lo[3], const int hi[3], int mark_free, flip_list *flips)
{
    const lattice_xf *xf = grid_xf(g);
    lattice_kind k = grid_lattice(g);
    long long n = 0;
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++)
            for (int x = lo[0]; x < hi[0]; x++) {
                if (!lattice_is_point(k, x, y, z))
                    continue;
                double p[3] = {x, y, z}, w[3];
                xf_to_world(xf, p, w);
                int in = shape_sdf(s, w) < 0;
                if (in || mark_free) {
                    if (grid_set(g, x, y, z, (int8_t)(in ? GRID_LOGODDS_ONE : -GRID_LOGODDS_ONE), flips) < -1)
                        return -1;
                }
                n += in;
            }
    return n;
}
