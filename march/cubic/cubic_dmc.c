/* `dmc`: discretised marching cubes on the cubic lattice, vertices at edge midpoints, the
 * case table generated with a per-face rule (diagonal object corners joined) so that
 * neighbouring cuberilles agree and the surface is closed (docs/sharp-boundary.md).
 *
 * Passes, per tile of at most 63 x 64 x 64 anchors: gather the occupancy of the tile's
 * corners [lo, hi+1) as bit rows (march/cubic/cubic_bits.h; uniform tiles stop here); per anchor
 * row find the mixed cuberilles with word operations, index the table by their occupancy
 * byte and emit. Reach 1: a cell reads only its corners.
 */
#include "march/cubic/cubic_bits.h"
#include "march/cubic/cubic_march.h"
#include "march/cubic/cubic_cases.h"
#include "march/extractor.h"

enum { DMC_TX = CB_MAX_X - 1, DMC_TYZ = 64 };

static int dmc_tile(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                    const cuberille_table *tb, uint64_t *o)
{
    int dim[3];
    for (int a = 0; a < 3; a++)
        dim[a] = hi[a] - lo[a] + 1;
    if (cubic_gather_bits(g, lo, dim, o) != CB_MIXED)
        return 0;
    const int ny = dim[1], w = hi[0] - lo[0];
    const uint64_t anchors = w >= 64 ? ~0ull : (1ull << w) - 1;
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++) {
            const long row = (long)(z - lo[2]) * ny + (y - lo[1]);
            const uint64_t r[4] = {o[row], o[row + 1], o[row + ny], o[row + ny + 1]};
            uint64_t mixed = cubic_mixed(r) & anchors;
            while (mixed) {
                int i = __builtin_ctzll(mixed);
                mixed &= mixed - 1;
                if (st)
                    st->cells++;
                if (cubic_emit(out, tb, &tb->e[cubic_corners(r, i)], lo[0] + i, y, z))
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
    const int tile[3] = {DMC_TX, DMC_TYZ, DMC_TYZ};
    return cubic_tiles(g, lo, hi, tile, (size_t)(DMC_TYZ + 1) * (DMC_TYZ + 1), out, st, tb, dmc_tile);
}

const extractor EXTRACTOR_DMC = {
    .name = "dmc",
    .lattice = LATTICE_CUBIC,
    .reach = 1,
    .summary = "cubic: discretised marching cubes (mid-edge vertices, consistent faces)",
    .march_box = dmc_march_box,
};
