/* Invariant 1: the incrementally maintained mesh equals a full re-march, bit for bit, after
 * every step of randomised scenarios (moving balls, noise, changes straddling block edges and
 * corners, shapes shrinking to nothing), for every registered method and an independent test
 * extractor. Snapshot + deltas rebuild the mesh; applying a delta twice changes nothing;
 * only blocks whose mesh changed are emitted, and only blocks within reach of a flip. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "grid/task_pool.h"
#include "march/incremental.h"
#include "mesh/mesh_topology.h"
#include "tests/incremental/faces_extractor.h"

static uint64_t rng_state;
static uint32_t rnd(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(rng_state >> 33);
}
static int rnd_in(int lo, int hi) { return lo + (int)(rnd() % (uint32_t)(hi - lo + 1)); }

static int scale(void) { return getenv("FCCMESH_SANITIZED") ? 4 : 1; }

/* --threads: every scenario's deltas are folded into g_digest; run at 1, 2 and 4 threads */
static task_pool *g_pool;
static uint64_t g_digest = 14695981039346656037ULL;
static void digest(const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++)
        g_digest = (g_digest ^ c[i]) * 1099511628211ULL;
}

typedef struct harness {
    grid_t *g;
    const extractor *ex;
    mesher *m;
    mesh_store *client;
    flip_list flips;
    mesh_delta d;
    uint64_t steps, updates;
} harness;

static void h_init(harness *h, const extractor *ex)
{
    memset(h, 0, sizeof *h);
    h->ex = ex;
    h->g = grid_new(ex->lattice, NULL);
    h->m = mesher_new(h->g, ex, 42);
    if (h->m && g_pool)
        assert_int_equal(mesher_set_pool(h->m, g_pool), 0);
    h->client = mesh_store_new();
    assert_non_null(h->g);
    assert_non_null(h->m);
    assert_non_null(h->client);
}

static void h_free(harness *h)
{
    mesher_free(h->m);
    mesh_store_free(h->client);
    grid_free(h->g);
    flip_list_free(&h->flips);
    mesh_delta_free(&h->d);
}

static int within_reach_of_flip(const harness *h, block_id id)
{
    int b[3];
    block_id_unpack(id, b);
    for (size_t i = 0; i < h->flips.n; i++) {
        int p[3] = {h->flips.p[i].x, h->flips.p[i].y, h->flips.p[i].z}, ok = 1;
        for (int a = 0; a < 3 && ok; a++) {
            int lo = b[a] * GRID_B, hi = lo + GRID_B - 1; /* anchors of the block */
            ok = p[a] + h->ex->reach >= lo && p[a] - h->ex->reach <= hi;
        }
        if (ok)
            return 1;
    }
    return 0;
}

/* One step: the flips recorded in h->flips have been applied to the grid. */
static void h_step(harness *h)
{
    assert_int_equal(mesher_note_flips(h->m, &h->flips), 0);
    assert_int_equal(mesher_march(h->m, &h->d), 0);
    digest(&h->d.seq, sizeof h->d.seq);
    for (size_t i = 0; i < h->d.n; i++) {
        digest(&h->d.u[i].id, sizeof h->d.u[i].id);
        digest(&h->d.u[i].revision, sizeof h->d.u[i].revision);
        digest(h->d.u[i].m.v, h->d.u[i].m.nv * sizeof *h->d.u[i].m.v);
        digest(h->d.u[i].m.t, h->d.u[i].m.nt * sizeof *h->d.u[i].m.t);
    }
    for (size_t i = 0; i < h->d.n; i++) {
        const block_update *u = &h->d.u[i];
        if (i)
            assert_true(h->d.u[i - 1].id < u->id);
        assert_true(within_reach_of_flip(h, u->id));
        const mesh *held = mesh_store_find(h->client, u->id, NULL);
        mesh empty = {0};
        assert_false(mesh_equal(held ? held : &empty, &u->m)); /* a real change */
        /* the delta holds the mesher's own arrays, not a copy (mesh_share) */
        const mesh *mine = mesh_store_find(mesher_store(h->m), u->id, NULL);
        assert_ptr_equal(mine ? mine->v : NULL, u->m.v);
    }
    int changed = mesh_store_apply(h->client, &h->d);
    assert_int_equal(changed, (int)h->d.n);
    assert_int_equal(mesh_store_apply(h->client, &h->d), 0); /* idempotent */
    h->updates += h->d.n;

    mesh inc, full, cli;
    assert_int_equal(mesh_store_union(mesher_store(h->m), &inc), 0);
    assert_int_equal(march_full(h->g, h->ex, &full, NULL), 0);
    assert_int_equal(mesh_store_union(h->client, &cli), 0);
    if (!mesh_equal(&inc, &full))
        fail_msg("%s: incremental mesh (%u tris) != full re-march (%u tris) at step %llu", h->ex->name, inc.nt,
                 full.nt, (unsigned long long)h->steps);
    assert_true(mesh_equal(&cli, &full));
    mesh_free(&inc);
    mesh_free(&full);
    mesh_free(&cli);
    flip_list_clear(&h->flips);
    h->steps++;
}

static void set_ball(harness *h, const double c[3], double r, int8_t v)
{
    int lo[3], hi[3];
    for (int a = 0; a < 3; a++) {
        lo[a] = (int)floor(c[a] - r) - 1;
        hi[a] = (int)ceil(c[a] + r) + 1;
    }
    for (int z = lo[2]; z <= hi[2]; z++)
        for (int y = lo[1]; y <= hi[1]; y++)
            for (int x = lo[0]; x <= hi[0]; x++) {
                double dx = x - c[0], dy = y - c[1], dz = z - c[2];
                if (dx * dx + dy * dy + dz * dz <= r * r && lattice_is_point(h->ex->lattice, x, y, z))
                    assert_true(grid_set(h->g, x, y, z, v, &h->flips) >= 0);
            }
}

static void scenario_moving_ball(const extractor *ex)
{
    harness h;
    h_init(&h, ex);
    double c[3] = {16.3, 15.7, 16.1}, r = 5.2;
    int steps = 24 / scale();
    for (int s = 0; s < steps; s++) {
        set_ball(&h, c, r, -GRID_LOGODDS_ONE);
        for (int a = 0; a < 3; a++)
            c[a] += (double)rnd_in(-30, 30) / 10.0;
        r = 2.0 + (double)rnd_in(0, 50) / 10.0;
        set_ball(&h, c, r, GRID_LOGODDS_ONE);
        h_step(&h);
    }
    assert_true(h.updates > 0);
    h_free(&h);
}

static void scenario_noise_corners(const extractor *ex)
{
    harness h;
    h_init(&h, ex);
    int steps = 120 / scale();
    for (int s = 0; s < steps; s++) {
        /* points around a block corner (multiple of GRID_B on all axes, negatives too); mostly
         * a few points, so a flip's neighbour blocks are not dirtied by other flips */
        int cx = GRID_B * rnd_in(-1, 1), cy = GRID_B * rnd_in(-1, 1), cz = GRID_B * rnd_in(-1, 1);
        int n = rnd() % 4 == 0 ? rnd_in(10, 60) : rnd_in(1, 3);
        for (int i = 0; i < n; i++) {
            int x = cx + rnd_in(-4, 3), y = cy + rnd_in(-4, 3), z = cz + rnd_in(-4, 3);
            if (!lattice_is_point(ex->lattice, x, y, z))
                continue;
            int8_t v = (int8_t)(rnd() & 1 ? GRID_LOGODDS_ONE : -GRID_LOGODDS_ONE);
            assert_true(grid_set(h.g, x, y, z, v, &h.flips) >= 0);
        }
        h_step(&h);
    }
    h_free(&h);
}

static void scenario_shrink_to_nothing(const extractor *ex)
{
    harness h;
    h_init(&h, ex);
    double c[3] = {GRID_B + 0.4, -0.3, GRID_B * 2 - 0.6};
    set_ball(&h, c, 9.0, GRID_LOGODDS_ONE);
    h_step(&h);
    assert_true(mesh_store_count(mesher_store(h.m)) > 0);
    for (double r = 9.0; r > 0; r -= 1.5 * scale()) {
        set_ball(&h, c, 9.5, -GRID_LOGODDS_ONE);
        set_ball(&h, c, r - 1.5 * scale(), GRID_LOGODDS_ONE);
        h_step(&h);
    }
    set_ball(&h, c, 10, -GRID_LOGODDS_ONE);
    h_step(&h);
    assert_int_equal(mesh_store_count(mesher_store(h.m)), 0);
    assert_int_equal(mesh_store_count(h.client), 0);
    h_free(&h);
}

static void scenario_snapshot(const extractor *ex)
{
    harness h;
    h_init(&h, ex);
    double c[3] = {3.5, 4.5, -2.5};
    set_ball(&h, c, 7.0, GRID_LOGODDS_ONE);
    h_step(&h);
    c[0] += 5;
    set_ball(&h, c, 4.0, -GRID_LOGODDS_ONE);
    h_step(&h);
    mesh_delta snap = {0};
    assert_int_equal(mesh_store_snapshot(mesher_store(h.m), &snap), 0);
    mesh_store *fresh = mesh_store_new();
    assert_int_equal(mesh_store_apply(fresh, &snap), (int)snap.n);
    mesh a, b;
    assert_int_equal(mesh_store_union(fresh, &a), 0);
    assert_int_equal(march_full(h.g, ex, &b, NULL), 0);
    assert_true(a.nt > 0);
    assert_true(mesh_equal(&a, &b));
    /* an older delta after the snapshot changes nothing */
    mesh_delta old = {0};
    mesh m0 = {0};
    assert_int_equal(mesh_delta_push(&old, snap.u[0].id, snap.u[0].revision - 1, &m0), 0);
    assert_int_equal(mesh_store_apply(fresh, &old), 0);
    mesh_delta_free(&old);
    mesh_free(&a);
    mesh_free(&b);
    mesh_delta_free(&snap);
    mesh_store_free(fresh);
    h_free(&h);
}

static void run_all(void (*fn)(const extractor *))
{
    rng_state = 12345;
    fn(&TEST_EXTRACTOR_FACES);
    for (size_t i = 0; i < extractor_count(); i++) {
        rng_state = 777 + i;
        print_message("  method %s (reach %d)\n", extractor_at(i)->name, extractor_at(i)->reach);
        fn(extractor_at(i));
    }
}

static void test_moving_ball(void **s) { (void)s; run_all(scenario_moving_ball); }

/* The same scenarios at 1, 2 and 4 threads give the same deltas, bit for bit. */
static void test_threads_identical(void **s)
{
    (void)s;
    static const int threads[] = {1, 2, 4};
    uint64_t d[3];
    for (int i = 0; i < 3; i++) {
        g_pool = task_pool_new(threads[i]);
        assert_non_null(g_pool);
        g_digest = 14695981039346656037ULL;
        run_all(scenario_moving_ball);
        run_all(scenario_noise_corners);
        d[i] = g_digest;
        task_pool_free(g_pool);
        g_pool = NULL;
        if (i)
            assert_true(d[i] == d[0]);
    }
}
static void test_noise_corners(void **s) { (void)s; run_all(scenario_noise_corners); }
static void test_shrink(void **s) { (void)s; run_all(scenario_shrink_to_nothing); }
static void test_snapshot(void **s) { (void)s; run_all(scenario_snapshot); }

/* A failing march (out of memory inside the extractor) leaves a valid partial delta and the
 * rest dirty: publishing the partial delta and marching again converges to the full mesh. */
static int fail_after = -1;
static int march_faces_failing(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    if (fail_after == 0)
        return -1;
    if (fail_after > 0)
        fail_after--;
    return TEST_EXTRACTOR_FACES.march_box(g, lo, hi, out, st);
}

static void test_failed_march_recovers(void **s)
{
    (void)s;
    extractor ex = TEST_EXTRACTOR_FACES;
    ex.march_box = march_faces_failing;
    harness h;
    h_init(&h, &ex);
    double c[3] = {15.5, 16.5, 15.5};
    set_ball(&h, c, 9.0, GRID_LOGODDS_ONE); /* spans 8 blocks */
    assert_int_equal(mesher_note_flips(h.m, &h.flips), 0);
    size_t dirty = mesher_dirty_count(h.m);
    assert_true(dirty >= 8);
    fail_after = 3;
    assert_int_equal(mesher_march(h.m, &h.d), -1);
    assert_int_equal(h.d.n, 3);                        /* the three finished blocks */
    assert_int_equal(h.d.seq, 1);
    assert_int_equal(mesher_dirty_count(h.m), dirty - 3); /* the rest stay dirty */
    assert_int_equal(mesh_store_apply(h.client, &h.d), 3);
    fail_after = -1;
    h_step(&h); /* notes the same flips again (the finished blocks re-march unchanged), marches
                 * the rest, compares with the full re-march and the client */
    assert_int_equal(h.d.seq, 2);
    assert_int_equal(mesher_dirty_count(h.m), 0);
    h_free(&h);
}

/* Invariant 1 must cover every product method, not only what happens to be registered. */
static void test_all_methods_registered(void **s)
{
    (void)s;
    const char *names[] = {"delaunay", "tetra", "rd", "rd-e2", "sharp", "dmc"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (!extractor_find(names[i]))
            fail_msg("method %s is not registered", names[i]);
}

/* The test extractor itself must be right for the comparisons to mean something. */
static void test_faces_extractor_closed(void **s)
{
    (void)s;
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    for (int z = -2; z < 3; z++)
        for (int y = 0; y < 4; y++)
            for (int x = 14; x < 19; x++)
                grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL);
    mesh m;
    mesh_topology t;
    assert_int_equal(march_full(g, &TEST_EXTRACTOR_FACES, &m, NULL), 0);
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    assert_true(t.manifold);
    assert_true(t.oriented);
    assert_int_equal(t.euler, 2);
    assert_int_equal(m.nt, 2 * 2 * (5 * 4 + 4 * 5 + 5 * 5));
    mesh_free(&m);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_all_methods_registered),
        cmocka_unit_test(test_faces_extractor_closed),
        cmocka_unit_test(test_failed_march_recovers),
        cmocka_unit_test(test_moving_ball),
        cmocka_unit_test(test_threads_identical),
        cmocka_unit_test(test_noise_corners),
        cmocka_unit_test(test_shrink),
        cmocka_unit_test(test_snapshot),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
