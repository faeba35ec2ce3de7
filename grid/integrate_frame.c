/* integrate_frame (grid/integrate.h): slice frames here, depth frames in integrate.c. */
#include "grid/integrate.h"
#include "grid/integrate_int.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int integ_pose_ok(const frame_pose *p)
{
    for (int i = 0; i < 9; i++)
        if (!isfinite(p->R[i]))
            return 0;
    for (int i = 0; i < 3; i++)
        if (!isfinite(p->t[i]))
            return 0;
    for (int i = 0; i < 3; i++) /* columns orthonormal */
        for (int j = 0; j < 3; j++) {
            double d = p->R[i] * p->R[j] + p->R[3 + i] * p->R[3 + j] + p->R[6 + i] * p->R[6 + j];
            if (fabs(d - (i == j)) > 1e-3)
                return 0;
        }
    return 1;
}

int integ_frame_size_ok(const frame *f, int bpp, char *err, size_t errlen)
{
    if (!f->data || !f->width || !f->height || f->stride < (uint64_t)f->width * (uint64_t)bpp ||
        f->size < (uint64_t)f->stride * f->height) {
        snprintf(err, errlen, "frame buffer does not hold %ux%u pixels (stride %u, %zu bytes)", f->width, f->height,
                 f->stride, f->size);
        return 0;
    }
    return 1;
}

/* ---- slices ---- */

static int integral(double x, long long *out)
{
    double r = floor(x + 0.5);
    if (!isfinite(x) || fabs(x - r) > 1e-9 || fabs(r) >= GRID_COORD_LIMIT)
        return 0;
    *out = (long long)r;
    return 1;
}

static int integrate_slice(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st,
                           char *err, size_t errlen)
{
    int bpp = f->format == FRAME_Y16 ? 2 : 1;
    if (!integ_frame_size_ok(f, bpp, err, errlen))
        return -1;
    long long R[9], t[3];
    for (int i = 0; i < 9; i++)
        if (!integral(f->pose.R[i], &R[i]) || llabs(R[i]) > 1) {
            snprintf(err, errlen, "slice pose rotation must have integer entries (-1, 0, 1)");
            return -1;
        }
    for (int i = 0; i < 3; i++)
        if (!integral(f->pose.t[i], &t[i])) {
            snprintf(err, errlen, "slice pose translation must be integral lattice units");
            return -1;
        }
    int8_t val = (int8_t)(integrator_opts(it)->slice_value > 127 ? 127 : integrator_opts(it)->slice_value < 1 ? 1 : integrator_opts(it)->slice_value);
    long long k = f->layer;
    for (uint32_t v = 0; v < f->height; v++) {
        const uint8_t *row = f->data + (size_t)v * f->stride;
        for (uint32_t u = 0; u < f->width; u++) {
            long long p[3];
            for (int i = 0; i < 3; i++)
                p[i] = R[3 * i] * u + R[3 * i + 1] * v + R[3 * i + 2] * k + t[i];
            if (llabs(p[0]) >= GRID_COORD_LIMIT || llabs(p[1]) >= GRID_COORD_LIMIT || llabs(p[2]) >= GRID_COORD_LIMIT) {
                snprintf(err, errlen, "slice pixel (%u,%u) of layer %lld maps outside the grid", u, v, k);
                return -1;
            }
            if (!lattice_is_point(grid_lattice(g), (int)p[0], (int)p[1], (int)p[2]))
                continue;
            uint16_t px;
            if (bpp == 2)
                memcpy(&px, row + 2 * u, 2);
            else
                px = row[u];
            int r = grid_set(g, (int)p[0], (int)p[1], (int)p[2], px >= f->threshold ? val : (int8_t)-val, flips);
            if (r < -1) {
                snprintf(err, errlen, "out of memory integrating a slice");
                return -1;
            }
            st->points++;
            st->flips += r == 1;
        }
    }
    return 0;
}

int integrate_frame(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st, char *err,
                    size_t errlen)
{
    integrate_stats local = {0};
    if (!st)
        st = &local;
    int r;
    switch (f->format) {
    case FRAME_Z16:
    case FRAME_F32: r = integ_depth(it, g, f, flips, st, err, errlen); break;
    case FRAME_Y16:
    case FRAME_GREY: r = integrate_slice(it, g, f, flips, st, err, errlen); break;
    default:
        snprintf(err, errlen, "cannot integrate frame format %d", (int)f->format);
        return -1;
    }
    if (!r)
        st->frames++;
    return r;
}
