/* The depth edge filter (grid/depth_edges.h). */
#include "grid/depth_edges.h"
#include <float.h>
#include <math.h>
#include <stdlib.h>

double depth_edge_sigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

double depth_edge_jump(double setting, double z, double pixel)
{
    if (setting > 0)
        return setting;
    return fmax(fmax(DEPTH_EDGE_K * depth_edge_sigma(z), DEPTH_EDGE_FLOOR), DEPTH_EDGE_SLOPE * z * pixel);
}

/* Row y's minimum and maximum over x-1..x+1 (+inf / -inf where nothing) of its pixels, a
 * pixel with no return taken as +inf: never the minimum, always the maximum (a hole is the far
 * end). A row outside the image has nothing. t: scratch of W floats. */
static void row_range(const float *depth, int W, int H, int y, float *t, float *mn, float *mx)
{
    if (y < 0 || y >= H) {
        for (int x = 0; x < W; x++)
            mn[x] = INFINITY, mx[x] = -INFINITY;
        return;
    }
    const float *d = depth + (size_t)y * (size_t)W;
    for (int x = 0; x < W; x++)
        t[x] = d[x] > 0 ? d[x] : INFINITY;
    if (W == 1) {
        mn[0] = mx[0] = t[0];
        return;
    }
    mn[0] = fminf(t[0], t[1]), mx[0] = fmaxf(t[0], t[1]);
    for (int x = 1; x < W - 1; x++) { /* branch-free: the compiler vectorises it */
        float a = t[x - 1], b = t[x], c = t[x + 1];
        float lo = a < b ? a : b, hi = a > b ? a : b;
        mn[x] = lo < c ? lo : c;
        mx[x] = hi > c ? hi : c;
    }
    mn[W - 1] = fminf(t[W - 2], t[W - 1]), mx[W - 1] = fmaxf(t[W - 2], t[W - 1]);
}

size_t depth_edges_mark(const float *depth, int W, int H, double setting, double pixel, float *near, float *far,
                        float *rows)
{
    const size_t n = (size_t)W * (size_t)H;
    if (!(setting > 0) && setting != DEPTH_EDGE_SENSOR) {
        for (size_t i = 0; i < n; i++)
            near[i] = far[i] = 0;
        return 0;
    }
    /* three rows of horizontal ranges, rolling: slot r % 3 holds row r */
    float *mn[3] = {rows, rows + W, rows + 2 * (size_t)W};
    float *mx[3] = {rows + 3 * (size_t)W, rows + 4 * (size_t)W, rows + 5 * (size_t)W}, *t = rows + 6 * (size_t)W;
    /* flying needs hi - lo > 2 J, and J is never below this */
    const float span_min = (float)(2 * (setting > 0 ? setting : DEPTH_EDGE_FLOOR));
    const int model = !(setting > 0);
    const float fj = (float)setting, fk = (float)DEPTH_EDGE_K, ffloor = (float)DEPTH_EDGE_FLOOR,
                fslope = (float)(DEPTH_EDGE_SLOPE * pixel);
    size_t flying = 0;
    row_range(depth, W, H, -1, t, mn[2], mx[2]); /* row -1 in slot 2 (== -1 mod 3) */
    row_range(depth, W, H, 0, t, mn[0], mx[0]);
    for (int y = 0; y < H; y++) {
        const int a = (y + 2) % 3, b = y % 3, c = (y + 1) % 3; /* rows y-1, y, y+1 */
        row_range(depth, W, H, y + 1, t, mn[c], mx[c]);
        const float *d = depth + (size_t)y * (size_t)W;
        float *out = near + (size_t)y * (size_t)W, *outf = far + (size_t)y * (size_t)W;
        for (int x = 0; x < W; x++) {
            out[x] = outf[x] = 0;
            const float z = d[x];
            if (!(z > 0))
                continue;
            float lo = mn[a][x] < mn[b][x] ? mn[a][x] : mn[b][x];
            lo = mn[c][x] < lo ? mn[c][x] : lo;
            float hi = mx[a][x] > mx[b][x] ? mx[a][x] : mx[b][x];
            hi = mx[c][x] > hi ? mx[c][x] : hi;
            if (!(hi - lo > span_min))
                continue;
            float j = fj;
            if (model) {
                float e = z - 0.4f;
                j = fk * (0.0012f + 0.0019f * e * e);
                j = j > ffloor ? j : ffloor;
                j = j > fslope * z ? j : fslope * z;
            }
            if (z - lo > j && hi - z > j) {
                out[x] = lo;
                outf[x] = hi;
                flying++;
            }
        }
    }
    return flying;
}

void depth_edges_apply(float *depth, const float *near, size_t n, float trunc)
{
    for (size_t i = 0; i < n; i++)
        if (near[i] > 0) {
            float free_to = near[i] - trunc;
            depth[i] = -(free_to > FLT_MIN ? free_to : FLT_MIN);
        }
}

float *depth_edges_buffer(float **buf, size_t *cap, int W, int H)
{
    size_t need = 2 * (size_t)W * (size_t)H + 7 * (size_t)W;
    if (need > *cap) {
        float *b = realloc(*buf, need * sizeof *b);
        if (!b)
            return NULL;
        *buf = b;
        *cap = need;
    }
    return *buf;
}
