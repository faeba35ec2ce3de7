/* Occupancy against the rule as docs/depth-fusion.md's table states it (tests/grid/occ_oracle.h,
 * which does not call grid_occ_rule), under the volume closure (--closure volume; the closure
 * hull that narrows hidden space has its own oracle in tests/sources/test_closure_hull.c):
 *   - every (v, w) state the table names, for min_weight 1..6, inside and outside the working
 *     volume, on cubic and fcc (odd positions never occupied): the blocks' occupancy bits, their
 *     n_occupied, grid_occupied, grid_gather, grid_gather_rows and grid_count_occupied;
 *   - grid_set_min_weight recounts the bits under the new m;
 *   - after depth frames integrated into a volume (near-surface, free, hidden and never-seen
 *     points, weights below and above m) every bit equals the table's answer.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include "grid/grid.h"
#include "grid/integrate.h"
#include "tests/grid/occ_oracle.h"

static uint64_t rng = 0x1234567;
static uint32_t rnd(void)
{
    rng = rng * UINT64_C(6364136223846793005) + UINT64_C(1442695040888963407);
    return (uint32_t)(rng >> 33);
}

/* a (v, w) state the table names, w drawn around m so that every row comes up */
static void random_state(int m, int *v, int *w)
{
    switch (rnd() % 6) {
    case 0: /* never seen, or only occluded */
        *w = 0;
        *v = (int)(rnd() % 2);
        break;
    case 1: /* seen only as far free space, few times */
        *w = m > 1 ? 1 + (int)(rnd() % (unsigned)(m - 1)) : m;
        *v = -127;
        break;
    case 2: /* near a surface, few times */
        *w = m > 1 ? 1 + (int)(rnd() % (unsigned)(m - 1)) : m;
        *v = (int)(rnd() % 255) - 127;
        break;
    case 3: /* the boundary values */
        *w = (int)(rnd() % 3) == 0 ? m - 1 : m;
        if (*w == 0)
            *w = m;
        *v = (int[]){-127, -126, -1, 0, 1, 2, 127}[rnd() % 7];
        break;
    default: /* observed, anything */
        *w = m + (int)(rnd() % (unsigned)(256 - m));
        *v = (int)(rnd() % 255) - 127;
        break;
    }
}

static int is_point(lattice_kind k, int x, int y, int z) { return k == LATTICE_CUBIC || !((x + y + z) & 1); }

/* Every position of every block of g against the oracle. */
static void check_all(const grid_t *g)
{
    const int m = grid_min_weight(g);
    const lattice_kind k = grid_lattice(g);
    uint64_t total = 0;
    for (size_t bi = 0; bi < grid_block_count(g); bi++) {
        const grid_block *b = grid_block_at(g, bi);
        uint32_t n = 0;
        for (int i = 0; i < GRID_B_VOL; i++) {
            int x = b->b[0] * GRID_B + (i & 15), y = b->b[1] * GRID_B + ((i >> 4) & 15), z = b->b[2] * GRID_B + (i >> 8);
            int want = occ_oracle(b->v[i], b->w[i], m, b->in_volume, is_point(k, x, y, z));
            if (want < 0)
                fail_msg("position (%d,%d,%d) holds v %d w %d: a state the table does not name", x, y, z, b->v[i],
                         b->w[i]);
            int bit = (b->occ[i >> GRID_B_LOG2] >> (i & (GRID_B - 1))) & 1;
            if (bit != want || grid_occupied(g, x, y, z) != want)
                fail_msg("(%d,%d,%d) v %d w %d m %d in_volume %d: bit %d, grid_occupied %d, table %d", x, y, z, b->v[i],
                         b->w[i], m, b->in_volume, bit, grid_occupied(g, x, y, z), want);
            n += (uint32_t)want;
        }
        assert_int_equal(b->n_occupied, n);
        total += n;
        /* the block as a gathered box and as bit rows */
        int lo[3] = {b->b[0] * GRID_B, b->b[1] * GRID_B, b->b[2] * GRID_B}, dim[3] = {GRID_B, GRID_B, GRID_B};
        uint8_t occ[GRID_B_VOL];
        uint64_t rows[GRID_B * GRID_B];
        grid_gather(g, lo, dim, occ);
        grid_gather_rows(g, lo, dim, rows);
        for (int i = 0; i < GRID_B_VOL; i++) {
            int x = lo[0] + (i & 15), y = lo[1] + ((i >> 4) & 15), z = lo[2] + (i >> 8);
            int want = occ_oracle(b->v[i], b->w[i], m, b->in_volume, is_point(k, x, y, z));
            assert_int_equal(occ[i], want);
            assert_int_equal((int)((rows[i >> GRID_B_LOG2] >> (i & 15)) & 1), want);
        }
    }
    assert_true(grid_count_occupied(g) == total);
}

static void fill_random(grid_t *g, int m)
{
    const lattice_kind k = grid_lattice(g);
    for (size_t bi = 0; bi < grid_block_count(g); bi++) {
        grid_block *b = grid_block_at_mut(g, bi);
        for (int i = 0; i < GRID_B_VOL; i++) {
            int x = b->b[0] * GRID_B + (i & 15), y = b->b[1] * GRID_B + ((i >> 4) & 15), z = b->b[2] * GRID_B + (i >> 8);
            if (!is_point(k, x, y, z))
                continue; /* left as the grid made them */
            int v, w;
            random_state(m, &v, &w);
            b->v[i] = (int8_t)v;
            b->w[i] = (uint8_t)w;
        }
        grid_block_recount(g, b);
    }
}

static void test_table_states(void **st)
{
    (void)st;
    for (int kind = 0; kind < 2; kind++)
        for (int m = 1; m <= 6; m++) {
            grid_t *g = grid_new(kind ? LATTICE_FCC : LATTICE_CUBIC, NULL);
            assert_non_null(g);
            grid_set_min_weight(g, (uint8_t)m);
            int blo[3] = {-1, 0, 0}, bhi[3] = {0, 1, 0};
            assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
            /* the table's rule: hidden counts in the whole volume (the closure hull, which
             * narrows it, has its own oracle: tests/sources/test_closure_hull.c) */
            if (kind)
                assert_int_equal(grid_set_closure(g, GRID_CLOSURE_VOLUME, NULL), 0);
            for (int b = 0; b < 3; b++) /* blocks outside the volume */
                assert_non_null(grid_get_block(g, 3 + b, -2, 1));
            int nin = 0, nout = 0;
            for (size_t i = 0; i < grid_block_count(g); i++)
                grid_block_at(g, i)->in_volume ? nin++ : nout++;
            assert_int_equal(nin, 4);
            assert_int_equal(nout, 3);
            fill_random(g, m);
            check_all(g);
            /* another min_weight over the same values */
            int m2 = m % 6 + 1;
            grid_set_min_weight(g, (uint8_t)m2);
            assert_int_equal(grid_min_weight(g), m2);
            check_all(g);
            grid_free(g);
        }
}

/* A depth frame of a tilted wall (z = 0.8 m + 0.3 x) seen from the origin along +z. */
static void wall_frame(frame *f, uint16_t *px, int W, int H, double shift)
{
    memset(f, 0, sizeof *f);
    const double fx = 60, fy = 55, cx = (W - 1) / 2.0, cy = (H - 1) / 2.0;
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++) {
            double rx = (u - cx) / fx; /* ray (rx, ry, 1): z = (0.8 + shift) / (1 - 0.3 rx) */
            double z = (0.8 + shift) / (1 - 0.3 * rx);
            px[v * W + u] = (u + v) % 17 == 0 ? 0 : (uint16_t)(z * 1000 + 0.5); /* some misses */
        }
    f->format = FRAME_Z16;
    f->width = (uint32_t)W, f->height = (uint32_t)H, f->stride = (uint32_t)W * 2;
    f->data = (const uint8_t *)px;
    f->size = (size_t)W * H * 2;
    f->K = (frame_intrinsics){fx, fy, cx, cy};
    for (int i = 0; i < 3; i++)
        f->pose.R[i * 3 + i] = 1;
}

static void test_integrated_states(void **st)
{
    (void)st;
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.02;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    grid_set_min_weight(g, 2);
    const double lo[3] = {-0.3, -0.25, 0.5}, hi[3] = {0.3, 0.25, 1.1};
    int blo[3], bhi[3];
    grid_volume_from_world(g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    assert_int_equal(grid_set_closure(g, GRID_CLOSURE_VOLUME, NULL), 0); /* the table's rule */
    integrate_opts o;
    integrate_default_opts(&o, xf.s);
    integrator *it = integrator_new(&o);
    assert_non_null(it);
    const int W = 64, H = 48;
    uint16_t *px = malloc((size_t)W * H * sizeof *px);
    assert_non_null(px);
    const double shifts[] = {0, 0, 0.05, -0.03};
    uint64_t seen_state[4] = {0, 0, 0, 0}; /* hidden w=0, unknown 0<w<m, observed occupied, observed free */
    for (size_t k = 0; k < sizeof shifts / sizeof shifts[0]; k++) {
        frame f;
        wall_frame(&f, px, W, H, shifts[k]);
        char err[256];
        if (integrate_frame(it, g, &f, NULL, NULL, err, sizeof err))
            fail_msg("%s", err);
        check_all(g);
    }
    for (size_t bi = 0; bi < grid_block_count(g); bi++) {
        const grid_block *b = grid_block_at(g, bi);
        for (int i = 0; i < GRID_B_VOL; i++) {
            int v = b->v[i], w = b->w[i];
            seen_state[0] += w == 0 && v == 1;
            seen_state[1] += w > 0 && w < 2;
            seen_state[2] += w >= 2 && v > 0;
            seen_state[3] += w >= 2 && v <= 0;
        }
    }
    for (int s = 0; s < 4; s++) /* the frames reached every row of the table */
        assert_true(seen_state[s] > 0);
    free(px);
    integrator_free(it);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_states),
        cmocka_unit_test(test_integrated_states),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
