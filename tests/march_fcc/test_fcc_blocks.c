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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
