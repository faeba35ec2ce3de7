/* Test helpers: exact grid equality and the grid's internal consistency. */
#ifndef FCCMESH_TESTS_EXTRACT_GRID_EQUAL_H
#define FCCMESH_TESTS_EXTRACT_GRID_EQUAL_H
#include <stdbool.h>
#include <string.h>
#include "grid/grid.h"

/* Same lattice, bit-equal transform, same clamp, same set of blocks with equal values. */
static inline bool grids_equal(const grid_t *a, const grid_t *b)
{
    if (grid_lattice(a) != grid_lattice(b) || memcmp(grid_xf(a), grid_xf(b), sizeof(lattice_xf)))
        return false;
    int8_t alo, ahi, blo, bhi;
    grid_get_clamp(a, &alo, &ahi);
    grid_get_clamp(b, &blo, &bhi);
    if (alo != blo || ahi != bhi || grid_block_count(a) != grid_block_count(b) ||
        grid_min_weight(a) != grid_min_weight(b))
        return false;
    int av[6], bv[6];
    int ha = grid_volume(a, av, av + 3), hb = grid_volume(b, bv, bv + 3);
    if (ha != hb || (ha && memcmp(av, bv, sizeof av)))
        return false;
    for (size_t i = 0; i < grid_block_count(a); i++) {
        const grid_block *x = grid_block_at(a, i), *y = grid_find_block(b, x->b[0], x->b[1], x->b[2]);
        if (!y || memcmp(x->v, y->v, sizeof x->v) || memcmp(x->w, y->w, sizeof x->w) ||
            x->n_occupied != y->n_occupied || x->in_volume != y->in_volume)
            return false;
    }
    return true;
}

/* Every block findable by its coordinates, its id matching, n_occupied the count of lattice
 * points that grid_occupied() calls occupied, in_volume as the volume box says, and on fcc no
 * occupied non-lattice position. */
static inline bool grid_consistent(const grid_t *g)
{
    for (size_t i = 0; i < grid_block_count(g); i++) {
        const grid_block *b = grid_block_at(g, i);
        if (grid_find_block(g, b->b[0], b->b[1], b->b[2]) != b || b->id != block_id_pack(b->b[0], b->b[1], b->b[2]))
            return false;
        int vl[3], vh[3], inv = grid_volume(g, vl, vh);
        for (int a = 0; a < 3; a++)
            inv = inv && b->b[a] >= vl[a] && b->b[a] <= vh[a];
        if (inv != b->in_volume)
            return false;
        uint32_t n = 0;
        for (int z = 0; z < GRID_B; z++)
            for (int y = 0; y < GRID_B; y++)
                for (int x = 0; x < GRID_B; x++) {
                    int li = (z * GRID_B + y) * GRID_B + x;
                    int X = b->b[0] * GRID_B + x, Y = b->b[1] * GRID_B + y, Z = b->b[2] * GRID_B + z;
                    /* the closure hull decides hidden points (grid_check_bits below): here only
                     * that no non-lattice position counts and the count adds up */
                    (void)li;
                    int occ = grid_occupied(g, X, Y, Z);
                    if (!lattice_is_point(grid_lattice(g), X, Y, Z)) {
                        if (occ)
                            return false;
                        continue;
                    }
                    n += (uint32_t)occ;
                }
        if (n != b->n_occupied)
            return false;
    }
    return grid_check_bits(g) != 0; /* bits against the values, the volume and the closure hull */
}

#endif
