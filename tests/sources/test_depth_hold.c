/* Holding small moves (docs/depth-fusion.md, "Holding small moves"): a noisy depth scan of a
 * torus fed to two meshers, one exact and one with mesher_set_hold, frame by frame.
 *   - some re-marches are held back, and some held blocks are sent again later, once their
 *     change passes the threshold or their triangles change;
 *   - after every frame the held mesher's store has the exact one's blocks, each equal to the
 *     exact block or with the same triangles and every vertex within the threshold, and their
 *     union (what a client welds) has no more open edges than the exact mesh: no seams;
 *   - after mesher_flush the store is march_full of the grid, bit for bit, and block by block
 *     equal to the exact mesher's (and it was not before the flush);
 *   - mesh_near and block_set_remove on their own. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "grid/block_set.h"
#include "grid/integrate.h"
#include "grid/task_pool.h"
#include "march/extractor.h"
#include "march/incremental.h"
#include "sim/depth_camera.h"
#include "sim/rng.h"

#define S 0.02
#define TOL (2 * MESHER_PLACE_STEP)

static int sanitized(void) { return getenv("FCCMESH_SANITIZED") != NULL; }

typedef struct scan {
    sim_scene sc;
    grid_t *g;
    integrator *it;
    sim_camera cam;
    uint16_t *px;
} scan;

static void scan_open(scan *s, uint64_t seed)
{
    memset(s, 0, sizeof *s);
    char err[256];
    sim_scene_params p = {0.3, 0.12};
    if (sim_scene_make(&s->sc, "torus", &p, err, sizeof err))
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
    assert_non_null(s->g);
    grid_set_min_weight(s->g, 2);
    double lo[3], hi[3];
    for (int i = 0; i < 3; i++)
        lo[i] = s->sc.lo[i] - 0.06, hi[i] = s->sc.hi[i] + 0.06;
    int blo[3], bhi[3];
    grid_volume_from_world(s->g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(s->g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, S);
    o.no_return_free = 10;
    s->it = integrator_new(&o);
    sim_camera_default_intrinsics(&s->cam, 160, 120);
    s->cam.max_range = 10;
    s->px = malloc(160 * 120 * sizeof *s->px);
    assert_non_null(s->it);
    assert_non_null(s->px);
}

static void scan_close(scan *s)
{
    grid_free(s->g);
    integrator_free(s->it);
    free(s->px);
}

/* View k of n (a golden-spiral point), rendered with noise seed `seed`, integrated. */
static void view_integrate(scan *s, int k, int n, uint64_t seed, double noise, flip_list *fl)
{
    double zc = 1 - (2 * k + 1.0) / n, rr = sqrt(1 - zc * zc), a = k * 2.399963229728653;
    double eye[3] = {1.6 * rr * cos(a), 1.6 * rr * sin(a), 1.6 * zc};
    assert_int_equal(sim_camera_look_at(&s->cam, eye, s->sc.centre), 0);
    s->cam.noise = noise;
    s->cam.seed = seed;
    sim_camera_render(&s->cam, &s->sc, 0, (uint64_t)k, s->px);
    frame f;
    memset(&f, 0, sizeof f);
    f.format = FRAME_Z16;
    f.width = 160, f.height = 120, f.stride = 320;
    f.data = (const uint8_t *)s->px;
    f.size = 160 * 120 * 2;
    f.K = (frame_intrinsics){s->cam.fx, s->cam.fy, s->cam.cx, s->cam.cy};
    memcpy(f.pose.R, s->cam.R, sizeof f.pose.R);
    memcpy(f.pose.t, s->cam.t, sizeof f.pose.t);
    char err[256];
    if (integrate_frame(s->it, s->g, &f, fl, NULL, err, sizeof err))
        fail_msg("%s", err);
}

/* Block by block: the same ids; each held block equal to the exact one or near it. Returns
 * the number of blocks that differ. */
static size_t compare_stores(const mesh_store *held, const mesh_store *exact, const char *when)
{
    if (mesh_store_count(held) != mesh_store_count(exact))
        fail_msg("%s: %zu blocks held, %zu exact", when, mesh_store_count(held), mesh_store_count(exact));
    size_t differ = 0;
    for (size_t i = 0; i < mesh_store_count(exact); i++) {
        block_id id, hid;
        const mesh *e = mesh_store_at(exact, i, &id, NULL), *h = mesh_store_at(held, i, &hid, NULL);
        if (id != hid)
            fail_msg("%s: block %zu: ids differ", when, i);
        if (mesh_equal(h, e))
            continue;
        differ++;
        if (mesh_near(h, e, TOL) != 1)
            fail_msg("%s: a held block is not within %d key units of the exact one", when, TOL);
    }
    return differ;
}

static int cmp_u64(const void *a, const void *b)
{
    const uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

/* Edges of m used by one triangle only (its boundary; a seam between a held block and a
 * published neighbour that disagree on a shared vertex shows up as such edges). */
static size_t open_edges(const mesh *m)
{
    uint64_t *e = malloc(3 * (size_t)m->nt * sizeof *e + 1);
    assert_non_null(e);
    size_t n = 0;
    for (uint32_t i = 0; i < m->nt; i++)
        for (int k = 0; k < 3; k++) {
            uint64_t a = m->t[i][k], b = m->t[i][(k + 1) % 3];
            e[n++] = a < b ? a << 32 | b : b << 32 | a;
        }
    qsort(e, n, sizeof *e, cmp_u64);
    size_t open = 0;
    for (size_t i = 0; i < n;) {
        size_t j = i + 1;
        while (j < n && e[j] == e[i])
            j++;
        open += j - i == 1;
        i = j;
    }
    free(e);
    return open;
}

/* The published mesh (the union of the held mesher's blocks, welded by key) has no more
 * open edges than the exact one: holding never opens a seam. */
static void no_seams(const mesher *hold, const mesher *exact, const char *when, int k)
{
    mesh h, e;
    assert_int_equal(mesh_store_union(mesher_store(hold), &h), 0);
    assert_int_equal(mesh_store_union(mesher_store(exact), &e), 0);
    const size_t oh = open_edges(&h), oe = open_edges(&e);
    if (oh != oe)
        fail_msg("%s frame %d: the published mesh has %zu open edges, the exact one %zu (%zu blocks held)", when,
                 k, oh, oe, mesher_held_count(hold));
    mesh_free(&h);
    mesh_free(&e);
}

static void hold_and_flush(const char *method, uint64_t seed)
{
    scan s;
    scan_open(&s, seed);
    const extractor *ex = extractor_find(method);
    mesher *exact = mesher_new(s.g, ex, 1), *hold = mesher_new(s.g, ex, 1);
    assert_non_null(exact);
    assert_non_null(hold);
    mesher_set_hold(hold, TOL);
    task_pool *pool = task_pool_new(2); /* the holding mesher compares on the pool, as the daemon's */
    assert_non_null(pool);
    assert_int_equal(mesher_set_pool(hold, pool), 0);
    assert_int_equal(mesher_mark_all(exact), 0);
    assert_int_equal(mesher_mark_all(hold), 0);
    flip_list fl = {0};
    int views = 16, passes = sanitized() ? 2 : 3; /* 16 views: blocks without fill, which may be held */
    size_t resent = 0, max_differ = 0;
    for (int k = 0; k < views * passes; k++) {
        flip_list_clear(&fl);
        view_integrate(&s, k % views, views, 99 + (uint64_t)(k / views), 0.004, &fl);
        assert_int_equal(mesher_note_flips(exact, &fl) < 0, 0);
        assert_int_equal(mesher_note_flips(hold, &fl) < 0, 0);
        /* the blocks that differ before this march are the held ones */
        block_set was_held = {0};
        const mesh_store *hs = mesher_store(hold), *es = mesher_store(exact);
        for (size_t i = 0; i < mesh_store_count(es); i++) {
            block_id id;
            const mesh *e = mesh_store_at(es, i, &id, NULL), *h = mesh_store_find(hs, id, NULL);
            if (h && !mesh_equal(h, e))
                assert_int_equal(block_set_add(&was_held, id) >= 0, 1);
        }
        mesh_delta de = {0}, dh = {0};
        assert_int_equal(mesher_march(exact, &de), 0);
        assert_int_equal(mesher_march(hold, &dh), 0);
        for (size_t i = 0; i < dh.n; i++)
            resent += block_set_has(&was_held, dh.u[i].id) ? 1 : 0;
        block_set_free(&was_held);
        mesh_delta_free(&de);
        mesh_delta_free(&dh);
        size_t differ = compare_stores(hs, es, method);
        if (differ > max_differ)
            max_differ = differ;
        assert_int_equal(differ, mesher_held_count(hold));
        no_seams(hold, exact, method, k);
    }
    /* on this small torus every small move shares a vertex with a block whose triangles
     * change in the same march, so holding releases it (no seam); hold_one_block holds */
    const mesher_stats *st = mesher_get_stats(hold);
    if (st->blocks_held + st->blocks_unheld == 0)
        fail_msg("%s: no small move was found", method);
    if (st->blocks_held && 2 * st->blocks_held_paired < st->blocks_held)
        fail_msg("%s: %llu of %llu holds through the element pairing", method,
                 (unsigned long long)st->blocks_held_paired, (unsigned long long)st->blocks_held);
    (void)resent;
    (void)max_differ;
    mesh full, inc;
    assert_int_equal(march_full(s.g, ex, &full, NULL), 0);
    assert_int_equal(mesh_store_union(mesher_store(hold), &inc), 0);
    size_t held_now = mesher_held_count(hold);
    if (held_now && mesh_equal(&inc, &full))
        fail_msg("%s: %zu blocks held, yet the mesh is already exact", method, held_now);
    mesh_free(&inc);
    mesh_delta d = {0};
    uint64_t seq0 = mesher_seq(hold);
    assert_int_equal(mesher_flush(hold, &d), 0);
    assert_int_equal(d.n, held_now);
    assert_int_equal(mesher_seq(hold), seq0 + (held_now ? 1 : 0));
    mesh_delta_free(&d);
    assert_int_equal(mesher_held_count(hold), 0);
    assert_int_equal(compare_stores(mesher_store(hold), mesher_store(exact), "flushed"), 0);
    assert_int_equal(mesh_store_union(mesher_store(hold), &inc), 0);
    if (!mesh_equal(&inc, &full))
        fail_msg("%s: flushed != full (%u vs %u triangles)", method, inc.nt, full.nt);
    mesh_free(&inc);
    mesh_free(&full);
    /* a second flush has nothing to do */
    assert_int_equal(mesher_flush(hold, &d), 0);
    assert_int_equal(d.n, 0);
    mesh_delta_free(&d);
    flip_list_free(&fl);
    mesher_free(exact);
    mesher_free(hold);
    task_pool_free(pool);
    scan_close(&s);
}

/* Both meshers note the same changed points (as the integrator reports them) and march. */
static void march_both(mesher *exact, mesher *hold, const flip_list *fl)
{
    assert_int_equal(mesher_note_flips(exact, fl) < 0, 0);
    assert_int_equal(mesher_note_flips(hold, fl) < 0, 0);
    mesh_delta de = {0}, dh = {0};
    assert_int_equal(mesher_march(exact, &de), 0);
    assert_int_equal(mesher_march(hold, &dh), 0);
    mesh_delta_free(&de);
    mesh_delta_free(&dh);
}

/* Nudge the observed values of block b's points whose local coordinates lie in [lo, hi] on
 * every axis away from zero by one, except those within 2 of zero (no occupancy flips) and
 * the saturated ones, and note each; returns how many moved. */
static int nudge(grid_t *g, const int b[3], const int lo[3], const int hi[3], flip_list *fl)
{
    grid_block *k = (grid_block *)grid_find_block(g, b[0], b[1], b[2]);
    assert_non_null(k);
    int n = 0;
    for (int z = lo[2]; z <= hi[2]; z++)
        for (int y = lo[1]; y <= hi[1]; y++)
            for (int x = lo[0]; x <= hi[0]; x++) {
                const int i = (z * GRID_B + y) * GRID_B + x;
                if (k->w[i] < grid_min_weight(g) || (k->v[i] >= -2 && k->v[i] <= 2) || k->v[i] <= -126 || k->v[i] >= 126)
                    continue;
                k->v[i] = (int8_t)(k->v[i] + (k->v[i] > 0 ? 1 : -1));
                assert_int_equal(flip_list_push(fl, b[0] * GRID_B + x, b[1] * GRID_B + y, b[2] * GRID_B + z), 0);
                n++;
            }
    grid_block_recount(g, k);
    return n;
}

/* Block b's centre point flips (a bubble or a hole in b alone: b's triangles change), noted. */
static void flip_centre(grid_t *g, const int b[3], flip_list *fl)
{
    grid_block *k = (grid_block *)grid_find_block(g, b[0], b[1], b[2]);
    assert_non_null(k);
    const int c = GRID_B / 2, i = (c * GRID_B + c) * GRID_B + c;
    const int occ = grid_occupied(g, b[0] * GRID_B + c, b[1] * GRID_B + c, b[2] * GRID_B + c);
    k->v[i] = (int8_t)(occ ? -60 : 60);
    k->w[i] = k->w[i] > grid_min_weight(g) ? k->w[i] : grid_min_weight(g);
    assert_int_equal(flip_list_push(fl, b[0] * GRID_B + c, b[1] * GRID_B + c, b[2] * GRID_B + c), 0);
    grid_block_recount(g, k);
}

/* Holding without seams, on blocks chosen in a scanned torus (docs/depth-fusion.md):
 *   1. values moved only inside block A (more than a lattice unit from its faces): A is held
 *      although its neighbours are re-marched too;
 *   2. values moved next to A's face with neighbour B: both may hold the shared vertices;
 *   3. then a point of B flips (B's triangles change) while nothing in A's cells does: A is
 *      re-marched and published with B;
 *   4. A's face values move while B's triangles change, in one march: A is published with B;
 *   after each the welded mesh has no seam (with either rule off it has);
 *   5. the flush makes the store march_full again. */
static void hold_one_block(void **unused)
{
    (void)unused;
    scan s;
    scan_open(&s, 31);
    const extractor *ex = extractor_find("delaunay");
    flip_list fl = {0};
    for (int k = 0; k < 24; k++) /* every side seen twice or more: blocks without fill to hold */
        view_integrate(&s, k, 24, 5, 0.004, &fl);
    flip_list_clear(&fl);
    mesher *exact = mesher_new(s.g, ex, 1), *hold = mesher_new(s.g, ex, 1);
    assert_non_null(exact);
    assert_non_null(hold);
    mesher_set_hold(hold, 4 * MESHER_PLACE_STEP);
    assert_int_equal(mesher_mark_all(exact), 0);
    assert_int_equal(mesher_mark_all(hold), 0);
    march_both(exact, hold, &fl);
    /* A: a block with many vertices whose +x neighbour B has a mesh too */
    const mesh_store *es = mesher_store(exact);
    int a[3] = {0, 0, 0}, found = 0;
    uint32_t best = 0;
    for (size_t i = 0; i < mesh_store_count(es); i++) {
        block_id id;
        const mesh *m = mesh_store_at(es, i, &id, NULL);
        int b[3];
        block_id_unpack(id, b);
        const mesh *nb = mesh_store_find(es, block_id_pack(b[0] + 1, b[1], b[2]), NULL);
        /* blocks with fill triangles are never held (docs/depth-fusion.md, "Measured and fill") */
        if (block_id_is_fill(id) || mesh_store_find(es, block_id_fill(id), NULL))
            continue;
        if (m->nv > best && nb && nb->nt > 100) {
            best = m->nv;
            memcpy(a, b, sizeof a);
            found = 1;
        }
    }
    assert_true(found);
    const int bb[3] = {a[0] + 1, a[1], a[2]};
    /* 1: inside A only */
    const int in_lo[3] = {3, 3, 3}, in_hi[3] = {12, 12, 12};
    assert_true(nudge(s.g, a, in_lo, in_hi, &fl) > 0);
    march_both(exact, hold, &fl);
    flip_list_clear(&fl);
    const mesh *pa = mesh_store_find(mesher_store(hold), block_id_pack(a[0], a[1], a[2]), NULL);
    const mesh *xa = mesh_store_find(es, block_id_pack(a[0], a[1], a[2]), NULL);
    assert_non_null(pa);
    if (mesh_equal(pa, xa) || mesher_held_count(hold) == 0)
        fail_msg("step 1: block A was not held (%zu held)", mesher_held_count(hold));
    no_seams(hold, exact, "step 1", 1);
    /* 2: values next to A's +x face: A and B both move a vertex they share, both may be held */
    const int face_lo[3] = {GRID_B - 1, 0, 0}, face_hi[3] = {GRID_B - 1, GRID_B - 1, GRID_B - 1};
    assert_true(nudge(s.g, a, face_lo, face_hi, &fl) > 0);
    march_both(exact, hold, &fl);
    flip_list_clear(&fl);
    no_seams(hold, exact, "step 2", 2);
    /* 3: then B's triangles change and A's cells do not: A, held with B's old copy of the
     * shared vertices, is published with B (re-marched because a held neighbour of a dirty
     * block is) */
    flip_centre(s.g, bb, &fl);
    march_both(exact, hold, &fl);
    flip_list_clear(&fl);
    no_seams(hold, exact, "step 3", 3);
    /* 4: both at once: A's face moves while B's triangles change, in one march */
    assert_true(nudge(s.g, a, face_lo, face_hi, &fl) > 0);
    flip_centre(s.g, bb, &fl);
    const uint64_t unheld = mesher_get_stats(hold)->blocks_unheld;
    march_both(exact, hold, &fl);
    flip_list_clear(&fl);
    no_seams(hold, exact, "step 4", 4);
    assert_true(mesher_get_stats(hold)->blocks_unheld > unheld); /* the rule, not luck, published A */
    /* 5: the flush */
    mesh_delta d = {0};
    assert_int_equal(mesher_flush(hold, &d), 0);
    mesh_delta_free(&d);
    mesh full, inc;
    assert_int_equal(march_full(s.g, ex, &full, NULL), 0);
    assert_int_equal(mesh_store_union(mesher_store(hold), &inc), 0);
    assert_true(mesh_equal(&inc, &full));
    mesh_free(&inc);
    mesh_free(&full);
    flip_list_free(&fl);
    mesher_free(exact);
    mesher_free(hold);
    scan_close(&s);
}

static void hold_delaunay(void **st) { (void)st; hold_and_flush("delaunay", 21); }
static void hold_rd(void **st) { (void)st; hold_and_flush("rd", 22); }
static void hold_tetra(void **st) { (void)st; hold_and_flush("tetra", 23); }

static void near_rules(void **st)
{
    (void)st;
    /* canonical: O Z Y X sorted by key; triangles (O,X,Y) and (O,Y,Z) */
    vkey v[4] = {{0, 0, 0}, {0, 0, 840}, {0, 840, 0}, {5, 0, 420}};
    uint32_t t[2][3] = {{0, 2, 1}, {0, 3, 2}};
    mesh a = {.v = v, .nv = 4, .t = t, .nt = 2};
    vkey w[4];
    memcpy(w, v, sizeof w);
    mesh b = {.v = w, .nv = 4, .t = t, .nt = 2};
    assert_int_equal(mesh_near(&a, &b, 0), 1);
    w[2].y += 42;
    assert_int_equal(mesh_near(&a, &b, 42), 1);
    assert_int_equal(mesh_near(&a, &b, 41), 0);
    /* X moves to x = -5 and comes first in sorted order: X O Z Y, the same triangles renamed */
    vkey x[4] = {{-5, 0, 420}, {0, 0, 0}, {0, 0, 840}, {0, 840, 0}};
    uint32_t y[2][3] = {{0, 3, 1}, {1, 3, 2}};
    mesh c = {.v = x, .nv = 4, .t = y, .nt = 2};
    assert_int_equal(mesh_near(&a, &c, 10), 1);
    assert_int_equal(mesh_near(&a, &c, 9), 0);
    /* the same pairing, the second triangle (O,Y,X) instead of (O,Y,Z): differs in its last index */
    uint32_t y2[2][3] = {{0, 3, 1}, {1, 3, 0}};
    mesh c2 = {.v = x, .nv = 4, .t = y2, .nt = 2};
    assert_int_equal(mesh_near(&a, &c2, 10), 0);
    /* the same through a given pairing (the mesher's, through the lattice elements): c's
     * X O Z Y are a's 3 0 1 2; a pairing that is not one-to-one, out of range, or pairs the
     * wrong vertices is refused however large the bound */
    const uint32_t good[4] = {3, 0, 1, 2}, twice[4] = {3, 0, 0, 2}, outside[4] = {4, 0, 1, 2}, wrong[4] = {0, 3, 1, 2};
    assert_int_equal(mesh_near_paired(&a, &c, 10, good), 1);
    assert_int_equal(mesh_near_paired(&a, &c, 9, good), 0);
    assert_int_equal(mesh_near_paired(&a, &c2, 10, good), 0);
    assert_int_equal(mesh_near_paired(&a, &c, 1 << 20, twice), 0);
    assert_int_equal(mesh_near_paired(&a, &c, 1 << 20, outside), 0);
    assert_int_equal(mesh_near_paired(&a, &c, 1 << 20, wrong), 0);
    const uint32_t id[4] = {0, 1, 2, 3};
    assert_int_equal(mesh_near_paired(&a, &b, 42, id), 1);
    assert_int_equal(mesh_near_paired(&a, &b, 41, id), 0);
    /* the same vertices, one triangle turned over */
    uint32_t z[2][3] = {{0, 1, 2}, {0, 3, 2}};
    mesh e = {.v = v, .nv = 4, .t = z, .nt = 2};
    assert_int_equal(mesh_near(&a, &e, 1000), 0);
    mesh empty = {0};
    assert_int_equal(mesh_near(&empty, &empty, 0), 1);
    assert_int_equal(mesh_near(&a, &empty, 1000), 0);
}

static void set_remove(void **st)
{
    (void)st;
    block_set s = {0};
    enum { N = 3000 };
    for (int i = 0; i < N; i++)
        assert_int_equal(block_set_add(&s, block_id_pack(i % 17, i / 17, -i % 5)), 1);
    for (int i = 0; i < N; i += 2)
        assert_int_equal(block_set_remove(&s, block_id_pack(i % 17, i / 17, -i % 5)), 1);
    assert_int_equal(block_set_remove(&s, block_id_pack(0, 0, 0)), 0);
    assert_int_equal(s.n, N / 2);
    for (int i = 0; i < N; i++)
        assert_int_equal(block_set_has(&s, block_id_pack(i % 17, i / 17, -i % 5)), i % 2);
    block_id out[N];
    assert_int_equal(block_set_take_sorted(&s, out, N), N / 2);
    assert_int_equal(s.n, 0);
    block_set_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(near_rules),      cmocka_unit_test(set_remove), cmocka_unit_test(hold_delaunay),
        cmocka_unit_test(hold_rd),         cmocka_unit_test(hold_tetra),      cmocka_unit_test(hold_one_block),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
