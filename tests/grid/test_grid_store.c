/* The block store: flips, clamping, lattice parity, negative coordinates, gather, ids. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>
#include "grid/grid.h"

static void test_block_id_roundtrip(void **st)
{
    (void)st;
    int cases[][3] = {{0, 0, 0}, {-1, 2, -3}, {(1 << 20) - 1, -(1 << 20), 7}, {-5, -5, -5}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int b[3];
        block_id_unpack(block_id_pack(cases[i][0], cases[i][1], cases[i][2]), b);
        assert_int_equal(b[0], cases[i][0]);
        assert_int_equal(b[1], cases[i][1]);
        assert_int_equal(b[2], cases[i][2]);
    }
    assert_true(block_id_pack(1, 0, 0) != block_id_pack(0, 1, 0));
}

static void test_flips_and_parity(void **st)
{
    (void)st;
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    flip_list f = {0};
    assert_int_equal(grid_set(g, 1, 0, 0, 10, &f), -1); /* odd: not an fcc point */
    assert_int_equal(grid_add(g, -1, -1, 0, 5, &f), 1);
    assert_int_equal(grid_add(g, -1, -1, 0, 5, &f), 0);
    assert_int_equal(grid_get(g, -1, -1, 0), 10);
    assert_int_equal(grid_add(g, -1, -1, 0, -20, &f), 1);
    assert_int_equal(f.n, 2);
    assert_int_equal(f.p[0].x, -1);
    assert_int_equal(grid_add(g, -1, -1, 0, -1000, NULL), 0);
    int8_t lo, hi;
    grid_get_clamp(g, &lo, &hi);
    assert_int_equal(grid_get(g, -1, -1, 0), lo);
    assert_int_equal(grid_count_occupied(g), 0);
    assert_int_equal(grid_get(g, 1000, 2000, -3000), 0);
    flip_list_free(&f);
    grid_free(g);
}

static void test_gather_matches_get(void **st)
{
    (void)st;
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    srand(7);
    for (int i = 0; i < 4000; i++) {
        int x = rand() % 70 - 35, y = rand() % 70 - 35, z = rand() % 70 - 35;
        grid_set(g, x, y, z, (int8_t)(rand() % 9 - 4), NULL);
    }
    int lo[3] = {-33, -20, -17}, dim[3] = {61, 45, 50};
    uint8_t *occ = malloc((size_t)dim[0] * dim[1] * dim[2]);
    grid_gather(g, lo, dim, occ);
    size_t i = 0, n = 0;
    for (int z = 0; z < dim[2]; z++)
        for (int y = 0; y < dim[1]; y++)
            for (int x = 0; x < dim[0]; x++, i++) {
                assert_int_equal(occ[i], grid_occupied(g, lo[0] + x, lo[1] + y, lo[2] + z));
                n += occ[i];
            }
    assert_true(n > 0);
    grid_t *c = grid_clone(g);
    assert_int_equal(grid_count_occupied(c), grid_count_occupied(g));
    grid_free(c);
    free(occ);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_block_id_roundtrip),
        cmocka_unit_test(test_flips_and_parity),
        cmocka_unit_test(test_gather_matches_get),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
