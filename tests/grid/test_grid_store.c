/* The block store: flips, clamping, lattice parity, negative coordinates, gather, ids. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "grid/grid.h"
#include "grid/block_set.h"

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

/* The occupancy bits (what the extractors gather) against the values, through every kind of
 * write: set, add, a working volume, a min-weight change, a clone; bit rows equal the byte
 * gather for boxes at any offset. */
static void check_rows(const grid_t *g, int x0, int y0, int z0)
{
    int lo[3] = {x0, y0, z0}, dim[3] = {64, 21, 19};
    for (int w = 1; w <= 64; w += 21) {
        dim[0] = w;
        uint8_t *occ = malloc((size_t)w * dim[1] * dim[2]);
        uint64_t *rows = malloc(sizeof *rows * (size_t)dim[1] * dim[2]);
        grid_gather(g, lo, dim, occ);
        grid_gather_rows(g, lo, dim, rows);
        for (int r = 0; r < dim[1] * dim[2]; r++)
            for (int x = 0; x < w; x++)
                assert_int_equal((int)(rows[r] >> x & 1), occ[(size_t)r * w + x]);
        for (int r = 0; r < dim[1] * dim[2]; r++)
            if (w < 64)
                assert_true(rows[r] >> w == 0);
        free(occ);
        free(rows);
    }
}

static void test_occupancy_bits(void **st)
{
    (void)st;
    for (int k = 0; k < 2; k++) {
        grid_t *g = grid_new(k ? LATTICE_FCC : LATTICE_CUBIC, NULL);
        srand(11 + k);
        for (int i = 0; i < 6000; i++) {
            int x = rand() % 60 - 30, y = rand() % 60 - 30, z = rand() % 60 - 30;
            if (rand() & 1)
                grid_set(g, x, y, z, (int8_t)(rand() % 9 - 4), NULL);
            else
                grid_add(g, x, y, z, rand() % 9 - 4, NULL);
        }
        assert_true(grid_check_bits(g));
        int blo[3] = {-3, -2, -2}, bhi[3] = {2, 1, 2};
        assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
        assert_true(grid_check_bits(g));
        for (size_t i = 0; i < grid_block_count(g); i++) { /* direct writes, then the recount */
            grid_block *b = grid_block_at_mut(g, i);
            for (int q = 0; q < GRID_B_VOL; q += 1 + rand() % 5) {
                if (k && ((q & 15) + (q >> 4 & 15) + (q >> 8)) & 1)
                    continue; /* fcc: only lattice points are ever written */
                b->v[q] = (int8_t)(rand() % 255 - 127);
                b->w[q] = (uint8_t)(rand() % 4);
            }
            grid_block_recount(g, b);
        }
        assert_true(grid_check_bits(g));
        grid_set_min_weight(g, 2);
        assert_true(grid_check_bits(g));
        check_rows(g, -37, -20, -17);
        check_rows(g, 5, 3, -40);
        check_rows(g, -64, 0, 0);
        grid_t *c = grid_clone(g);
        assert_true(grid_check_bits(c));
        check_rows(c, -21, -9, -1);
        grid_free(c);
        /* a wrong bit is seen */
        grid_block *b = grid_block_at_mut(g, 0);
        b->occ[5] ^= 4;
        assert_false(grid_check_bits(g));
        grid_free(g);
    }
}

/* block_set against a plain array: adds, removes, the walk (every id once, nothing removed),
 * then take_sorted (ascending, the set emptied). */
static void test_block_set_walk(void **unused)
{
    (void)unused;
    enum { N = 3000 };
    static uint8_t in[N];
    memset(in, 0, sizeof in);
    block_set s = {0};
    uint64_t r = 12345;
    for (int i = 0; i < 4 * N; i++) {
        r = r * 6364136223846793005u + 1442695040888963407u;
        const unsigned k = (unsigned)(r >> 33) % N;
        const block_id id = (block_id)k * 7919u + 3u;
        if ((r >> 20) & 3) {
            assert_int_equal(block_set_add(&s, id), !in[k]);
            in[k] = 1;
        } else {
            assert_int_equal(block_set_remove(&s, id), in[k]);
            in[k] = 0;
        }
    }
    size_t want = 0;
    for (int k = 0; k < N; k++)
        want += in[k];
    assert_int_equal(s.n, want);
    static uint8_t seen[N];
    memset(seen, 0, sizeof seen);
    size_t pos = 0, got = 0;
    block_id id;
    while (block_set_next(&s, &pos, &id)) {
        assert_int_equal((id - 3u) % 7919u, 0);
        const unsigned k = (unsigned)((id - 3u) / 7919u);
        assert_true(k < N && in[k] && !seen[k]);
        seen[k] = 1;
        got++;
    }
    assert_int_equal(got, want);
    assert_int_equal(block_set_next(&s, &pos, &id), 0); /* stays at the end */
    assert_int_equal(s.n, want);                        /* the walk removed nothing */
    block_id *out = malloc(want * sizeof *out);
    assert_int_equal(block_set_take_sorted(&s, out, want), want);
    for (size_t i = 1; i < want; i++)
        assert_true(out[i - 1] < out[i]);
    assert_int_equal(s.n, 0);
    pos = 0;
    assert_int_equal(block_set_next(&s, &pos, &id), 0);
    /* a table grown for thousands that now holds a few: emptying it leaves a small one (so a
     * frame's take costs its few ids, not the largest set ever held), with room to put the
     * taken ids back without growing */
    for (size_t i = 0; i < want; i++)
        assert_int_equal(block_set_add(&s, out[i]), 1);
    const size_t big = s.cap;
    for (size_t i = 5; i < want; i++)
        assert_int_equal(block_set_remove(&s, out[i]), 1);
    block_id few[5];
    assert_int_equal(block_set_take_sorted(&s, few, 5), 5);
    assert_true(s.cap < big && s.cap <= 64);
    const size_t small = s.cap;
    for (int i = 0; i < 5; i++)
        assert_int_equal(block_set_add(&s, few[i]), 1);
    assert_int_equal(s.cap, small);
    free(out);
    block_set_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_block_id_roundtrip),
        cmocka_unit_test(test_block_set_walk),
        cmocka_unit_test(test_flips_and_parity),
        cmocka_unit_test(test_gather_matches_get),
        cmocka_unit_test(test_occupancy_bits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
