/* The depth edge filter (docs/drivers.md "Depth edge filter", grid/depth_edges.h) on frames
 * rendered here: a camera (identity rotation, pinhole fx = fy = 525, 160 x 120) looks along
 * world +z at a wall, with a box or a 1 cm pole in front of it. A pixel's depth is the mean of
 * 4 x 4 sub-pixel depths, so the pixels on a silhouette come out between the two surfaces, as
 * a real sensor's flying pixels do, plus the Kinect-like noise sigma(z) of the filter's model.
 *   - box 40 cm in front of a wall: a still pair of frames and two moving sequences. With the
 *     filter there is no occupied lattice point in space that every view sees as free (further
 *     than a tolerance from both true surfaces) and no more mesh components in the middle of
 *     the view than the same frames rendered without flying pixels give; without it
 *     (edge_filter 0) there are such points, and in the moving sequences extra components;
 *   - a 1 cm pole 30 cm in front of a wall at 1 m (5 pixels wide) and at 2.5 m (2 pixels),
 *     four noisy frames with the filter: every centimetre of the pole's visible length has
 *     occupied points and mesh vertices within a few millimetres of its axis;
 *   - a flying pixel's ray: points in front of its near depth minus the truncation become
 *     observed free, points up to its far depth get no evidence, points behind are hidden;
 *   - the classification itself on hand-made images (a step, a ramp, holes, fixed jumps), and
 *     on random small images against the rule of grid/depth_edges.h written out here;
 *   - options: edge_filter= on every source kind (0, off, on, METRES; bad values refused by
 *     name), defaults per kind (sim off, replay as recorded and on without it, tum on), and
 *     the recording's hint round-trips.
 * No timing assertions; temporary files are removed. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>
#include "drivers/record.h"
#include "drivers/source.h"
#include "grid/depth_edges.h"
#include "grid/integrate.h"
#include "march/extractor.h"
#include "mesh/mesh.h"
#include "mesh/mesh_topology.h"
#include "sim/rng.h"

#define W 160
#define H 120
#define FX 525.0
#define CX 79.5
#define CY 59.5

typedef struct scene {
    double wall_z;                       /* the plane z = wall_z */
    int has_box;
    double box_lo[3], box_hi[3];
    int has_pole;                        /* a cylinder along world y */
    double pole_x, pole_z, pole_r, pole_y0, pole_y1;
} scene;

/* z-depth of the first surface along the ray from eye through the camera point (xn, yn, 1). */
static double trace(const scene *sc, const double eye[3], double xn, double yn)
{
    const double d[3] = {xn, yn, 1};
    double best = sc->wall_z - eye[2];
    if (sc->has_box) {
        double t0 = -INFINITY, t1 = INFINITY;
        for (int i = 0; i < 3; i++) {
            if (fabs(d[i]) < 1e-15) {
                if (eye[i] < sc->box_lo[i] || eye[i] > sc->box_hi[i])
                    t0 = INFINITY;
                continue;
            }
            double a = (sc->box_lo[i] - eye[i]) / d[i], b = (sc->box_hi[i] - eye[i]) / d[i];
            t0 = fmax(t0, fmin(a, b));
            t1 = fmin(t1, fmax(a, b));
        }
        if (t0 <= t1 && t0 > 0 && t0 < best)
            best = t0;
    }
    if (sc->has_pole) {
        double ox = eye[0] - sc->pole_x, oz = eye[2] - sc->pole_z;
        double a = xn * xn + 1, b = 2 * (xn * ox + oz), c = ox * ox + oz * oz - sc->pole_r * sc->pole_r;
        double disc = b * b - 4 * a * c;
        if (disc >= 0) {
            double t = (-b - sqrt(disc)) / (2 * a), y = eye[1] + t * yn;
            if (t > 0 && t < best && y >= sc->pole_y0 && y <= sc->pole_y1)
                best = t;
        }
    }
    return best;
}

/* One F32 frame from eye: mixed = 1 averages 4 x 4 sub-pixels (flying pixels on silhouettes),
 * 0 takes the pixel centre; noise = 1 adds sigma(z) Gaussian noise (seeded). */
static void render(const scene *sc, const double eye[3], int mixed, int noise, uint64_t seed, float *px)
{
    sim_rng r;
    sim_rng_seed(&r, seed, 1);
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++) {
            double z = 0;
            if (mixed) {
                for (int j = 0; j < 4; j++)
                    for (int i = 0; i < 4; i++)
                        z += trace(sc, eye, (u - 0.375 + 0.25 * i - CX) / FX, (v - 0.375 + 0.25 * j - CY) / FX);
                z /= 16;
            } else {
                z = trace(sc, eye, (u - CX) / FX, (v - CY) / FX);
            }
            double n = sim_rng_normal(&r); /* drawn either way: the same noise with and without mixing */
            if (noise)
                z += depth_edge_sigma(z) * n;
            px[v * W + u] = (float)z;
        }
}

static frame make_frame(const float *px, const double eye[3])
{
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_F32;
    f.width = W, f.height = H, f.stride = W * 4;
    f.data = (const uint8_t *)px;
    f.size = (size_t)W * H * 4;
    f.K = (frame_intrinsics){FX, FX, CX, CY};
    f.pose.R[0] = f.pose.R[4] = f.pose.R[8] = 1;
    memcpy(f.pose.t, eye, sizeof f.pose.t);
    return f;
}

/* A grid of spacing s (a small offset of the lattice) whose working volume is the box seen. */
static grid_t *make_grid(double s, double zmax)
{
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = s;
    xf.t[0] = 0.11 * s, xf.t[1] = 0.17 * s, xf.t[2] = 0.23 * s;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    assert_non_null(g);
    grid_set_min_weight(g, 2);
    double lo[3] = {-0.16, -0.12, 0.6}, hi[3] = {0.16, 0.12, zmax};
    int blo[3], bhi[3];
    grid_volume_from_world(g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    return g;
}

static integrator *make_integrator(double s, double edge)
{
    integrate_opts o;
    integrate_default_opts(&o, s);
    o.edge_filter = edge;
    integrator *it = integrator_new(&o);
    assert_non_null(it);
    return it;
}

static void fuse(integrator *it, grid_t *g, const float *px, const double eye[3], integrate_stats *st)
{
    frame f = make_frame(px, eye);
    char err[256];
    if (integrate_frame(it, g, &f, NULL, st, err, sizeof err))
        fail_msg("%s", err);
    if (!grid_check_bits(g))
        fail_msg("occupancy bits disagree with the values");
}

static uint32_t uf_find(uint32_t *p, uint32_t a)
{
    while (p[a] != a)
        a = p[a] = p[p[a]];
    return a;
}

/* Mesh components all of whose vertices lie in |x| < cx, |y| < cy (world): debris near the
 * middle of the view, away from the frustum's sides (whose edge effects are not at issue). */
static uint32_t central_components(const grid_t *g, double cx, double cy)
{
    mesh m;
    assert_int_equal(march_full(g, extractor_find("delaunay"), &m, NULL), 0);
    uint32_t *root = malloc((m.nv ? m.nv : 1) * sizeof *root);
    uint8_t *out = calloc(m.nv ? m.nv : 1, 1);
    assert_true(root && out);
    for (uint32_t i = 0; i < m.nv; i++)
        root[i] = i;
    for (uint32_t t = 0; t < m.nt; t++)
        for (int k = 1; k < 3; k++) {
            uint32_t a = uf_find(root, m.t[t][0]), b = uf_find(root, m.t[t][k]);
            if (a != b)
                root[a] = b;
        }
    for (uint32_t i = 0; i < m.nv; i++) {
        double p[3], w[3];
        vkey_to_lattice(m.v[i], p);
        xf_to_world(grid_xf(g), p, w);
        if (fabs(w[0]) >= cx || fabs(w[1]) >= cy)
            out[uf_find(root, i)] = 1;
    }
    uint32_t n = 0;
    for (uint32_t i = 0; i < m.nv; i++)
        n += uf_find(root, i) == i && !out[i];
    free(root);
    free(out);
    mesh_free(&m);
    return n;
}

static uint32_t components(const grid_t *g, mesh *keep)
{
    mesh m;
    assert_int_equal(march_full(g, extractor_find("delaunay"), &m, NULL), 0);
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    if (keep)
        *keep = m;
    else
        mesh_free(&m);
    return t.components;
}

/* Runs the block after g for every lattice point (x, y, z) of the working volume, w its world position. */
#define FOR_VOLUME_POINTS(g, ...)                                                                             \
    do {                                                                                                      \
        int blo_[3], bhi_[3];                                                                                 \
        assert_true(grid_volume(g, blo_, bhi_));                                                              \
        for (int z = blo_[2] * GRID_B; z < (bhi_[2] + 1) * GRID_B; z++)                                       \
            for (int y = blo_[1] * GRID_B; y < (bhi_[1] + 1) * GRID_B; y++)                                   \
                for (int x = blo_[0] * GRID_B + ((blo_[0] * GRID_B + y + z) & 1); x < (bhi_[0] + 1) * GRID_B; \
                     x += 2) {                                                                                \
                    double p_[3] = {x, y, z}, w[3];                                                           \
                    xf_to_world(grid_xf(g), p_, w);                                                           \
                    __VA_ARGS__                                                                               \
                }                                                                                             \
    } while (0)

static double box_distance(const scene *sc, const double w[3])
{
    double d2 = 0;
    for (int i = 0; i < 3; i++) {
        double e = fmax(sc->box_lo[i] - w[i], fmax(0, w[i] - sc->box_hi[i]));
        d2 += e * e;
    }
    return sqrt(d2);
}

/* Occupied points further than tol from the box that every view (eyes) sees at least tol in
 * front of the true (noise-free, unmixed) surface at their pixel: debris in free space. */
static int debris(const grid_t *g, const scene *sc, const double (*eyes)[3], int n_eyes, double tol)
{
    int count = 0;
    FOR_VOLUME_POINTS(g, {
        if (!grid_occupied(g, x, y, z) || box_distance(sc, w) <= tol)
            continue;
        int seen = 0, free_in_all = 1;
        for (int e = 0; e < n_eyes; e++) {
            double c[3] = {w[0] - eyes[e][0], w[1] - eyes[e][1], w[2] - eyes[e][2]};
            if (c[2] <= 0)
                continue;
            long u = lround(FX * c[0] / c[2] + CX), v = lround(FX * c[1] / c[2] + CY);
            if (u < 0 || v < 0 || u >= W || v >= H)
                continue;
            seen = 1;
            double d = trace(sc, eyes[e], (u - CX) / FX, (v - CY) / FX);
            free_in_all &= d - c[2] > tol;
        }
        count += seen && free_in_all;
    });
    return count;
}

/* ---- box in front of a wall ---- */

static void box_scene(scene *sc)
{
    memset(sc, 0, sizeof *sc);
    sc->wall_z = 1.2;
    sc->has_box = 1;
    const double lo[3] = {-0.05, -0.04, 0.8}, hi[3] = {0.05, 0.04, 0.9};
    memcpy(sc->box_lo, lo, sizeof lo);
    memcpy(sc->box_hi, hi, sizeof hi);
}

typedef struct box_result {
    int debris;         /* occupied points in space every view sees free */
    uint32_t comps;     /* mesh components in the middle of the view */
    uint64_t filtered;  /* pixels the filter found flying */
} box_result;

/* The frames from eyes (x, y, 0) fused at 5 mm spacing with the given filter; mixed: with
 * flying pixels. */
static box_result box_run(const double (*eyes)[3], int n, double edge, int mixed)
{
    const double s = 0.005;
    scene sc;
    box_scene(&sc);
    grid_t *g = make_grid(s, 1.3);
    integrator *it = make_integrator(s, edge);
    float *px = malloc((size_t)W * H * sizeof *px);
    assert_non_null(px);
    integrate_stats st = {0};
    for (int k = 0; k < n; k++) {
        render(&sc, eyes[k], mixed, 1, 40 + (uint64_t)k, px);
        fuse(it, g, px, eyes[k], &st);
    }
    box_result r = {debris(g, &sc, eyes, n, 0.015 + 2 * s), central_components(g, 0.1, 0.08), st.edge_pixels};
    free(px);
    integrator_free(it);
    grid_free(g);
    return r;
}

static void box_case(const char *name, const double (*eyes)[3], int n, int want_debris, int want_comps)
{
    box_result clean = box_run(eyes, n, 0, 0);                 /* no flying pixels, no filter */
    box_result off = box_run(eyes, n, 0, 1);                   /* flying pixels, edge_filter=0 */
    box_result on = box_run(eyes, n, DEPTH_EDGE_SENSOR, 1);    /* flying pixels, the filter */
    print_message("box, %s: debris points / components: clean %d / %u; flying, filter off %d / %u; on %d / %u "
                  "(%llu pixels filtered)\n",
                  name, clean.debris, clean.comps, off.debris, off.comps, on.debris, on.comps,
                  (unsigned long long)on.filtered);
    assert_int_equal(clean.debris, 0);
    assert_int_equal(off.filtered, 0);
    assert_true(on.filtered > 0);
    /* without the filter the flying pixels leave debris: the test can see it */
    if (want_debris)
        assert_true(off.debris > 0);
    if (want_comps)
        assert_true(off.comps > clean.comps);
    /* with it: none, and no extra component */
    assert_int_equal(on.debris, 0);
    assert_true(on.comps <= clean.comps);
}

/* A still camera, two frames: the flying pixels' surface evidence sits between box and wall. */
static void box_pair(void **state)
{
    (void)state;
    static const double eyes[2][3] = {{0, 0, 0}, {0, 0, 0}};
    box_case("still pair", eyes, 2, 1, 0);
}

/* A camera that dwells and moves: the later views carve the space around the debris, which
 * is left as small components in free space. */
static void box_moving(void **state)
{
    (void)state;
    static const double slow[6][3] = {{0, 0, 0}, {0.003, 0, 0}, {0.006, 0, 0}, {0.009, 0, 0}, {0.03, 0.02, 0},
                                      {0.06, 0.04, 0}};
    box_case("slow then fast", slow, 6, 1, 1);
    static const double dwell[4][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0.05, 0.03, 0}};
    box_case("dwell then move", dwell, 4, 1, 1);
}

/* ---- a 1 cm pole at 1 m ---- */

/* A 1 cm pole at pole_z (its pixels: 1 cm x 525 / pole_z wide) 30 cm in front of a wall. */
static void pole_case(double pole_z)
{
    const double s = 0.004;
    scene sc;
    memset(&sc, 0, sizeof sc);
    sc.wall_z = pole_z + 0.3;
    sc.has_pole = 1;
    sc.pole_x = 0, sc.pole_z = pole_z, sc.pole_r = 0.005, sc.pole_y0 = -0.3, sc.pole_y1 = 0.3;
    grid_t *g = make_grid(s, sc.wall_z + 0.06);
    integrator *it = make_integrator(s, DEPTH_EDGE_SENSOR);
    float *px = malloc((size_t)W * H * sizeof *px);
    assert_non_null(px);
    integrate_stats st = {0};
    for (int k = 0; k < 4; k++) {
        double eye[3] = {-0.03 + 0.02 * k, 0.005 * k, 0};
        render(&sc, eye, 1, 1, 70 + (uint64_t)k, px);
        fuse(it, g, px, eye, &st);
    }
    assert_true(st.edge_pixels > 0); /* the pole's silhouette pixels were flying */
    /* per centimetre of the pole's length in view (|y| < 8 cm): occupied points and mesh
     * vertices within the radius plus a lattice step of the axis */
    enum { BINS = 16 };
    int occ[BINS] = {0}, vert[BINS] = {0};
    const double reach = sc.pole_r + 1.5 * s;
    FOR_VOLUME_POINTS(g, {
        double rx = w[0] - sc.pole_x, rz = w[2] - sc.pole_z;
        int bin = (int)floor((w[1] + 0.08) / 0.01);
        if (bin >= 0 && bin < BINS && rx * rx + rz * rz <= reach * reach && grid_occupied(g, x, y, z))
            occ[bin]++;
    });
    mesh m;
    components(g, &m);
    for (uint32_t i = 0; i < m.nv; i++) {
        double p[3], w[3];
        vkey_to_lattice(m.v[i], p);
        xf_to_world(grid_xf(g), p, w);
        double rx = w[0] - sc.pole_x, rz = w[2] - sc.pole_z;
        int bin = (int)floor((w[1] + 0.08) / 0.01);
        if (bin >= 0 && bin < BINS && rx * rx + rz * rz <= reach * reach)
            vert[bin]++;
    }
    mesh_free(&m);
    int bins_occ = 0, bins_vert = 0;
    for (int b = 0; b < BINS; b++)
        bins_occ += occ[b] > 0, bins_vert += vert[b] > 0;
    print_message("pole at %.1f m: %llu pixels filtered; %d of %d cm with occupied points at the axis, %d with mesh "
                  "vertices\n",
                  pole_z, (unsigned long long)st.edge_pixels, bins_occ, BINS, bins_vert);
    assert_int_equal(bins_occ, BINS);
    assert_int_equal(bins_vert, BINS);
    free(px);
    integrator_free(it);
    grid_free(g);
}

static void pole_kept(void **state)
{
    (void)state;
    pole_case(1.0); /* 5 pixels wide */
    pole_case(2.5); /* 2 pixels: every pixel of it has the jump in its 3 x 3 neighbourhood */
}

/* ---- what a flying pixel still says ---- */

/* Left at 0.8 m, right at 1.2 m, column 80 between them at 1.0 m: flying. */
static void step_image(float *px)
{
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            px[v * W + u] = u < 80 ? 0.8f : u == 80 ? 1.0f : 1.2f;
}

static void flying_pixel_free_space(void **state)
{
    (void)state;
    const double s = 0.005, T = 0.015, eye[3] = {0, 0, 0};
    float *px = malloc((size_t)W * H * sizeof *px);
    assert_non_null(px);
    step_image(px);
    grid_t *g = make_grid(s, 1.3);
    integrator *it = make_integrator(s, DEPTH_EDGE_SENSOR);
    integrate_stats st = {0};
    fuse(it, g, px, eye, &st);
    fuse(it, g, px, eye, &st); /* twice: min_weight 2 */
    assert_int_equal(st.edge_pixels, 2 * H);
    int in_front = 0, free_ok = 0, band = 0, untouched = 0, behind = 0, hidden = 0;
    FOR_VOLUME_POINTS(g, {
        long u = lround(FX * w[0] / w[2] + CX), v = lround(FX * w[1] / w[2] + CY);
        if (u != 80 || v < 2 || v >= H - 2)
            continue;
        if (w[2] < 0.8 - T - 2 * s && w[2] > 0.62) { /* in front of the near depth minus T */
            in_front++;
            free_ok += grid_get_weight(g, x, y, z) >= 2 && grid_get(g, x, y, z) == -GRID_V_MAX;
        } else if (w[2] > 0.8 - T + 0.5 * s && w[2] < 1.2 - 0.5 * s) { /* no evidence */
            band++;
            untouched += grid_get_weight(g, x, y, z) == 0 && grid_get(g, x, y, z) == 0;
        } else if (w[2] > 1.2 + 0.5 * s && w[2] < 1.29) { /* behind the far side: hidden */
            behind++;
            hidden += grid_get_weight(g, x, y, z) == 0 && grid_get(g, x, y, z) == 1;
        }
    });
    print_message("flying column: %d of %d points in front observed free, %d of %d between untouched, %d of "
                  "%d behind hidden\n",
                  free_ok, in_front, untouched, band, hidden, behind);
    assert_true(in_front > 20);
    assert_int_equal(free_ok, in_front);
    assert_true(band > 20);
    assert_int_equal(untouched, band);
    assert_true(behind > 5);
    assert_int_equal(hidden, behind);
    /* the same image unfiltered: the columns are a surface at 1 m */
    grid_t *g2 = make_grid(s, 1.3);
    integrator *it2 = make_integrator(s, 0);
    fuse(it2, g2, px, eye, NULL);
    fuse(it2, g2, px, eye, NULL);
    int occupied = 0;
    FOR_VOLUME_POINTS(g2, {
        long u = lround(FX * w[0] / w[2] + CX);
        if (u == 80 && fabs(w[2] - 1.0) < s && grid_occupied(g2, x, y, z))
            occupied++;
    });
    assert_true(occupied > 0);
    integrator_free(it2);
    grid_free(g2);
    free(px);
    integrator_free(it);
    grid_free(g);
}

/* ---- the classification ---- */

static void classification(void **state)
{
    (void)state;
    float *px = malloc((size_t)W * H * sizeof *px), *near = malloc((size_t)W * H * sizeof *near),
          *far = malloc((size_t)W * H * sizeof *far), *rows = malloc(7 * W * sizeof *rows);
    assert_true(px && near && far && rows);
    /* the step: exactly the middle column flies, its near depth is 0.8 */
    step_image(px);
    assert_int_equal(depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / FX, near, far, rows), H);
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            assert_true(u == 80 ? near[v * W + u] == 0.8f && far[v * W + u] == 1.2f
                                : near[v * W + u] == 0 && far[v * W + u] == 0);
    /* a fixed jump larger than the middle's distance to either side: nothing flies */
    assert_int_equal(depth_edges_mark(px, W, H, 0.25, 1 / FX, near, far, rows), 0);
    assert_int_equal(depth_edges_mark(px, W, H, 0.15, 1 / FX, near, far, rows), H);
    assert_int_equal(depth_edges_mark(px, W, H, 0, 1 / FX, near, far, rows), 0);
    /* a steep ramp (9 mm a pixel at 1 m, under J = 1 cm): nothing flies */
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            px[v * W + u] = 1.0f + 0.009f * (float)u;
    assert_int_equal(depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / FX, near, far, rows), 0);
    /* a ramp of 2 cm a pixel from 0.8 m: with the pixels of fx = 140 (5.7 mm wide at 0.8 m: 74
     * degrees from the normal) a surface, J = 3.7 pixel widths; with fx = 525 (1.5 mm: 86
     * degrees) flying wherever 2 cm exceeds J (up to about 1.9 m) */
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            px[v * W + u] = 0.8f + 0.02f * (float)u;
    assert_int_equal(depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / 140.0, near, far, rows), 0);
    size_t steep = depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / FX, near, far, rows);
    print_message("the 2 cm a pixel ramp at fx = 525: %zu of %d pixels flying\n", steep, W * H);
    assert_true(steep > (size_t)(W * H) / 4);
    /* a no-return neighbour is the far end: between the near side and a hole is flying; beside
     * a hole with no nearer neighbour (the hole's far side, a hole in a flat region, a pixel
     * at the near end) is kept; the image border is no neighbour */
    step_image(px);
    for (int v = 0; v < H; v++)
        px[v * W + 81] = 0, px[v * W + 120] = 0, px[v * W + 40] = 0;
    px[W * 5 + 10] = 0.5f;
    assert_int_equal(depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / FX, near, far, rows), H);
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            assert_true(u == 80 ? near[v * W + u] == 0.8f && far[v * W + u] == INFINITY : near[v * W + u] == 0);
    /* a hole between the two sides (a sensor's shadow): nothing flies */
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            px[v * W + u] = u == 80 ? 0 : u < 80 ? 0.8f : 1.2f;
    assert_int_equal(depth_edges_mark(px, W, H, DEPTH_EDGE_SENSOR, 1 / FX, near, far, rows), 0);
    /* the model */
    assert_true(fabs(depth_edge_sigma(1.0) - (0.0012 + 0.0019 * 0.36)) < 1e-12);
    assert_true(depth_edge_jump(DEPTH_EDGE_SENSOR, 1.0, 1 / FX) == DEPTH_EDGE_FLOOR);
    assert_true(fabs(depth_edge_jump(DEPTH_EDGE_SENSOR, 3.0, 1 / FX) - 4 * (0.0012 + 0.0019 * 6.76)) < 1e-12);
    assert_true(fabs(depth_edge_jump(DEPTH_EDGE_SENSOR, 1.0, 1 / 140.0) - 3.7 / 140) < 1e-12);
    assert_true(depth_edge_jump(0.03, 3.0, 1 / 140.0) == 0.03);
    free(px);
    free(near);
    free(far);
    free(rows);
}

/* Random small images (1..33 wide, 1..8 high, holes, depths a jump apart or close to J)
 * against the rule of grid/depth_edges.h written out here: the 3x3 neighbourhood inside the
 * image, a hole the far end, J(z) = max(4 sigma(z), 1 cm, 3.7 z p) or the fixed jump. Pixels
 * within 0.1 mm of a threshold are not compared (float against double). */
static double rule_jump(double setting, double z, double p)
{
    if (setting > 0)
        return setting;
    double sig = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4), j = 4 * sig;
    j = j > 0.01 ? j : 0.01;
    return j > 3.7 * z * p ? j : 3.7 * z * p;
}

static void classification_brute_force(void **state)
{
    (void)state;
    static const float wide[] = {0, 0.8f, 1.0f, 1.2f, 2.94f, 3.0f, 3.06f}, close[] = {0, 2.94f, 3.0f, 3.06f};
    static const int ws[] = {1, 2, 3, 4, 9, 33}, hs[] = {1, 2, 3, 5, 8};
    static const double settings[][2] = {{DEPTH_EDGE_SENSOR, 1 / 525.0}, {DEPTH_EDGE_SENSOR, 1 / 140.0},
                                         {0.15, 1 / 525.0}, {0.05, 1 / 140.0}};
    enum { MAXN = 33 * 8 };
    float px[MAXN], near[MAXN], far[MAXN], rows[7 * 33];
    sim_rng rng;
    sim_rng_seed(&rng, 7, 0);
    long compared = 0, flying = 0, skipped = 0;
    for (int rep = 0; rep < 400; rep++) {
        const int w = ws[rep % 6], h = hs[(rep / 6) % 5], pal = (rep / 30) % 2;
        const double *set = settings[(rep / 60) % 4];
        for (int i = 0; i < w * h; i++) {
            int c = (int)(sim_rng_uniform(&rng) * (pal ? 4 : 7));
            px[i] = pal ? close[c] : wide[c];
        }
        size_t n = depth_edges_mark(px, w, h, set[0], set[1], near, far, rows);
        size_t want = 0;
        const long skipped_before = skipped;
        for (int v = 0; v < h; v++)
            for (int u = 0; u < w; u++) {
                const double z = px[v * w + u];
                double lo = INFINITY, hi = -INFINITY;
                for (int y = v - 1; y <= v + 1; y++)
                    for (int x = u - 1; x <= u + 1; x++)
                        if (x >= 0 && x < w && y >= 0 && y < h) {
                            double d = px[y * w + x] > 0 ? px[y * w + x] : INFINITY;
                            lo = d < lo ? d : lo;
                            hi = d > hi ? d : hi;
                        }
                const double j = z > 0 ? rule_jump(set[0], z, set[1]) : 0;
                const int fly = z > 0 && z - lo > j && hi - z > j;
                want += (size_t)fly;
                if (z > 0 && (fabs(z - lo - j) < 1e-4 || fabs(hi - z - j) < 1e-4)) {
                    skipped++;
                    continue;
                }
                compared++;
                flying += fly;
                const float gn = near[v * w + u], gf = far[v * w + u];
                if (fly ? !(gn == (float)lo && gf == (float)hi) : !(gn == 0 && gf == 0))
                    fail_msg("rep %d (%dx%d, setting %g, p %g) pixel (%d, %d) at %g: marked [%g, %g], rule says %s "
                             "[%g, %g]",
                             rep, w, h, set[0], set[1], u, v, z, (double)gn, (double)gf, fly ? "flying" : "kept", lo,
                             hi);
            }
        if (skipped == skipped_before)
            assert_int_equal(n, want);
    }
    print_message("brute force: %ld pixels compared (%ld flying), %ld at a threshold\n", compared, flying, skipped);
    assert_true(flying > 1000 && compared - flying > 1000);
    assert_true(skipped * 100 < compared);
}

/* ---- options ---- */

static double opened_edge(const char *uri)
{
    char err[512];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s: %s", uri, err);
    double e = s->edge_filter;
    source_close(s);
    return e;
}

static void refused(const char *uri, const char *want)
{
    char err[512] = "";
    source *s = source_open(uri, err, sizeof err);
    if (s)
        fail_msg("%s was accepted", uri);
    if (!strstr(err, want))
        fail_msg("%s: '%s' does not say '%s'", uri, err, want);
}

static void write_recording(const char *path, const record_hints *h)
{
    char err[256];
    record_writer *w = record_writer_open_hints(path, 0, h, err, sizeof err);
    if (!w)
        fail_msg("%s", err);
    static uint16_t px[4 * 3];
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_Z16;
    f.width = 4, f.height = 3, f.stride = 8, f.size = sizeof px, f.data = (const uint8_t *)px;
    f.K = (frame_intrinsics){4, 4, 1.5, 1};
    f.pose.R[0] = f.pose.R[4] = f.pose.R[8] = 1;
    f.layer = -1;
    assert_int_equal(record_writer_write(w, &f, err, sizeof err), 0);
    assert_int_equal(record_writer_close(w, err, sizeof err), 0);
}

/* the options test's temporary folder, removed by its teardown even when an assertion fails */
static char g_dir[64];

static void remove_in(const char *dir, const char *name)
{
    char p[200];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    unlink(p);
}

static int options_teardown(void **state)
{
    (void)state;
    if (g_dir[0]) {
        remove_in(g_dir, "a.fccrec");
        remove_in(g_dir, "tum/depth.txt");
        char tum[100];
        snprintf(tum, sizeof tum, "%s/tum", g_dir);
        rmdir(tum);
        rmdir(g_dir);
        g_dir[0] = 0;
    }
    return 0;
}

static void options(void **state)
{
    (void)state;
    const char *sim = "sim:scene=ball,frames=1,fps=0,width=8,height=6";
    char uri[600];
    assert_true(opened_edge(sim) == 0); /* sim: off (sim_edge_filter_default) */
    snprintf(uri, sizeof uri, "%s,edge_filter=on", sim);
    assert_true(opened_edge(uri) == SOURCE_EDGE_SENSOR);
    snprintf(uri, sizeof uri, "%s,edge_filter=0", sim);
    assert_true(opened_edge(uri) == 0);
    snprintf(uri, sizeof uri, "%s,edge_filter=off", sim);
    assert_true(opened_edge(uri) == 0);
    snprintf(uri, sizeof uri, "%s,edge_filter=0.025", sim);
    assert_true(opened_edge(uri) == 0.025);
    snprintf(uri, sizeof uri, "%s,edge_filter=0.0300004", sim); /* to the micrometre */
    assert_true(opened_edge(uri) == 0.03);
    snprintf(uri, sizeof uri, "sim:scene=ball,mode=slices,frames=1,fps=0,edge_filter=on");
    assert_true(opened_edge(uri) == SOURCE_EDGE_SENSOR);
    static const char *const bad[] = {"1", "-0.1", "0.6", "x", "", "on1", "nan", "1e-9"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        snprintf(uri, sizeof uri, "%s,edge_filter=%s", sim, bad[i]);
        refused(uri, "edge_filter=");
    }
    /* every depth source takes the key (the device ones fail at their device, not at it) */
    refused("v4l2:/nonexistent/video9,edge_filter=0", "/nonexistent/video9");
    refused("v4l2:/nonexistent/video9,edge_filter=bogus", "edge_filter=bogus");
    refused("usb:kinect,edge_filter=bogus", "edge_filter=bogus");
    refused("libcamera:nocam,edge_filter=bogus", "edge_filter=bogus");
    char e1[512] = "";
    assert_null(source_open("usb:kinect,edge_filter=0.02", e1, sizeof e1));
    assert_null(strstr(e1, "unknown option"));
    assert_null(source_open("libcamera:nocam,edge_filter=off", e1, sizeof e1));
    assert_null(strstr(e1, "unknown option"));
    refused("sim:scene=ball,edge_filtr=0", "edge_filter"); /* a typo lists the key */

    char dir[] = "/tmp/fccmesh-edge-XXXXXX";
    assert_non_null(mkdtemp(dir));
    snprintf(g_dir, sizeof g_dir, "%s", dir);
    char path[300], tum[300], txt[400];
    /* tum: on */
    snprintf(tum, sizeof tum, "%s/tum", dir);
    assert_int_equal(mkdir(tum, 0700), 0);
    snprintf(txt, sizeof txt, "%s/depth.txt", tum);
    FILE *f = fopen(txt, "w");
    assert_non_null(f);
    fputs("# no frames\n", f);
    fclose(f);
    snprintf(uri, sizeof uri, "tum:%s", tum);
    assert_true(opened_edge(uri) == SOURCE_EDGE_SENSOR);
    snprintf(uri, sizeof uri, "tum:%s,edge_filter=0", tum);
    assert_true(opened_edge(uri) == 0);
    /* replay: without a hint on; with one as recorded; the key overrides */
    record_hints h;
    memset(&h, 0, sizeof h);
    snprintf(path, sizeof path, "%s/a.fccrec", dir);
    write_recording(path, &h);
    snprintf(uri, sizeof uri, "replay:%s", path);
    assert_true(opened_edge(uri) == SOURCE_EDGE_SENSOR);
    snprintf(uri, sizeof uri, "replay:%s,edge_filter=0", path);
    assert_true(opened_edge(uri) == 0);
    const double values[] = {0, SOURCE_EDGE_SENSOR, 0.025, 0.5};
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        h.has_edge_filter = 1;
        h.edge_filter = values[i];
        write_recording(path, &h);
        char err[256];
        record_reader *rd = record_reader_open(path, err, sizeof err);
        assert_non_null(rd);
        record_hints back;
        record_reader_hints(rd, &back);
        record_reader_close(rd);
        assert_int_equal(back.has_edge_filter, 1);
        assert_true(back.edge_filter == values[i]);
        snprintf(uri, sizeof uri, "replay:%s", path);
        assert_true(opened_edge(uri) == values[i]);
        snprintf(uri, sizeof uri, "replay:%s,edge_filter=on", path);
        assert_true(opened_edge(uri) == SOURCE_EDGE_SENSOR);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(classification),
        cmocka_unit_test(classification_brute_force),
        cmocka_unit_test_teardown(options, options_teardown),
        cmocka_unit_test(flying_pixel_free_space),
        cmocka_unit_test(box_pair),
        cmocka_unit_test(box_moving),
        cmocka_unit_test(pole_kept),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
