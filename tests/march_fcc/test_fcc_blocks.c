/* Marching a box gives exactly the triangles of its cells: march_full (block by block) ==
 * march_full_box (one box, several tiles), and the union of marches of a random partition of
 * the box into pieces equals the whole, bit for bit, for the four fcc methods. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include "fcc_test_util.h"

static const char *const METHODS[] = {"delaunay", "tetra", "rd", "rd-e2"};

static void check_grid(const grid_t *g, uint64_t *seed)
{
    int lo[3], hi[3];
    assert_true(grid_occupied_bounds(g, lo, hi));
    for (int a = 0; a < 3; a++) {
        lo[a] -= 2;
        hi[a] += 2;
    }
    for (int m = 0; m < 4; m++) {
        const extractor *ex = extractor_find(METHODS[m]);
        mesh a, b, c;
        march_stats sa = {0}, sb = {0};
        assert_int_equal(march_full(g, ex, &a, &sa), 0);
        assert_int_equal(march_full_box(g, ex, &b, &sb), 0);
        assert_true(a.nt > 0);
        assert_true(mesh_equal(&a, &b));
        assert_int_equal(sa.cells, sb.cells);
        /* the welded mesh of the whole box (slab by slab when it is wide) is the same mesh */
        mesh w;
        march_stats sw = {0};
        assert_int_equal(march_welded(g, ex, &w, &sw), 0);
        assert_int_equal(mesh_canonicalize(&w), 0);
        assert_true(mesh_equal(&a, &w));
        assert_int_equal(sa.cells, sw.cells);
        mesh_free(&w);
        /* random partition: 1..3 cuts per axis */
        int cut[3][5], nc[3];
        for (int ax = 0; ax < 3; ax++) {
            nc[ax] = 0;
            cut[ax][nc[ax]++] = lo[ax];
            int k = 1 + (int)(3 * rnd01(seed));
            int prev = lo[ax];
            for (int i = 0; i < k; i++) {
                int x = prev + 1 + (int)((hi[ax] - prev - 1) * rnd01(seed));
                if (x >= hi[ax])
                    break;
                cut[ax][nc[ax]++] = prev = x;
            }
            cut[ax][nc[ax]++] = hi[ax];
        }
        tri_soup s = {0};
        for (int i = 0; i + 1 < nc[0]; i++)
            for (int j = 0; j + 1 < nc[1]; j++)
                for (int k = 0; k + 1 < nc[2]; k++) {
                    int l[3] = {cut[0][i], cut[1][j], cut[2][k]}, h[3] = {cut[0][i + 1], cut[1][j + 1], cut[2][k + 1]};
                    assert_int_equal(ex->march_box(g, l, h, &s, NULL), 0);
                }
        assert_int_equal(mesh_from_soup(&c, &s), 0);
        assert_true(mesh_equal(&a, &c));
        soup_free(&s);
        mesh_free(&a);
        mesh_free(&b);
        mesh_free(&c);
    }
}

static void test_small_shapes(void **state)
{
    (void)state;
    uint64_t s = 7;
    int n = sanitized() ? 3 : 12;
    for (int i = 0; i < n; i++) {
        lattice_xf xf;
        xf_identity(&xf);
        xf_set_rotation_deg(&xf, 360 * rnd01(&s), 360 * rnd01(&s), 360 * rnd01(&s));
        for (int a = 0; a < 3; a++)
            xf.t[a] = 100 * rnd01(&s) - 50; /* negative coordinates too */
        shape sh = {i % 2 ? SHAPE_TORUS : SHAPE_BALL, {0, 0, 0}, 3 + 8 * rnd01(&s), 2};
        grid_t *g = digitised(&xf, &sh, sh.R + sh.r, NULL);
        check_grid(g, &s);
        grid_free(g);
    }
}

/* A box wider than one tile (62 x 62 x 30 cells) with full interior blocks. */
static void test_big_ball(void **state)
{
    (void)state;
    uint64_t s = 8;
    lattice_xf xf;
    xf_identity(&xf);
    xf_set_rotation_deg(&xf, 10, 20, 30);
    shape sh = {SHAPE_BALL, {0.3, 0.1, -0.2}, sanitized() ? 20 : 40, 0};
    grid_t *g = digitised(&xf, &sh, sh.R, NULL);
    check_grid(g, &s);
    grid_free(g);
}

/* Per block (the mesher's unit) and per random box: the extractor's canonical mesh (welded
 * from the march, march/fcc/fcc_weld.h) is mesh_from_soup of march_box's soup, bit for bit,
 * and its welded mesh canonicalises to the same. */
static void check_canonical_boxes(const grid_t *g, uint64_t *seed)
{
    for (int m = 0; m < 4; m++) {
        const extractor *ex = extractor_find(METHODS[m]);
        block_id *ids;
        size_t n;
        assert_int_equal(march_candidate_blocks(g, ex, &ids, &n), 0);
        march_scratch *sc = march_scratch_new();
        size_t nonempty = 0;
        for (size_t i = 0; i < n + 8; i++) {
            int lo[3], hi[3];
            if (i < n) {
                int b[3];
                block_id_unpack(ids[i], b);
                for (int a = 0; a < 3; a++)
                    hi[a] = (lo[a] = b[a] * GRID_B) + GRID_B;
            } else { /* random boxes inside the candidates' range */
                int b0[3], b1[3];
                block_id_unpack(ids[0], b0);
                block_id_unpack(ids[n - 1], b1);
                for (int a = 0; a < 3; a++) {
                    lo[a] = b0[a] * GRID_B - 4 + (int)(40 * rnd01(seed));
                    hi[a] = lo[a] + 1 + (int)(50 * rnd01(seed));
                }
            }
            tri_soup s = {0};
            mesh want, got, wel;
            assert_int_equal(ex->march_box(g, lo, hi, &s, NULL), 0);
            assert_int_equal(mesh_from_soup(&want, &s), 0);
            assert_int_equal(march_box_canonical(ex, g, lo, hi, sc, &got, NULL), 0);
            assert_int_equal(march_box_mesh(ex, g, lo, hi, sc, &wel, NULL), 0);
            assert_int_equal(mesh_canonicalize(&wel), 0);
            if (!mesh_equal(&want, &got))
                fail_msg("%s: box %d,%d,%d..%d,%d,%d: canonical march (%u v, %u t) != sorted soup (%u v, %u t)",
                         METHODS[m], lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], got.nv, got.nt, want.nv, want.nt);
            assert_true(mesh_equal(&want, &wel));
            nonempty += want.nt > 0;
            soup_free(&s);
            mesh_free(&want);
            mesh_free(&got);
            mesh_free(&wel);
        }
        assert_true(nonempty > 0);
        march_scratch_free(sc);
        free(ids);
    }
}

static void test_block_canonical(void **state)
{
    (void)state;
    uint64_t s = 11;
    for (int i = 0; i < (sanitized() ? 2 : 6); i++) {
        lattice_xf xf;
        xf_identity(&xf);
        xf_set_rotation_deg(&xf, 360 * rnd01(&s), 360 * rnd01(&s), 360 * rnd01(&s));
        shape sh = {i % 2 ? SHAPE_TORUS : SHAPE_BALL, {0, 0, 0}, 6 + 10 * rnd01(&s), 3};
        grid_t *g = digitised(&xf, &sh, sh.R + sh.r, NULL);
        check_canonical_boxes(g, &s);
        grid_free(g);
    }
}

/* The same with placed vertices: a working volume and random distances and weights, so
 * vertices leave their element centres (and cross their neighbours in key order). */
static void test_block_canonical_placed(void **state)
{
    (void)state;
    uint64_t s = 12;
    for (int i = 0; i < (sanitized() ? 2 : 5); i++) {
        grid_t *g = grid_new(LATTICE_FCC, NULL);
        int blo[3] = {-1, 0, -2}, bhi[3] = {1, 2, 0};
        assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
        shape sh = {SHAPE_BALL, {3.3, 17.1, -9.7}, 9 + 6 * rnd01(&s), 0};
        for (size_t k = 0; k < grid_block_count(g); k++) {
            grid_block *b = grid_block_at_mut(g, k);
            for (int q = 0; q < GRID_B_VOL; q++) {
                int p[3] = {b->b[0] * GRID_B + (q & 15), b->b[1] * GRID_B + (q >> 4 & 15), b->b[2] * GRID_B + (q >> 8)};
                if ((p[0] + p[1] + p[2]) & 1)
                    continue;
                double d = sh.R - sqrt((p[0] - sh.c[0]) * (p[0] - sh.c[0]) + (p[1] - sh.c[1]) * (p[1] - sh.c[1]) +
                                       (p[2] - sh.c[2]) * (p[2] - sh.c[2]));
                double v = 30 * d + 40 * (rnd01(&s) - 0.5);
                b->v[q] = (int8_t)(v > 127 ? 127 : v < -127 ? -127 : v);
                b->w[q] = rnd01(&s) < 0.1 ? 0 : (uint8_t)(1 + 20 * rnd01(&s));
            }
            grid_block_recount(g, b);
        }
        check_canonical_boxes(g, &s);
        grid_free(g);
    }
}

/* The same on noise: every point's distance and weight random, so cells take every case and
 * two triangles of a block often share a directed edge (a non-manifold edge), which only the
 * third index orders. */
static void test_block_canonical_noise(void **state)
{
    (void)state;
    uint64_t s = 13;
    for (int i = 0; i < (sanitized() ? 1 : 3); i++) {
        grid_t *g = grid_new(LATTICE_FCC, NULL);
        int blo[3] = {0, -1, 0}, bhi[3] = {2, 1, 1};
        assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
        for (size_t k = 0; k < grid_block_count(g); k++) {
            grid_block *b = grid_block_at_mut(g, k);
            for (int q = 0; q < GRID_B_VOL; q++) {
                b->v[q] = (int8_t)(254 * rnd01(&s) - 127);
                b->w[q] = rnd01(&s) < 0.2 ? 0 : (uint8_t)(1 + 20 * rnd01(&s));
            }
            grid_block_recount(g, b);
        }
        check_canonical_boxes(g, &s);
        grid_free(g);
    }
}

/* Non-fcc grids are refused. */
static void test_cubic_refused(void **state)
{
    (void)state;
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    grid_set(g, 1, 2, 3, 16, NULL);
    tri_soup s = {0};
    int lo[3] = {0, 0, 0}, hi[3] = {4, 4, 4};
    for (int m = 0; m < 4; m++)
        assert_int_equal(extractor_find(METHODS[m])->march_box(g, lo, hi, &s, NULL), -1);
    assert_int_equal((int)s.n, 0);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_small_shapes),
        cmocka_unit_test(test_big_ball),
        cmocka_unit_test(test_cubic_refused),
        cmocka_unit_test(test_block_canonical),
        cmocka_unit_test(test_block_canonical_placed),
        cmocka_unit_test(test_block_canonical_noise),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
