/* Realistic simulation (issue 30): the Kinect-like sensor model of noise=kinect (sigma(z) on
 * flat walls, 1 mm rounding, flying pixels only across > 5 cm true 3x3 depth spans and between
 * their sides, dropout share, determinism), no no_return_free hint when misses are not free
 * space, the range applied to the measured depth, the tabletop scene's solids and contacts (one
 * leg per corner), and the hemisphere and walk paths. */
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
#include "sim/camera_path.h"
#include "sim/depth_camera.h"
#include "sim/depth_noise.h"
#include "sim/scene.h"

#define PI 3.141592653589793

static double sigma_mm(double z) { return 1000.0 * (0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)); }

static source *open_ok(const char *uri)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s: %s", uri, err);
    return s;
}

static void next_ok(source *s, frame *f)
{
    int r = source_next(s, f, 1000);
    if (r != 1)
        fail_msg("source_next: %d (%s)", r, s->err);
}

/* ---- noise=kinect on flat walls ---------------------------------------------------------- */

typedef struct wall_stats {
    double mean, sd;   /* mm, over the pixels with a return */
    double zero_share; /* pixels with no return */
    long n;
} wall_stats;

/* A wall square to the view at z-depth z: the face x = 2 of a 4 m box seen along -x from
 * distance 2 + z (turntable at elevation 0, azimuth 0 every frame: orbit=1). */
static wall_stats wall(double z, const char *extra, int frames)
{
    char uri[256];
    snprintf(uri, sizeof uri,
             "sim:scene=box,radius=2,fps=0,width=160,height=120,path=turntable,elevations=0,orbit=1,"
             "orbit_radius=%.17g,noise=kinect%s",
             2 + z, extra);
    source *s = open_ok(uri);
    double sum = 0, sum2 = 0;
    long n = 0, zeros = 0, total = 0;
    for (int k = 0; k < frames; k++) {
        frame f;
        next_ok(s, &f);
        const uint16_t *d = (const uint16_t *)f.data;
        for (uint32_t i = 0; i < f.width * f.height; i++, total++) {
            if (!d[i]) {
                zeros++;
                continue;
            }
            double e = d[i] - 1000.0 * z; /* about 0: no cancellation in the sums */
            sum += e, sum2 += e * e, n++;
        }
    }
    source_close(s);
    wall_stats w;
    w.n = n;
    w.mean = 1000.0 * z + sum / (double)n;
    w.sd = sqrt((sum2 - sum * sum / (double)n) / (double)(n - 1));
    w.zero_share = (double)zeros / (double)total;
    return w;
}

static void kinect_sigma_on_walls(void **st)
{
    (void)st;
    const double z[2] = {0.8, 2.0};
    for (int i = 0; i < 2; i++) {
        wall_stats w = wall(z[i], "", 2);
        /* rounding to whole mm adds 1/12 mm^2 of variance (Sheppard) */
        double want = sqrt(sigma_mm(z[i]) * sigma_mm(z[i]) + 1.0 / 12), other = sigma_mm(z[1 - i]);
        if (fabs(w.sd / want - 1) > 0.04)
            fail_msg("wall at %g m: sd %.4f mm, sigma(z) %.4f mm", z[i], w.sd, want);
        assert_true(fabs(w.sd - other) > 0.5 * fabs(want - other)); /* not the other depth's */
        /* rounding, not truncation: unbiased to well under half a millimetre */
        if (fabs(w.mean - 1000.0 * z[i]) > 0.15)
            fail_msg("wall at %g m: mean %.4f mm", z[i], w.mean);
        /* the default dropout of noise=kinect, 0.01 (38400 pixels: 3 sd = 0.0015) */
        if (fabs(w.zero_share - 0.01) > 0.0025)
            fail_msg("wall at %g m: %.4f of the pixels dropped, not 0.01", z[i], w.zero_share);
    }
    wall_stats w = wall(0.8, ",dropout=0.2", 2);
    if (fabs(w.zero_share - 0.2) > 0.01)
        fail_msg("dropout=0.2: %.4f of the pixels dropped", w.zero_share);
    w = wall(0.8, ",dropout=0", 1);
    assert_true(w.zero_share == 0);
}

/* ---- flying pixels: the model on a synthetic true-depth image ---------------------------- */

enum { FW = 240, FH = 200 };

static double synthetic_depth(int u, int v)
{
    if (v >= FH - 20 || (u == 30 && v == 30))
        return 0; /* no return: a band at the bottom and one lone pixel */
    if (u < 60)
        return 1.0;
    if (u < 120)
        return 2.0; /* a 1 m step at u = 59 | 60, and back down to 0.5 m at 119 | 120 */
    if (u < 180)
        return 0.5 + 0.02 * ((u - 120) % 20); /* a ramp: 3x3 spans of 4 cm, below the threshold */
    return 0.5 + 0.03 * ((u - 180) % 15);     /* a steeper ramp: 6 cm spans, above it */
}

/* The test's own 3x3 rule: the span of the true returns around (u, v). */
static void span_of(const double *z, int u, int v, double *near, double *far)
{
    *near = INFINITY, *far = -INFINITY;
    for (int y = v - 1; y <= v + 1; y++)
        for (int x = u - 1; x <= u + 1; x++)
            if (x >= 0 && x < FW && y >= 0 && y < FH && z[y * FW + x] > 0) {
                *near = fmin(*near, z[y * FW + x]);
                *far = fmax(*far, z[y * FW + x]);
            }
}

static void kinect_flying_pixels(void **st)
{
    (void)st;
    double *z = malloc(sizeof *z * FW * FH);
    uint16_t *out = malloc(sizeof *out * FW * FH), *again = malloc(sizeof *again * FW * FH);
    assert_non_null(z);
    assert_non_null(out);
    assert_non_null(again);
    for (int v = 0; v < FH; v++)
        for (int u = 0; u < FW; u++)
            z[v * FW + u] = synthetic_depth(u, v);
    double expect = 0, var = 0;
    long flown = 0, candidates = 0, quiet = 0, flown_ramp6 = 0;
    for (uint64_t k = 0; k < 4; k++) {
        sim_kinect_apply(z, FW, FH, 0.0, 0.05, 10.0, 42, k, out);
        for (int v = 0; v < FH; v++)
            for (int u = 0; u < FW; u++) {
                int i = v * FW + u;
                double t = z[i], near, far;
                if (!(t > 0)) {
                    if (out[i])
                        fail_msg("frame %d (%d, %d): no true return, yet %u mm", (int)k, u, v, out[i]);
                    continue;
                }
                assert_true(out[i] > 0); /* dropout 0, everything in range */
                span_of(z, u, v, &near, &far);
                double band = 6 * sigma_mm(t) + 0.5; /* the noise and the rounding */
                int off = fabs(out[i] - 1000.0 * t) > band;
                if (far - near <= 0.05) { /* never flies */
                    if (off)
                        fail_msg("frame %d (%d, %d): span %.4f m, yet %u mm for %.4f m", (int)k, u, v, far - near,
                                 out[i], t);
                    quiet++;
                    continue;
                }
                candidates++;
                if (!off)
                    continue;
                /* a flying pixel: between the neighbourhood's two sides, rounded */
                if (out[i] < floor(1000 * near + 0.5) || out[i] > floor(1000 * far + 0.5))
                    fail_msg("frame %d (%d, %d): flying %u mm outside [%.4f, %.4f] m", (int)k, u, v, out[i], near,
                             far);
                flown++;
                flown_ramp6 += u >= 182 && (u - 180) % 15 >= 2 && (u - 180) % 15 <= 13; /* inside a tooth */
            }
        /* the expected off-band count: a candidate flies with probability SHARE, uniformly over
         * [near, far], and lands off its noise band with the rest of that length */
        for (int v = 0; v < FH; v++)
            for (int u = 0; u < FW; u++) {
                double t = z[v * FW + u], near, far;
                if (!(t > 0))
                    continue;
                span_of(z, u, v, &near, &far);
                if (far - near <= 0.05)
                    continue;
                double band = 6 * sigma_mm(t) + 0.5;
                double lo = fmax(1000 * near, 1000 * t - band), hi = fmin(1000 * far, 1000 * t + band);
                double p = SIM_KINECT_FLYING_SHARE * (1 - fmax(0, hi - lo) / (1000 * (far - near)));
                expect += p, var += p * (1 - p);
            }
    }
    /* the design exercises all cases: quiet pixels, candidates at the steps, the 6 cm ramp */
    assert_true(quiet > 50000);
    assert_true(candidates > 10000);
    assert_true(flown_ramp6 > 500); /* spans just over 5 cm fly too */
    if (fabs((double)flown - expect) > 5 * sqrt(var) + 10)
        fail_msg("%ld flying pixels off the noise band, expected %.1f +- %.1f (share %g)", flown, expect, sqrt(var),
                 SIM_KINECT_FLYING_SHARE);
    assert_true(SIM_KINECT_FLYING_SHARE == 0.5); /* what docs/drivers.md says */
    /* determinism: the same (seed, frame) gives the same frame, another seed another */
    sim_kinect_apply(z, FW, FH, 0.0, 0.05, 10.0, 42, 3, again);
    assert_memory_equal(out, again, sizeof *out * FW * FH);
    sim_kinect_apply(z, FW, FH, 0.0, 0.05, 10.0, 43, 3, again);
    assert_true(memcmp(out, again, sizeof *out * FW * FH) != 0);
    /* dropout: the share of missing pixels */
    long zeros = 0, returns = 0;
    sim_kinect_apply(z, FW, FH, 0.3, 0.05, 10.0, 42, 0, out);
    for (int i = 0; i < FW * FH; i++)
        if (z[i] > 0)
            returns++, zeros += !out[i];
    assert_true(fabs((double)zeros / (double)returns - 0.3) < 0.015);
    /* the range: nothing beyond max_range */
    sim_kinect_apply(z, FW, FH, 0.0, 0.05, 1.5, 42, 0, out);
    for (int i = 0; i < FW * FH; i++)
        assert_true(out[i] <= 1500);
    free(z);
    free(out);
    free(again);
}

/* The range applies to the measured depth (step 4 of sim/depth_noise.h): a flat wall exactly
 * at max_range (or min_range) loses the returns its noise puts outside, about half, and no
 * kept return lies outside the range. */
static void kinect_range_on_measured(void **st)
{
    (void)st;
    double *z = malloc(sizeof *z * FW * FH);
    uint16_t *out = malloc(sizeof *out * FW * FH);
    assert_non_null(z);
    assert_non_null(out);
    for (int edge = 0; edge < 2; edge++) {
        const double at = edge ? 1.5 : 0.5;
        for (int i = 0; i < FW * FH; i++)
            z[i] = at;
        sim_kinect_apply(z, FW, FH, 0.0, edge ? 0.05 : at, edge ? at : 10.0, 5, 0, out);
        long kept = 0;
        for (int i = 0; i < FW * FH; i++) {
            if (!out[i])
                continue;
            kept++;
            if (edge ? out[i] > 1500 : out[i] < 500)
                fail_msg("a return of %u mm outside the range [%g, %g] m", out[i], edge ? 0.05 : at,
                         edge ? at : 10.0);
        }
        const double share = (double)kept / (FW * FH);
        print_message("wall at the %s range: %.3f of the returns kept\n", edge ? "maximum" : "minimum", share);
        assert_true(share > 0.4 && share < 0.6);
    }
    free(z);
    free(out);
}

/* ---- noise=kinect on rendered frames: flying pixels at the real edges -------------------- */

static void kinect_rendered_edges(void **st)
{
    (void)st;
    const char *uri = "sim:scene=tabletop,fps=0,width=160,height=120,noise=kinect,dropout=0,seed=5";
    source *s = open_ok(uri);
    sim_scene sc;
    char err[256];
    assert_int_equal(sim_scene_make(&sc, "tabletop", NULL, err, sizeof err), 0);
    double *z = malloc(sizeof *z * 160 * 120);
    assert_non_null(z);
    long flown = 0, candidates = 0;
    for (int k = 0; k < 3; k++) {
        frame f;
        next_ok(s, &f);
        sim_camera cam;
        memset(&cam, 0, sizeof cam);
        sim_camera_default_intrinsics(&cam, f.width, f.height);
        assert_true(cam.fx == f.K.fx && cam.cx == f.K.cx && cam.cy == f.K.cy);
        memcpy(cam.R, f.pose.R, sizeof cam.R);
        memcpy(cam.t, f.pose.t, sizeof cam.t);
        cam.max_range = 10;
        sim_camera_render_true(&cam, &sc, k, z);
        const uint16_t *d = (const uint16_t *)f.data;
        for (int v = 0; v < 120; v++)
            for (int u = 0; u < 160; u++) {
                int i = v * 160 + u;
                double t = z[i], near = INFINITY, far = -INFINITY;
                if (!(t > 0)) {
                    assert_int_equal(d[i], 0);
                    continue;
                }
                for (int y = v - 1; y <= v + 1; y++)
                    for (int x = u - 1; x <= u + 1; x++)
                        if (x >= 0 && x < 160 && y >= 0 && y < 120 && z[y * 160 + x] > 0)
                            near = fmin(near, z[y * 160 + x]), far = fmax(far, z[y * 160 + x]);
                int off = fabs(d[i] - 1000.0 * t) > 6 * sigma_mm(t) + 0.5;
                if (far - near <= 0.05) {
                    if (off)
                        fail_msg("frame %d (%d, %d): %u mm for %.4f m with no edge near", k, u, v, d[i], t);
                    continue;
                }
                candidates++;
                if (off) {
                    flown++;
                    assert_true(d[i] >= floor(1000 * near + 0.5) && d[i] <= floor(1000 * far + 0.5));
                }
            }
    }
    source_close(s);
    free(z);
    /* the ball and the box stand out against the table behind them */
    assert_true(candidates > 100);
    assert_true(flown > candidates / 5 && flown < candidates * 3 / 5);
}

static uint64_t frames_hash(const char *uri, int n)
{
    source *s = open_ok(uri);
    uint64_t h = UINT64_C(1469598103934665603);
    for (int k = 0; k < n; k++) {
        frame f;
        next_ok(s, &f);
        for (size_t i = 0; i < f.size; i++)
            h = (h ^ f.data[i]) * UINT64_C(1099511628211);
    }
    source_close(s);
    return h;
}

static void kinect_determinism_and_hints(void **st)
{
    (void)st;
    const char *a = "sim:scene=tabletop,fps=0,width=64,height=48,noise=kinect,seed=3";
    uint64_t h = frames_hash(a, 3);
    assert_true(h == frames_hash(a, 3));
    assert_true(h != frames_hash("sim:scene=tabletop,fps=0,width=64,height=48,noise=kinect,seed=4", 3));
    assert_true(h != frames_hash("sim:scene=tabletop,fps=0,width=64,height=48,seed=3", 3));
    /* a still camera: each frame draws its own noise, the same again for the same (seed, frame) */
    const char *still = "sim:scene=box,radius=2,fps=0,width=64,height=48,path=turntable,elevations=0,orbit=1,"
                        "orbit_radius=3,noise=kinect";
    uint16_t first[2][64 * 48];
    for (int run = 0; run < 2; run++) {
        source *s = open_ok(still);
        frame f0, f1;
        next_ok(s, &f0);
        memcpy(first[run], f0.data, sizeof first[run]);
        frame_pose p0 = f0.pose;
        next_ok(s, &f1);
        assert_memory_equal(&p0, &f1.pose, sizeof p0);
        assert_true(memcmp(first[run], f1.data, sizeof first[run]) != 0);
        source_close(s);
    }
    assert_memory_equal(first[0], first[1], sizeof first[0]);
    /* misses are free space only in perfect frames */
    static const struct {
        const char *uri;
        double nrf;
    } hint[] = {
        {"sim:fps=0", 10},
        {"sim:fps=0,range=4", 4},
        {"sim:fps=0,noise=0.01", 10},
        {"sim:fps=0,dropout=0.1", 0},
        {"sim:fps=0,noise=kinect", 0},
        {"sim:fps=0,noise=kinect,dropout=0", 0},
        {"sim:fps=0,noise=kinect,range=4", 0},
    };
    for (size_t i = 0; i < sizeof hint / sizeof hint[0]; i++) {
        source *s = open_ok(hint[i].uri);
        if (s->no_return_free != hint[i].nrf)
            fail_msg("%s: no_return_free %g, expected %g", hint[i].uri, s->no_return_free, hint[i].nrf);
        source_close(s);
    }
}

/* ---- the tabletop scene ------------------------------------------------------------------ */

/* The distance of part i alone. */
static double part_sdf(const sim_scene *sc, int i, double x, double y, double z)
{
    sim_scene one = *sc;
    one.part[0] = sc->part[i];
    one.n = 1;
    one.moving = -1;
    const double w[3] = {x, y, z};
    return sim_scene_sdf(&one, w, 0);
}

/* The exact distance to a box of half-extents h centred at c, turned by yaw about z, written
 * apart: the distance to the nearest point of the box (clamping) outside, minus the distance to
 * the nearest face inside. */
static double box_distance(const double c[3], const double h[3], double yaw, const double w[3])
{
    double dx = w[0] - c[0], dy = w[1] - c[1];
    double l[3] = {cos(yaw) * dx + sin(yaw) * dy, -sin(yaw) * dx + cos(yaw) * dy, w[2] - c[2]};
    double out = 0, in = INFINITY;
    int inside = 1;
    for (int a = 0; a < 3; a++) {
        double q = fmin(fmax(l[a], -h[a]), h[a]);
        out += (l[a] - q) * (l[a] - q);
        inside &= fabs(l[a]) <= h[a];
        in = fmin(in, h[a] - fabs(l[a]));
    }
    return inside ? -in : sqrt(out);
}

static void tabletop_scene(void **st)
{
    (void)st;
    sim_scene sc;
    char err[256];
    assert_int_equal(sim_scene_make(&sc, "tabletop", NULL, err, sizeof err), 0);
    const double T = SIM_TABLE_TOP;
    assert_true(T > 0.6 && T < 0.9);
    assert_int_equal(sc.n, 8);
    /* the top: a 1 x 1 m slab about 3 cm thick whose top surface is at T */
    const sim_part *top = &sc.part[0];
    assert_true(top->is_cuboid && !top->turned);
    assert_true(fabs(top->h[0] - 0.5) < 1e-12 && fabs(top->h[1] - 0.5) < 1e-12);
    assert_true(top->h[2] > 0.01 && top->h[2] < 0.02);
    assert_true(fabs(top->c[2] + top->h[2] - T) < 1e-12);
    assert_true(part_sdf(&sc, 0, 0, 0, T - top->h[2]) < -0.01);
    /* four legs of ~4 cm square from the floor into the slab, under its corners */
    for (int i = 1; i <= 4; i++) {
        const sim_part *l = &sc.part[i];
        assert_true(l->is_cuboid && !l->turned);
        assert_true(fabs(l->h[0] - 0.02) < 1e-12 && fabs(l->h[1] - 0.02) < 1e-12);
        assert_true(fabs(l->c[2] - l->h[2]) < 1e-12);                      /* down to z = 0 */
        assert_true(l->c[2] + l->h[2] > T - 2 * top->h[2] + 1e-3);         /* into the slab */
        assert_true(fabs(l->c[0]) > 0.3 && fabs(l->c[1]) > 0.3 && fabs(l->c[0]) + l->h[0] <= 0.5);
        assert_true(sim_scene_sdf(&sc, l->c, 0) < -0.019);
        const double foot[3] = {l->c[0], l->c[1], 0};
        assert_true(fabs(sim_scene_sdf(&sc, foot, 0)) < 1e-12);
    }
    /* one leg under each corner of the top (not two in one corner) */
    int quadrant[4] = {0, 0, 0, 0};
    for (int i = 1; i <= 4; i++)
        quadrant[(sc.part[i].c[0] > 0) + 2 * (sc.part[i].c[1] > 0)]++;
    for (int q = 0; q < 4; q++)
        assert_int_equal(quadrant[q], 1);
    /* the objects: a ball, a box turned 30 degrees about z, a torus lying flat */
    const sim_part *ball = &sc.part[5], *box = &sc.part[6], *torus = &sc.part[7];
    assert_true(!ball->is_cuboid && ball->sh.kind == SHAPE_BALL);
    assert_true(box->is_cuboid && box->turned && fabs(box->yaw - PI / 6) < 1e-15);
    assert_true(!torus->is_cuboid && torus->sh.kind == SHAPE_TORUS);
    /* inside each: its centre (the torus: its tube's) is as deep as the object is thin */
    assert_true(fabs(sim_scene_sdf(&sc, ball->sh.c, 0) + ball->sh.R) < 1e-12);
    assert_true(fabs(sim_scene_sdf(&sc, box->c, 0) + fmin(box->h[0], fmin(box->h[1], box->h[2]))) < 1e-12);
    const double tube[3] = {torus->sh.c[0] + torus->sh.R, torus->sh.c[1], torus->sh.c[2]};
    assert_true(fabs(sim_scene_sdf(&sc, tube, 0) + torus->sh.r) < 1e-12);
    /* the turned box's distance is exact: against the clamp formula at random points */
    uint64_t seed = 77;
    for (int i = 0; i < 20000; i++) {
        double w[3];
        for (int a = 0; a < 3; a++) {
            seed = seed * UINT64_C(6364136223846793005) + UINT64_C(1442695040888963407);
            w[a] = box->c[a] + 0.4 * ((double)(seed >> 11) / 9007199254740992.0 - 0.5);
        }
        double want = box_distance(box->c, box->h, PI / 6, w), got = part_sdf(&sc, 6, w[0], w[1], w[2]);
        if (fabs(got - want) > 1e-12)
            fail_msg("turned box at (%g, %g, %g): %.17g, expected %.17g", w[0], w[1], w[2], got, want);
    }
    /* each object rests on the table top: nothing of it below the plane z = T, its lowest point
     * on it (2 mm grid over the top), on the table and at distance ~0 from the scene there */
    for (int i = 5; i <= 7; i++) {
        double best = INFINITY, bx = 0, by = 0;
        for (int a = 0; a <= 500; a++)
            for (int b = 0; b <= 500; b++) {
                double x = -0.5 + 0.002 * a, y = -0.5 + 0.002 * b, d = part_sdf(&sc, i, x, y, T);
                if (d < -1e-12)
                    fail_msg("part %d reaches below the table top at (%g, %g)", i, x, y);
                if (d < best)
                    best = d, bx = x, by = y;
            }
        if (!(best < 1e-4))
            fail_msg("part %d: %g m above the table top", i, best);
        const double contact[3] = {bx, by, T};
        assert_true(fabs(sim_scene_sdf(&sc, contact, 0)) < 1e-4);
        assert_true(fabs(part_sdf(&sc, 0, bx, by, T)) < 1e-12); /* on the table's top face */
        assert_true(part_sdf(&sc, i, bx, by, T + 2e-3) < 0);    /* the object stands on it */
        assert_true(part_sdf(&sc, 0, bx, by, T - 2e-3) < 0);    /* the table is below it */
    }
    /* the bounds hold every solid and are tight to 1 cm */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int a = 0; a <= 130; a++)
        for (int b = 0; b <= 130; b++)
            for (int c = 0; c <= 130; c++) {
                double w[3] = {-0.65 + 0.01 * a, -0.65 + 0.01 * b, -0.15 + 0.01 * c};
                if (sim_scene_sdf(&sc, w, 0) < 0)
                    for (int k = 0; k < 3; k++)
                        lo[k] = fmin(lo[k], w[k]), hi[k] = fmax(hi[k], w[k]);
            }
    for (int k = 0; k < 3; k++) {
        if (!(sc.lo[k] <= lo[k] && sc.hi[k] >= hi[k] && lo[k] - sc.lo[k] < 0.02 && sc.hi[k] - hi[k] < 0.02))
            fail_msg("axis %d: bounds [%g, %g], solids in [%g, %g]", k, sc.lo[k], sc.hi[k], lo[k], hi[k]);
    }
    assert_true(fabs(sc.lo[2]) < 1e-12 && fabs(sc.lo[0] + 0.5) < 1e-12 && fabs(sc.hi[0] - 0.5) < 1e-12);
    /* the camera: looking at a point above the table's middle from ~1.2 m */
    assert_true(sc.centre[2] > T && fabs(sc.centre[0]) < 0.1 && fabs(sc.centre[1]) < 0.1);
    assert_true(sc.orbit_radius > 1.0 && sc.orbit_radius < 1.5 && sc.orbit_height > 0);
    /* and the suggested orbit sees the table: most of the middle of the frame returns */
    source *s = open_ok("sim:scene=tabletop,fps=0,width=64,height=48");
    frame f;
    next_ok(s, &f);
    const uint16_t *d = (const uint16_t *)f.data;
    int seen = 0;
    for (int v = 20; v < 40; v++)
        for (int u = 16; u < 48; u++)
            seen += d[v * 64 + u] > 0;
    assert_true(seen > 20 * 32 * 9 / 10);
    source_close(s);
}

/* ---- paths ------------------------------------------------------------------------------- */

typedef struct pose {
    double R[9], t[3];
    double valid; /* share of pixels with a return */
} pose;

static void read_poses(const char *uri, pose *out, int n)
{
    source *s = open_ok(uri);
    for (int i = 0; i < n; i++) {
        frame f;
        next_ok(s, &f);
        memcpy(out[i].R, f.pose.R, sizeof out[i].R);
        memcpy(out[i].t, f.pose.t, sizeof out[i].t);
        long valid = 0;
        for (uint32_t j = 0; j < f.width * f.height; j++)
            valid += ((const uint16_t *)f.data)[j] > 0;
        out[i].valid = (double)valid / (f.width * f.height);
    }
    source_close(s);
}

/* The optical axis (forward) of a pose. */
static void forward(const pose *p, double fw[3])
{
    for (int i = 0; i < 3; i++)
        fw[i] = p->R[3 * i + 2];
}

static void hemisphere_views(void **st)
{
    (void)st;
    enum { N = 60 };
    pose p[2 * N];
    read_poses("sim:scene=tabletop,fps=0,width=32,height=24,path=hemisphere", p, 2 * N); /* views=60 */
    sim_scene sc;
    char err[256];
    assert_int_equal(sim_scene_make(&sc, "tabletop", NULL, err, sizeof err), 0);
    int sector[8] = {0}, band[4] = {0};
    double top = -1, low = 2, min_sep = PI;
    const double zmin = sin(15 * PI / 180);
    for (int k = 0; k < 2 * N; k++) {
        double v[3] = {p[k].t[0] - sc.centre[0], p[k].t[1] - sc.centre[1], p[k].t[2] - sc.centre[2]}, fw[3];
        double r = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        assert_true(fabs(r - sc.orbit_radius) < 1e-9);
        forward(&p[k], fw);
        for (int i = 0; i < 3; i++) /* it looks at the centre */
            assert_true(fabs(fw[i] + v[i] / r) < 1e-9);
        if (!(v[2] / r >= zmin - 1e-12 && p[k].t[2] > SIM_TABLE_TOP))
            fail_msg("view %d: elevation %g degrees", k, asin(v[2] / r) * 180 / PI);
        if (k >= N) { /* cycles */
            assert_memory_equal(p[k].t, p[k - N].t, sizeof p[k].t);
            continue;
        }
        double az = atan2(v[1], v[0]) + PI;
        sector[(int)(az / (2 * PI) * 8) % 8]++;
        band[(int)((v[2] / r - zmin) / (1 - zmin) * 4) % 4]++; /* equal-area bands of the cap */
        top = fmax(top, v[2] / r), low = fmin(low, v[2] / r);
        for (int j = 0; j < k; j++) { /* no two views close: golden-spiral neighbours are ~0.24 rad apart */
            double u[3] = {p[j].t[0] - sc.centre[0], p[j].t[1] - sc.centre[1], p[j].t[2] - sc.centre[2]};
            min_sep = fmin(min_sep, acos(fmin(1, (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / (r * r))));
        }
        assert_true(p[k].valid > 0.05); /* each view sees the table */
    }
    for (int i = 0; i < 8; i++) /* azimuths even: 7.5 a sector */
        if (sector[i] < 5 || sector[i] > 10)
            fail_msg("sector %d holds %d of the %d views", i, sector[i], N);
    for (int i = 0; i < 4; i++)
        assert_true(band[i] >= 14 && band[i] <= 16);
    assert_true(min_sep > 0.2);
    assert_true(top > 1 - (1 - zmin) / N - 1e-12 && low < zmin + (1 - zmin) / N + 1e-12); /* zenith to 15 deg */
    /* the ball scene's centre is the origin: eyes above z = 0 */
    pose q[7];
    read_poses("sim:scene=ball,fps=0,width=32,height=24,path=hemisphere,views=7,orbit_radius=1.5", q, 7);
    for (int k = 0; k < 7; k++) {
        double r = sqrt(q[k].t[0] * q[k].t[0] + q[k].t[1] * q[k].t[1] + q[k].t[2] * q[k].t[2]);
        assert_true(fabs(r - 1.5) < 1e-9 && q[k].t[2] / r >= zmin - 1e-12);
    }
}

/* Distance from (x, y) to the square [-a, a]^2. */
static double to_square(double x, double y, double a)
{
    double dx = fmax(fabs(x) - a, 0), dy = fmax(fabs(y) - a, 0);
    return sqrt(dx * dx + dy * dy);
}

static void walk_path(void **st)
{
    (void)st;
    enum { TURN = 48 };
    pose p[TURN + 1];
    read_poses("sim:scene=room,fps=0,width=64,height=48,path=walk,orbit=48", p, TURN + 1);
    const double L = 4 * 2 * (SIM_WALK_HALF - SIM_WALK_CORNER) + 2 * PI * SIM_WALK_CORNER;
    assert_memory_equal(p[TURN].t, p[0].t, sizeof p[0].t); /* a closed loop */
    for (int k = 0; k < TURN; k++) {
        const double *e = p[k].t, *n = p[k + 1].t;
        /* inside the room (x, y in [-2, 2]), 1 m from the walls, at 1.5 m */
        assert_true(fabs(e[2] - 1.5) < 1e-12);
        assert_true(fabs(e[0]) <= 1 + 1e-12 && fabs(e[1]) <= 1 + 1e-12);
        if (fabs(to_square(e[0], e[1], 0.5) - 0.5) > 1e-9) /* on the rounded square */
            fail_msg("frame %d: eye (%g, %g) is off the loop", k, e[0], e[1]);
        /* constant speed, counter-clockwise */
        double step = hypot(n[0] - e[0], n[1] - e[1]);
        assert_true(step <= L / TURN + 1e-9 && step > 0.98 * L / TURN);
        assert_true(e[0] * n[1] - e[1] * n[0] > 0);
        /* looking ahead, 30 degrees to the inside and 20 degrees down */
        double fw[3], out[2] = {e[0] - fmin(fmax(e[0], -0.5), 0.5), e[1] - fmin(fmax(e[1], -0.5), 0.5)};
        double head[2] = {-out[1], out[0]}; /* the tangent: the outward normal turned left */
        forward(&p[k], fw);
        assert_true(fabs(fw[2] + sin(20 * PI / 180)) < 1e-9);
        double turn = atan2(head[0] * fw[1] - head[1] * fw[0], head[0] * fw[0] + head[1] * fw[1]);
        if (fabs(turn - 30 * PI / 180) > 1e-9)
            fail_msg("frame %d: the view is %g degrees off the heading", k, turn * 180 / PI);
        /* the closed room returns every pixel */
        if (p[k].valid < 0.999)
            fail_msg("frame %d: only %g of the pixels return", k, p[k].valid);
    }
    /* with the sensor model: the dropout share and a few edges lost */
    pose q[12];
    read_poses("sim:scene=room,fps=0,width=64,height=48,path=walk,orbit=12,noise=kinect", q, 12);
    for (int k = 0; k < 12; k++) {
        assert_memory_equal(q[k].t, p[4 * k].t, sizeof q[k].t);
        assert_true(q[k].valid > 0.97 && q[k].valid < 1);
    }
}

static void expect_open_error(const char *uri, const char *needle)
{
    char err[256] = "";
    source *s = source_open(uri, err, sizeof err);
    if (s)
        fail_msg("'%s' opened", uri);
    if (!strstr(err, needle))
        fail_msg("'%s': message '%s' lacks '%s'", uri, err, needle);
}

static void option_errors(void **st)
{
    (void)st;
    expect_open_error("sim:noise=kinnect", "noise=kinnect: expected a number in [0, 1] or kinect");
    expect_open_error("sim:noise=2", "noise=2");
    expect_open_error("sim:noise=kinect,dropout=2", "dropout=2");
    expect_open_error("sim:path=walk", "path=walk walks through scene=room or floor only, not scene=ball");
    expect_open_error("sim:scene=tabletop,path=walk", "not scene=tabletop");
    expect_open_error("sim:scene=room,path=walk,orbit_radius=1", "orbit_radius does not apply to path=walk");
    expect_open_error("sim:scene=room,path=walk,views=3", "views does not apply to path=walk");
    expect_open_error("sim:scene=room,path=walk,orbit_height=1", "orbit_height does not apply to path=walk");
    expect_open_error("sim:path=hemisphere,orbit=10", "orbit does not apply to path=hemisphere");
    expect_open_error("sim:path=hemisphere,elevations=10", "elevations does not apply to path=hemisphere");
    expect_open_error("sim:path=hemisphere,views=0", "views=0");
    expect_open_error("sim:path=hemi", "expected orbit|sphere|turntable|hemisphere|walk");
    expect_open_error("sim:scene=table", "tabletop");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(kinect_sigma_on_walls), cmocka_unit_test(kinect_flying_pixels),
        cmocka_unit_test(kinect_range_on_measured),
        cmocka_unit_test(kinect_rendered_edges), cmocka_unit_test(kinect_determinism_and_hints),
        cmocka_unit_test(tabletop_scene),        cmocka_unit_test(hemisphere_views),
        cmocka_unit_test(walk_path),             cmocka_unit_test(option_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
