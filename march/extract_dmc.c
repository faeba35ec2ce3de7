/* `dmc`: discretised marching cubes on the cubic lattice, vertices at edge midpoints, the
 * case table generated with a per-face rule (diagonal object corners joined) so that
 * neighbouring cuberilles agree and the surface is closed (docs/sharp-boundary.md).
 *
 * Passes, per tile: gather occupancy of the tile's corners [lo, hi+1); per cuberille index
 * the table by its occupancy byte and emit. Reach 1: a cell reads only its corners.
 */
#include "march/cubic_march.h"
#include "march/cuberille_table.h"
#include "march/extractor.h"

static int dmc_tile(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                    const cuberille_table *tb, uint8_t *occ, uint8_t *f)
{
    (void)f;
    int dim[3];
    for (int a = 0; a < 3; a++)
        dim[a] = hi[a] - lo[a] + 1;
    grid_gather(g, lo, dim, occ);
    const long sy = dim[0], sz = (long)dim[0] * dim[1];
    const long off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++) {
            long i = (z - lo[2]) * sz + (y - lo[1]) * sy;
            for (int x = lo[0]; x < hi[0]; x++, i++) {
                unsigned o = 0;
                for (int k = 0; k < 8; k++)
                    o |= (unsigned)occ[i + off[k]] << k;
                if (!o || o == 255)
                    continue;
                if (st)
                    st->cells++;
                if (cubic_emit(out, tb, &tb->e[o], x, y, z))
                    return -1;
            }
        }
    return 0;
}

static int dmc_march_box(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    const cuberille_table *tb = cuberille_table_dmc();
    if (!tb || grid_lattice(g) != LATTICE_CUBIC)
        return -1;
    return cubic_tiles(g, lo, hi, 1, out, st, tb, dmc_tile);
}

const extractor EXTRACTOR_DMC = {
    .name = "dmc",
    .lattice = LATTICE_CUBIC,
    .reach = 1,
    .summary = "cubic: discretised marching cubes (mid-edge vertices, consistent faces)",
    .march_box = dmc_march_box,
};
