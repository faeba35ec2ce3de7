/* Measured and fill triangles (docs/depth-fusion.md, "Measured and fill"), on noisy fused
 * scans with misses as no evidence (no_return_free 0: what recordings, tum: and real sensors
 * give):
 *   - the per-triangle kind equals a geometric oracle that shares no code with the product
 *     (the vertex's lattice segment or cube found by brute force among nearby lattice points,
 *     the ends' weights read from the grid), for delaunay, tetra and rd;
 *   - on a partial scan (one orbit) the measured surface is a manifold with boundary (no edge
 *     in three triangles, each vertex one fan) on the true ball, and every fill triangle
 *     touches space no view observed; measured + fill is the closed mesh;
 *   - with every side seen, the measured surface alone is closed, one component, Euler 2,
 *     within 0.1 spacing of the ball, and there is no fill (the closure hull); with the
 *     volume closure the uncarved shadows are fill and the measured surface is the same;
 *   - misses as free space give the same measured surface (near-identical area and error);
 *   - the mesher's records carry the same kinds as the full march (incremental == full,
 *     kinds included), and a grid saved and loaded gives the same kinds. */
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
#include "march/extractor.h"
#include "march/incremental.h"
#include "march/surface_split.h"
#include "mesh/mesh_surface.h"
#include "mesh/mesh_topology.h"
#include "sim/depth_camera.h"
#include "sim/scene.h"

#define S 0.02
#define W 160
#define H 120

typedef struct scan {
    sim_scene sc;
    grid_t *g;
    integrator *it;
    sim_camera cam;
    uint16_t *px;
    flip_list fl;
} scan;

static void scan_open(scan *s, double no_return_free)
{
    memset(s, 0, sizeof *s);
    char err[256];
    sim_scene_params p = {0.3, 0.1};
    if (sim_scene_make(&s->sc, "ball", &p, err, sizeof err))
        fail_msg("%s", err);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = S;
    xf_set_rotation_deg(&xf, 11, 23, 37); /* the lattice not aligned with anything */
    s->g = grid_new(LATTICE_FCC, &xf);
    assert_non_null(s->g);
    grid_set_min_weight(s->g, 2);
    double lo[3], hi[3];
    for (int i = 0; i < 3; i++)
        lo[i] = s->sc.lo[i] - 0.25, hi[i] = s->sc.hi[i] + 0.25;
    int blo[3], bhi[3];
    grid_volume_from_world(s->g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(s->g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, S);
    o.no_return_free = no_return_free;
    s->it = integrator_new(&o);
    sim_camera_default_intrinsics(&s->cam, W, H);
    s->cam.max_range = 10;
    s->px = malloc(W * H * sizeof *s->px);
    assert_non_null(s->px);
}

static void scan_close(scan *s)
{
    integrator_free(s->it);
    grid_free(s->g);
    free(s->px);
    flip_list_free(&s->fl);
}

/* One noisy view from eye (world), fused; flips appended to s->fl. */
static void view(scan *s, const double eye[3], uint64_t k)
{
    assert_int_equal(sim_camera_look_at(&s->cam, eye, s->sc.centre), 0);
    s->cam.noise = 0.002;
    s->cam.seed = 9;
    sim_camera_render(&s->cam, &s->sc, 0, k, s->px);
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_Z16;
    f.width = W, f.height = H, f.stride = 2 * W;
    f.data = (const uint8_t *)s->px;
    f.size = W * H * 2;
    f.K = (frame_intrinsics){s->cam.fx, s->cam.fy, s->cam.cx, s->cam.cy};
    memcpy(f.pose.R, s->cam.R, sizeof f.pose.R);
    memcpy(f.pose.t, s->cam.t, sizeof f.pose.t);
    char err[256];
    if (integrate_frame(s->it, s->g, &f, &s->fl, NULL, err, sizeof err))
        fail_msg("%s", err);
}

/* One orbit of n views at 25 degrees elevation: the underside is never seen. */
static void orbit(scan *s, int n)
{
    for (int k = 0; k < n; k++) {
        double a = 2 * M_PI * k / n, r = 1.4;
        double eye[3] = {r * cos(a) * cos(0.436), r * sin(a) * cos(0.436), r * sin(0.436)};
        view(s, eye, (uint64_t)k);
    }
}

/* n views on a sphere (golden spiral): every side seen. */
static void sphere(scan *s, int n)
{
    for (int k = 0; k < n; k++) {
        double zc = 1 - (2 * k + 1.0) / n, rr = sqrt(1 - zc * zc), a = k * 2.399963229728653;
        double eye[3] = {1.4 * rr * cos(a), 1.4 * rr * sin(a), 1.4 * zc};
        view(s, eye, (uint64_t)k);
    }
}

/* ---- the oracle: kinds from geometry, no product code --------------------------------------- */

static int obs(const grid_t *g, int x, int y, int z) { return grid_get_weight(g, x, y, z) >= grid_min_weight(g); }

/* Whether vertex key k is measured: the lattice segment (|b - a|^2 = 2: an fcc edge, or 4: an
 * axis diagonal, tetra's split octahedron) through k, found among the even points near it,
 * or else the unit cube holding k strictly inside (rd), with all of its ends observed. */
static int oracle_vertex(const grid_t *g, vkey k)
{
    const int64_t D = VKEY_DEN;
    int64_t c[3] = {k.x, k.y, k.z};
    int base[3];
    for (int a = 0; a < 3; a++)
        base[a] = (int)floor((double)c[a] / (double)D);
    if (c[0] % D == 0 && c[1] % D == 0 && c[2] % D == 0) /* an odd point: tetra's octahedron centre, split along z */
        return obs(g, base[0], base[1], base[2] - 1) && obs(g, base[0], base[1], base[2] + 1);
    for (int i = -1; i <= 2; i++)
        for (int j = -1; j <= 2; j++)
            for (int l = -1; l <= 2; l++) {
                int p[3] = {base[0] + i, base[1] + j, base[2] + l};
                if ((p[0] + p[1] + p[2]) & 1)
                    continue;
                static const int dirs[][3] = {{1, 1, 0}, {1, -1, 0}, {1, 0, 1}, {1, 0, -1}, {0, 1, 1}, {0, 1, -1},
                                              {2, 0, 0}, {0, 2, 0}, {0, 0, 2}};
                for (int d = 0; d < 9; d++) {
                    /* k = p*D + t*(dir*D), 0 < t < 1: every axis agrees on t */
                    int64_t num = -1, den = 1, ok = 1;
                    for (int a = 0; a < 3 && ok; a++) {
                        int64_t off = c[a] - (int64_t)p[a] * D, dd = (int64_t)dirs[d][a] * D;
                        if (!dd) {
                            ok = off == 0;
                            continue;
                        }
                        if (num < 0) {
                            num = off, den = dd;
                            if (den < 0)
                                num = -num, den = -den;
                            ok = num > 0 && num < den;
                        } else
                            ok = off * den == num * dd;
                    }
                    if (ok && num > 0)
                        return obs(g, p[0], p[1], p[2]) &&
                               obs(g, p[0] + dirs[d][0], p[1] + dirs[d][1], p[2] + dirs[d][2]);
                }
            }
    /* inside a unit cube: its even corners */
    for (int a = 0; a < 3; a++)
        if (c[a] % D == 0)
            fail_msg("vertex (%d %d %d) is on no lattice segment and in no cube", k.x, k.y, k.z);
    for (int i = 0; i < 8; i++) {
        int p[3] = {base[0] + (i & 1), base[1] + ((i >> 1) & 1), base[2] + ((i >> 2) & 1)};
        if (!((p[0] + p[1] + p[2]) & 1) && !obs(g, p[0], p[1], p[2]))
            return 0;
    }
    return 1;
}

/* ---- independent mesh checks ----------------------------------------------------------------- */

typedef struct edge { uint32_t a, b; } edge;
static int edge_cmp(const void *x, const void *y)
{
    const edge *p = x, *q = y;
    return p->a != q->a ? (p->a < q->a ? -1 : 1) : p->b != q->b ? (p->b < q->b ? -1 : 1) : 0;
}

/* Edges in more than two triangles, boundary edges; and vertices with more than one fan. */
static void manifold_with_boundary(const mesh *m, uint64_t *over, uint64_t *boundary, uint32_t *multi_fan)
{
    edge *e = malloc((size_t)m->nt * 3 * sizeof *e);
    assert_non_null(e);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int c = 0; c < 3; c++) {
            uint32_t a = m->t[i][c], b = m->t[i][(c + 1) % 3];
            e[3 * i + c] = (edge){a < b ? a : b, a < b ? b : a};
        }
    qsort(e, (size_t)m->nt * 3, sizeof *e, edge_cmp);
    *over = *boundary = 0;
    for (size_t i = 0, j; i < (size_t)m->nt * 3; i = j) {
        for (j = i; j < (size_t)m->nt * 3 && !edge_cmp(&e[i], &e[j]); j++)
            ;
        *over += j - i > 2;
        *boundary += j - i == 1;
    }
    free(e);
    /* fans: per vertex, its triangles joined through shared edges (a flood fill over the star) */
    *multi_fan = 0;
    uint32_t *deg = calloc(m->nv + 1, sizeof *deg), *star, *pos;
    assert_non_null(deg);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int c = 0; c < 3; c++)
            deg[m->t[i][c] + 1]++;
    for (uint32_t v = 0; v < m->nv; v++)
        deg[v + 1] += deg[v];
    star = malloc((size_t)m->nt * 3 * sizeof *star);
    pos = malloc((size_t)m->nv * sizeof *pos);
    assert_true(star && pos);
    memcpy(pos, deg, m->nv * sizeof *pos);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int c = 0; c < 3; c++)
            star[pos[m->t[i][c]]++] = i;
    for (uint32_t v = 0; v < m->nv; v++) {
        uint32_t n = deg[v + 1] - deg[v], seen[64] = {0}, stack[64], top = 0, reached = 1;
        assert_true(n <= 64);
        seen[0] = 1, stack[top++] = 0;
        while (top) {
            uint32_t t = star[deg[v] + stack[--top]];
            for (uint32_t o = 0; o < n; o++) {
                uint32_t u = star[deg[v] + o], shared = 0;
                if (seen[o])
                    continue;
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++)
                        shared += m->t[t][a] == m->t[u][b] && m->t[t][a] != v;
                if (shared) {
                    seen[o] = 1, stack[top++] = o, reached++;
                }
            }
        }
        *multi_fan += reached != n;
    }
    free(deg);
    free(star);
    free(pos);
}

/* Area-weighted mean and max |sdf| of the triangle centroids, in spacings; area in m^2. */
static void error_to_ball(const scan *s, const mesh *m, double *mean, double *max, double *area)
{
    double sum = 0, wsum = 0;
    *max = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        double p[3][3], w[3][3];
        for (int c = 0; c < 3; c++) {
            vkey_to_lattice(m->v[m->t[i][c]], p[c]);
            xf_to_world(grid_xf(s->g), p[c], w[c]);
        }
        double u[3], v[3], n[3], ctr[3];
        for (int a = 0; a < 3; a++)
            u[a] = w[1][a] - w[0][a], v[a] = w[2][a] - w[0][a], ctr[a] = (w[0][a] + w[1][a] + w[2][a]) / 3;
        n[0] = u[1] * v[2] - u[2] * v[1], n[1] = u[2] * v[0] - u[0] * v[2], n[2] = u[0] * v[1] - u[1] * v[0];
        double ar = 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        double e = fabs(sim_scene_sdf(&s->sc, ctr, 0)) / S;
        sum += ar * e, wsum += ar;
        if (e > *max)
            *max = e;
    }
    *mean = wsum > 0 ? sum / wsum : 0;
    *area = wsum;
}

/* The full march's mesh with its kinds (surface_classify), and the measured sub-mesh. */
static void march_kinds(const scan *s, const char *method, mesh *m, uint8_t **k)
{
    const extractor *ex = extractor_find(method);
    assert_non_null(ex);
    assert_int_equal(march_full(s->g, ex, m, NULL), 0);
    *k = malloc(m->nt ? m->nt : 1);
    assert_non_null(*k);
    assert_int_equal(surface_classify(s->g, m, *k), 0);
}

/* ---- the tests ------------------------------------------------------------------------------- */

static void kinds_match_oracle(void **unused)
{
    (void)unused;
    scan s;
    scan_open(&s, 0);
    orbit(&s, 12);
    const char *methods[] = {"delaunay", "tetra", "rd"};
    for (int mi = 0; mi < 3; mi++) {
        mesh m;
        uint8_t *k;
        march_kinds(&s, methods[mi], &m, &k);
        uint32_t nmeas = 0, wrong = 0;
        for (uint32_t i = 0; i < m.nt; i++) {
            int want = oracle_vertex(s.g, m.v[m.t[i][0]]) && oracle_vertex(s.g, m.v[m.t[i][1]]) &&
                       oracle_vertex(s.g, m.v[m.t[i][2]]);
            wrong += want != k[i];
            nmeas += k[i];
        }
        if (wrong)
            fail_msg("%s: %u of %u triangles of the wrong kind", methods[mi], wrong, m.nt);
        assert_true(nmeas > 1000 && nmeas < m.nt); /* both kinds occur */
        mesh_free(&m);
        free(k);
    }
    scan_close(&s);
}

static void partial_scan(void **unused)
{
    (void)unused;
    scan s;
    scan_open(&s, 0);
    orbit(&s, 16);
    mesh m;
    uint8_t *k;
    march_kinds(&s, "delaunay", &m, &k);
    /* closed = measured + fill: the union is a closed 2-manifold */
    mesh_topology tp;
    assert_int_equal(mesh_topology_compute(&m, &tp), 0);
    assert_true(tp.manifold && tp.boundary_edges == 0);
    /* every fill triangle touches a lattice point no view observed (within one unit of a corner) */
    for (uint32_t i = 0; i < m.nt; i++) {
        if (k[i])
            continue;
        int found = 0;
        for (int c = 0; c < 3 && !found; c++) {
            double p[3];
            vkey_to_lattice(m.v[m.t[i][c]], p);
            for (int dx = -1; dx <= 2 && !found; dx++)
                for (int dy = -1; dy <= 2 && !found; dy++)
                    for (int dz = -1; dz <= 2 && !found; dz++) {
                        int q[3] = {(int)floor(p[0]) + dx, (int)floor(p[1]) + dy, (int)floor(p[2]) + dz};
                        double d2 = 0;
                        for (int a = 0; a < 3; a++)
                            d2 += (q[a] - p[a]) * (q[a] - p[a]);
                        found = !((q[0] + q[1] + q[2]) & 1) && d2 < 1.0 + 1e-9 && !obs(s.g, q[0], q[1], q[2]);
                    }
        }
        if (!found)
            fail_msg("fill triangle %u touches no unobserved point", i);
    }
    /* the measured surface, tidied: a manifold with boundary on the true ball */
    mesh_surface_stats st;
    assert_int_equal(mesh_surface_tidy(&m, k, MESH_SURFACE_MIN_COMPONENT, &st), 0);
    assert_int_equal(mesh_surface_pick(&m, &k, MESH_SURFACE_MEASURED), 0);
    uint64_t over, boundary;
    uint32_t multi;
    manifold_with_boundary(&m, &over, &boundary, &multi);
    assert_int_equal(over, 0);
    assert_int_equal(multi, 0);
    assert_true(boundary > 0); /* open: the underside was never seen */
    double mean, max, area;
    error_to_ball(&s, &m, &mean, &max, &area);
    print_message("partial: measured %u triangles, area %.4f m^2 (ball %.4f), err mean %.3f max %.3f s; "
                  "fans split %u, components dropped %u\n",
                  m.nt, area, 4 * M_PI * 0.09, mean, max, st.fans_split, st.components_dropped);
    assert_true(mean < 0.1);
    assert_true(max < 1.0);
    assert_true(area > 0.6 * 4 * M_PI * 0.09 && area < 4 * M_PI * 0.09);
    mesh_free(&m);
    free(k);
    scan_close(&s);
}

/* The tidied measured surface of s's grid, its error and area. */
static void measured_of(const scan *s, mesh *m, mesh_topology *tp, double *mean, double *max, double *area,
                        uint32_t *nfill)
{
    uint8_t *k;
    march_kinds(s, "delaunay", m, &k);
    *nfill = 0;
    for (uint32_t i = 0; i < m->nt; i++)
        *nfill += !k[i];
    assert_int_equal(mesh_surface_tidy(m, k, MESH_SURFACE_MIN_COMPONENT, NULL), 0);
    assert_int_equal(mesh_surface_pick(m, &k, MESH_SURFACE_MEASURED), 0);
    free(k);
    assert_int_equal(mesh_topology_compute(m, tp), 0);
    error_to_ball(s, m, mean, max, area);
}

static void every_side_misses_no_evidence(void **unused)
{
    (void)unused;
    scan a, b;
    scan_open(&a, 0);  /* misses: no evidence */
    scan_open(&b, 10); /* misses: free space */
    sphere(&a, 40);
    sphere(&b, 40);
    mesh ma, mb;
    mesh_topology ta, tb;
    double ea, xa, aa, eb, xb, ab;
    uint32_t fa, fb;
    measured_of(&a, &ma, &ta, &ea, &xa, &aa, &fa);
    measured_of(&b, &mb, &tb, &eb, &xb, &ab, &fb);
    print_message("every side, misses no evidence: %u measured (fill %u), components %u, euler %lld, "
                  "boundary %llu, err %.3f s, area %.4f; misses free: %u (fill %u), err %.3f, area %.4f\n",
                  ma.nt, fa, ta.components, (long long)ta.euler, (unsigned long long)ta.boundary_edges, ea, aa, mb.nt,
                  fb, eb, ab);
    assert_int_equal(fa, 0); /* the closure hull: no fill once every side is seen */
    assert_true(ta.manifold);
    assert_int_equal(ta.boundary_edges, 0);
    assert_int_equal(ta.components, 1);
    assert_int_equal(ta.euler, 2);
    assert_true(ea <= 0.1);
    /* the same measured surface either way */
    assert_true(tb.manifold && tb.components == 1 && tb.euler == 2);
    assert_true(fabs(aa - ab) < 0.01 * ab);
    assert_true(fabs(ea - eb) < 0.03);
    /* the shadows to the volume's faces (the old closure) are fill, and the measured surface
     * is the same: the kind does not depend on the closure */
    assert_int_equal(grid_set_closure(a.g, GRID_CLOSURE_VOLUME, NULL), 0);
    mesh mv;
    mesh_topology tv;
    double ev, xv, av;
    uint32_t fv;
    measured_of(&a, &mv, &tv, &ev, &xv, &av, &fv);
    print_message("volume closure: fill %u, measured %u\n", fv, mv.nt);
    assert_true(fv > 0);
    assert_true(mesh_equal(&mv, &ma));
    mesh_free(&mv);
    mesh_free(&ma);
    mesh_free(&mb);
    scan_close(&a);
    scan_close(&b);
}

/* The kinds a store's records carry, against the full march's kinds, bit for bit. */
static void store_matches_full(const scan *s, const mesh_store *st, const char *method)
{
    mesh u, f;
    uint8_t *ku, *kf;
    assert_int_equal(mesh_store_union_kinds(st, &u, &ku), 0);
    march_kinds(s, method, &f, &kf);
    assert_true(mesh_equal(&u, &f));
    assert_memory_equal(ku, kf, f.nt);
    mesh_free(&u);
    mesh_free(&f);
    free(ku);
    free(kf);
}

static void incremental_kinds(void **unused)
{
    (void)unused;
    scan s;
    scan_open(&s, 0);
    const char *methods[] = {"delaunay", "rd", "tetra"};
    mesher *ms[3];
    for (int i = 0; i < 3; i++)
        assert_non_null(ms[i] = mesher_new(s.g, extractor_find(methods[i]), 1));
    mesh_delta d = {0};
    for (int k = 0; k < 10; k++) {
        double a = 2 * M_PI * k / 10;
        double eye[3] = {1.4 * cos(a) * cos(0.436), 1.4 * sin(a) * cos(0.436), 1.4 * sin(0.436)};
        view(&s, eye, (uint64_t)k);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(mesher_note_flips(ms[i], &s.fl), 0);
            assert_int_equal(mesher_march(ms[i], &d), 0);
            for (size_t u = 1; u < d.n; u++) /* sorted by id, fill records too */
                assert_true(d.u[u - 1].id < d.u[u].id);
        }
        flip_list_clear(&s.fl);
        if (k % 3 == 2)
            for (int i = 0; i < 3; i++)
                store_matches_full(&s, mesher_store(ms[i]), methods[i]);
    }
    for (int i = 0; i < 3; i++)
        store_matches_full(&s, mesher_store(ms[i]), methods[i]);
    /* fill records: ids of their blocks with bit 61 flipped, each block's coordinates */
    size_t nfill = 0;
    for (size_t i = 0; i < mesh_store_count(mesher_store(ms[0])); i++) {
        block_id id;
        mesh_store_at(mesher_store(ms[0]), i, &id, NULL);
        if (block_id_is_fill(id)) {
            nfill++;
            int b[3], c[3];
            block_id_unpack(id, b);
            block_id_unpack(block_id_base(id), c);
            assert_memory_equal(b, c, sizeof b);
            assert_true(block_id_base(id) == (id ^ BLOCK_ID_FILL_BIT));
        }
    }
    assert_true(nfill > 0);
    /* saved and loaded: the same kinds */
    char path[] = "/tmp/fccmesh-surface-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    char err[256];
    assert_int_equal(grid_file_save(path, s.g, NULL, err, sizeof err), 0);
    scan t = s;
    assert_non_null(t.g = grid_file_load(path, NULL, err, sizeof err));
    unlink(path);
    store_matches_full(&t, mesher_store(ms[0]), methods[0]);
    grid_free(t.g);
    mesh_delta_free(&d);
    for (int i = 0; i < 3; i++)
        mesher_free(ms[i]);
    scan_close(&s);
}

static void block_id_marks(void **unused)
{
    (void)unused;
    const int lim = GRID_COORD_LIMIT / GRID_B;
    const int cs[] = {0, 1, -1, lim - 1, -lim, 12345, -54321};
    for (size_t i = 0; i < sizeof cs / sizeof cs[0]; i++)
        for (size_t j = 0; j < sizeof cs / sizeof cs[0]; j++) {
            block_id id = block_id_pack(cs[i], cs[j], cs[(i + j) % 7]);
            assert_false(block_id_is_fill(id));
            assert_true(block_id_is_fill(block_id_fill(id)));
            assert_true(block_id_fill(id) != id);
            assert_true(block_id_base(block_id_fill(id)) == id);
            assert_true(block_id_fill(id) >> 63 == 0); /* still a valid wire id */
        }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(block_id_marks),       cmocka_unit_test(kinds_match_oracle),
        cmocka_unit_test(partial_scan),         cmocka_unit_test(every_side_misses_no_evidence),
        cmocka_unit_test(incremental_kinds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
