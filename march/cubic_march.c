#include "march/cubic_march.h"
#include <stdlib.h>

int cubic_tiles(const grid_t *g, const int lo[3], const int hi[3], int pad, tri_soup *out, march_stats *st,
                const cuberille_table *tb, cubic_tile_fn fn)
{
    for (int a = 0; a < 3; a++)
        if (hi[a] <= lo[a])
            return 0;
    size_t side = (size_t)CUBIC_TILE + (size_t)pad;
    uint8_t *occ = malloc(side * side * side), *f = malloc(side * side * side);
    int r = (occ && f) ? 0 : -1;
    for (int z = lo[2]; z < hi[2] && !r; z += CUBIC_TILE)
        for (int y = lo[1]; y < hi[1] && !r; y += CUBIC_TILE)
            for (int x = lo[0]; x < hi[0] && !r; x += CUBIC_TILE) {
                int tlo[3] = {x, y, z}, thi[3];
                for (int a = 0; a < 3; a++) {
                    thi[a] = tlo[a] + CUBIC_TILE;
                    if (thi[a] > hi[a])
                        thi[a] = hi[a];
                }
                r = fn(g, tlo, thi, out, st, tb, occ, f);
            }
    free(occ);
    free(f);
    return r;
}
