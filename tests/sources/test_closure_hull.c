/* The closure hull (docs/depth-fusion.md, "Closure: hidden space inside the hull of what was
 * measured"), on simulated scans whose misses are no evidence (dropout > 0: no_return_free
 * off, a pixel with no return carves nothing):
 *   - one orbit of a ball at 25 degrees elevation: the closed mesh is one closed 2-manifold
 *     component of Euler characteristic 2 within 1 spacing (mean) of the true ball; with the
 *     working-volume closure the shadow makes it many spacings;
 *   - H is a pure function of the grid: grid_check_bits (bits and hull maxima) after every
 *     frame, the incremental mesher equals march_full after every frame (so every change of H
 *     reported its flips), a saved and reloaded grid has the same bits and mesh, and so does
 *     switching the closure back and forth;
 *   - every side seen (golden spiral views, and the sim source's path=sphere on its own
 *     volume): mean error <= 0.1 spacing, one component (with the volume closure: 22 and 30
 *     spacings, 22 and 140 components);
 *   - an oracle: the rule evaluated per point with the k-DOP computed from scratch (its own
 *     26 directions) equals the grid's bits, during a scan, after direct writes that grow and
 *     shrink H, and after a change of the minimum weight;
 *   - H shrinks past stale block bounds: two outliers below a torus, the inner one carved
 *     before the outer one, H back to the torus's (grid_check_bits after every frame).
 * The views and the distance oracle are the test's own (sim_scene_sdf is the analytic
 * surface). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/source.h"
#include "grid/grid_file.h"
#include "grid/integrate.h"
#include "march/extractor.h"
#include "march/incremental.h"
#include "mesh/mesh_topology.h"
#include "sim/depth_camera.h"
#include "sim/rng.h"

#define S 0.02
#define W 160
#define H 120

typedef struct scan {
    sim_scene sc;
    grid_t *g;
    integrator *it;
    sim_camera cam;
    uint16_t px[W * H];
} scan;

/* A scene, a grid at a random rotation and offset of the lattice, the scene's box grown by
 * margin as the working volume, and an integrator for which a miss is no evidence. */
static scan *scan_open(const char *scene, double R, double r, uint64_t seed, double margin)
{
    scan *s = calloc(1, sizeof *s);
    assert_non_null(s);
    char err[256];
    sim_scene_params p = {R, r};
    if (sim_scene_make(&s->sc, scene, &p, err, sizeof err))
        fail_msg("%s", err);
    sim_rng rng;
    sim_rng_seed(&rng, seed, 3);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = S;
    xf_set_rotation_deg(&xf, 360 * sim_rng_uniform(&rng), 360 * sim_rng_uniform(&rng), 360 * sim_rng_uniform(&rng));
    for (int i = 0; i < 3; i++)
        xf.t[i] = S * sim_rng_uniform(&rng);
    s->g = grid_new(LATTICE_FCC, &xf);
    assert_non_null(s->g);
    grid_set_min_weight(s->g, 2);
    double lo[3], hi[3];
    for (int i = 0; i < 3; i++)
        lo[i] = s->sc.lo[i] - margin, hi[i] = s->sc.hi[i] + margin;
    int blo[3], bhi[3];
    grid_volume_from_world(s->g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(s->g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, S);
    o.no_return_free = 0; /* misses are no evidence */
    s->it = integrator_new(&o);
    assert_non_null(s->it);
    sim_camera_default_intrinsics(&s->cam, W, H);
    s->cam.max_range = 10;
    s->cam.dropout = 0.001;
    s->cam.seed = 17;
    return s;
}

static void scan_close(scan *s)
{
    grid_free(s->g);
    integrator_free(s->it);
    free(s);
}

/* Frame k of n on one orbit at `elev` degrees, distance dist from the centre. */
static void orbit_view(scan *s, int k, int n, double dist, double elev)
{
    double a = 2 * M_PI * k / n, e = elev * M_PI / 180;
    double eye[3] = {s->sc.centre[0] + dist * cos(e) * cos(a), s->sc.centre[1] + dist * cos(e) * sin(a),
                     s->sc.centre[2] + dist * sin(e)};
    assert_int_equal(sim_camera_look_at(&s->cam, eye, s->sc.centre), 0);
    sim_camera_render(&s->cam, &s->sc, 0, (uint64_t)k, s->px);
}

/* View k of n: a golden-spiral point on a sphere of radius dist around the centre. */
static void sphere_view(scan *s, int k, int n, double dist)
{
    double zc = 1 - (2 * k + 1.0) / n, rr = sqrt(1 - zc * zc), a = k * 2.399963229728653;
    double eye[3] = {s->sc.centre[0] + dist * rr * cos(a), s->sc.centre[1] + dist * rr * sin(a),
                     s->sc.centre[2] + dist * zc};
    assert_int_equal(sim_camera_look_at(&s->cam, eye, s->sc.centre), 0);
    sim_camera_render(&s->cam, &s->sc, 0, (uint64_t)k, s->px);
}

/* Integrate the view just rendered; the bits and the hull agree with the values after it. */
static void integrate_view(scan *s, flip_list *flips)
{
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_Z16;
    f.width = W, f.height = H, f.stride = 2 * W;
    f.data = (const uint8_t *)s->px;
    f.size = sizeof s->px;
    f.K = (frame_intrinsics){s->cam.fx, s->cam.fy, s->cam.cx, s->cam.cy};
    memcpy(f.pose.R, s->cam.R, sizeof f.pose.R);
    memcpy(f.pose.t, s->cam.t, sizeof f.pose.t);
    char err[256];
    if (integrate_frame(s->it, s->g, &f, flips, NULL, err, sizeof err))
        fail_msg("%s", err);
    if (!grid_check_bits(s->g))
        fail_msg("occupancy bits or closure hull disagree with the values after a frame");
}

static void key_world(const grid_t *g, vkey k, double w[3])
{
    double p[3];
    vkey_to_lattice(k, p);
    xf_to_world(grid_xf(g), p, w);
}

/* Area-weighted mean |sdf| (in spacings) over centroid and edge-midpoint samples; the area
 * (square metres) to *area. */
static double mean_error(const scan *s, const mesh *m, double *area_out)
{
    double sum = 0, area = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        double P[3][3];
        for (int j = 0; j < 3; j++)
            key_world(s->g, m->v[m->t[i][j]], P[j]);
        double e1[3], e2[3];
        for (int a = 0; a < 3; a++)
            e1[a] = P[1][a] - P[0][a], e2[a] = P[2][a] - P[0][a];
        double c[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        double A = 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        static const double bary[4][3] = {{1 / 3.0, 1 / 3.0, 1 / 3.0}, {0.5, 0.5, 0}, {0, 0.5, 0.5}, {0.5, 0, 0.5}};
        for (int q = 0; q < 4; q++) {
            double w[3];
            for (int a = 0; a < 3; a++)
                w[a] = bary[q][0] * P[0][a] + bary[q][1] * P[1][a] + bary[q][2] * P[2][a];
            sum += A * fabs(sim_scene_sdf(&s->sc, w, 0)) / S;
        }
        area += A;
    }
    if (area_out)
        *area_out = area;
    return area > 0 ? sum / (4 * area) : INFINITY;
}

/* The closed mesh of the grid: its topology and mean error. */
static double measure(const scan *s, mesh_topology *tp, double *area)
{
    mesh m;
    assert_int_equal(march_full(s->g, extractor_find("delaunay"), &m, NULL), 0);
    assert_int_equal(mesh_topology_compute(&m, tp), 0);
    double e = mean_error(s, &m, area);
    mesh_free(&m);
    return e;
}

/* ---- the oracle: the rule per point, the k-DOP from scratch ------------------------------ */

/* The 26 directions (a, b, c) in {-1, 0, 1}^3 \ 0, listed here independently of the grid. */
static int oracle_dirs(int d[26][3])
{
    int n = 0;
    for (int a = -1; a <= 1; a++)
        for (int b = -1; b <= 1; b++)
            for (int c = -1; c <= 1; c++)
                if (a || b || c)
                    d[n][0] = a, d[n][1] = b, d[n][2] = c, n++;
    return n;
}

/* Every lattice point of every block: occupied iff observed with v > 0, or unknown and hidden
 * inside the working volume and (hull) inside the k-DOP of all observed-occupied points. The
 * number of points that disagree with grid_occupied. */
static uint64_t oracle_mismatches(const grid_t *g, int hull)
{
    int d[26][3];
    const int K = oracle_dirs(d);
    int64_t h[26];
    for (int k = 0; k < K; k++)
        h[k] = INT64_MIN;
    const unsigned mw = grid_min_weight(g);
    int any = 0;
    for (size_t i = 0; i < grid_block_count(g); i++) {
        const grid_block *b = grid_block_at(g, i);
        for (int j = 0; j < GRID_B_VOL; j++) {
            if (b->w[j] < mw || b->v[j] <= 0)
                continue;
            int64_t p[3] = {b->b[0] * GRID_B + (j & 15), b->b[1] * GRID_B + (j >> 4 & 15), b->b[2] * GRID_B + (j >> 8)};
            for (int k = 0; k < K; k++) {
                int64_t s = d[k][0] * p[0] + d[k][1] * p[1] + d[k][2] * p[2];
                h[k] = s > h[k] ? s : h[k];
            }
            any = 1;
        }
    }
    int vlo[3], vhi[3];
    const int has_vol = grid_volume(g, vlo, vhi);
    uint64_t bad = 0;
    for (size_t i = 0; i < grid_block_count(g); i++) {
        const grid_block *b = grid_block_at(g, i);
        int inv = has_vol;
        for (int a = 0; a < 3; a++)
            inv = inv && b->b[a] >= vlo[a] && b->b[a] <= vhi[a];
        for (int j = 0; j < GRID_B_VOL; j++) {
            int p[3] = {b->b[0] * GRID_B + (j & 15), b->b[1] * GRID_B + (j >> 4 & 15), b->b[2] * GRID_B + (j >> 8)};
            if (!lattice_is_point(LATTICE_FCC, p[0], p[1], p[2]))
                continue;
            const int v = b->v[j], w = b->w[j];
            int occ;
            if (w >= (int)mw) {
                occ = v > 0;
            } else {
                occ = inv && (w ? v > -GRID_V_MAX : v > 0);
                if (occ && hull) {
                    occ = any;
                    for (int k = 0; occ && k < K; k++)
                        occ = (int64_t)d[k][0] * p[0] + (int64_t)d[k][1] * p[1] + (int64_t)d[k][2] * p[2] <= h[k];
                }
            }
            bad += occ != grid_occupied(g, p[0], p[1], p[2]);
        }
    }
    return bad;
}

/* The number of hidden unknown points of the volume outside the hull (the oracle's test is
 * exercised only if some exist). */
static uint64_t hidden_points(const grid_t *g)
{
    uint64_t n = 0;
    for (size_t i = 0; i < grid_block_count(g); i++) {
        const grid_block *b = grid_block_at(g, i);
        for (int j = 0; j < GRID_B_VOL; j++)
            n += b->in_volume && b->w[j] < grid_min_weight(g) && (b->w[j] ? b->v[j] > -GRID_V_MAX : b->v[j] > 0);
    }
    return n;
}

/* ---- tests ------------------------------------------------------------------------------- */

/* One orbit at 25 degrees: the hull closes the ball, the volume closes its shadow. */
static void partial_scan_follows_object(void **st)
{
    (void)st;
    double err[2], area[2];
    for (int c = 0; c < 2; c++) {
        scan *s = scan_open("ball", 0.25, 0, 21, 0.25);
        if (c)
            assert_int_equal(grid_set_closure(s->g, GRID_CLOSURE_VOLUME, NULL), 0);
        for (int k = 0; k < 24; k++) {
            orbit_view(s, k, 24, 1.2, 25);
            integrate_view(s, NULL);
        }
        mesh_topology tp;
        err[c] = measure(s, &tp, &area[c]);
        print_message("closure %s: mean error %.3f spacings, area %.4f m^2 (true %.4f), %u components, euler %lld\n",
                      c ? "volume" : "hull", err[c], area[c], 4 * M_PI * 0.25 * 0.25, tp.components,
                      (long long)tp.euler);
        assert_int_equal(tp.boundary_edges, 0);
        assert_true(tp.manifold);
        assert_true(tp.oriented);
        if (!c) {
            assert_int_equal(tp.components, 1);
            assert_int_equal(tp.euler, 2);
        }
        scan_close(s);
    }
    assert_true(err[0] <= 1.0);
    assert_true(err[1] >= 4.0);            /* the shadow, extruded to the volume's faces */
    assert_true(area[1] > 1.5 * area[0]);
}

/* The mesher's held mesh is march_full of the grid, bit for bit. */
static void check_incremental(const scan *s, mesher *ms, const flip_list *fl, const char *what, int k)
{
    assert_int_equal(mesher_note_flips(ms, fl) < 0, 0);
    mesh_delta d;
    memset(&d, 0, sizeof d);
    assert_int_equal(mesher_march(ms, &d), 0);
    mesh_delta_free(&d);
    mesh inc, full;
    assert_int_equal(mesh_store_union(mesher_store(ms), &inc), 0);
    assert_int_equal(march_full(s->g, extractor_find("delaunay"), &full, NULL), 0);
    if (!mesh_equal(&inc, &full))
        fail_msg("incremental != full after %s %d (%u vs %u triangles)", what, k, inc.nt, full.nt);
    mesh_free(&inc);
    mesh_free(&full);
}

/* Incremental == full after every frame, bits and hull checked after every frame, a saved
 * and loaded grid gives the same bits and mesh, and so does switching the closure. */
static void hull_is_a_function_of_the_grid(void **st)
{
    (void)st;
    scan *s = scan_open("torus", 0.25, 0.09, 5, 0.2);
    const extractor *ex = extractor_find("delaunay");
    mesher *ms = mesher_new(s->g, ex, 1);
    assert_non_null(ms);
    assert_int_equal(mesher_mark_all(ms), 0);
    flip_list fl = {0};
    const int n = 16;
    for (int k = 0; k < n; k++) {
        orbit_view(s, k, n, 1.1, 25);
        flip_list_clear(&fl);
        integrate_view(s, &fl);
        check_incremental(s, ms, &fl, "frame", k);
    }
    /* two frames from below that see only a small patch 0.16 m under the torus, in space no
     * view saw free (a flying outlier): they update only the patch's blocks, but H stretches
     * over the hidden space below the torus; those flips come from the change of H alone */
    uint64_t before = grid_count_occupied(s->g);
    for (int k = 0; k < 2; k++) {
        const double *c = s->sc.centre;
        double eye[3] = {c[0] + 0.2, c[1] + 0.1, c[2] - 1.2}, t[3] = {c[0] + 0.3, c[1], c[2] - 0.25}, q[3];
        assert_int_equal(sim_camera_look_at(&s->cam, eye, c), 0);
        for (int a = 0; a < 3; a++) /* the target in the camera frame: R^T (t - eye) */
            q[a] = s->cam.R[a] * (t[0] - eye[0]) + s->cam.R[3 + a] * (t[1] - eye[1]) + s->cam.R[6 + a] * (t[2] - eye[2]);
        const int u = (int)lrint(s->cam.fx * q[0] / q[2] + s->cam.cx), v = (int)lrint(s->cam.fy * q[1] / q[2] + s->cam.cy);
        assert_true(u > 4 && u < W - 5 && v > 4 && v < H - 5);
        memset(s->px, 0, sizeof s->px); /* 9 x 9 pixels: about 3 spacings across */
        for (int dy = -4; dy <= 4; dy++)
            for (int dx = -4; dx <= 4; dx++)
                s->px[(v + dy) * W + u + dx] = (uint16_t)lrint(q[2] * 1000);
        flip_list_clear(&fl);
        integrate_view(s, &fl);
        check_incremental(s, ms, &fl, "outlier frame", k);
    }
    assert_true(grid_count_occupied(s->g) > before + 100);
    /* a direct write stretching H, and its undoing */
    int vlo[3], vhi[3];
    assert_int_equal(grid_volume(s->g, vlo, vhi), 1);
    for (int k = 0; k < 2; k++) {
        flip_list_clear(&fl);
        assert_int_equal(grid_set(s->g, vhi[0] * GRID_B + 10, vlo[1] * GRID_B + 4, vlo[2] * GRID_B + 4, k ? -30 : 30, &fl), 1);
        assert_true(grid_check_bits(s->g));
        check_incremental(s, ms, &fl, "grid_set", k);
    }
    /* the closure switched back and forth, its flips noted: still incremental == full */
    for (int c = 0; c < 2; c++) {
        flip_list_clear(&fl);
        assert_int_equal(grid_set_closure(s->g, c ? GRID_CLOSURE_HULL : GRID_CLOSURE_VOLUME, &fl), 0);
        assert_true(grid_check_bits(s->g));
        assert_true(fl.n > 0);
        check_incremental(s, ms, &fl, "closure switch", c);
    }
    assert_int_equal(grid_closure(s->g), GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME);
    /* save and load: the same occupancy (no closure in the file: the default is the hull) */
    uint8_t *buf;
    size_t len;
    assert_int_equal(grid_file_encode(s->g, NULL, &buf, &len), 0);
    char err[256];
    grid_t *h = grid_file_decode(buf, len, "mem", NULL, err, sizeof err);
    if (!h)
        fail_msg("%s", err);
    free(buf);
    assert_true(grid_check_bits(h));
    assert_int_equal(grid_block_count(h), grid_block_count(s->g));
    for (size_t i = 0; i < grid_block_count(s->g); i++) {
        const grid_block *x = grid_block_at(s->g, i), *y = grid_find_block(h, x->b[0], x->b[1], x->b[2]);
        assert_non_null(y);
        assert_int_equal(x->n_occupied, y->n_occupied);
        assert_memory_equal(x->occ, y->occ, sizeof x->occ);
    }
    mesh a, b;
    assert_int_equal(march_full(s->g, ex, &a, NULL), 0);
    assert_int_equal(march_full(h, ex, &b, NULL), 0);
    assert_true(mesh_equal(&a, &b));
    mesh_free(&a);
    mesh_free(&b);
    /* a clone as well */
    grid_t *c = grid_clone(s->g);
    assert_non_null(c);
    assert_true(grid_check_bits(c));
    assert_int_equal(grid_count_occupied(c), grid_count_occupied(s->g));
    grid_free(c);
    grid_free(h);
    flip_list_free(&fl);
    mesher_free(ms);
    scan_close(s);
}

/* Every side seen, misses no evidence: the shadows outside H are gone. */
static void every_side_scan_is_the_object(void **st)
{
    (void)st;
    scan *s = scan_open("ball", 0.25, 0, 8, 0.25);
    const int n = 40;
    for (int k = 0; k < n; k++) {
        sphere_view(s, k, n, 1.2);
        integrate_view(s, NULL);
    }
    mesh_topology tp;
    double area, e = measure(s, &tp, &area);
    print_message("every side: mean error %.3f spacings, area %.4f m^2 (true %.4f), %u components\n", e, area,
                  4 * M_PI * 0.25 * 0.25, tp.components);
    assert_int_equal(tp.boundary_edges, 0);
    assert_true(tp.manifold);
    assert_int_equal(tp.components, 1);
    assert_int_equal(tp.euler, 2);
    assert_true(e <= 0.1);
    scan_close(s);
}

/* The same through the sim source (path=sphere, dropout: it says misses are no evidence),
 * on its own working volume: one component, within 0.1 spacing. */
static void sim_sphere_path_is_the_object(void **st)
{
    (void)st;
    char err[256];
    source *src = source_open("sim:scene=ball,fps=0,frames=40,width=160,height=120,noise=0,seed=5,path=sphere,"
                              "views=40,dropout=0.001",
                              err, sizeof err);
    if (!src || source_start(src))
        fail_msg("%s", src ? src->err : err);
    assert_true(src->has_volume);
    assert_true(src->no_return_free == 0);
    scan *s = scan_open("ball", 0, 0, 4, 0); /* the source's ball (default radius) for the distance */
    grid_free(s->g);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = S;
    s->g = grid_new(LATTICE_FCC, &xf);
    grid_set_min_weight(s->g, 2);
    int blo[3], bhi[3];
    grid_volume_from_world(s->g, src->volume, src->volume + 3, blo, bhi);
    assert_int_equal(grid_set_volume(s->g, blo, bhi, NULL), 0);
    for (int k = 0; k < 40; k++) {
        frame f;
        assert_int_equal(source_next(src, &f, -1), 1);
        if (integrate_frame(s->it, s->g, &f, NULL, NULL, err, sizeof err))
            fail_msg("%s", err);
    }
    source_close(src);
    assert_true(grid_check_bits(s->g));
    mesh_topology tp;
    double area, e = measure(s, &tp, &area);
    print_message("sim path=sphere: mean error %.3f spacings, area %.4f m^2 (true %.4f), %u components\n", e, area,
                  M_PI, tp.components);
    assert_int_equal(tp.boundary_edges, 0);
    assert_int_equal(tp.components, 1);
    assert_int_equal(tp.euler, 2);
    assert_true(e <= 0.1);
    scan_close(s);
}

/* The oracle against the bits: during a partial scan, after direct writes that stretch and
 * shrink H, after a change of the minimum weight, and with the volume closure. */
static void oracle_equals_bits(void **st)
{
    (void)st;
    if (GRID_HULL_K != 26) /* the oracle's own directions are the 26 */
        skip();
    scan *s = scan_open("torus", 0.25, 0.09, 13, 0.2);
    for (int k = 0; k < 8; k++) {
        orbit_view(s, k, 8, 1.1, 25);
        integrate_view(s, NULL);
        if (k == 0 || k == 3 || k == 7) {
            uint64_t bad = oracle_mismatches(s->g, 1);
            if (bad)
                fail_msg("after frame %d: %llu points disagree with the oracle", k, (unsigned long long)bad);
        }
    }
    assert_true(hidden_points(s->g) > 1000);
    /* a far observed-occupied point stretches H (a flying outlier); clearing it shrinks H back */
    int vlo[3], vhi[3];
    assert_int_equal(grid_volume(s->g, vlo, vhi), 1);
    int p[3] = {vlo[0] * GRID_B + 2, vlo[1] * GRID_B + 2, vlo[2] * GRID_B + 2};
    uint64_t before = grid_count_occupied(s->g);
    flip_list fl = {0};
    assert_int_equal(grid_set(s->g, p[0], p[1], p[2], 40, &fl), 1);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    uint64_t stretched = grid_count_occupied(s->g);
    assert_true(stretched > before + 1); /* hidden space the outlier pulled into H */
    assert_true(fl.n > 1);              /* and its flips reported */
    assert_int_equal(grid_set(s->g, p[0], p[1], p[2], -40, &fl), 1);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    assert_int_equal(grid_count_occupied(s->g), before);
    /* a direct write of values, then the recount */
    grid_block *b = (grid_block *)grid_find_block(s->g, vhi[0], vhi[1], vhi[2]);
    assert_non_null(b);
    const int j = ((GRID_B - 1) * GRID_B + GRID_B - 1) * GRID_B + GRID_B - 2; /* x+y+z even: a lattice point */
    assert_true(lattice_is_point(LATTICE_FCC, vhi[0] * GRID_B + 14, vhi[1] * GRID_B + 15, vhi[2] * GRID_B + 15));
    b->v[j] = 50;
    b->w[j] = 9;
    grid_block_recount(s->g, b);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    assert_true(grid_count_occupied(s->g) > before + 1);
    b->v[j] = -50;
    grid_block_recount(s->g, b);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    /* the minimum weight changes what is observed, so H */
    grid_set_min_weight(s->g, 4);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    grid_set_min_weight(s->g, 2);
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    /* the volume closure is today's rule */
    assert_int_equal(grid_set_closure(s->g, GRID_CLOSURE_VOLUME, NULL), 0);
    assert_true(grid_check_bits(s->g));
    assert_int_equal(oracle_mismatches(s->g, 0), 0);
    assert_true(grid_count_occupied(s->g) > before);
    flip_list_free(&fl);
    scan_close(s);
}

/* Looks from eye at target, renders the scene, then (for each of n patches) writes the
 * (2 half + 1)^2 pixels around patch point P's projection with P's depth: a flat patch at P. */
static void patch_view(scan *s, const double eye[3], const double target[3], const double (*P)[3], int n, int half,
                       uint64_t k)
{
    assert_int_equal(sim_camera_look_at(&s->cam, eye, target), 0);
    sim_camera_render(&s->cam, &s->sc, 0, k, s->px);
    for (int i = 0; i < n; i++) {
        double q[3];
        for (int a = 0; a < 3; a++) /* R^T (P - eye) */
            q[a] = s->cam.R[a] * (P[i][0] - eye[0]) + s->cam.R[3 + a] * (P[i][1] - eye[1]) +
                   s->cam.R[6 + a] * (P[i][2] - eye[2]);
        const int u = (int)lrint(s->cam.fx * q[0] / q[2] + s->cam.cx), v = (int)lrint(s->cam.fy * q[1] / q[2] + s->cam.cy);
        assert_true(q[2] > 0 && u >= half && u < W - half && v >= half && v < H - half);
        for (int dy = -half; dy <= half; dy++)
            for (int dx = -half; dx <= half; dx++)
                s->px[(v + dy) * W + u + dx] = (uint16_t)lrint(q[2] * 1000);
    }
}

/* H shrinks exactly when its extreme point is carved while another block's maximum is only a
 * bound: two outliers below a torus, P1 far (it holds H's maxima downwards) and P2 nearer,
 * inside the hull of the torus and P1 (so P2 never holds a maximum, its block's maxima become
 * bounds when it is carved). P2 is carved first by views through it onto the torus, then P1:
 * H must come back to the torus's, not stop at P2's stale bound (grid_check_bits after every
 * frame compares H with maxima computed from scratch). */
static void hull_shrinks_past_stale_bounds(void **st)
{
    (void)st;
    scan *s = scan_open("torus", 0.25, 0.09, 21, 1.1);
    for (int k = 0; k < 8; k++) {
        orbit_view(s, k, 8, 1.1, 25);
        integrate_view(s, NULL);
    }
    const uint64_t torus = grid_count_occupied(s->g);
    const double *c = s->sc.centre;
    const double P[2][3] = {{c[0], c[1], c[2] - 1.0}, {c[0], c[1], c[2] - 0.35}};
    const double eye[3] = {c[0] + 1.5, c[1], c[2] - 0.7}, look[3] = {c[0], c[1], c[2] - 0.65};
    for (int k = 0; k < 2; k++) { /* both outliers, seen twice (the minimum weight) */
        patch_view(s, eye, look, P, 2, 4, 100 + (uint64_t)k);
        integrate_view(s, NULL);
    }
    const uint64_t stretched = grid_count_occupied(s->g);
    print_message("occupied: %llu after the orbit, %llu with the outliers\n", (unsigned long long)torus,
                  (unsigned long long)stretched);
    assert_true(stretched > torus + 1000); /* the hidden space under the torus, inside H */
    /* views through P2 onto a patch at the torus's bottom point behind it (eye on the line
     * bottom - P2, the patch wide enough to carve all of P2), then the same through P1 */
    const double b2[3] = {c[0] - 0.25, c[1], c[2] - 0.09}, b1[3] = {c[0] + 0.25, c[1], c[2] - 0.09};
    const double *bot[2] = {b2, b1}, *thr[2] = {P[1], P[0]};
    uint64_t after[2];
    for (int which = 0; which < 2; which++) {
        double d[3], n = 0, e[3];
        for (int a = 0; a < 3; a++)
            d[a] = thr[which][a] - bot[which][a], n += d[a] * d[a];
        for (int a = 0; a < 3; a++)
            e[a] = thr[which][a] + 0.8 * d[a] / sqrt(n);
        for (int k = 0; k < 5; k++) {
            patch_view(s, e, thr[which], (const double(*)[3])bot[which], 1, 15, 200 + 10 * (uint64_t)which + (uint64_t)k);
            integrate_view(s, NULL);
        }
        after[which] = grid_count_occupied(s->g);
    }
    print_message("occupied: %llu with P2 carved, %llu with both\n", (unsigned long long)after[0],
                  (unsigned long long)after[1]);
    assert_true(after[1] + 1000 < after[0]); /* H left the space under the torus */
    scan_close(s);
}

/* No observed-occupied point: H is empty, nothing hidden counts; grids without a volume and
 * the cubic lattice keep their rules. */
static void empty_hull_and_other_grids(void **st)
{
    (void)st;
    scan *s = scan_open("ball", 0.25, 0, 3, 0.1);
    assert_int_equal(grid_count_occupied(s->g), 0);
    int vlo[3], vhi[3];
    assert_int_equal(grid_volume(s->g, vlo, vhi), 1);
    grid_block *b = grid_block_at_mut(s->g, 0);
    b->v[0] = 1; /* index 0 of a block: x+y+z = 16 (bx+by+bz), a lattice point; occluded only */
    b->w[0] = 0;
    grid_block_recount(s->g, b);
    assert_int_equal(grid_count_occupied(s->g), 0); /* hidden, but H is empty */
    assert_int_equal(oracle_mismatches(s->g, 1), 0);
    scan_close(s);
    grid_t *c = grid_new(LATTICE_CUBIC, NULL);
    assert_int_equal(grid_closure(c), GRID_CLOSURE_VOLUME);
    assert_int_equal(grid_set_closure(c, GRID_CLOSURE_HULL, NULL), -1);
    grid_free(c);
    grid_t *f = grid_new(LATTICE_FCC, NULL); /* a digitised shape: no volume, no hull kept */
    assert_int_equal(grid_set(f, 0, 0, 0, 16, NULL), 1);
    assert_int_equal(grid_set(f, 40, 2, 0, 16, NULL), 1);
    assert_int_equal(grid_count_occupied(f), 2);
    assert_true(grid_check_bits(f));
    assert_int_equal(grid_set_closure(f, 0, NULL), -1);
    grid_free(f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(partial_scan_follows_object), cmocka_unit_test(hull_is_a_function_of_the_grid),
        cmocka_unit_test(every_side_scan_is_the_object), cmocka_unit_test(sim_sphere_path_is_the_object),
        cmocka_unit_test(oracle_equals_bits),
        cmocka_unit_test(hull_shrinks_past_stale_bounds),
        cmocka_unit_test(empty_hull_and_other_grids),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
