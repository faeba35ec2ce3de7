/* Shared driver of the cubic-lattice extractors (sharp, dmc): splits a box of anchors into
 * tiles (bounded memory; each extractor picks a tile whose padded x extent fits one 64-bit
 * row, march/cubic/cubic_bits.h), finds the cuberilles of a row of anchors that are neither all
 * object nor all background with word operations, and emits a table entry's triangles at an
 * anchor. */
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_MARCH_H
#define FCCMESH_MARCH_CUBIC_CUBIC_MARCH_H
#include <stddef.h>
#include <stdint.h>
#include "grid/grid.h"
#include "march/cubic/cubic_cases.h"
#include "march/extractor.h"
#include "mesh/mesh.h"

/* One tile: anchors [lo, hi); scratch holds the words asked for in cubic_tiles. */
typedef int (*cubic_tile_fn)(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                             const cuberille_table *tb, uint64_t *scratch);

int cubic_tiles(const grid_t *g, const int lo[3], const int hi[3], const int tile[3], size_t scratch_words,
                tri_soup *out, march_stats *st, const cuberille_table *tb, cubic_tile_fn fn);

/* The 8 corner bits of the cuberille at bit i of four rows (y,z), (y+1,z), (y,z+1),
 * (y+1,z+1): corner k = (k&1, k>>1&1, k>>2&1) -> bit k. */
static inline unsigned cubic_corners(const uint64_t w[4], int i)
{
    return (unsigned)((w[0] >> i & 3) | (w[1] >> i & 3) << 2 | (w[2] >> i & 3) << 4 | (w[3] >> i & 3) << 6);
}

/* bits i of the anchor row whose cuberille has both object and background corners */
static inline uint64_t cubic_mixed(const uint64_t w[4])
{
    uint64_t any = w[0] | w[1] | w[2] | w[3], all = w[0] & w[1] & w[2] & w[3];
    return (any | any >> 1) & ~(all & all >> 1);
}

static inline int cubic_emit(tri_soup *out, const cuberille_table *tb, const ct_entry *e, int x, int y, int z)
{
    const int32_t bx = x * VKEY_DEN, by = y * VKEY_DEN, bz = z * VKEY_DEN;
    for (uint32_t t = e->first; t < e->first + e->n; t++) {
        const int16_t(*v)[3] = tb->t[t].v;
        if (soup_push(out, vkey_make(bx + v[0][0], by + v[0][1], bz + v[0][2]),
                      vkey_make(bx + v[1][0], by + v[1][1], bz + v[1][2]),
                      vkey_make(bx + v[2][0], by + v[2][1], bz + v[2][2])))
            return -1;
    }
    return 0;
}

#endif
