/* Shared driver of the cubic-lattice extractors (sharp, dmc): splits a box of anchors into
 * tiles of at most CUBIC_TILE per axis (bounded memory), and emits a table entry's triangles
 * at an anchor. */
#ifndef FCCMESH_MARCH_CUBIC_MARCH_H
#define FCCMESH_MARCH_CUBIC_MARCH_H
#include <stdint.h>
#include "grid/grid.h"
#include "march/cuberille_table.h"
#include "march/extractor.h"
#include "march/mesh.h"

#define CUBIC_TILE 64

/* One tile: anchors [lo, hi); occ and f are scratch of (CUBIC_TILE + pad)^3 bytes. */
typedef int (*cubic_tile_fn)(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                             const cuberille_table *tb, uint8_t *occ, uint8_t *f);

int cubic_tiles(const grid_t *g, const int lo[3], const int hi[3], int pad, tri_soup *out, march_stats *st,
                const cuberille_table *tb, cubic_tile_fn fn);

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
