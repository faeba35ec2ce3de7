/* `sharp`: the sharp-boundary representation on the cubic lattice (docs/sharp-boundary.md).
 *
 * Passes, per tile of at most CUBIC_TILE^3 anchors:
 *   1. gather the occupancy of the tile padded by SHARP_S_RADIUS below and
 *      SHARP_S_RADIUS + 1 above (grid_gather);
 *   2. boundary S: 6-border, pass 1 (concave edges), pass 2 (concave corners);
 *   3. per cuberille: index = occupancy byte | S byte << 8 into the generated table, emit its
 *      triangles at anchor * VKEY_DEN + offset.
 * A cuberille's output depends only on O and S at its 8 corners, hence on O within distance
 * 4 of them: reach 5. The output of a cell does not depend on the box it is marched in.
 */
#include <stdlib.h>
#include "march/cubic_march.h"
#include "march/cuberille_table.h"
#include "march/extractor.h"
#include "march/sharp_boundary.h"

static int sharp_tile(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                      const cuberille_table *tb, uint8_t *occ, uint8_t *f)
{
    const int r = SHARP_S_RADIUS;
    int plo[3], dim[3];
    for (int a = 0; a < 3; a++) {
        plo[a] = lo[a] - r;
        dim[a] = hi[a] - lo[a] + 2 * r + 1;
    }
    grid_gather(g, plo, dim, occ);
    size_t nall = (size_t)dim[0] * dim[1] * dim[2], nobj = 0;
    for (size_t i = 0; i < nall; i++)
        nobj += occ[i];
    if (!nobj || nobj == nall)
        return 0; /* all background or all object: no cuberille has a patch */
    sharp_boundary_compute(occ, dim, f);
    const long sy = dim[0], sz = (long)dim[0] * dim[1];
    const long off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++) {
            long i = (z - plo[2]) * sz + (y - plo[1]) * sy + (lo[0] - plo[0]);
            for (int x = lo[0]; x < hi[0]; x++, i++) {
                unsigned o = 0, s = 0;
                for (int k = 0; k < 8; k++) {
                    unsigned v = f[i + off[k]];
                    o |= (v & SB_OBJ) << k;
                    s |= ((v >> 2) & 1u) << k;
                }
                if (!o || o == 255)
                    continue;
                const ct_entry *e = &tb->e[o | s << 8];
                if (st) {
                    st->cells++;
                    st->nonmanifold += (e->flags & CT_NONMANIFOLD) != 0;
                }
                if (cubic_emit(out, tb, e, x, y, z))
                    return -1;
            }
        }
    return 0;
}

static int sharp_march_box(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    const cuberille_table *tb = cuberille_table_sharp();
    if (!tb || grid_lattice(g) != LATTICE_CUBIC)
        return -1;
    int pad = 2 * SHARP_S_RADIUS + 1;
    return cubic_tiles(g, lo, hi, pad, out, st, tb, sharp_tile);
}

const extractor EXTRACTOR_SHARP = {
    .name = "sharp",
    .lattice = LATTICE_CUBIC,
    .reach = SHARP_S_RADIUS + 1,
    .summary = "cubic: sharp-boundary representation (6-border, concavity masks, restricted connectivity)",
    .march_box = sharp_march_box,
};
