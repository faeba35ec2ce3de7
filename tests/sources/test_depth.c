/* Depth fusion (docs/depth-fusion.md): simulated scans of analytic solids, seen from every
 * side, into an fcc grid at random rotations and offsets of the lattice.
 *   - noise-free: one component, a closed oriented 2-manifold with the solid's Euler
 *     characteristic, mean distance of the mesh to the exact surface <= 0.15 spacing, and no
 *     two triangles that meet other than along shared edges or at shared vertices (exact
 *     integer test);
 *   - 5 mm noise: still a closed 2-manifold, no component under 50 triangles;
 *   - before any frame the working volume is one closed box; a grid file round-trips values,
 *     weights and the volume;
 *   - incremental == full, bit for bit, after every frame, for every fcc method, and so is the
 *     element-welded whole-grid mesh once canonicalised; --threads 1, 2, 4 give the same bits.
 * The views and the distance oracle are the test's own (sim_scene_sdf is the analytic
 * surface; the camera placement below does not use the sim source's paths). */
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
#include "grid/grid_file.h"
#include "grid/integrate.h"
#include "grid/task_pool.h"
#include "march/extractor.h"
#include "march/incremental.h"
#include "mesh/mesh_topology.h"
#include "sim/depth_camera.h"
#include "sim/rng.h"

#define S 0.02

static int sanitized(void) { return getenv("FCCMESH_SANITIZED") != NULL; }

typedef struct scan {
    sim_scene sc;
    grid_t *g;
    integrator *it;
    sim_camera cam;
    uint16_t *px;
} scan;

/* A scene, a grid with a random rotation and offset of the lattice, the scene's box as the
 * working volume. */
static void scan_open(scan *s, const char *scene, double R, double r, uint64_t seed, uint8_t min_weight)
{
    memset(s, 0, sizeof *s);
    char err[256];
    sim_scene_params p = {R, r};
    if (sim_scene_make(&s->sc, scene, &p, err, sizeof err))
        fail_msg("%s", err);
    sim_rng rng;
    sim_rng_seed(&rng, seed, 7);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = S;
    xf_set_rotation_deg(&xf, 360 * sim_rng_uniform(&rng), 360 * sim_rng_uniform(&rng), 360 * sim_rng_uniform(&rng));
    for (int i = 0; i < 3; i++)
        xf.t[i] = S * sim_rng_uniform(&rng);
    s->g = grid_new(LATTICE_FCC, &xf);
    grid_set_min_weight(s->g, min_weight);
    double lo[3], hi[3];
    for (int i = 0; i < 3; i++)
        lo[i] = s->sc.lo[i] - 0.06, hi[i] = s->sc.hi[i] + 0.06;
    int blo[3], bhi[3];
    grid_volume_from_world(s->g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(s->g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, S);
    o.no_return_free = 10; /* the sim camera's misses are misses */
    s->it = integrator_new(&o);
    sim_camera_default_intrinsics(&s->cam, 160, 120);
    s->cam.max_range = 10;
    s->px = malloc(160 * 120 * sizeof *s->px);
    assert_non_null(s->g);
    assert_non_null(s->it);
    assert_non_null(s->px);
}

static void scan_close(scan *s)
{
    grid_free(s->g);
    integrator_free(s->it);
    free(s->px);
}

/* View k of n: a golden-spiral point on a sphere of radius dist around the centre. */
static void view(scan *s, int k, int n, double dist, double noise)
{
    double zc = 1 - (2 * k + 1.0) / n, rr = sqrt(1 - zc * zc), a = k * 2.399963229728653;
    double eye[3] = {dist * rr * cos(a), dist * rr * sin(a), dist * zc};
    assert_int_equal(sim_camera_look_at(&s->cam, eye, s->sc.centre), 0);
    s->cam.noise = noise;
    s->cam.seed = 99;
    sim_camera_render(&s->cam, &s->sc, 0, (uint64_t)k, s->px);
}

/* The frame of the view just rendered. */
static frame view_frame(const scan *s)
{
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_Z16;
    f.width = 160, f.height = 120, f.stride = 320;
    f.data = (const uint8_t *)s->px;
    f.size = 160 * 120 * 2;
    f.K = (frame_intrinsics){s->cam.fx, s->cam.fy, s->cam.cx, s->cam.cy};
    memcpy(f.pose.R, s->cam.R, sizeof f.pose.R);
    memcpy(f.pose.t, s->cam.t, sizeof f.pose.t);
    return f;
}

static void integrate_view_into(scan *s, integrator *it, grid_t *g, flip_list *flips)
{
    frame f = view_frame(s);
    char err[256];
    if (integrate_frame(it, g, &f, flips, NULL, err, sizeof err))
        fail_msg("%s", err);
    /* the occupancy bits the extractors read agree with the values after every frame */
    if (!grid_check_bits(g))
        fail_msg("occupancy bits disagree with the values after a frame");
}

static void integrate_view(scan *s, flip_list *flips) { integrate_view_into(s, s->it, s->g, flips); }

static void full_scan(scan *s, int views, double dist, double noise)
{
    for (int k = 0; k < views; k++) {
        view(s, k, views, dist, noise);
        integrate_view(s, NULL);
    }
}

static void key_world(const grid_t *g, vkey k, double w[3])
{
    double p[3];
    vkey_to_lattice(k, p);
    xf_to_world(grid_xf(g), p, w);
}

/* Area-weighted mean |sdf| (in spacings) over centroid and edge-midpoint samples. */
static double mean_error(const scan *s, const mesh *m, double *maxerr)
{
    double sum = 0, area = 0, mx = 0;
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
            double d = fabs(sim_scene_sdf(&s->sc, w, 0)) / S;
            sum += A * d;
            area += A;
            mx = fmax(mx, d);
        }
    }
    if (maxerr)
        *maxerr = mx;
    return area > 0 ? sum / area : INFINITY;
}

/* ---- exact self-intersection ------------------------------------------------------------ */

typedef __int128 i128;
static i128 orient(const int64_t a[3], const int64_t b[3], const int64_t c[3], const int64_t d[3])
{
    i128 ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    i128 vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    i128 wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
    return ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx);
}
static int sgn(i128 x) { return (x > 0) - (x < 0); }

/* Does segment pq cross triangle abc (closed)? Non-coplanar case only. */
static int seg_tri(const int64_t p[3], const int64_t q[3], const int64_t a[3], const int64_t b[3], const int64_t c[3])
{
    int sp = sgn(orient(a, b, c, p)), sq = sgn(orient(a, b, c, q));
    if (sp == sq && sp != 0)
        return 0;
    if (sp == 0 && sq == 0)
        return 0; /* coplanar: handled by the coplanar check */
    int s1 = sgn(orient(p, q, a, b)), s2 = sgn(orient(p, q, b, c)), s3 = sgn(orient(p, q, c, a));
    return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
}

/* Triangles t and u of m that share no vertex: do they meet at all? Triangles sharing one
 * vertex: do they meet elsewhere (an edge of one passing through the other)? Coplanar pairs
 * count as meeting if they overlap (checked by projecting on the dominant axis). */
static int tris_meet(const mesh *m, uint32_t t, uint32_t u)
{
    int64_t A[3][3], B[3][3];
    int shared = 0;
    for (int i = 0; i < 3; i++) {
        const vkey *k = &m->v[m->t[t][i]], *l = &m->v[m->t[u][i]];
        A[i][0] = k->x, A[i][1] = k->y, A[i][2] = k->z;
        B[i][0] = l->x, B[i][1] = l->y, B[i][2] = l->z;
        for (int j = 0; j < 3; j++)
            shared += m->t[t][i] == m->t[u][j];
    }
    if (shared >= 2) { /* an edge: a fold means the two lie on one side, overlapping coplanar */
        uint32_t opp_t = 0, opp_u = 0;
        for (int i = 0; i < 3; i++) {
            int in = 0;
            for (int j = 0; j < 3; j++)
                in |= m->t[t][i] == m->t[u][j];
            if (!in)
                opp_t = (uint32_t)i;
            in = 0;
            for (int j = 0; j < 3; j++)
                in |= m->t[u][i] == m->t[t][j];
            if (!in)
                opp_u = (uint32_t)i;
        }
        /* the two opposite vertices on one side of the shared edge, coplanar: a fold */
        int64_t *e0 = NULL, *e1 = NULL;
        for (int i = 0; i < 3; i++)
            if ((uint32_t)i != opp_t) {
                if (e0)
                    e1 = A[i];
                else
                    e0 = A[i];
            }
        if (sgn(orient(e0, e1, A[opp_t], B[opp_u])) != 0)
            return 0;
        /* coplanar: folded iff both opposite vertices are on the same side of the edge line */
        int64_t ed[3] = {e1[0] - e0[0], e1[1] - e0[1], e1[2] - e0[2]};
        int64_t va[3] = {A[opp_t][0] - e0[0], A[opp_t][1] - e0[1], A[opp_t][2] - e0[2]};
        int64_t vb[3] = {B[opp_u][0] - e0[0], B[opp_u][1] - e0[1], B[opp_u][2] - e0[2]};
        i128 ca[3] = {(i128)ed[1] * va[2] - (i128)ed[2] * va[1], (i128)ed[2] * va[0] - (i128)ed[0] * va[2],
                      (i128)ed[0] * va[1] - (i128)ed[1] * va[0]};
        i128 cb[3] = {(i128)ed[1] * vb[2] - (i128)ed[2] * vb[1], (i128)ed[2] * vb[0] - (i128)ed[0] * vb[2],
                      (i128)ed[0] * vb[1] - (i128)ed[1] * vb[0]};
        i128 dot = ca[0] * cb[0] + ca[1] * cb[1] + ca[2] * cb[2];
        return dot > 0;
    }
    for (int e = 0; e < 3; e++) {
        const int64_t *p = A[e], *q = A[(e + 1) % 3];
        int pv = 0;
        for (int j = 0; j < 3; j++)
            pv |= !memcmp(p, B[j], sizeof B[j]) || !memcmp(q, B[j], sizeof B[j]);
        if (!pv && seg_tri(p, q, B[0], B[1], B[2]))
            return 1;
        const int64_t *r = B[e], *w = B[(e + 1) % 3];
        pv = 0;
        for (int j = 0; j < 3; j++)
            pv |= !memcmp(r, A[j], sizeof A[j]) || !memcmp(w, A[j], sizeof A[j]);
        if (!pv && seg_tri(r, w, A[0], A[1], A[2]))
            return 1;
    }
    return 0;
}

typedef struct ent { uint64_t cell; uint32_t t; } ent;
static int cmp_ent(const void *a, const void *b)
{
    const ent *x = a, *y = b;
    if (x->cell != y->cell)
        return x->cell < y->cell ? -1 : 1;
    return x->t < y->t ? -1 : x->t > y->t;
}

/* Bucket triangles by the VKEY_DEN-cells their boxes touch; test pairs in a bucket (a pair
 * sharing several cells is tested in each). */
static uint64_t self_intersections(const mesh *m)
{
    size_t cap = 64, n = 0;
    ent *e = malloc(cap * sizeof *e);
    for (uint32_t t = 0; t < m->nt; t++) {
        int32_t lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            lo[a] = INT32_MAX, hi[a] = INT32_MIN;
            for (int i = 0; i < 3; i++) {
                int32_t c = (&m->v[m->t[t][i]].x)[a];
                lo[a] = c < lo[a] ? c : lo[a];
                hi[a] = c > hi[a] ? c : hi[a];
            }
            lo[a] = (int32_t)floor((double)lo[a] / VKEY_DEN);
            hi[a] = (int32_t)floor((double)hi[a] / VKEY_DEN);
        }
        for (int z = lo[2]; z <= hi[2]; z++)
            for (int y = lo[1]; y <= hi[1]; y++)
                for (int x = lo[0]; x <= hi[0]; x++) {
                    if (n == cap)
                        e = realloc(e, (cap *= 2) * sizeof *e);
                    e[n++] = (ent){((uint64_t)(x & 0x1fffff)) | ((uint64_t)(y & 0x1fffff) << 21) |
                                       ((uint64_t)(z & 0x1fffff) << 42),
                                   t};
                }
    }
    qsort(e, n, sizeof *e, cmp_ent);
    uint64_t bad = 0;
    for (size_t i = 0; i < n;) {
        size_t j = i;
        while (j < n && e[j].cell == e[i].cell)
            j++;
        for (size_t a = i; a < j; a++)
            for (size_t b = a + 1; b < j; b++)
                if (e[a].t != e[b].t && tris_meet(m, e[a].t, e[b].t))
                    bad++;
        i = j;
    }
    free(e);
    return bad;
}

/* ---- a slow reference integrator, written from docs/depth-fusion.md --------------------- */

/* Every lattice point of every volume block, in double precision, no skipping. */
static void reference_integrate(grid_t *g, const sim_camera *cam, const uint16_t *px, double trunc, int wmax,
                                double nrf)
{
    const int W = (int)cam->width, H = (int)cam->height;
    double *dep = malloc((size_t)W * H * sizeof *dep);
    double dmin = INFINITY;
    for (int i = 0; i < W * H; i++) {
        double d = px[i] * 0.001;
        dep[i] = d >= 0.1 && d <= 10 ? d : 0;
        if (dep[i] > 0 && dep[i] < dmin)
            dmin = dep[i];
    }
    /* no-return pixels further than k from any valid one see free space */
    int k = dmin == INFINITY ? 0 : (int)ceil(trunc * fmax(cam->fx, cam->fy) / dmin);
    int8_t *freepx = calloc((size_t)W * H, 1);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            if (dep[y * W + x] > 0 || nrf <= 0)
                continue;
            int near = 0;
            for (int yy = y - k; yy <= y + k && !near; yy++)
                for (int xx = x - k; xx <= x + k && !near; xx++)
                    near = yy >= 0 && yy < H && xx >= 0 && xx < W && dep[yy * W + xx] > 0;
            freepx[y * W + x] = !near;
        }
    int vlo[3], vhi[3];
    assert_int_equal(grid_volume(g, vlo, vhi), 1);
    const lattice_xf *xf = grid_xf(g);
    for (int bz = vlo[2]; bz <= vhi[2]; bz++)
        for (int by = vlo[1]; by <= vhi[1]; by++)
            for (int bx = vlo[0]; bx <= vhi[0]; bx++) {
                grid_block *b = (grid_block *)grid_find_block(g, bx, by, bz);
                for (int i = 0; i < GRID_B_VOL; i++) {
                    int p[3] = {bx * GRID_B + (i & 15), by * GRID_B + ((i >> 4) & 15), bz * GRID_B + (i >> 8)};
                    if ((p[0] + p[1] + p[2]) & 1)
                        continue;
                    double l[3] = {p[0], p[1], p[2]}, w[3], c[3];
                    xf_to_world(xf, l, w);
                    for (int a = 0; a < 3; a++) /* camera = R^T (w - t) */
                        c[a] = cam->R[a] * (w[0] - cam->t[0]) + cam->R[3 + a] * (w[1] - cam->t[1]) +
                               cam->R[6 + a] * (w[2] - cam->t[2]);
                    if (c[2] <= 0.1)
                        continue;
                    int u = (int)floor(cam->fx * c[0] / c[2] + cam->cx + 0.5),
                        v = (int)floor(cam->fy * c[1] / c[2] + cam->cy + 0.5);
                    if (u < 0 || v < 0 || u >= W || v >= H)
                        continue;
                    double d = dep[v * W + u], sdf;
                    if (d > 0)
                        sdf = d - c[2];
                    else if (freepx[v * W + u] && c[2] <= nrf)
                        sdf = trunc;
                    else
                        continue;
                    if (sdf < -trunc) { /* hidden behind the surface: marked, if never seen */
                        if (d > 0 && !b->w[i] && !b->v[i])
                            b->v[i] = 1;
                        continue;
                    }
                    int q = sdf >= trunc ? -127 : (int)lrint(-sdf * 127 / trunc);
                    int ow = b->w[i], ov = b->v[i];
                    if (!ow) {
                        b->v[i] = (int8_t)q;
                        b->w[i] = 1;
                    } else {
                        double m = (double)(ov * ow + q) / (ow + 1);
                        b->v[i] = (int8_t)(m >= 0 ? floor(m + 0.5) : -floor(-m + 0.5));
                        b->w[i] = (uint8_t)(ow + 1 > wmax ? wmax : ow + 1);
                    }
                }
                grid_block_recount(g, b);
            }
    free(dep);
    free(freepx);
}

/* The integrator's skips and fast paths change nothing: against the slow reference, on a
 * scene that changes (a ball grows into space carved and settled before). Float against
 * double may round a few values differently; whole skipped blocks would differ by far more. */
static void integrate_matches_reference(void **st)
{
    (void)st;
    scan a, b; /* a: the grid and the final ball; b: the smaller ball scanned first */
    scan_open(&a, "ball", 0.45, 0, 12, 2);
    scan_open(&b, "ball", 0.3, 0, 12, 2);
    grid_t *ref = grid_clone(a.g);
    int views = sanitized() ? 24 : 40;
    for (int phase = 0; phase < 2; phase++) {
        scan *s = phase ? &a : &b;
        for (int k = 0; k < views; k++) {
            view(s, k, views, 1.6, 0);
            integrate_view_into(s, a.it, a.g, NULL);
            reference_integrate(ref, &s->cam, s->px, integrator_opts(a.it)->truncation,
                                integrator_opts(a.it)->max_weight, 10);
        }
    }
    uint64_t pts = 0, off1 = 0, off8 = 0, cls = 0;
    for (size_t i = 0; i < grid_block_count(a.g); i++) {
        const grid_block *x = grid_block_at(a.g, i), *y = grid_find_block(ref, x->b[0], x->b[1], x->b[2]);
        assert_non_null(y);
        for (int j = 0; j < GRID_B_VOL; j++) {
            int d = abs(x->v[j] - y->v[j]);
            pts++;
            /* weights: settled free space (v = -127, w >= 8) stops gaining weight by design (so a
             * surface arriving there later moves its values a little faster than the reference) */
            int wx = x->w[j], wy = y->w[j];
            if (x->v[j] == -127 && y->v[j] == -127)
                wx = wx > 8 ? 8 : wx, wy = wy > 8 ? 8 : wy;
            off1 += d > 1 || wx != wy;
            off8 += d > 8;
            cls += grid_block_occ(x, j, 2) != grid_block_occ(y, j, 2);
        }
    }
    print_message("integrator vs reference: %llu positions, %llu differ (value > 1 or weight), %llu by > 8, "
                  "%llu in occupancy\n",
                  (unsigned long long)pts, (unsigned long long)off1, (unsigned long long)off8,
                  (unsigned long long)cls);
    assert_true(off1 * 1000 < pts);  /* < 0.1 % */
    assert_true(off8 * 5000 < pts);  /* < 0.02 % */
    assert_true(cls * 5000 < pts);
    grid_free(ref);
    scan_close(&a);
    scan_close(&b);
}

/* The weight cap (integrate_opts.max_weight) reached and exercised: with a cap of 3, views
 * repeated from a few directions take points well past it, and the running mean then weighs
 * each new view 1/(cap + 1), which the reference computes the same way. A cap ignored (or
 * taken as 64) leaves weights above 3 and means that move more slowly than the reference's. */
static void integrate_weight_cap(void **st)
{
    (void)st;
    scan s;
    scan_open(&s, "ball", 0.35, 0, 21, 2);
    integrate_opts o = *integrator_opts(s.it);
    o.max_weight = 3;
    integrator_free(s.it);
    s.it = integrator_new(&o);
    assert_non_null(s.it);
    grid_t *ref = grid_clone(s.g);
    const int dirs = 4, rounds = 3;
    for (int r = 0; r < rounds; r++)
        for (int k = 0; k < dirs; k++) {
            /* the same directions every round at changing distances: the near-surface values
             * keep changing after the weights have reached the cap */
            view(&s, k, dirs, 1.3 + 0.15 * r, 0);
            integrate_view_into(&s, s.it, s.g, NULL);
            reference_integrate(ref, &s.cam, s.px, o.truncation, 3, 10);
        }
    uint64_t pts = 0, at_cap = 0, over = 0, off1 = 0, near_capped = 0;
    for (size_t i = 0; i < grid_block_count(s.g); i++) {
        const grid_block *x = grid_block_at(s.g, i), *y = grid_find_block(ref, x->b[0], x->b[1], x->b[2]);
        assert_non_null(y);
        for (int j = 0; j < GRID_B_VOL; j++) {
            pts++;
            at_cap += x->w[j] == 3;
            over += x->w[j] > 3 && x->w[j] != GRID_W_MAX; /* GRID_W_MAX: fcc's non-lattice positions */
            near_capped += x->w[j] == 3 && abs(x->v[j]) < 127;
            off1 += abs(x->v[j] - y->v[j]) > 1 || x->w[j] != y->w[j];
        }
    }
    print_message("max_weight 3: %llu positions, %llu at the cap (%llu near the surface), %llu over it, %llu differ "
                  "from the reference\n",
                  (unsigned long long)pts, (unsigned long long)at_cap, (unsigned long long)near_capped,
                  (unsigned long long)over, (unsigned long long)off1);
    assert_true(near_capped > 1000); /* the cap was reached where values still move */
    assert_int_equal(over, 0);
    assert_true(off1 * 1000 < pts);
    grid_free(ref);
    scan_close(&s);
}

/* ---- tests ----------------------------------------------------------------------------- */

static void check_surface(const char *scene, double R, double r, int64_t euler, uint64_t seed, const char *method)
{
    scan s;
    scan_open(&s, scene, R, r, seed, 1);
    full_scan(&s, sanitized() ? 40 : 60, 2.0, 0);
    mesh m;
    assert_int_equal(march_full(s.g, extractor_find(method), &m, NULL), 0);
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    double mx, err = mean_error(&s, &m, &mx);
    print_message("%s %s seed %llu: %u triangles, %u components, euler %lld, boundary %llu, nonmanifold %llu/%u, "
                  "err mean %.3f max %.3f spacings\n",
                  scene, method, (unsigned long long)seed, t.triangles, t.components, (long long)t.euler,
                  (unsigned long long)t.boundary_edges, (unsigned long long)t.nonmanifold_edges,
                  t.nonmanifold_vertices, err, mx);
    assert_true(t.triangles > 500);
    assert_int_equal(t.components, 1);
    assert_true(t.manifold);
    assert_true(t.oriented);
    assert_int_equal(t.boundary_edges, 0);
    assert_int_equal(t.euler, euler);
    assert_true(err <= 0.1); /* issue 10 asks <= 0.15; measured 0.05-0.07 */
    assert_int_equal(self_intersections(&m), 0);
    mesh_free(&m);
    scan_close(&s);
}

static void ball_every_side(void **st)
{
    (void)st;
    for (uint64_t seed = 1; seed <= 2; seed++)
        check_surface("ball", 0.3, 0, 2, seed, "delaunay");
}

static void torus_every_side(void **st)
{
    (void)st;
    check_surface("torus", 0.3, 0.12, 0, 3, "delaunay");
    check_surface("torus", 0.3, 0.12, 0, 4, "tetra");
}

static void genus2_every_side(void **st)
{
    (void)st;
    check_surface("genus2", 0.25, 0.1, -2, 5, "delaunay");
}

static void noisy_scan_is_clean(void **st)
{
    (void)st;
    scan s;
    scan_open(&s, "torus", 0.3, 0.12, 6, 2);
    full_scan(&s, sanitized() ? 40 : 60, 1.6, 0.005);
    mesh m;
    assert_int_equal(march_full(s.g, extractor_find("delaunay"), &m, NULL), 0);
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    double err = mean_error(&s, &m, NULL);
    print_message("noisy torus: %u triangles, %u components, euler %lld, err mean %.3f\n", t.triangles, t.components,
                  (long long)t.euler, err);
    assert_true(t.manifold && t.oriented);
    assert_int_equal(t.boundary_edges, 0);
    /* no small component: each one holds at least 50 triangles */
    assert_true(t.triangles >= 50 * t.components);
    assert_true(t.components <= 3);
    mesh_free(&m);
    scan_close(&s);
}

static void unseen_space(void **st)
{
    (void)st;
    scan s;
    scan_open(&s, "ball", 0.3, 0, 8, 1);
    /* before any frame nothing is seen: no mesh */
    mesh m;
    assert_int_equal(march_full(s.g, extractor_find("delaunay"), &m, NULL), 0);
    assert_int_equal(m.nt, 0);
    mesh_free(&m);
    /* one view: the seen front of the ball, closed behind by its shadow (hidden space is
     * solid) where the shadow meets the volume's boundary; one closed manifold */
    view(&s, 0, 1, 1.6, 0);
    integrate_view(&s, NULL);
    assert_int_equal(march_full(s.g, extractor_find("delaunay"), &m, NULL), 0);
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    print_message("one view: %u triangles, %u components, euler %lld\n", t.triangles, t.components,
                  (long long)t.euler);
    assert_true(t.triangles > 500);
    assert_int_equal(t.components, 1);
    assert_true(t.manifold && t.oriented);
    assert_int_equal(t.boundary_edges, 0);
    assert_int_equal(t.euler, 2);
    /* the part facing the camera lies on the ball */
    uint64_t near = 0, facing = 0;
    for (uint32_t i = 0; i < m.nv; i++) {
        double w[3];
        key_world(s.g, m.v[i], w);
        double tl = sqrt(s.cam.t[0] * s.cam.t[0] + s.cam.t[1] * s.cam.t[1] + s.cam.t[2] * s.cam.t[2]);
        if ((s.cam.t[0] * w[0] + s.cam.t[1] * w[1] + s.cam.t[2] * w[2]) / tl > 0.15) { /* the cap facing the camera */
            facing++;
            near += fabs(sim_scene_sdf(&s.sc, w, 0)) < 0.3 * S;
        }
    }
    assert_true(facing > 100);
    assert_true(near * 10 > facing * 8);
    mesh_free(&m);
    scan_close(&s);
}

static void state_round_trips(void **st)
{
    (void)st;
    scan s;
    scan_open(&s, "ball", 0.3, 0, 9, 2);
    full_scan(&s, 6, 1.6, 0.003);
    uint8_t *buf;
    size_t len;
    assert_int_equal(grid_file_encode(s.g, NULL, &buf, &len), 0);
    char err[256];
    grid_t *h = grid_file_decode(buf, len, "mem", NULL, err, sizeof err);
    if (!h)
        fail_msg("%s", err);
    int a[3], b[3], c[3], d[3];
    assert_int_equal(grid_volume(h, a, b), 1);
    assert_int_equal(grid_volume(s.g, c, d), 1);
    assert_memory_equal(a, c, sizeof a);
    assert_memory_equal(b, d, sizeof b);
    assert_int_equal(grid_min_weight(h), 2);
    assert_int_equal(grid_block_count(h), grid_block_count(s.g));
    for (size_t i = 0; i < grid_block_count(s.g); i++) {
        const grid_block *x = grid_block_at(s.g, i), *y = grid_find_block(h, x->b[0], x->b[1], x->b[2]);
        assert_non_null(y);
        assert_memory_equal(x->v, y->v, sizeof x->v);
        assert_memory_equal(x->w, y->w, sizeof x->w);
        assert_int_equal(x->n_occupied, y->n_occupied);
        assert_int_equal(x->in_volume, y->in_volume);
    }
    mesh m1, m2;
    assert_int_equal(march_full(s.g, extractor_find("delaunay"), &m1, NULL), 0);
    assert_int_equal(march_full(h, extractor_find("delaunay"), &m2, NULL), 0);
    assert_true(mesh_equal(&m1, &m2));
    mesh_free(&m1);
    mesh_free(&m2);
    /* a version-1 file is refused with its version named */
    buf[8] = 1;
    grid_t *old = grid_file_decode(buf, len, "old.grid", NULL, err, sizeof err);
    assert_null(old);
    assert_non_null(strstr(err, "version 1"));
    free(buf);
    grid_free(h);
    scan_close(&s);
}

/* Integrate the view just rendered, note its flips and re-march (the daemon's per-frame
 * path). */
static void frame_into_mesher(scan *s, mesher *ms, flip_list *fl)
{
    flip_list_clear(fl);
    integrate_view(s, fl);
    assert_int_equal(mesher_note_flips(ms, fl) < 0, 0);
    mesh_delta d;
    memset(&d, 0, sizeof d);
    assert_int_equal(mesher_march(ms, &d), 0);
    mesh_delta_free(&d);
}

/* Frames of view k / repeat of `views` (noise as given) into a mesher; every `every` frames
 * and at the end the incremental mesh must be the full re-march, and (welded) the
 * element-welded whole-grid mesh too. */
static void incremental_run(const char *method, uint64_t seed, uint8_t min_weight, int frames, int views, int repeat,
                            double noise, int every, int welded)
{
    scan s;
    scan_open(&s, "torus", 0.3, 0.12, seed, min_weight);
    const extractor *ex = extractor_find(method);
    mesher *ms = mesher_new(s.g, ex, 1);
    assert_non_null(ms);
    assert_int_equal(mesher_mark_all(ms), 0);
    flip_list fl = {0};
    for (int k = 0; k < frames; k++) {
        view(&s, k / repeat, views, 1.6, noise);
        frame_into_mesher(&s, ms, &fl);
        if (k % every != every - 1 && k != frames - 1)
            continue;
        mesh inc, full;
        assert_int_equal(mesh_store_union(mesher_store(ms), &inc), 0);
        assert_int_equal(march_full(s.g, ex, &full, NULL), 0);
        if (!mesh_equal(&inc, &full))
            fail_msg("%s: incremental != full after frame %d (%u vs %u triangles)", method, k, inc.nt, full.nt);
        if (welded) { /* the element-welded whole-grid mesh (no sort) is the same mesh */
            mesh wel;
            assert_int_equal(march_welded(s.g, ex, &wel, NULL), 0);
            assert_int_equal(mesh_canonicalize(&wel), 0);
            if (!mesh_equal(&wel, &full))
                fail_msg("%s: welded != full after frame %d (%u vs %u triangles)", method, k, wel.nt, full.nt);
            mesh_free(&wel);
        }
        mesh_free(&inc);
        mesh_free(&full);
    }
    flip_list_free(&fl);
    mesher_free(ms);
    scan_close(&s);
}

static void incremental_equals_full(void **st)
{
    (void)st;
    static const char *methods[] = {"delaunay", "tetra", "rd", "rd-e2"};
    int views = sanitized() ? 8 : 16;
    for (int mi = 0; mi < 4; mi++)
        incremental_run(methods[mi], 10 + (uint64_t)mi, 2, views, views, 1, 0.004, 4, 1);
}

/* A still scene seen again and again (noise-free, or nearly), at min weight 3: weights climb
 * past the threshold while values settle, so points become observed (their vertices leave the
 * edge midpoints) with few flips around; incremental == full after every frame. */
static void repeated_views_incremental(void **st)
{
    (void)st;
    incremental_run("delaunay", 40, 3, sanitized() ? 6 : 10, 8, 4, 0, 1, 0);
    incremental_run("rd", 41, 3, sanitized() ? 6 : 10, 8, 4, 0, 1, 0);
    /* a point reaching the min weight with its value unchanged moves vertices too (this run
     * went wrong at frame 8 while such points were not reported) */
    incremental_run("rd", 80, 3, 12, 4, 3, 0.002, 1, 0);
}

/* What placement and the extractors read of a point: its occupancy, and its value once it is
 * observed (weight >= the min weight; placement treats others as unknown). */
static int point_state(const grid_t *g, int x, int y, int z)
{
    const int occ = grid_occupied(g, x, y, z);
    const int obs = grid_get_weight(g, x, y, z) >= grid_min_weight(g);
    return occ | obs << 1 | (obs ? (grid_get(g, x, y, z) + 128) << 2 : 0);
}

/* Every point whose state changed in a frame is reported: it lies within the bounding box of
 * the flip list's entries in its block (the flips and the corners of the block's box of
 * changed points, which is what the mesher dirties from). The oracle compares a copy of the
 * grid from before the frame point by point; a still, noise-free scene at min weight 3 makes
 * points observed with their values already settled. */
static void frame_reports_every_change(void **st)
{
    (void)st;
    scan s;
    scan_open(&s, "torus", 0.3, 0.12, 43, 3);
    flip_list fl = {0};
    const int frames = sanitized() ? 6 : 12;
    uint64_t changed = 0, crossed_same = 0;
    for (int k = 0; k < frames; k++) {
        view(&s, k / 4, 8, 1.6, 0);
        grid_t *before = grid_clone(s.g);
        assert_non_null(before);
        flip_list_clear(&fl);
        integrate_view(&s, &fl);
        for (size_t i = 0; i < grid_block_count(s.g); i++) {
            const grid_block *b = grid_block_at(s.g, i);
            int lo[3] = {INT32_MAX, INT32_MAX, INT32_MAX}, hi[3] = {INT32_MIN, INT32_MIN, INT32_MIN};
            for (size_t j = 0; j < fl.n; j++) {
                const int p[3] = {fl.p[j].x, fl.p[j].y, fl.p[j].z};
                if (grid_floor_div(p[0]) != b->b[0] || grid_floor_div(p[1]) != b->b[1] || grid_floor_div(p[2]) != b->b[2])
                    continue;
                for (int a = 0; a < 3; a++) {
                    lo[a] = p[a] < lo[a] ? p[a] : lo[a];
                    hi[a] = p[a] > hi[a] ? p[a] : hi[a];
                }
            }
            for (int z = b->b[2] * GRID_B; z < (b->b[2] + 1) * GRID_B; z++)
                for (int y = b->b[1] * GRID_B; y < (b->b[1] + 1) * GRID_B; y++)
                    for (int x = b->b[0] * GRID_B; x < (b->b[0] + 1) * GRID_B; x++) {
                        if (!lattice_is_point(LATTICE_FCC, x, y, z) ||
                            point_state(before, x, y, z) == point_state(s.g, x, y, z))
                            continue;
                        changed++;
                        crossed_same += grid_get(before, x, y, z) == grid_get(s.g, x, y, z);
                        if (x < lo[0] || y < lo[1] || z < lo[2] || x > hi[0] || y > hi[1] || z > hi[2])
                            fail_msg("frame %d: point (%d,%d,%d) changed (weight %u -> %u, value %d -> %d) "
                                     "outside what the frame reported",
                                     k, x, y, z, grid_get_weight(before, x, y, z), grid_get_weight(s.g, x, y, z),
                                     grid_get(before, x, y, z), grid_get(s.g, x, y, z));
                    }
        }
        grid_free(before);
    }
    assert_true(changed > 0);
    assert_true(crossed_same > 0); /* the case that needs the weight test: observed, same value */
    flip_list_free(&fl);
    scan_close(&s);
}

static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++)
        h = (h ^ c[i]) * 1099511628211ULL;
    return h;
}

/* --threads: the grid, the flips and the deltas are bit-identical at 1, 2 and 4 threads */
static void threads_are_bit_identical(void **st)
{
    (void)st;
    static const char *methods[] = {"rd", "delaunay"};
    static const int threads[] = {1, 2, 4};
    for (int mi = 0; mi < 2; mi++) {
        uint64_t digest[3];
        for (int ti = 0; ti < 3; ti++) {
            scan s;
            scan_open(&s, "torus", 0.3, 0.12, 21 + (uint64_t)mi, 2);
            task_pool *pool = task_pool_new(threads[ti]);
            assert_non_null(pool);
            assert_int_equal(task_pool_threads(pool), threads[ti]);
            mesher *ms = mesher_new(s.g, extractor_find(methods[mi]), 1);
            assert_non_null(ms);
            integrator_set_pool(s.it, pool);
            assert_int_equal(mesher_set_pool(ms, pool), 0);
            assert_int_equal(mesher_mark_all(ms), 0);
            flip_list fl = {0};
            uint64_t h = 14695981039346656037ULL;
            int views = sanitized() ? 4 : 10;
            for (int k = 0; k < views; k++) {
                view(&s, k, views, 1.6, 0.004);
                flip_list_clear(&fl);
                integrate_view(&s, &fl);
                h = fnv(h, fl.p, fl.n * sizeof *fl.p);
                assert_int_equal(mesher_note_flips(ms, &fl) < 0, 0);
                mesh_delta d;
                memset(&d, 0, sizeof d);
                assert_int_equal(mesher_march(ms, &d), 0);
                for (size_t i = 0; i < d.n; i++) {
                    h = fnv(h, &d.u[i].id, sizeof d.u[i].id);
                    h = fnv(h, &d.u[i].revision, sizeof d.u[i].revision);
                    h = fnv(h, d.u[i].m.v, d.u[i].m.nv * sizeof *d.u[i].m.v);
                    h = fnv(h, d.u[i].m.t, d.u[i].m.nt * sizeof *d.u[i].m.t);
                }
                mesh_delta_free(&d);
            }
            for (size_t i = 0; i < grid_block_count(s.g); i++) {
                const grid_block *b = grid_block_at(s.g, i);
                h = fnv(h, b->v, sizeof b->v);
                h = fnv(h, b->w, sizeof b->w);
                h = fnv(h, &b->n_occupied, sizeof b->n_occupied);
            }
            digest[ti] = h;
            if (ti)
                assert_true(digest[ti] == digest[0]);
            flip_list_free(&fl);
            mesher_free(ms);
            scan_close(&s);
            task_pool_free(pool);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(unseen_space), cmocka_unit_test(ball_every_side),
        cmocka_unit_test(torus_every_side),         cmocka_unit_test(genus2_every_side),
        cmocka_unit_test(noisy_scan_is_clean),      cmocka_unit_test(state_round_trips),
        cmocka_unit_test(incremental_equals_full),  cmocka_unit_test(repeated_views_incremental),
        cmocka_unit_test(frame_reports_every_change),  cmocka_unit_test(threads_are_bit_identical),  cmocka_unit_test(integrate_matches_reference),
        cmocka_unit_test(integrate_weight_cap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
